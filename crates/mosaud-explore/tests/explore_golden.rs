//! Golden tests: r̂, m̂, RND, their losses and one Adam step each, and the relabelled
//! rewards and masks, against torch.
//!
//! The fixture comes from `explore_golden.py` beside this file (torch 2.15 of the project
//! venv): `$MOSAUD_VENV/bin/python crates/mosaud-explore/tests/explore_golden.py` regenerates
//! it.
//!
//! Tolerances (all f32): forward outputs and losses are O(1) sums of ≤ 38 products per
//! layer, over four layers; a different summation order changes them by a few ulp
//! (≈ 1e-7 each), so 1e-5 absolute leaves two orders of margin while an architecture error
//! (a missing ReLU, a swapped bias) moves them by ≥ 1e-2. After one Adam step a parameter
//! moves by ≈ lr = 1e-3 (m̂/√v̂ = ±1 at step 1), and the step itself is exact up to rounding,
//! so parameters must agree to 1e-6 (0.1 % of a step).

use mosaud_core::{NoveltyBonus, Optimism, RewardModel, SkillBatch};
use mosaud_explore::{ExploreConfig, RewardMaskModel, Rnd, add_bonus_online, relabel_offline};
use mosaud_nn::AdamConfig;
use std::collections::HashMap;
use tch::{Device, Tensor};

const OUT_TOL: f64 = 1e-5;
const PARAM_TOL: f64 = 1e-6;

fn fixture() -> HashMap<String, Tensor> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/explore_golden.npz");
    Tensor::read_npz(path).unwrap_or_else(|e| panic!("reading {path}: {e}")).into_iter().collect()
}

fn config() -> ExploreConfig {
    let adam = AdamConfig { lr: 1e-3, ..AdamConfig::default() };
    ExploreConfig {
        reward_hidden: vec![16; 3],
        mask_hidden: vec![16; 3],
        rnd_hidden: vec![16; 3],
        rnd_feature_dim: 12,
        reward_adam: adam.clone(),
        mask_adam: adam.clone(),
        rnd_adam: adam,
        ..Default::default()
    }
}

/// Copies the fixture's `w.{name}` into every parameter.
fn load(params: Vec<(String, Tensor)>, f: &HashMap<String, Tensor>) {
    for (name, mut dst) in params {
        let src = f.get(&format!("w.{name}")).unwrap_or_else(|| panic!("fixture lacks w.{name}"));
        tch::no_grad(|| dst.copy_(src));
    }
}

fn models(f: &HashMap<String, Tensor>) -> (RewardMaskModel, Rnd) {
    let rm = RewardMaskModel::new(&config(), Device::Cpu);
    let rnd = Rnd::new(&config(), Device::Cpu);
    load(rm.parameters(), f);
    load(rnd.predictor_parameters(), f);
    load(rnd.target_parameters(), f);
    (rm, rnd)
}

fn batch(f: &HashMap<String, Tensor>) -> SkillBatch {
    SkillBatch {
        obs: f["io.obs"].shallow_clone(),
        skills: f["io.skills"].shallow_clone(),
        rewards: f["io.rewards"].shallow_clone(),
        masks: f["io.masks"].shallow_clone(),
        next_obs: f["io.obs"].shallow_clone(),
    }
}

fn assert_close(what: &str, got: &Tensor, want: &Tensor, tol: f64) {
    assert_eq!(got.size(), want.size(), "{what}: shape");
    let d = (got - want).abs().max().double_value(&[]);
    assert!(d < tol, "{what}: max |Δ| = {d:e} ≥ {tol:e}");
}

fn assert_params(what: &str, params: Vec<(String, Tensor)>, f: &HashMap<String, Tensor>, prefix: &str) {
    for (name, p) in params {
        assert_close(&format!("{what} {name}"), &p, &f[&format!("{prefix}.{name}")], PARAM_TOL);
    }
}

#[test]
fn reward_and_mask_outputs_losses_and_one_step_match_torch() {
    let f = fixture();
    let (mut rm, _) = models(&f);
    let b = batch(&f);
    assert_close("r̂", &rm.reward(&b.obs, &b.skills), &f["io.r_hat"], OUT_TOL);
    assert_close("m̂ logit", &rm.mask_logit(&b.obs, &b.skills), &f["io.m_logit"], OUT_TOL);
    assert_close("sigmoid(m̂)", &rm.mask(&b.obs, &b.skills), &f["io.mask"], OUT_TOL);

    let metrics = rm.update(&b);
    let rl = metrics.get("training/reward_loss").unwrap();
    let ml = metrics.get("training/mask_loss").unwrap();
    assert!((rl - f["loss.reward"].double_value(&[])).abs() < OUT_TOL, "reward loss {rl}");
    assert!((ml - f["loss.mask"].double_value(&[])).abs() < OUT_TOL, "mask loss {ml}");
    assert_params("after one step", rm.parameters(), &f, "after");
    assert_close("r̂ after the step", &rm.reward(&b.obs, &b.skills), &f["io.r_hat_after"], OUT_TOL);
    assert_eq!(rm.step_counts(), (1, 1));
}

#[test]
fn rnd_novelty_loss_and_one_predictor_step_match_torch() {
    let f = fixture();
    let (_, mut rnd) = models(&f);
    let b = batch(&f);
    assert_close("novelty", &rnd.novelty(&b.obs, &b.skills), &f["io.novelty"], OUT_TOL);
    let loss = rnd.update(&b).get("training/rnd_loss").unwrap();
    assert!((loss - f["loss.predictor"].double_value(&[])).abs() < OUT_TOL, "rnd loss {loss}");
    assert_params("predictor after one step", rnd.predictor_parameters(), &f, "after");
    // The target did not move: it still equals its initial fixture weights.
    assert_params("target", rnd.target_parameters(), &f, "w");
    assert_close("novelty after the step", &rnd.novelty(&b.obs, &b.skills), &f["io.novelty_after"], OUT_TOL);
}

#[test]
fn relabelled_offline_and_online_batches_match_torch() {
    let f = fixture();
    let (rm, rnd) = models(&f);
    let cfg = config();
    let o = Optimism { reward: rm, novelty: rnd, bonus_coef: cfg.bonus_coef };
    let b = batch(&f);
    let off = relabel_offline(&b, &o, &cfg);
    assert_close("offline rewards r̂ + 8b", &off.rewards, &f["io.offline_rewards"], OUT_TOL);
    assert_close("offline masks sigmoid(m̂)", &off.masks, &f["io.mask"], OUT_TOL);
    let no_rnd = ExploreConfig { use_rnd_offline: false, ..cfg.clone() };
    let off = relabel_offline(&b, &o, &no_rnd);
    assert_close("offline rewards without RND", &off.rewards, &f["io.offline_rewards_no_rnd"], OUT_TOL);
    let on = add_bonus_online(&b, &o, &cfg);
    assert_close("online rewards R + 8b", &on.rewards, &f["io.online_rewards"], OUT_TOL);
    assert!(on.masks.equal(&b.masks), "online masks are the stored ones");
    assert!(b.rewards.equal(&f["io.rewards"]), "the input batch stays bonus-free");
}
