//! Golden tests of the SAC pieces against plain PyTorch: `sac_golden.py` beside this file
//! wrote the fixture (torch 2.15 of the project venv; re-run it with
//! `.venv/bin/python crates/mosaud-sac/tests/sac_golden.py`).
//!
//! Tolerances: f32 arithmetic in a different order (batched `baddbmm` against ten separate
//! `Linear`s, fused LayerNorm) differs by a few ulps per operation; through three layers of
//! width 16 that stays below 2e-5 relative to each quantity's scale.

use mosaud_core::SkillBatch;
use mosaud_sac::update::{actor_step_with, critic_step_with, critic_target, temperature_step};
use mosaud_sac::{SacAgent, SacConfig};
use std::collections::HashMap;
use tch::{Device, Kind, Tensor};

fn fixture() -> HashMap<String, Tensor> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/sac_golden.npz");
    Tensor::read_npz(path).unwrap_or_else(|e| panic!("reading {path}: {e}")).into_iter().collect()
}

fn close(name: &str, got: &Tensor, want: &Tensor) {
    assert_eq!(got.size(), want.size(), "{name}: shape");
    let scale = want.abs().max().double_value(&[]).max(1e-3);
    let d = (got.to_kind(Kind::Float) - want.to_kind(Kind::Float)).abs().max().double_value(&[]);
    assert!(d <= 2e-5 * scale, "{name}: max |Δ| = {d:e} (scale {scale:e})");
}

/// An agent of the fixture's size with the fixture's weights.
fn agent(f: &HashMap<String, Tensor>) -> SacAgent {
    let config = SacConfig { actor_hidden: vec![16; 3], critic_hidden: vec![16; 3], ..SacConfig::default() };
    let mut agent = SacAgent::new(&config, Device::Cpu);
    for (store, vs) in agent.var_stores_mut() {
        for (name, mut var) in vs.variables() {
            let key = format!("{store}.{name}");
            let src = f.get(&key).unwrap_or_else(|| panic!("fixture lacks `{key}`"));
            assert_eq!(var.size(), src.size(), "`{key}`");
            tch::no_grad(|| var.copy_(src));
        }
    }
    agent
}

fn batch(f: &HashMap<String, Tensor>) -> SkillBatch {
    let g = |k: &str| f[&format!("batch.{k}")].shallow_clone();
    SkillBatch { obs: g("obs"), skills: g("skills"), rewards: g("rewards"), masks: g("masks"), next_obs: g("next_obs") }
}

#[test]
fn the_batched_ensemble_equals_ten_separate_critics_forward_and_gradients() {
    let f = fixture();
    let mut a = agent(&f);
    let b = batch(&f);
    let q = a.critic().q(&b.obs, &b.skills);
    close("q", &q, &f["q"]);
    (&q * &f["batch.weights_q"]).sum(Kind::Float).backward();
    let [_, (_, critic_vs), ..] = a.var_stores_mut();
    for (name, var) in critic_vs.variables() {
        close(&format!("grad {name}"), &var.grad(), &f[&format!("grad.{name}")]);
    }
}

#[test]
fn critic_target_step_and_polyak_match_torch() {
    let f = fixture();
    let mut a = agent(&f);
    let b = batch(&f);
    let (noise, members) = (&f["batch.next_noise"], &f["batch.members"]);
    close("critic target", &critic_target(&a, &b, noise, members), &f["critic_target"]);
    let m = critic_step_with(&mut a, &b, noise, members);
    let want_loss = f["critic_loss"].double_value(&[]);
    assert!((m.get("training/critic_loss").unwrap() - want_loss).abs() < 2e-5 * want_loss, "critic loss");
    assert_eq!(a.critic_steps(), 1);
    for (store, vs) in a.var_stores_mut().into_iter().take(3).skip(1) {
        for (name, var) in vs.variables() {
            close(&format!("{store}.{name} after the step"), &var, &f[&format!("after_critic_step.{store}.{name}")]);
        }
    }
}

#[test]
fn tanh_gaussian_actor_step_and_temperature_step_match_torch() {
    let f = fixture();
    let mut a = agent(&f);
    let b = batch(&f);
    // The actor step uses the critics after one critic step, as the script does.
    critic_step_with(&mut a, &b, &f["batch.next_noise"], &f["batch.members"]);
    let noise = &f["batch.actor_noise"];
    let (skill, log_prob) = a.actor().dist(&b.obs).sample_with_noise(noise);
    close("actor skill", &skill, &f["actor_skill"]);
    close("actor log-prob", &log_prob, &f["actor_log_prob"]);
    let m = actor_step_with(&mut a, &b, noise);
    let want = f["actor_loss"].double_value(&[]);
    assert!((m.get("training/actor_loss").unwrap() - want).abs() < 2e-5 * want.abs().max(1.0), "actor loss");
    let entropy = m.get("training/entropy").unwrap();
    assert!((entropy - f["entropy"].double_value(&[])).abs() < 1e-4, "entropy {entropy}");
    let [(_, actor_vs), ..] = a.var_stores_mut();
    for (name, var) in actor_vs.variables() {
        close(&format!("actor.{name} after the step"), &var, &f[&format!("after_actor_step.actor.{name}")]);
    }
    // The critics are not trained by the actor's loss.
    let [_, (_, critic_vs), ..] = a.var_stores_mut();
    for (name, var) in critic_vs.variables() {
        close(&format!("critic.{name} untouched"), &var, &f[&format!("after_critic_step.critic.{name}")]);
    }
    let m = temperature_step(&mut a, f["entropy"].double_value(&[]));
    let want = f["temperature_loss"].double_value(&[]);
    assert!((m.get("training/temperature_loss").unwrap() - want).abs() < 1e-5 * want.abs().max(1.0));
    let [.., (_, temp_vs)] = a.var_stores_mut();
    close("log_alpha after the step", &temp_vs.variables()["log_alpha"], &f["after_temperature_step.log_alpha"]);
}
