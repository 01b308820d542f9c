//! Checking a network's bf16 path against its fp32 one (issue 20): the measure, the error
//! model of plain `Dense → ReLU` networks ([`crate::Mlp::forward_in`]) and one comparison
//! of output and gradients, for the tests of every network that has a bf16 path. The model
//! of one rounding and of a kink is in [`crate::precision`]; the derivation in
//! docs/precision.md.

use crate::precision::{Precision, bf16_rms_relative_error, kink_gradient_relative_error};
use tch::{Kind, Tensor};

/// The normwise relative error ‖a − b‖ / ‖b‖ (in f64), the measure of every bf16 check.
pub fn relative_error(a: &Tensor, b: &Tensor) -> f64 {
    let (a, b) = (a.to_kind(Kind::Double), b.to_kind(Kind::Double));
    (&a - &b).norm().double_value(&[]) / b.norm().double_value(&[])
}

/// Roundings to bf16 on the path of the output of a plain `Dense → ReLU → … → Dense` network
/// with `layers` dense layers in [`Mlp::forward_in`](crate::Mlp::forward_in): the input's
/// cast, then per layer its weights' cast and its output (the bias enters the fp32
/// accumulator; ReLU and dropout's scaling by a power of two round nothing).
pub fn dense_forward_roundings(layers: usize) -> usize {
    1 + 2 * layers
}

/// The modelled normwise relative error of the gradient of dense layer `l` (0-based; use 0
/// for the input's gradient too) of such a network, ReLU after every layer but the last,
/// with fp32 cotangents: the forward's roundings, the cotangent's cast, the input-gradient
/// matmul's output of each layer above `l`, the weight-gradient matmul's output; and the
/// kinks of the ReLUs after layers `l..layers − 1`, whose inputs carry
/// [`dense_forward_roundings`]`(j + 1)` roundings each ([`kink_gradient_relative_error`]).
pub fn dense_gradient_error(l: usize, layers: usize, reduction_len: usize) -> f64 {
    let roundings = dense_forward_roundings(layers) + 1 + (layers - 1 - l) + 1;
    let rounding = bf16_rms_relative_error(roundings, reduction_len);
    let kinks: f64 = (l..layers - 1)
        .map(|j| kink_gradient_relative_error(bf16_rms_relative_error(dense_forward_roundings(j + 1), reduction_len)))
        .map(|e| e * e)
        .sum();
    (rounding * rounding + kinks).sqrt()
}

/// The margin of the bf16 checks over the error model, which takes every rounding's gain
/// to the output as 1.
pub const MODEL_SAFETY: f64 = 1.5;

/// Asserts that the bf16 error `e` of `name` is within `safety`·`model` and above 0 (0 means
/// the bf16 path never ran); prints the three, so a test's output shows how close each is.
/// Returns the tolerance.
pub fn assert_within_model(name: &str, e: f64, model: f64, safety: f64) -> f64 {
    let tol = safety * model;
    println!("{name:<40} relative error {e:.5}  model {model:.5}  tolerance {tol:.5}");
    assert!(e > 0.0 && e <= tol, "{name}: relative error {e:.5} > tolerance {tol:.5}");
    tol
}

/// Relative errors of one network's bf16 pass against its fp32 pass.
#[derive(Debug)]
pub struct Comparison {
    /// Of the output.
    pub output: f64,
    /// Of each parameter's gradient, in the order `pass` returned the parameters.
    pub gradients: Vec<(String, f64)>,
    /// The output of the fp32 pass, detached (e.g. for checks that depend on its values).
    pub fp32_output: Tensor,
}

/// Runs `pass` in fp32 and in bf16 (it builds the network in that precision from a fixed
/// seed, so both have the same weights, and returns its fp32 output and its parameters);
/// back-propagates Σ c·output for one fixed random cotangent c (seed 3) in each, and compares.
pub fn compare_bf16_with_fp32(pass: impl Fn(Precision) -> (Tensor, Vec<(String, Tensor)>)) -> Comparison {
    let run = |p| {
        let (out, params) = pass(p);
        assert_eq!(out.kind(), Kind::Float, "the output is fp32 in either precision");
        let c = tch::no_grad(|| {
            tch::manual_seed(3);
            out.randn_like()
        });
        (&out * c).sum(Kind::Float).backward();
        let grads: Vec<(String, Tensor)> = params.into_iter().map(|(n, t)| (n, t.grad())).collect();
        (out.detach(), grads)
    };
    let ((y32, g32), (y16, g16)) = (run(Precision::Fp32), run(Precision::Bf16));
    let gradients = g16
        .iter()
        .zip(&g32)
        .map(|((n, a), (m, b))| {
            assert_eq!(n, m, "the same parameters in the same order");
            (n.clone(), relative_error(a, b))
        })
        .collect();
    Comparison { output: relative_error(&y16, &y32), gradients, fp32_output: y32 }
}

/// `…l{i}.…` in a parameter name → i (the dense layer it belongs to).
pub fn dense_layer_of(name: &str) -> usize {
    name.split('.').find_map(|p| p.strip_prefix('l')?.parse().ok()).expect("l{i} in the parameter name")
}
