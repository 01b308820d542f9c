//! Golden tests: D's prediction, loss, metrics and one AdamW step, against torch.
//!
//! The fixture comes from `dynamics_golden.py` beside this file (torch 2.15 of the project
//! venv): `$MOSAUD_VENV/bin/python crates/mosaud-dynamics/tests/dynamics_golden.py`
//! regenerates it.
//!
//! Tolerance: |got − want| ≤ 1e-6 + 1e-6·|want| (f32). Outputs are O(1) sums of ≤ 38
//! products per layer over three layers; another summation order moves them by a few ulp
//! (≈ 1e-7 each), while an architecture error (a missing ReLU, an unused bias, no residual)
//! moves them by ≥ 1e-2. One AdamW step moves a parameter by ≈ lr = 1e-3 (m̂/√v̂ = ±1 at step
//! 1) and is exact up to rounding, so 1e-6 is 0.1 % of a step.

use mosaud_core::{SkillBatch, SkillDynamics};
use mosaud_dynamics::{DynamicsConfig, ResidualDynamics};
use mosaud_nn::AdamConfig;
use std::collections::HashMap;
use tch::{Device, Tensor};

const RTOL: f64 = 1e-6;
const ATOL: f64 = 1e-6;

fn fixture() -> HashMap<String, Tensor> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/dynamics_golden.npz");
    Tensor::read_npz(path).unwrap_or_else(|e| panic!("reading {path}: {e}")).into_iter().collect()
}

fn config(dropout: f64, weight_decay: f64) -> DynamicsConfig {
    DynamicsConfig {
        hidden: vec![16, 16],
        dropout,
        adam: AdamConfig { lr: 1e-3, weight_decay, ..AdamConfig::default() },
        ..Default::default()
    }
}

/// A model of `config` with the fixture's `w.*` weights.
fn model(f: &HashMap<String, Tensor>, config: &DynamicsConfig) -> ResidualDynamics {
    let m = ResidualDynamics::new(config, Device::Cpu).unwrap();
    for (name, mut dst) in m.parameters() {
        let src = f.get(&format!("w.{name}")).unwrap_or_else(|| panic!("fixture lacks w.{name}"));
        tch::no_grad(|| dst.copy_(src));
    }
    m
}

fn batch(f: &HashMap<String, Tensor>) -> SkillBatch {
    let b = f["io.obs"].size()[0];
    SkillBatch {
        obs: f["io.obs"].shallow_clone(),
        skills: f["io.skills"].shallow_clone(),
        rewards: Tensor::zeros([b], (tch::Kind::Float, Device::Cpu)),
        masks: Tensor::ones([b], (tch::Kind::Float, Device::Cpu)),
        next_obs: f["io.next_obs"].shallow_clone(),
    }
}

fn assert_close(what: &str, got: &Tensor, want: &Tensor) {
    assert_eq!(got.size(), want.size(), "{what}: shape");
    let excess = ((got - want).abs() - (want.abs() * RTOL + ATOL)).max().double_value(&[]);
    let d = (got - want).abs().max().double_value(&[]);
    assert!(excess <= 0.0, "{what}: max |Δ| = {d:e} beyond {ATOL:e} + {RTOL:e}·|want|");
}

fn assert_scalar(what: &str, got: f64, want: &Tensor) {
    let want = want.double_value(&[]);
    assert!((got - want).abs() <= ATOL + RTOL * want.abs(), "{what}: {got} vs torch {want}");
}

#[test]
fn prediction_matches_torch_in_eval_mode() {
    let f = fixture();
    let b = batch(&f);
    // Dropout 0.1 as the reference: predictions run in eval mode, so it plays no part.
    for dropout in [0.0, 0.1] {
        let m = model(&f, &config(dropout, 0.0));
        assert_close(&format!("ŝ (dropout {dropout})"), &m.predict(&b.obs, &b.skills), &f["io.pred"]);
    }
}

#[test]
fn loss_metrics_and_one_adamw_step_match_torch() {
    let f = fixture();
    let b = batch(&f);
    for (tag, wd) in [("", 0.0), ("_wd", 0.1)] {
        let mut m = model(&f, &config(0.0, wd));
        let metrics = m.update(&b);
        assert_scalar(&format!("loss{tag}"), metrics.get("training/dynamics_loss").unwrap(), &f[&format!("loss{tag}")]);
        assert_scalar("‖Δ‖", metrics.get("training/dynamics_delta_norm").unwrap(), &f["io.delta_norm"]);
        assert_scalar("copy loss", metrics.get("training/dynamics_copy_loss").unwrap(), &f["io.copy_loss"]);
        for (name, p) in m.parameters() {
            assert_close(&format!("{name} after one step{tag}"), &p, &f[&format!("after{tag}.{name}")]);
        }
        assert_close(
            &format!("ŝ after the step{tag}"),
            &m.predict(&b.obs, &b.skills),
            &f[&format!("io.pred_after{tag}")],
        );
        assert_eq!(m.step_count(), 1);
    }
}
