//! How accurate D is over several skill steps: the k-step **open-loop** prediction error of
//! `mosaud dynamics report`, the question the planner depends on (it rolls D forward 5 skill
//! steps, `reference-algorithm.md` §9.2).
//!
//! The labelled chunks of an episode (one per start row t, [`mosaud_core::SkillBatch`]
//! `obs` = s_t, `skills` = ã_t, `next_obs` = s_{t+H}) link into **chains** of consecutive
//! chunks t, t+H, t+2H, … ([`build_chains`]); a chain never leaves its episode, so neither
//! does any prediction. From every chain position i, D is rolled k = 1..K skill steps with
//! the recorded skills, feeding its own predictions back in:
//!
//! ```text
//! ŝ_0 = s_{t_i},   ŝ_j = D(ŝ_{j-1}, ã_{t_{i+j-1}}),   error_k = ŝ_k − s_{t_{i+k}}
//! ```
//!
//! ([`rollout`]). A **window** is one start (chain, i); it reaches depth
//! min(K, L − i) for a chain of L chunks, so the depth-k rows are every window that has k
//! more chunks in its chain. Beside D stands the **copy-the-state baseline** ŝ_k = s_{t_i} on
//! exactly the same windows. Errors are MSEs over rows and dims, per kitchen state group
//! ([`crate::state_groups`]) when the observation is the 30-d kitchen one, summed in f64.
//!
//! The same rollout can be scored against other targets, e.g. the states reached by
//! executing the same skills in the simulator ([`Rollout::against`]).

use crate::state_groups::group_means;
use mosaud_core::{SkillBatch, SkillDynamics};
use std::collections::HashMap;
use std::ops::Range;
use tch::{Device, Kind, Tensor};

/// Chains of consecutive chunks: `start_rows[i]` is the dataset row where chunk i starts
/// (its s_t); `episodes` are sorted, disjoint row ranges. Chunk i is used only when its
/// episode is one of `episodes` and s_{t+H} lies inside it (`t + H < end`); chunk j follows
/// chunk i when it starts at `t + horizon` in the same episode. Returns the chains as chunk
/// indices, each in row order, ordered by first row; every usable chunk is in exactly one.
/// Panics when `horizon` is 0.
pub fn build_chains(start_rows: &[usize], episodes: &[Range<usize>], horizon: usize) -> Vec<Vec<usize>> {
    assert!(horizon > 0, "build_chains: the skill horizon must be at least 1 step");
    let episode_of = |row: usize| {
        let e = episodes.partition_point(|r| r.end <= row);
        (e < episodes.len() && episodes[e].contains(&row)).then_some(e)
    };
    // Usable chunks by start row (the first chunk of a row if the rows repeat).
    let mut by_row: HashMap<usize, (usize, usize)> = HashMap::new();
    for (i, &row) in start_rows.iter().enumerate() {
        if let Some(e) = episode_of(row).filter(|&e| row + horizon < episodes[e].end) {
            by_row.entry(row).or_insert((i, e));
        }
    }
    let mut heads: Vec<(usize, usize, usize)> = by_row
        .iter()
        .filter(|&(&row, &(_, e))| row < horizon || by_row.get(&(row - horizon)).is_none_or(|p| p.1 != e))
        .map(|(&row, &(i, e))| (row, i, e))
        .collect();
    heads.sort_unstable();
    heads
        .into_iter()
        .map(|(mut row, i, e)| {
            let mut chain = vec![i];
            while let Some(&(j, _)) = by_row.get(&(row + horizon)).filter(|p| p.1 == e) {
                chain.push(j);
                row += horizon;
            }
            chain
        })
        .collect()
}

/// One start of an open-loop prediction: position `start` of chain `chain`, rolled `len`
/// skill steps (min(K, chain length − start)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    pub chain: usize,
    pub start: usize,
    pub len: usize,
}

/// The depth-k rows of a rollout: every window with `len ≥ k`, in window order.
#[derive(Debug)]
pub struct Depth {
    pub k: usize,
    /// Indices into [`Rollout::windows`].
    pub windows: Vec<usize>,
    /// D's chained prediction ŝ_k `[N,S]`.
    pub predicted: Tensor,
    /// The recorded s_{t_{i+k}} `[N,S]`.
    pub recorded: Tensor,
    /// The window's start state s_{t_i} `[N,S]` (the copy-state prediction).
    pub start: Tensor,
}

/// D rolled open loop from every window, depths 1..=K.
#[derive(Debug)]
pub struct Rollout {
    pub windows: Vec<Window>,
    /// `depths[k − 1]` for k = 1..=K (present, possibly empty, for every k).
    pub depths: Vec<Depth>,
}

/// An MSE over `n` rows and all dims, and per kitchen state group (empty unless the
/// observation is the kitchen's 30-d one). NaN when `n` = 0.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupedMse {
    pub n: usize,
    pub mse: f64,
    pub groups: Vec<(&'static str, f64)>,
}

/// The errors at one depth k over the same rows.
#[derive(Debug, Clone, PartialEq)]
pub struct KStepErrors {
    pub k: usize,
    /// D's chained prediction against the targets.
    pub model: GroupedMse,
    /// The copy-the-state baseline ŝ_k = s_{t_i} against the targets.
    pub copy: GroupedMse,
    /// The recorded states against the targets: `None` when the targets are the recorded
    /// states; against executed states, how far the execution drifted from the demo.
    pub recorded: Option<GroupedMse>,
}

/// The MSE of `pred` against `target`, both `[N,S]`, over rows and dims, with the kitchen
/// groups when S = 30 (their values are means over the group's dims of the per-dim MSEs).
pub fn grouped_mse(pred: &Tensor, target: &Tensor) -> GroupedMse {
    assert!(
        pred.size() == target.size() && pred.dim() == 2,
        "grouped_mse: pred {:?} and target {:?} must both be [N,S]",
        pred.size(),
        target.size()
    );
    let n = pred.size()[0] as usize;
    let per_dim: Vec<f64> = tch::no_grad(|| {
        let d = (pred.to_kind(Kind::Double) - target.to_kind(Kind::Double)).square();
        let sum = d.sum_dim_intlist([0i64].as_slice(), false, Kind::Double) / n as f64;
        Vec::<f64>::try_from(sum.to_device(Device::Cpu)).expect("f64 vector")
    });
    let mse = per_dim.iter().sum::<f64>() / per_dim.len() as f64;
    let groups =
        if per_dim.len() == mosaud_core::kitchen_dims::AGENT_OBS_DIM { group_means(&per_dim) } else { Vec::new() };
    GroupedMse { n, mse, groups }
}

fn index(idx: &[i64], device: Device) -> Tensor {
    Tensor::from_slice(idx).to_device(device)
}

/// Rolls `dynamics` open loop along `chains` (chunk indices into `chunks`, e.g. from
/// [`build_chains`]) for up to `max_k` skill steps from every chain position; each depth is
/// one batched [`SkillDynamics::predict`] over all windows that reach it.
pub fn rollout(dynamics: &dyn SkillDynamics, chunks: &SkillBatch, chains: &[Vec<usize>], max_k: usize) -> Rollout {
    let windows: Vec<Window> = chains
        .iter()
        .enumerate()
        .flat_map(|(c, chain)| {
            (0..chain.len()).map(move |i| Window { chain: c, start: i, len: max_k.min(chain.len() - i) })
        })
        .collect();
    let device = chunks.obs.device();
    let chunk = |w: usize, step: usize| chains[windows[w].chain][windows[w].start + step] as i64;
    let mut active: Vec<usize> = (0..windows.len()).collect();
    let first: Vec<i64> = active.iter().map(|&w| chunk(w, 0)).collect();
    let mut start = chunks.obs.index_select(0, &index(&first, device));
    let mut state = start.shallow_clone();
    let mut depths = Vec::with_capacity(max_k);
    for k in 1..=max_k {
        let keep: Vec<i64> = (0..active.len()).filter(|&p| windows[active[p]].len >= k).map(|p| p as i64).collect();
        if keep.len() < active.len() {
            let keep = index(&keep, device);
            (start, state) = (start.index_select(0, &keep), state.index_select(0, &keep));
            active.retain(|&w| windows[w].len >= k);
        }
        let idx = index(&active.iter().map(|&w| chunk(w, k - 1)).collect::<Vec<_>>(), device);
        if !active.is_empty() {
            state = dynamics.predict(&state, &chunks.skills.index_select(0, &idx));
        }
        let recorded = chunks.next_obs.index_select(0, &idx);
        depths.push(Depth {
            k,
            windows: active.clone(),
            predicted: state.shallow_clone(),
            recorded,
            start: start.shallow_clone(),
        });
    }
    Rollout { windows, depths }
}

impl Rollout {
    /// Per depth, D and the copy baseline against the recorded states.
    pub fn against_recorded(&self) -> Vec<KStepErrors> {
        self.depths
            .iter()
            .map(|d| KStepErrors {
                k: d.k,
                model: grouped_mse(&d.predicted, &d.recorded),
                copy: grouped_mse(&d.start, &d.recorded),
                recorded: None,
            })
            .collect()
    }

    /// Per depth, against other targets: `targets[w]` `[m_w, S]` holds window w's states after
    /// 1..=m_w skill steps (m_w ≤ its `len`; 0 rows for a window without targets). The depth-k
    /// rows are the windows with m_w ≥ k. Panics when `targets` has not one entry per window.
    pub fn against(&self, targets: &[Tensor]) -> Vec<KStepErrors> {
        assert_eq!(targets.len(), self.windows.len(), "Rollout::against: one target tensor per window");
        self.depths
            .iter()
            .map(|d| {
                let rows: Vec<(i64, usize)> = d
                    .windows
                    .iter()
                    .enumerate()
                    .filter(|&(_, &w)| targets[w].size()[0] >= d.k as i64)
                    .map(|(p, &w)| (p as i64, w))
                    .collect();
                let pos = index(&rows.iter().map(|r| r.0).collect::<Vec<_>>(), d.predicted.device());
                let target = if rows.is_empty() {
                    d.recorded.narrow(0, 0, 0)
                } else {
                    let t: Vec<Tensor> = rows.iter().map(|&(_, w)| targets[w].get(d.k as i64 - 1)).collect();
                    Tensor::stack(&t, 0).to_kind(d.recorded.kind()).to_device(d.recorded.device())
                };
                let pick = |t: &Tensor| t.index_select(0, &pos);
                KStepErrors {
                    k: d.k,
                    model: grouped_mse(&pick(&d.predicted), &target),
                    copy: grouped_mse(&pick(&d.start), &target),
                    recorded: Some(grouped_mse(&pick(&d.recorded), &target)),
                }
            })
            .collect()
    }
}

/// [`rollout`] scored against the recorded states: per k = 1..=`max_k`, D's chained
/// prediction and the copy-the-state baseline.
pub fn open_loop_errors(
    dynamics: &dyn SkillDynamics,
    chunks: &SkillBatch,
    chains: &[Vec<usize>],
    max_k: usize,
) -> Vec<KStepErrors> {
    rollout(dynamics, chunks, chains, max_k).against_recorded()
}
