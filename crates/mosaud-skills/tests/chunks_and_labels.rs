//! Chunk rule, batch gathering and skill labels on hand-made datasets.

use mosaud_data::{ACTION_DIM, Dataset, FULL_OBS_DIM};
use mosaud_skills::chunks::{ChunkData, chunk_starts, segments};
use mosaud_skills::labels::{label_starts, labels_cached};
use mosaud_skills::sampler::ChunkSampler;
use mosaud_skills::{ChunkConfig, SkillVae, SkillsConfig, label_dataset};
use tch::{Device, Kind, Tensor};

/// Episodes of the given lengths; observation `[i][0] = i`, `[i][1] = episode`, so gathered
/// rows can be traced back. `terminal_at` marks rows as terminals (no timeout), the other
/// episode ends are timeouts.
fn ragged(lens: &[usize], terminal_at: &[usize]) -> Dataset {
    let n: usize = lens.iter().sum();
    let mut obs = vec![0.0f32; n * FULL_OBS_DIM];
    let mut ends = Vec::new();
    let mut row = 0;
    for (e, &l) in lens.iter().enumerate() {
        for _ in 0..l {
            obs[row * FULL_OBS_DIM] = row as f32;
            obs[row * FULL_OBS_DIM + 1] = e as f32;
            row += 1;
        }
        ends.push(row);
    }
    let mut terminals = vec![false; n];
    let mut timeouts = vec![false; n];
    for &end in &ends {
        if terminal_at.contains(&(end - 1)) {
            terminals[end - 1] = true;
        } else {
            timeouts[end - 1] = true;
        }
    }
    let actions = (0..n * ACTION_DIM).map(|k| ((k % 7) as f32 - 3.0) / 4.0).collect();
    let rewards = (0..n).map(|i| (i % 3) as f32).collect();
    Dataset::new("ragged", obs, actions, rewards, terminals, timeouts, ends).unwrap()
}

fn episode_of(ds: &Dataset, row: usize) -> usize {
    ds.episodes().iter().position(|r| r.contains(&row)).unwrap()
}

#[test]
fn sampled_chunks_never_cross_an_episode_end() {
    let lens = [5, 3, 9, 4, 12, 4];
    let ds = ragged(&lens, &[]);
    let h = 4;
    let starts = chunk_starts(&segments(&ds, &ChunkConfig::default()), h, false);
    let expected: usize = lens.iter().map(|&l| (l + 1).saturating_sub(h)).sum();
    assert_eq!(starts.len(), expected);
    let data = ChunkData::new(&ds, 30, h, Device::Cpu);
    let mut sampler = ChunkSampler::new(11);
    for _ in 0..200 {
        let picks: Vec<usize> = sampler.distinct(starts.len(), 8).unwrap().iter().map(|&i| starts[i]).collect();
        let (obs, actions) = data.gather(&picks);
        assert_eq!(obs.size(), vec![8, h as i64, 30]);
        assert_eq!(actions.size(), vec![8, h as i64, 9]);
        for (b, &s) in picks.iter().enumerate() {
            let e = episode_of(&ds, s);
            for k in 0..h {
                let row = obs.double_value(&[b as i64, k as i64, 0]) as usize;
                assert_eq!(row, s + k, "gathered row");
                assert_eq!(episode_of(&ds, row), e, "chunk at {s} crosses an episode end");
                let a = actions.double_value(&[b as i64, k as i64, 3]) as f32;
                assert_eq!(a, ds.action(row)[3]);
            }
        }
    }
}

#[test]
fn reference_switch_crosses_terminals_but_not_timeouts() {
    // Episode 0 ends in a terminal (row 4), episode 1 in a timeout (row 7).
    let ds = ragged(&[5, 3, 6], &[4]);
    let cfg = ChunkConfig { cross_episode_boundaries: true };
    let segs = segments(&ds, &cfg);
    assert_eq!(segs, vec![0..8, 8..14]);
    let starts = chunk_starts(&segs, 4, false);
    assert!(starts.contains(&3) && starts.contains(&4), "chunks start before the terminal and run into episode 1");
    assert!(!starts.contains(&5), "a chunk may not run past the timeout at row 7");
}

fn small_config() -> SkillsConfig {
    SkillsConfig {
        encoder_obs_hidden: vec![16, 16],
        gru_hidden: 8,
        prior_hidden: vec![16, 16],
        decoder_hidden: vec![16, 16],
        ..Default::default()
    }
}

#[test]
fn labels_have_the_documented_shapes_bounds_and_rewards() {
    let ds = ragged(&[7, 4, 10], &[10]);
    let mut cfg = small_config();
    cfg.labels.block_size = 3; // several blocks
    tch::manual_seed(0);
    let vae = SkillVae::new(&cfg, Device::Cpu);
    let starts = label_starts(&ds, &cfg);
    // s_{t+4} must lie in the episode: 7 → 3 starts, 4 → 0, 10 → 6.
    assert_eq!(starts, vec![0, 1, 2, 11, 12, 13, 14, 15, 16]);
    let b = label_dataset(&vae, &ds);
    let m = starts.len() as i64;
    b.check(30, 8).unwrap();
    assert_eq!(b.len() as i64, m);
    let bound = b.skills.abs().max().double_value(&[]);
    assert!(bound <= 1.0 - 1e-5 + 1e-7, "skills leave tanh space: {bound}");
    for (i, &s) in starts.iter().enumerate() {
        let i = i as i64;
        assert_eq!(b.obs.double_value(&[i, 0]) as usize, s);
        assert_eq!(b.next_obs.double_value(&[i, 0]) as usize, s + 4);
        // Rows 0..11 carry no terminal, so R = Σ 0.99^k r and the mask is 1.
        let want: f64 = (0..4).map(|k| 0.99f64.powi(k) * ds.rewards[s + k as usize] as f64).sum();
        assert!((b.rewards.double_value(&[i]) - want).abs() < 1e-5);
        assert_eq!(b.masks.double_value(&[i]), 1.0);
    }
    // The skills are the tanh of the posterior mean of the same chunk, block size irrelevant.
    let data = ChunkData::new(&ds, 30, 4, Device::Cpu);
    let (obs, act) = data.gather(&starts);
    let direct = mosaud_core::tanh_space::to_tanh(&vae.posterior(&obs, &act).0);
    assert!((direct - &b.skills).abs().max().double_value(&[]) < 1e-6);
}

#[test]
fn rewards_after_a_terminal_are_masked() {
    // One episode of 10 rows with a terminal at row 5 (reference switch so chunks cross it).
    let mut ds = ragged(&[10], &[]);
    ds.terminals[5] = true;
    let mut cfg = small_config();
    cfg.chunks.cross_episode_boundaries = true;
    let vae = SkillVae::new(&cfg, Device::Cpu);
    let b = label_dataset(&vae, &ds);
    // Start 4: rows 4, 5 count (5 is the terminal itself), rows 6, 7 are dropped; mask 0.
    let want = ds.rewards[4] as f64 + 0.99 * ds.rewards[5] as f64;
    assert!((b.rewards.double_value(&[4]) - want).abs() < 1e-6);
    assert_eq!(b.masks.double_value(&[4]), 0.0);
    assert_eq!(b.masks.double_value(&[1]), 1.0, "start 1 ends at row 4, before the terminal");
    assert_eq!(b.masks.double_value(&[2]), 0.0, "start 2 covers the terminal row 5");
}

#[test]
fn labels_are_cached_by_fingerprint() {
    let ds = ragged(&[9, 8], &[]);
    let cfg = small_config();
    let vae = SkillVae::new(&cfg, Device::Cpu);
    let dir = tempfile::tempdir().unwrap();
    let (a, cached) = labels_cached(&vae, "abc", &ds, dir.path()).unwrap();
    assert!(!cached);
    let (b, cached) = labels_cached(&vae, "abc", &ds, dir.path()).unwrap();
    assert!(cached);
    assert!(a.skills.equal(&b.skills) && a.rewards.equal(&b.rewards) && a.next_obs.equal(&b.next_obs));
    let (_, cached) = labels_cached(&vae, "another-checkpoint", &ds, dir.path()).unwrap();
    assert!(!cached, "another checkpoint fingerprint must not hit the cache");
    assert_eq!(b.masks.kind(), Kind::Float);
    let _ = Tensor::zeros([1], (Kind::Float, Device::Cpu));
}
