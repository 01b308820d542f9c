//! [`KitchenConfig`]: everything that selects a kitchen variant, loadable from TOML
//! (`mosaud_base::config::load_toml`). Unknown keys are rejected.
//!
//! Defaults (an empty TOML table gives exactly these):
//! ```toml
//! tasks = "kitchen-partial"      # or "kitchen-complete" / "kitchen-mixed", or a list:
//!                                # tasks = ["microwave", "kettle", "hinge cabinet"]
//! reward_mode = "online"         # "online" (= eval), "training" or "dataset"
//! observation_noise = true       # D4RL's uniform noise on the 30 qpos observation dims
//! max_episode_steps = 280        # truncation (TimeLimit)
//! substeps = 40                  # mj_step calls per env step (frame_skip)
//! ```

use crate::tasks::{KitchenTask, TaskMask, TaskSetName};
use mosaud_base::EnvError;
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};
use std::fmt;

/// How rewards and termination work (`kitchen-env.md` §8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardMode {
    /// D4RL as registered (eval and online): a target task pays 1 the first step it is
    /// satisfied and never again (`REMOVE_TASKS_WHEN_COMPLETE`); the episode terminates when
    /// every target task has been completed (`TERMINATE_ON_TASK_COMPLETE`).
    #[default]
    #[serde(alias = "eval")]
    Online,
    /// The MoSAUD training env: reward = number of target tasks satisfied *now* (0..=4),
    /// no early end; episodes end only by truncation at `max_episode_steps` (mask 1).
    /// Same code path as [`RewardMode::Dataset`]; the name documents intent in configs.
    Training,
    /// Dataset generation/relabelling ("Markovian reward"): reward = number of target tasks
    /// satisfied now, no removal, no termination. Generators usually raise
    /// `max_episode_steps`, since D4RL demos were not capped at 280.
    Dataset,
}

impl RewardMode {
    /// Whether a completed task stops paying and the episode ends when all are done.
    pub fn removes_completed_tasks(self) -> bool {
        matches!(self, Self::Online)
    }
}

/// Which tasks an env targets: a D4RL set name or an explicit list of tasks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TaskSelection {
    Named(TaskSetName),
    List(Vec<KitchenTask>),
}

impl TaskSelection {
    /// The selected tasks in the order given.
    pub fn tasks(&self) -> Vec<KitchenTask> {
        match self {
            Self::Named(n) => n.tasks().to_vec(),
            Self::List(l) => l.clone(),
        }
    }
}

impl Serialize for TaskSelection {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Named(n) => s.serialize_str(n.name()),
            Self::List(l) => l.serialize(s),
        }
    }
}

// Hand-written so a wrong name gets a message listing the valid ones (an untagged enum would
// only say "did not match any variant").
impl<'de> Deserialize<'de> for TaskSelection {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = TaskSelection;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a task set name (\"kitchen-complete\", \"kitchen-partial\", \"kitchen-mixed\") or a list of task names")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<TaskSelection, E> {
                TaskSetName::parse(v).map(TaskSelection::Named).ok_or_else(|| {
                    E::custom(format!(
                        "unknown task set `{v}`: expected kitchen-complete, kitchen-partial or kitchen-mixed (or a list of tasks)"
                    ))
                })
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<TaskSelection, A::Error> {
                let mut tasks = Vec::new();
                while let Some(t) = seq.next_element::<KitchenTask>()? {
                    tasks.push(t);
                }
                Ok(TaskSelection::List(tasks))
            }
        }
        d.deserialize_any(V)
    }
}

/// Configuration of a [`crate::KitchenEnv`]. See the module docs for the TOML form and defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KitchenConfig {
    /// Target tasks. Default `"kitchen-partial"` (microwave, kettle, light switch, slide cabinet).
    #[serde(default = "default_tasks")]
    pub tasks: TaskSelection,
    /// Reward and termination semantics. Default `online` (D4RL eval semantics).
    #[serde(default)]
    pub reward_mode: RewardMode,
    /// D4RL observation noise on (default) or off (exact qpos, e.g. for parity checks).
    #[serde(default = "default_noise")]
    pub observation_noise: bool,
    /// Time limit in env steps. Default 280.
    #[serde(default = "default_max_steps")]
    pub max_episode_steps: usize,
    /// Physics steps (0.002 s each) per env step. Default 40 (12.5 Hz).
    #[serde(default = "default_substeps")]
    pub substeps: usize,
}

fn default_tasks() -> TaskSelection {
    TaskSelection::Named(TaskSetName::Partial)
}
fn default_noise() -> bool {
    true
}
fn default_max_steps() -> usize {
    280
}
fn default_substeps() -> usize {
    40
}

impl Default for KitchenConfig {
    fn default() -> Self {
        Self {
            tasks: default_tasks(),
            reward_mode: RewardMode::default(),
            observation_noise: default_noise(),
            max_episode_steps: default_max_steps(),
            substeps: default_substeps(),
        }
    }
}

impl KitchenConfig {
    /// The default config for a named task set (`"kitchen-mixed"`, …).
    pub fn named(set: TaskSetName) -> Self {
        Self { tasks: TaskSelection::Named(set), ..Self::default() }
    }

    /// Checks the values and returns the target task mask.
    pub fn validate(&self) -> Result<TaskMask, EnvError> {
        let tasks = self.tasks.tasks();
        if tasks.is_empty() {
            return Err(EnvError::Config("`tasks` is an empty list: name at least one task".into()));
        }
        let mask = TaskMask::from_tasks(&tasks);
        if mask.len() != tasks.len() {
            return Err(EnvError::Config(format!("`tasks` lists a task twice: {tasks:?}")));
        }
        if self.max_episode_steps == 0 {
            return Err(EnvError::Config("`max_episode_steps` must be at least 1".into()));
        }
        if self.substeps == 0 {
            return Err(EnvError::Config("`substeps` must be at least 1 (D4RL uses 40)".into()));
        }
        Ok(mask)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mosaud_base::config::parse_toml;
    use std::path::Path;

    #[test]
    fn toml_defaults_names_lists_and_errors() {
        let p = Path::new("kitchen.toml");
        assert_eq!(parse_toml::<KitchenConfig>(p, "").unwrap(), KitchenConfig::default());
        let c: KitchenConfig = parse_toml(
            p,
            "tasks = [\"microwave\", \"hinge_cabinet\"]\nreward_mode = \"eval\"\nobservation_noise = false",
        )
        .unwrap();
        assert_eq!(c.tasks.tasks(), vec![KitchenTask::Microwave, KitchenTask::HingeCabinet]);
        assert_eq!(c.reward_mode, RewardMode::Online);
        assert!(!c.observation_noise);
        let c: KitchenConfig = parse_toml(p, "tasks = \"kitchen-mixed\"\nreward_mode = \"dataset\"").unwrap();
        assert_eq!(c.tasks, TaskSelection::Named(TaskSetName::Mixed));

        let e = parse_toml::<KitchenConfig>(p, "tasks = \"kitchen-full\"").unwrap_err().to_string();
        assert!(e.contains("kitchen-full") && e.contains("kitchen-mixed"), "{e}");
        let e = parse_toml::<KitchenConfig>(p, "tasks = [\"toaster\"]").unwrap_err().to_string();
        assert!(e.contains("toaster"), "{e}");
        let e = parse_toml::<KitchenConfig>(p, "noise = false").unwrap_err().to_string();
        assert!(e.contains("noise"), "{e}");

        let dup = KitchenConfig {
            tasks: TaskSelection::List(vec![KitchenTask::Kettle, KitchenTask::Kettle]),
            ..KitchenConfig::default()
        };
        assert!(dup.validate().unwrap_err().to_string().contains("twice"));
        let empty = KitchenConfig { tasks: TaskSelection::List(vec![]), ..KitchenConfig::default() };
        assert!(empty.validate().unwrap_err().to_string().contains("empty"));
    }

    #[test]
    fn default_config_round_trips_through_toml() {
        let text = toml::to_string(&KitchenConfig::default()).unwrap();
        assert!(text.contains("tasks = \"kitchen-partial\""), "{text}");
        let back: KitchenConfig = parse_toml(Path::new("x.toml"), &text).unwrap();
        assert_eq!(back, KitchenConfig::default());
    }
}
