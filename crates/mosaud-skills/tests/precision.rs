//! bf16 (issue 20) against fp32 for the skill VAE's training loss at the reference sizes
//! (30-d observations, 9-d actions, H = 4, 8-d skills, 2 × 256 MLPs, a 2-layer bidirectional
//! GRU of 256, batch 256): the posterior, the decoder's and the prior's outputs, the loss
//! terms and the parameters' gradients agree with fp32 within what bf16's rounding predicts
//! (`mosaud_nn::precision`, docs/precision.md). In its own test binary: torch's global RNG
//! and thread count are not shared with other tests.

use mosaud_nn::Precision;
use mosaud_nn::precision::{amx_bf16_available, bf16_rms_relative_error};
use mosaud_nn::precision_check::{
    MODEL_SAFETY, assert_within_model, dense_forward_roundings, dense_gradient_error, relative_error,
};
use mosaud_skills::{SkillVae, SkillsConfig, VaeLoss};
use tch::{Device, Kind, Tensor};

fn vae(p: Precision) -> SkillVae {
    tch::manual_seed(7);
    let v = SkillVae::new(&SkillsConfig { precision: Some(p), ..SkillsConfig::default() }, Device::Cpu);
    // Biases off zero, so that no rounding is exact (in name order: the same draws in both).
    tch::no_grad(|| {
        for (name, t) in v.named_tensors() {
            if name.ends_with("bias") || name.contains("b_") {
                let _ = t.shallow_clone().g_add_(&(t.randn_like() * 0.1));
            }
        }
    });
    v
}

#[test]
fn vae_loss_in_bf16_matches_fp32_within_the_rounding_model() {
    if !amx_bf16_available() {
        eprintln!("no AMX-BF16 on this CPU: `skills.precision = \"bf16\"` runs as fp32, nothing to compare");
        return;
    }
    tch::set_num_threads(1);
    tch::manual_seed(1);
    let obs = Tensor::randn([256, 4, 30], (Kind::Float, Device::Cpu));
    let act = Tensor::rand([256, 4, 9], (Kind::Float, Device::Cpu)) * 1.8 - 0.9;
    let eps = Tensor::randn([256, 8], (Kind::Float, Device::Cpu));
    let run = |p, fused: bool| {
        let mut v = vae(p);
        v.set_fused_gru(fused);
        assert_eq!(v.precision(), p);
        let l = v.loss_backward_with_noise(&obs, &act, &eps);
        let grads: Vec<(String, Tensor)> = v.named_tensors().into_iter().map(|(n, t)| (n, t.grad())).collect();
        (l, grads)
    };
    // bf16 on both GRU paths: the fused one (the default) and autograd.
    let (l32, g32) = run(Precision::Fp32, true);
    for fused in [true, false] {
        println!("bf16, {} GRU:", if fused { "fused" } else { "autograd" });
        let (l16, g16) = run(Precision::Bf16, fused);
        compare(&l32, &g32, &l16, &g16);
    }
}

fn compare(l32: &VaeLoss, g32: &[(String, Tensor)], l16: &VaeLoss, g16: &[(String, Tensor)]) {
    // The loss: a mean of log-densities of the decoder's and the prior's outputs, whose
    // errors (u·√(n/3) for n = 7 roundings on a 3-layer path) bound its relative error.
    let head = bf16_rms_relative_error(dense_forward_roundings(3), 256);
    for (name, a, b) in [("loss", &l16.loss, &l32.loss), ("nll", &l16.nll, &l32.nll), ("kl", &l16.kl, &l32.kl)] {
        check(name, relative_error(a, b), head);
    }
    for ((n, a), (_, b)) in g16.iter().zip(g32) {
        let e = relative_error(a, b);
        check(&format!("grad {n}"), e, gradient_model(n));
    }
    // The model overestimates here (the errors sit at 0.05–0.5 of it: docs/precision.md), but
    // every tolerance still refuses a gradient 20 % off (a cast dropped, a master not updated).
    assert!(g16.iter().all(|(n, _)| 1.5 * gradient_model(n) < 0.2), "a tolerance admits a 20 % error");
}

fn check(name: &str, e: f64, model: f64) {
    assert_within_model(name, e, model, MODEL_SAFETY);
}

/// The model of a parameter's gradient: the dense-ReLU model for the MLPs (prior and decoder
/// trunks: 3 dense layers with the heads; the encoder's observation MLP: its 2 layers feed
/// the GRU, counted as one more dense layer), rounding only for the GRU and the projection
/// (sigmoid and tanh have no kink): the forward's roundings on the encoder path (observation
/// MLP 5, per GRU layer the input projection's 2 and 3 per step for T = 4, the projection's
/// 2) and as many again backward.
fn gradient_model(name: &str) -> f64 {
    let layer = |n: &str| n.split('.').find_map(|p| p.strip_prefix('l')?.parse::<usize>().ok());
    let trunk = name.contains(".trunk.") || name.contains(".obs_mlp.");
    match (trunk, layer(name)) {
        (true, Some(l)) => dense_gradient_error(l, 3, 256),
        _ if name.contains(".mean.") || name.contains(".log_std.") => dense_gradient_error(2, 3, 256),
        _ => bf16_rms_relative_error(2 * (5 + 2 * (2 + 3 * 4) + 2), 256),
    }
}
