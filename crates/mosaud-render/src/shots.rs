//! [`Shot`]: one frame's state (the 30 qpos entries) with its [`Caption`] (step, skill,
//! completions so far), built from a running env ([`Recorder`]) or from recorded states
//! ([`shots_from_states`]: dataset rows, replay traces).

use mosaud_base::Step;
use mosaud_env::layout::NQ;
use mosaud_env::{KitchenEnv, KitchenInfo, KitchenTask, TaskMask};

/// What the overlay writes on a frame.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Caption {
    /// A heading, e.g. `demo`, `replay` or `seed 43`.
    pub title: String,
    /// Env steps since the episode's start (0: its first state).
    pub step: usize,
    /// Index of the skill being executed (steps `k·H + 1 ..= (k + 1)·H` run skill `k`); `None`
    /// before the first step or without skills.
    pub skill: Option<usize>,
    /// The tasks listed, each with the step it was completed at, if it is by now.
    pub tasks: Vec<(KitchenTask, Option<usize>)>,
}

/// One frame to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Shot {
    pub qpos: Vec<f64>,
    pub caption: Caption,
}

/// The skill executed in step `step` (1-based) with skills of `horizon` steps.
pub fn skill_of_step(step: usize, horizon: Option<usize>) -> Option<usize> {
    horizon.filter(|&h| h > 0 && step > 0).map(|h| (step - 1) / h)
}

/// Builds the shots of an episode as it runs: pass [`Recorder::observe`] to
/// [`mosaud_env::run_episode_observed`] (or call it after the reset and after each step). It
/// reads the env's true qpos and its step report only.
#[derive(Debug, Clone)]
pub struct Recorder {
    title: String,
    tasks: Vec<KitchenTask>,
    horizon: Option<usize>,
    done: Vec<Option<usize>>,
    pub shots: Vec<Shot>,
}

impl Recorder {
    /// Lists `tasks` (usually the env's targets) in the captions; `horizon`: skill length H.
    pub fn new(title: impl Into<String>, tasks: Vec<KitchenTask>, horizon: Option<usize>) -> Self {
        let done = vec![None; tasks.len()];
        Self { title: title.into(), tasks, horizon, done, shots: Vec::new() }
    }

    /// Records the env's state after the reset (`step = None`) or after `step`.
    pub fn observe(&mut self, env: &KitchenEnv, step: Option<&Step<KitchenInfo>>) {
        let t = step.map_or(0, |s| s.info.step);
        if t == 0 {
            self.done.iter_mut().for_each(|d| *d = None);
        }
        if let Some(s) = step {
            for (task, done) in self.tasks.iter().zip(&mut self.done) {
                if done.is_none() && s.info.completed.contains(*task) {
                    *done = Some(t);
                }
            }
        }
        let caption = Caption {
            title: self.title.clone(),
            step: t,
            skill: skill_of_step(t, self.horizon),
            tasks: self.tasks.iter().copied().zip(self.done.iter().copied()).collect(),
        };
        self.shots.push(Shot { qpos: env.data().qpos().to_vec(), caption });
    }
}

/// Shots of recorded states (state `i` after `i` steps), e.g. a dataset episode's
/// observations or a replay trace. A task counts as completed at the first state that
/// satisfies it (`TaskMask::satisfied_by`) if the first state does not; the tasks listed are
/// those completed within the states, in the order of completion.
pub fn shots_from_states(title: &str, states: &[Vec<f64>], horizon: Option<usize>) -> Vec<Shot> {
    let Some(first) = states.first() else { return Vec::new() };
    let at_start = TaskMask::satisfied_by(&first[..NQ.min(first.len())]);
    let mut order: Vec<(KitchenTask, usize)> = Vec::new();
    for (i, q) in states.iter().enumerate() {
        let now = TaskMask::satisfied_by(&q[..NQ.min(q.len())]).difference(at_start);
        for task in now.iter() {
            if !order.iter().any(|(t, _)| *t == task) {
                order.push((task, i));
            }
        }
    }
    (0..states.len())
        .map(|i| Shot {
            qpos: states[i].clone(),
            caption: Caption {
                title: title.into(),
                step: i,
                skill: skill_of_step(i, horizon),
                tasks: order.iter().map(|&(t, at)| (t, (at <= i).then_some(at))).collect(),
            },
        })
        .collect()
}

/// Every `stride`-th shot, and the last one (so that the final state is always shown).
pub fn thin(shots: Vec<Shot>, stride: usize) -> Vec<Shot> {
    let (stride, n) = (stride.max(1), shots.len());
    shots.into_iter().enumerate().filter(|(i, _)| i % stride == 0 || i + 1 == n).map(|(_, s)| s).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mosaud_env::layout::INIT_QPOS;

    #[test]
    fn skills_and_completions_from_states() {
        assert_eq!(skill_of_step(0, Some(4)), None);
        assert_eq!(
            (skill_of_step(1, Some(4)), skill_of_step(4, Some(4)), skill_of_step(5, Some(4))),
            (Some(0), Some(0), Some(1))
        );
        assert_eq!(skill_of_step(3, None), None);
        // The microwave's goal reached at state 2, nothing else.
        let start = INIT_QPOS.to_vec();
        let mut open = start.clone();
        open[KitchenTask::Microwave.indices()[0]] = KitchenTask::Microwave.goal()[0];
        let states = vec![start.clone(), start.clone(), open.clone(), open];
        let shots = shots_from_states("demo", &states, Some(2));
        assert_eq!(shots.len(), 4);
        assert_eq!(shots[1].caption.tasks, vec![(KitchenTask::Microwave, None)]);
        assert_eq!(shots[3].caption.tasks, vec![(KitchenTask::Microwave, Some(2))]);
        assert_eq!((shots[3].caption.step, shots[3].caption.skill), (3, Some(1)));
        let every_other = thin(shots_from_states("demo", &states, None), 2);
        assert_eq!(every_other.iter().map(|s| s.caption.step).collect::<Vec<_>>(), vec![0, 2, 3]);
    }
}
