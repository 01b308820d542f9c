//! The k-step report of `mosaud dynamics report`: the copy-state baseline equals a direct
//! computation, a perfect model has zero error, chains stay inside their episodes, and a
//! biased model's error grows with k.

use mosaud_core::{Metrics, SkillBatch, SkillDynamics};
use mosaud_dynamics::{KITCHEN_GROUPS, build_chains, open_loop_errors, rollout};
use std::ops::Range;
use tch::{Device, Kind, Tensor};

const S: usize = 30;
const Z: usize = 8;
const H: usize = 4;
const K: usize = 5;

/// Labelled chunks over `states [N,S]` starting at `rows` (s_t, ã_t, s_{t+H}); skill entry
/// 0 is t/100 so that a chunk can be found by its skill.
fn chunks(states: &Tensor, rows: &[usize]) -> SkillBatch {
    let idx = Tensor::from_slice(&rows.iter().map(|&r| r as i64).collect::<Vec<_>>());
    let next = Tensor::from_slice(&rows.iter().map(|&r| (r + H) as i64).collect::<Vec<_>>());
    let n = rows.len() as i64;
    let tag = Tensor::from_slice(&rows.iter().map(|&r| r as f32 / 100.0).collect::<Vec<_>>()).unsqueeze(1);
    let skills = Tensor::cat(&[tag, Tensor::rand([n, Z as i64 - 1], (Kind::Float, Device::Cpu)) * 0.5], 1);
    SkillBatch {
        obs: states.index_select(0, &idx),
        skills,
        rewards: Tensor::zeros([n], (Kind::Float, Device::Cpu)),
        masks: Tensor::ones([n], (Kind::Float, Device::Cpu)),
        next_obs: states.index_select(0, &next),
    }
}

/// Rows of the data.
const N: usize = 61;

/// Two adjacent episodes, rows 0..26 and 26..61, with a chunk at every row whose s_{t+H}
/// exists in the data, also those that cross from the first episode into the second (as
/// `skills.chunks.cross_episode_boundaries` labels them).
fn layout() -> (Vec<Range<usize>>, Vec<usize>) {
    (vec![0..26, 26..N], (0..N - H).collect())
}

fn rows_of(t: &Tensor) -> Vec<Vec<f64>> {
    let n = t.size()[0];
    (0..n).map(|i| Vec::<f64>::try_from(t.get(i).to_kind(Kind::Double)).unwrap()).collect()
}

/// Returns the true s_{t+H} of the chunk whose skill and start state match, NaN otherwise.
struct Lookup {
    skills: Vec<Vec<f64>>,
    obs: Vec<Vec<f64>>,
    next: Vec<Vec<f64>>,
}

impl SkillDynamics for Lookup {
    fn predict(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        let out: Vec<Tensor> = rows_of(s)
            .iter()
            .zip(rows_of(skill))
            .map(|(s, z)| match (0..self.skills.len()).find(|&i| self.skills[i] == z && self.obs[i] == *s) {
                Some(i) => Tensor::from_slice(&self.next[i]),
                None => Tensor::full([S as i64], f64::NAN, (Kind::Double, Device::Cpu)),
            })
            .collect();
        Tensor::stack(&out, 0).to_kind(Kind::Float)
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

/// ŝ = s + step + bias, whatever the skill.
struct Shift {
    step: Tensor,
}

impl SkillDynamics for Shift {
    fn predict(&self, s: &Tensor, _: &Tensor) -> Tensor {
        s + &self.step
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

#[test]
fn chains_stay_inside_their_episodes() {
    let (episodes, rows) = layout();
    let chains = build_chains(&rows, &episodes, H);
    let used: Vec<usize> = chains.iter().flatten().map(|&i| rows[i]).collect();
    // Episode 0 keeps rows 0..=21 (21 + 4 < 26); 22..=25 would need a row of episode 1.
    let mut expected: Vec<usize> = (0..22).chain(26..57).collect();
    let mut sorted = used.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, expected, "every usable chunk once, no crossing chunk");
    for chain in &chains {
        let r: Vec<usize> = chain.iter().map(|&i| rows[i]).collect();
        assert!(r.windows(2).all(|w| w[1] == w[0] + H), "consecutive chunks: {r:?}");
        let e = usize::from(r[0] >= 26);
        assert!(r.iter().all(|&x| episodes[e].contains(&(x + H))), "chain {r:?} leaves episode {e}");
    }
    assert!(chains.iter().any(|c| c.iter().map(|&i| rows[i]).eq([2, 6, 10, 14, 18])), "2 … 18, not on to 22");
    // Only the episodes asked for.
    let second = build_chains(&rows, &episodes[1..], H);
    expected.retain(|&r| r >= 26);
    let mut r: Vec<usize> = second.iter().flatten().map(|&i| rows[i]).collect();
    r.sort_unstable();
    assert_eq!(r, expected);

    // A perfect model that refuses anything but its own chunks would give NaN if a window
    // ran across the boundary.
    tch::manual_seed(0);
    let states = Tensor::randn([N as i64, S as i64], (Kind::Float, Device::Cpu));
    let batch = chunks(&states, &rows);
    let lookup = Lookup { skills: rows_of(&batch.skills), obs: rows_of(&batch.obs), next: rows_of(&batch.next_obs) };
    let errors = open_loop_errors(&lookup, &batch, &chains, K);
    assert_eq!(errors.len(), K);
    for e in &errors {
        assert_eq!(e.model.mse, 0.0, "k = {}: a perfect model has zero error", e.k);
        assert!(e.model.groups.iter().all(|g| g.1 == 0.0), "{:?}", e.model.groups);
        assert!(e.copy.mse > 0.0);
    }
    // Windows per depth, counted by rows: a start t reaches k when t + kH stays inside.
    let direct = |k: usize| {
        episodes
            .iter()
            .flat_map(|r| r.clone())
            .filter(|&t| episodes.iter().any(|r| r.contains(&t) && t + k * H < r.end))
            .count()
    };
    let counts: Vec<usize> = errors.iter().map(|e| e.model.n).collect();
    assert_eq!(counts, (1..=K).map(direct).collect::<Vec<_>>());
    assert_eq!(counts[0], 53, "22 + 31 starts");
    assert_eq!(counts[K - 1], 6 + 15, "starts t with t + 20 inside");
}

#[test]
fn the_copy_baseline_row_equals_a_direct_computation() {
    let (episodes, rows) = layout();
    tch::manual_seed(7);
    let states = Tensor::randn([N as i64, S as i64], (Kind::Float, Device::Cpu));
    let batch = chunks(&states, &rows);
    let chains = build_chains(&rows, &episodes, H);
    let model = Shift { step: Tensor::full([S as i64], 0.1, (Kind::Float, Device::Cpu)) };
    let errors = open_loop_errors(&model, &batch, &chains, K);
    let s = rows_of(&states);
    for e in &errors {
        // By hand over the state rows: every t with t + kH in its episode, (s_t − s_{t+kH})².
        let (mut sum, mut n) = (vec![0.0f64; S], 0usize);
        for r in &episodes {
            for t in r.clone().filter(|&t| t + e.k * H < r.end) {
                for (d, acc) in sum.iter_mut().enumerate() {
                    *acc += (s[t][d] - s[t + e.k * H][d]).powi(2);
                }
                n += 1;
            }
        }
        let per_dim: Vec<f64> = sum.iter().map(|x| x / n as f64).collect();
        assert_eq!(e.copy.n, n, "k = {}", e.k);
        let total = per_dim.iter().sum::<f64>() / S as f64;
        assert!((e.copy.mse - total).abs() <= 1e-12 * total, "k = {}: {} vs {total}", e.k, e.copy.mse);
        assert_eq!(e.copy.groups.len(), KITCHEN_GROUPS.len());
        for (g, (name, v)) in KITCHEN_GROUPS.iter().zip(&e.copy.groups) {
            let want = g.indices.iter().map(|&i| per_dim[i]).sum::<f64>() / g.indices.len() as f64;
            assert_eq!(g.name, *name);
            assert!((v - want).abs() <= 1e-12 * want, "k = {}, {name}: {v} vs {want}", e.k);
        }
    }
}

#[test]
fn a_biased_model_errs_more_with_every_step() {
    // A straight-line trajectory s_r = r · v: the true D adds H · v; this one adds H · v + b,
    // so after k steps it is k · b off and its MSE is k² · mean(b²).
    let (episodes, rows) = layout();
    let v = Tensor::linspace(-1.0, 1.0, S as i64, (Kind::Float, Device::Cpu)) * 0.01;
    let r = Tensor::arange(N as i64, (Kind::Float, Device::Cpu)).unsqueeze(1);
    let states = &r * v.unsqueeze(0);
    let batch = chunks(&states, &rows);
    let chains = build_chains(&rows, &episodes, H);
    let b = Tensor::linspace(0.0, 0.02, S as i64, (Kind::Float, Device::Cpu));
    let model = Shift { step: &v * H as f64 + &b };
    let errors = open_loop_errors(&model, &batch, &chains, K);
    let b2 = f64::try_from(b.to_kind(Kind::Double).square().mean(Kind::Double)).unwrap();
    for w in errors.windows(2) {
        assert!(w[1].model.mse > w[0].model.mse, "k = {}: {} ≤ {}", w[1].k, w[1].model.mse, w[0].model.mse);
    }
    for e in &errors {
        let want = (e.k * e.k) as f64 * b2;
        assert!((e.model.mse - want).abs() < 1e-3 * want, "k = {}: {} vs {want}", e.k, e.model.mse);
    }
}

#[test]
fn other_targets_use_the_windows_that_have_them() {
    let (episodes, rows) = layout();
    tch::manual_seed(3);
    let states = Tensor::randn([N as i64, S as i64], (Kind::Float, Device::Cpu));
    let batch = chunks(&states, &rows);
    let chains = build_chains(&rows, &episodes, H);
    let model = Shift { step: Tensor::zeros([S as i64], (Kind::Float, Device::Cpu)) };
    let roll = rollout(&model, &batch, &chains, K);
    // Every other window gets "executed" states 0.5 off the recorded ones for up to 2 steps.
    let targets: Vec<Tensor> = (0..roll.windows.len())
        .map(|w| {
            let m = if w % 2 == 0 { roll.windows[w].len.min(2) } else { 0 };
            let recorded: Vec<Tensor> = (1..=m)
                .map(|k| {
                    let d = &roll.depths[k - 1];
                    let p = d.windows.iter().position(|&x| x == w).unwrap() as i64;
                    d.recorded.get(p) + 0.5
                })
                .collect();
            if m == 0 { Tensor::zeros([0, S as i64], (Kind::Float, Device::Cpu)) } else { Tensor::stack(&recorded, 0) }
        })
        .collect();
    let errors = roll.against(&targets);
    let want_n = |k: usize| (0..roll.windows.len()).filter(|&w| w % 2 == 0 && roll.windows[w].len.min(2) >= k).count();
    for e in &errors {
        assert_eq!(e.model.n, want_n(e.k), "k = {}", e.k);
        let recorded = e.recorded.as_ref().unwrap();
        if e.k <= 2 {
            assert!((recorded.mse - 0.25).abs() < 1e-6, "k = {}: {}", e.k, recorded.mse);
            // This D is the copy baseline.
            assert_eq!(e.model, e.copy);
        } else {
            assert_eq!(e.model.n, 0);
            assert!(e.model.mse.is_nan());
        }
    }
    assert!(roll.against_recorded().iter().all(|e| e.recorded.is_none()));
}
