//! bf16 (issue 20) against fp32 for the skill dynamics D at the reference size (30 + 8
//! inputs, 2 × 256, 30 outputs, batch 256, eval mode): Δ and its gradients agree within the
//! error that bf16's rounding predicts (`mosaud_nn::precision_check`, derivation in
//! docs/precision.md), the bound is tight (four times the measured error fails it), and the
//! prediction ŝ = s + Δ carries Δ's error scaled by ‖Δ‖ / ‖ŝ‖. In its own test binary:
//! torch's global RNG and thread count are not shared with other tests.

use mosaud_dynamics::{DynamicsConfig, ResidualDynamics};
use mosaud_nn::Precision;
use mosaud_nn::precision::bf16_rms_relative_error;
use mosaud_nn::precision_check::{
    MODEL_SAFETY, assert_within_model, compare_bf16_with_fp32, dense_forward_roundings, dense_gradient_error,
    dense_layer_of, relative_error,
};
use tch::{Device, Kind, Tensor};

/// Dense layers (2 hidden + the output layer) and their width.
const LAYERS: usize = 3;
const WIDTH: usize = 256;

fn check(name: &str, e: f64, model: f64) -> f64 {
    assert_within_model(name, e, model, MODEL_SAFETY)
}

#[test]
fn dynamics_in_bf16_matches_fp32_within_the_rounding_model() {
    if !mosaud_nn::precision::amx_bf16_available() {
        eprintln!("no AMX-BF16 on this CPU: `dynamics.precision = \"bf16\"` runs as fp32, nothing to compare");
        return;
    }
    tch::set_num_threads(1);
    tch::manual_seed(1);
    let s = Tensor::randn([256, 30], (Kind::Float, Device::Cpu));
    let z = Tensor::rand([256, 8], (Kind::Float, Device::Cpu)) * 1.8 - 0.9;
    let model = |p: Precision| {
        tch::manual_seed(7);
        let config = DynamicsConfig { precision: Some(p), ..DynamicsConfig::default() };
        let d = ResidualDynamics::new(&config, Device::Cpu).unwrap();
        assert_eq!(d.precision(), p);
        // Biases off zero, so that no rounding is exact.
        tch::no_grad(|| {
            for (name, t) in d.parameters() {
                if name.ends_with("bias") {
                    let _ = t.shallow_clone().g_add_(&(t.randn_like() * 0.2));
                }
            }
        });
        d
    };
    let c = compare_bf16_with_fp32(|p| {
        let d = model(p);
        (d.delta(&s, &z, false), d.parameters())
    });
    let tol = check("Δ", c.output, bf16_rms_relative_error(dense_forward_roundings(LAYERS), WIDTH));
    assert!(4.0 * c.output > tol, "Δ: four times the error passes, the tolerance is loose");
    for (n, e) in &c.gradients {
        let tol = check(&format!("grad {n}"), *e, dense_gradient_error(dense_layer_of(n), LAYERS, WIDTH));
        if n.ends_with("l0.weight") {
            assert!(4.0 * e > tol, "grad {n}: four times the error passes, the tolerance is loose");
        }
    }
    // ŝ = s + Δ: s is exact, so ŝ's relative error is Δ's times ‖Δ‖ / ‖ŝ‖.
    let (d32, d16) = (model(Precision::Fp32), model(Precision::Bf16));
    let (p32, p16) =
        (mosaud_core::SkillDynamics::predict(&d32, &s, &z), mosaud_core::SkillDynamics::predict(&d16, &s, &z));
    let scale = (c.fp32_output.norm() / p32.norm()).double_value(&[]);
    check(
        "ŝ = s + Δ",
        relative_error(&p16, &p32),
        scale * bf16_rms_relative_error(dense_forward_roundings(LAYERS), WIDTH),
    );
}
