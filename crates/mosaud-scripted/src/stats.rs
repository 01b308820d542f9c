//! A dataset report (`mosaud data stats`): sizes, episode lengths, which subtasks each episode
//! completes and in what order, and action statistics. Task completion is judged on the
//! stored noisy observations (D4RL's rule: within 0.3 of the goal), so it works on any
//! kitchen dataset, generated or original.

use mosaud_data::{ACTION_DIM, Dataset};
use mosaud_env::KitchenTask;
use std::collections::BTreeMap;
use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub struct DatasetStats {
    pub name: String,
    pub rows: usize,
    pub lengths: Vec<usize>,
    /// Episodes in which each task of [`KitchenTask::ALL`] is ever satisfied.
    pub task_episodes: [usize; 7],
    /// Order in which tasks first became satisfied → number of episodes.
    pub orders: BTreeMap<Vec<KitchenTask>, usize>,
    /// Per action dim: (mean, std, min, max).
    pub actions: Vec<(f64, f64, f64, f64)>,
    /// Reward range.
    pub reward_min: f32,
    pub reward_max: f32,
    pub terminals: usize,
    pub timeouts: usize,
}

impl DatasetStats {
    pub fn of(d: &Dataset) -> Self {
        let mut task_episodes = [0; 7];
        let mut orders = BTreeMap::new();
        let mut lengths = vec![];
        for ep in d.episodes() {
            lengths.push(ep.len());
            let mut first: Vec<(usize, KitchenTask)> = vec![];
            for i in ep.clone() {
                let q: Vec<f64> = d.agent_observation(i).iter().map(|&x| f64::from(x)).collect();
                for t in KitchenTask::ALL {
                    if !first.iter().any(|&(_, f)| f == t) && t.is_satisfied(&q) {
                        first.push((i, t));
                    }
                }
            }
            for &(_, t) in &first {
                task_episodes[t.index()] += 1;
            }
            *orders.entry(first.into_iter().map(|(_, t)| t).collect()).or_insert(0) += 1;
        }
        let n = d.len().max(1) as f64;
        let actions = (0..ACTION_DIM)
            .map(|j| {
                let col = d.actions.iter().skip(j).step_by(ACTION_DIM).map(|&x| f64::from(x));
                let (mut s, mut s2, mut lo, mut hi) = (0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
                for x in col {
                    s += x;
                    s2 += x * x;
                    lo = lo.min(x);
                    hi = hi.max(x);
                }
                let mean = s / n;
                (mean, (s2 / n - mean * mean).max(0.0).sqrt(), lo, hi)
            })
            .collect();
        Self {
            name: d.name.clone(),
            rows: d.len(),
            lengths,
            task_episodes,
            orders,
            actions,
            reward_min: d.rewards.iter().copied().fold(f32::INFINITY, f32::min),
            reward_max: d.rewards.iter().copied().fold(f32::NEG_INFINITY, f32::max),
            terminals: d.terminals.iter().filter(|&&t| t).count(),
            timeouts: d.timeouts.iter().filter(|&&t| t).count(),
        }
    }

    /// Sorted episode lengths' (min, median, mean, max).
    pub fn length_summary(&self) -> (usize, usize, f64, usize) {
        let mut l = self.lengths.clone();
        l.sort_unstable();
        if l.is_empty() {
            return (0, 0, 0.0, 0);
        }
        (l[0], l[l.len() / 2], l.iter().sum::<usize>() as f64 / l.len() as f64, l[l.len() - 1])
    }
}

impl fmt::Display for DatasetStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (lo, med, mean, hi) = self.length_summary();
        writeln!(f, "dataset {}", self.name)?;
        writeln!(
            f,
            "rows {}  episodes {}  terminals {}  timeouts {}",
            self.rows,
            self.lengths.len(),
            self.terminals,
            self.timeouts
        )?;
        writeln!(f, "episode length: min {lo}  median {med}  mean {mean:.1}  max {hi}")?;
        let mut hist = BTreeMap::new();
        for &l in &self.lengths {
            *hist.entry(l / 50 * 50).or_insert(0usize) += 1;
        }
        for (b, c) in hist {
            writeln!(
                f,
                "  {:>4}-{:<4} {:>5} {}",
                b,
                b + 49,
                c,
                "#".repeat((c * 60).div_ceil(self.lengths.len().max(1)))
            )?;
        }
        writeln!(f, "reward range [{}, {}]", self.reward_min, self.reward_max)?;
        writeln!(f, "episodes completing each task (on the noisy observations):")?;
        for t in KitchenTask::ALL {
            writeln!(f, "  {:<14} {:>5}", t.name(), self.task_episodes[t.index()])?;
        }
        writeln!(f, "completion orders ({} distinct; most common first):", self.orders.len())?;
        let mut orders: Vec<_> = self.orders.iter().collect();
        orders.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
        for (order, c) in orders.iter().take(12) {
            let names: Vec<&str> = order.iter().map(|t| t.name()).collect();
            writeln!(f, "  {:>5}  {}", c, if names.is_empty() { "(none)".into() } else { names.join(" → ") })?;
        }
        writeln!(f, "actions (dim: mean std min max):")?;
        for (j, (m, s, lo, hi)) in self.actions.iter().enumerate() {
            writeln!(f, "  a{j}: {m:+.3} {s:.3} {lo:+.3} {hi:+.3}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mosaud_data::FULL_OBS_DIM;

    /// Two episodes: the first opens the microwave at row 1 then turns the light at row 2,
    /// the second does nothing.
    fn tiny() -> Dataset {
        let mut obs = vec![0.0f32; 5 * FULL_OBS_DIM];
        for r in 1..3 {
            obs[r * FULL_OBS_DIM + 22] = -0.7;
        }
        obs[2 * FULL_OBS_DIM + 17] = -0.69;
        obs[2 * FULL_OBS_DIM + 18] = -0.05;
        let mut acts = vec![0.0f32; 5 * ACTION_DIM];
        acts[0] = 0.5;
        acts[ACTION_DIM] = -0.5;
        Dataset::new(
            "tiny",
            obs,
            acts,
            vec![0.0, 1.0, 2.0, 0.0, 0.0],
            vec![false, false, true, false, true],
            vec![false; 5],
            vec![3, 5],
        )
        .unwrap()
    }

    #[test]
    fn completions_orders_and_action_moments() {
        let s = DatasetStats::of(&tiny());
        assert_eq!(s.lengths, vec![3, 2]);
        assert_eq!(s.task_episodes[KitchenTask::Microwave.index()], 1);
        assert_eq!(s.task_episodes[KitchenTask::LightSwitch.index()], 1);
        assert_eq!(s.task_episodes[KitchenTask::Kettle.index()], 0);
        assert_eq!(s.orders.get(&vec![KitchenTask::Microwave, KitchenTask::LightSwitch]), Some(&1));
        assert_eq!(s.orders.get(&vec![]), Some(&1));
        let (mean, std, lo, hi) = s.actions[0];
        assert!((mean - 0.0).abs() < 1e-12 && (std - (0.1f64).sqrt()).abs() < 1e-6 && lo == -0.5 && hi == 0.5);
        assert_eq!((s.reward_min, s.reward_max, s.terminals), (0.0, 2.0, 2));
        let text = s.to_string();
        assert!(text.contains("episodes 2") && text.contains("microwave → light switch"), "{text}");
    }

    #[test]
    fn plot_renders_a_png_without_system_fonts() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("p.png");
        crate::plot::draw(&DatasetStats::of(&tiny()), &png).unwrap();
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert!(bytes.len() > 2000);
    }
}
