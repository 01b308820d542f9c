//! Golden test: [`mosaud_nn::Adam`] against `torch.optim.Adam` / `AdamW`.
//!
//! The fixture comes from `adam_golden.py` beside this file (torch 2.15 of the project venv);
//! re-run it with `$MOSAUD_VENV/bin/python crates/mosaud-nn/tests/adam_golden.py`.

use mosaud_nn::{Adam, AdamConfig};
use std::collections::HashMap;
use tch::{Kind, Tensor};

fn fixture() -> HashMap<String, Tensor> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/adam_golden.npz");
    Tensor::read_npz(path).unwrap_or_else(|e| panic!("reading {path}: {e}")).into_iter().collect()
}

fn run(label: &str, weight_decay: f64) {
    let f = fixture();
    let names = ["a", "b", "c"];
    let params: Vec<(String, Tensor)> =
        names.iter().map(|n| (n.to_string(), f[&format!("init.{n}")].copy().set_requires_grad(true))).collect();
    let mut opt = Adam::from_named(
        params.iter().map(|(n, t)| (n.clone(), t.shallow_clone())).collect(),
        AdamConfig { lr: 1e-2, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay },
    );
    for t in 0..5 {
        // d/dp Σ p·g = g exactly, so each parameter receives the fixture's gradient.
        let loss = params
            .iter()
            .map(|(n, p)| (p * &f[&format!("grad.{t}.{n}")]).sum(Kind::Float))
            .fold(Tensor::zeros([], (Kind::Float, tch::Device::Cpu)), |acc, x| acc + x);
        opt.backward_step(&loss);
        for (n, p) in &params {
            let want = &f[&format!("{label}.{t}.{n}")];
            let diff = (p - want).abs().max().double_value(&[]);
            assert!(diff < 1e-6, "{label} step {t} param {n}: max |Δ| = {diff}");
        }
    }
    assert_eq!(opt.step_count(), 5);
}

#[test]
fn adam_matches_torch() {
    run("adam", 0.0);
}

#[test]
fn adamw_matches_torch() {
    run("adamw", 0.1);
}
