//! The seven kitchen tasks, their qpos indices and goals, and the named task sets
//! (`kitchen-env.md` §7, §9).
//!
//! A task is satisfied when the L2 distance between the observation entries at its indices and
//! its goal is below [`BONUS_THRESH`] (0.3). Like D4RL, the check runs on the *noisy*
//! observation.

use crate::layout::NQ;
use serde::{Deserialize, Serialize};
use std::fmt;

/// D4RL `BONUS_THRESH`.
pub const BONUS_THRESH: f64 = 0.3;

/// One kitchen subtask. Serialised with D4RL's names (`"light switch"`, …); the snake_case
/// spelling (`"light_switch"`) is accepted too.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum KitchenTask {
    #[serde(rename = "bottom burner", alias = "bottom_burner")]
    BottomBurner,
    #[serde(rename = "top burner", alias = "top_burner")]
    TopBurner,
    #[serde(rename = "light switch", alias = "light_switch")]
    LightSwitch,
    #[serde(rename = "slide cabinet", alias = "slide_cabinet")]
    SlideCabinet,
    #[serde(rename = "hinge cabinet", alias = "hinge_cabinet")]
    HingeCabinet,
    #[serde(rename = "microwave")]
    Microwave,
    #[serde(rename = "kettle")]
    Kettle,
}

impl KitchenTask {
    /// All seven, in D4RL's `OBS_ELEMENT_INDICES` order (also the [`TaskMask`] bit order).
    pub const ALL: [KitchenTask; 7] = [
        Self::BottomBurner,
        Self::TopBurner,
        Self::LightSwitch,
        Self::SlideCabinet,
        Self::HingeCabinet,
        Self::Microwave,
        Self::Kettle,
    ];

    /// Position in [`KitchenTask::ALL`] (0..7).
    pub fn index(self) -> usize {
        self as usize
    }

    /// D4RL's name of the task.
    pub fn name(self) -> &'static str {
        match self {
            Self::BottomBurner => "bottom burner",
            Self::TopBurner => "top burner",
            Self::LightSwitch => "light switch",
            Self::SlideCabinet => "slide cabinet",
            Self::HingeCabinet => "hinge cabinet",
            Self::Microwave => "microwave",
            Self::Kettle => "kettle",
        }
    }

    /// qpos / observation indices the task is judged on (D4RL `OBS_ELEMENT_INDICES`).
    pub fn indices(self) -> &'static [usize] {
        match self {
            Self::BottomBurner => &[11, 12],
            Self::TopBurner => &[15, 16],
            Self::LightSwitch => &[17, 18],
            Self::SlideCabinet => &[19],
            Self::HingeCabinet => &[20, 21],
            Self::Microwave => &[22],
            Self::Kettle => &[23, 24, 25, 26, 27, 28, 29],
        }
    }

    /// Goal values at [`KitchenTask::indices`] (D4RL `OBS_ELEMENT_GOALS`).
    pub fn goal(self) -> &'static [f64] {
        match self {
            Self::BottomBurner => &[-0.88, -0.01],
            Self::TopBurner => &[-0.92, -0.01],
            Self::LightSwitch => &[-0.69, -0.05],
            Self::SlideCabinet => &[0.37],
            Self::HingeCabinet => &[0.0, 1.45],
            Self::Microwave => &[-0.75],
            Self::Kettle => &[-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06],
        }
    }

    /// L2 distance between `qpos` (a 30-d state or the first 30 observation dims) and the goal.
    pub fn distance(self, qpos: &[f64]) -> f64 {
        self.indices().iter().zip(self.goal()).map(|(&i, g)| (qpos[i] - g).powi(2)).sum::<f64>().sqrt()
    }

    /// Whether `qpos` is within [`BONUS_THRESH`] of the goal.
    pub fn is_satisfied(self, qpos: &[f64]) -> bool {
        self.distance(qpos) < BONUS_THRESH
    }
}

impl fmt::Display for KitchenTask {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A set of kitchen tasks as a 7-bit mask (bit = [`KitchenTask::index`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct TaskMask(u8);

impl TaskMask {
    pub const EMPTY: TaskMask = TaskMask(0);

    pub fn from_tasks(tasks: &[KitchenTask]) -> Self {
        let mut m = Self::EMPTY;
        for &t in tasks {
            m.insert(t);
        }
        m
    }

    /// The tasks of [`KitchenTask::ALL`] satisfied by `qpos`.
    pub fn satisfied_by(qpos: &[f64]) -> Self {
        let mut m = Self::EMPTY;
        for t in KitchenTask::ALL {
            if t.is_satisfied(qpos) {
                m.insert(t);
            }
        }
        m
    }

    pub fn insert(&mut self, task: KitchenTask) {
        self.0 |= 1 << task.index();
    }

    pub fn contains(self, task: KitchenTask) -> bool {
        self.0 & (1 << task.index()) != 0
    }

    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    pub fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    pub fn intersection(self, other: Self) -> Self {
        Self(self.0 & other.0)
    }

    pub fn difference(self, other: Self) -> Self {
        Self(self.0 & !other.0)
    }

    /// The member tasks in [`KitchenTask::ALL`] order.
    pub fn iter(self) -> impl Iterator<Item = KitchenTask> {
        KitchenTask::ALL.into_iter().filter(move |t| self.contains(*t))
    }

    /// Raw bits (bit i = `KitchenTask::ALL[i]`), e.g. for storing in datasets.
    pub fn bits(self) -> u8 {
        self.0
    }
}

impl fmt::Display for TaskMask {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = self.iter().map(KitchenTask::name).collect();
        write!(f, "{{{}}}", names.join(", "))
    }
}

/// The named task sets of D4RL's registered kitchen envs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TaskSetName {
    /// `kitchen-complete-v0`: microwave, kettle, light switch, slide cabinet.
    #[serde(rename = "kitchen-complete")]
    Complete,
    /// `kitchen-partial-v0`: the same four tasks as complete (only the dataset differs).
    #[serde(rename = "kitchen-partial")]
    Partial,
    /// `kitchen-mixed-v0`: microwave, kettle, **bottom burner**, light switch.
    #[serde(rename = "kitchen-mixed")]
    Mixed,
}

impl TaskSetName {
    pub const ALL: [TaskSetName; 3] = [Self::Complete, Self::Partial, Self::Mixed];

    pub fn name(self) -> &'static str {
        match self {
            Self::Complete => "kitchen-complete",
            Self::Partial => "kitchen-partial",
            Self::Mixed => "kitchen-mixed",
        }
    }

    /// The set's tasks in D4RL's `TASK_ELEMENTS` order.
    pub fn tasks(self) -> &'static [KitchenTask] {
        use KitchenTask::*;
        match self {
            Self::Complete | Self::Partial => &[Microwave, Kettle, LightSwitch, SlideCabinet],
            Self::Mixed => &[Microwave, Kettle, BottomBurner, LightSwitch],
        }
    }

    /// Parses a set name; accepts an optional `-v0` suffix.
    pub fn parse(name: &str) -> Option<Self> {
        let base = name.strip_suffix("-v0").unwrap_or(name);
        Self::ALL.into_iter().find(|s| s.name() == base)
    }
}

/// The 30-d goal block of the observation: zeros, with each target task's goal written at
/// its indices (D4RL `_get_task_goal`).
pub fn goal_vector(tasks: TaskMask) -> [f64; NQ] {
    let mut goal = [0.0; NQ];
    for t in tasks.iter() {
        for (&i, &g) in t.indices().iter().zip(t.goal()) {
            goal[i] = g;
        }
    }
    goal
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_and_goal_block_match_the_doc() {
        let partial = TaskMask::from_tasks(TaskSetName::Partial.tasks());
        let g = goal_vector(partial);
        assert_eq!(g[22], -0.75);
        assert_eq!(&g[23..30], &[-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06]);
        assert_eq!((g[17], g[18], g[19]), (-0.69, -0.05, 0.37));
        assert_eq!((g[11], g[12]), (0.0, 0.0));
        let mixed = goal_vector(TaskMask::from_tasks(TaskSetName::Mixed.tasks()));
        assert_eq!((mixed[11], mixed[12], mixed[19]), (-0.88, -0.01, 0.0));
        assert_eq!(TaskSetName::parse("kitchen-mixed-v0"), Some(TaskSetName::Mixed));
        assert_eq!(TaskSetName::parse("kitchen-foo"), None);
        assert_eq!(partial.len(), 4);
        assert_eq!(partial.to_string(), "{light switch, slide cabinet, microwave, kettle}");
    }
}
