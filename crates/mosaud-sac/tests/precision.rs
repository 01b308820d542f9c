//! bf16 (issue 20) against fp32 at the reference sizes: the critic ensemble's and the
//! actor's outputs and gradients agree within the error that bf16's rounding predicts, and
//! that bound is tight (four times the measured error fails it). In its own test binary:
//! torch's global RNG and thread count are not shared with other tests.
//!
//! The error model (derivation in docs/precision.md, functions in `mosaud_nn::precision`):
//! n roundings to bf16 on a quantity's path give a normwise relative error u·√(n/3),
//! u = 2⁻⁸; each ReLU or clip a gradient passes adds √(2ρ/π) for the relative error ρ of
//! the kink's input (its mask flips where the input is near the kink); errors add in
//! quadrature. The tests allow `MODEL_SAFETY` times the model.

use mosaud_nn::Precision;
use mosaud_nn::precision::{bf16_rms_relative_error, kink_gradient_relative_error};
use mosaud_nn::precision_check::{MODEL_SAFETY, assert_within_model, relative_error};
use mosaud_sac::CriticEnsemble;
use mosaud_sac::actor::{Actor, TanhGaussian};
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

/// Reference sizes: 30 + 8 inputs, 3 × 256, ten critics, batch 256.
const OBS: i64 = 30;
const SKILL: i64 = 8;
const HIDDEN: [i64; 3] = [256, 256, 256];
const L: usize = HIDDEN.len();
const BATCH: i64 = 256;

/// Torch's RNG and thread count are global: the tests here take turns.
static TORCH: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn torch_turn() -> std::sync::MutexGuard<'static, ()> {
    let guard = TORCH.lock().unwrap_or_else(|e| e.into_inner());
    tch::set_num_threads(1);
    tch::manual_seed(1);
    guard
}

/// The modelled RMS error of `roundings` roundings plus the kinks whose inputs carry
/// `kink_roundings` roundings each.
fn model(roundings: usize, kink_roundings: &[usize]) -> f64 {
    let rounding = bf16_rms_relative_error(roundings, HIDDEN[0] as usize);
    let kinks: f64 = kink_roundings
        .iter()
        .map(|&n| kink_gradient_relative_error(bf16_rms_relative_error(n, HIDDEN[0] as usize)).powi(2))
        .sum();
    (rounding * rounding + kinks).sqrt()
}

/// Asserts `got` (f32) within [`MODEL_SAFETY`]·model of `want`; returns (error, tolerance).
/// The measured errors are 0.5–0.8 of the model.
fn check(name: &str, got: &Tensor, want: &Tensor, model: f64) -> (f64, f64) {
    assert_eq!(got.kind(), Kind::Float, "{name}: fp32 in either precision");
    let e = relative_error(got, want);
    (e, assert_within_model(name, e, model, MODEL_SAFETY))
}

/// Moves the biases and LayerNorm parameters off their initial values (scale 1 and zero
/// offsets and biases would make some roundings exact and the test weaker). In name order: a store's
/// map order differs from another's, and so would the draws.
fn perturb(vs: &VarStore) {
    let mut vars: Vec<_> = vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    tch::no_grad(|| {
        for (name, mut t) in vars {
            if name.ends_with("bias") || name.starts_with("ln") {
                let _ = t.g_add_(&(t.randn_like() * 0.2));
            }
        }
    });
}

/// The layer a parameter belongs to: `l{i}`, `ln{i}`, `trunk.l{i}` → i; heads → the last.
fn layer_of(name: &str) -> usize {
    let digits: String = name.chars().filter(char::is_ascii_digit).collect();
    digits.parse().unwrap_or(L)
}

/// Critic, forward: the input; per hidden layer the weights, the matmul's output,
/// LayerNorm's output, the scale and the affine output (the ReLU's input); the output
/// layer's weights and output.
fn critic_forward(hidden_layers: usize) -> usize {
    1 + 5 * hidden_layers
}
const CRITIC_OUT: usize = 1 + 5 * L + 2;

/// Critic, gradient of layer `l` (or of the input, l = 0): the forward, the cotangent's
/// cast, per hidden layer passed the input-gradient matmul's, the affine's and LayerNorm's
/// backward outputs, the weight-gradient matmul's output; kinks: the ReLUs of layers l..L.
fn critic_gradient(l: usize) -> f64 {
    let kinks: Vec<usize> = (l..L).map(|j| critic_forward(j + 1)).collect();
    model(CRITIC_OUT + 1 + 3 * (L - l) + 1, &kinks)
}

#[test]
fn critic_ensemble_in_bf16_matches_fp32_within_the_rounding_model() {
    let _turn = torch_turn();
    let x = Tensor::randn([BATCH, OBS + SKILL], (Kind::Float, Device::Cpu));
    let r = Tensor::randn([10, BATCH], (Kind::Float, Device::Cpu));
    // The same weights in both precisions; Q and the gradients of Σ r·Q (fixed cotangent).
    let pass = |p: Precision| {
        tch::manual_seed(7);
        let vs = VarStore::new(Device::Cpu);
        let c = CriticEnsemble::new(&vs.root(), OBS + SKILL, &HIDDEN, 10, Some(1e-6)).with_precision(p);
        perturb(&vs);
        let x = x.detach().set_requires_grad(true);
        let q = c.forward(&x);
        (&q * &r).sum(Kind::Float).backward();
        let mut grads: Vec<(String, Tensor)> = vs.variables().into_iter().map(|(n, t)| (n, t.grad())).collect();
        grads.sort_by(|a, b| a.0.cmp(&b.0));
        grads.push(("input".into(), x.grad()));
        (q.detach(), grads)
    };
    let ((q32, g32), (q16, g16)) = (pass(Precision::Fp32), pass(Precision::Bf16));
    let (e, tol) = check("Q", &q16, &q32, model(CRITIC_OUT, &[]));
    // Tight enough to fail: the bf16 result with its error made four times as large, or 2 %
    // too large throughout (a systematic error), is refused.
    let worse = &q16 + (&q16 - &q32) * 3.0;
    assert!(
        relative_error(&worse, &q32) > tol,
        "Q: four times the error ({:.5}) passes, the tolerance is loose",
        4.0 * e
    );
    assert!(relative_error(&(&q16 * 1.02), &q32) > tol, "Q: 2 % too large passes");
    for ((name, a), (_, b)) in g16.iter().zip(&g32) {
        let l = if name == "input" { 0 } else { layer_of(name) };
        let (e, tol) = check(&format!("grad {name}"), a, b, critic_gradient(l));
        if name == "l0.weight" || name == "l1.weight" {
            assert!(4.0 * e > tol, "grad {name}: four times the error passes, the tolerance is loose");
        }
    }
}

/// Actor, forward: the input; per trunk layer the weights and the output; a head's weights
/// and output.
const ACTOR_OUT: usize = 1 + 2 * L + 2;

/// Actor, gradient of layer `l` (the heads: l = L): the forward, the cotangent's cast, the
/// input-gradient matmuls' outputs of the layers above l, the weight-gradient matmul's;
/// kinks: the ReLUs of trunk layers l..L. (The log-std clip would be one more where a
/// log-std lies near a bound; the test checks that none does.)
fn actor_gradient(l: usize) -> f64 {
    let kinks: Vec<usize> = (l..L).map(|j| 1 + 2 * (j + 1)).collect();
    model(ACTOR_OUT + 1 + (L - l) + 1, &kinks)
}

#[test]
fn actor_in_bf16_matches_fp32_within_the_rounding_model() {
    let _turn = torch_turn();
    let s = Tensor::randn([BATCH, OBS], (Kind::Float, Device::Cpu));
    let eps = Tensor::randn([BATCH, SKILL], (Kind::Float, Device::Cpu));
    let (rm, rs) = (eps.randn_like(), eps.randn_like());
    let pass = |p: Precision| {
        tch::manual_seed(11);
        let vs = VarStore::new(Device::Cpu);
        let a = Actor::new(&vs.root(), OBS, SKILL, &HIDDEN, (-20.0, 2.0)).with_precision(p);
        perturb(&vs);
        let d = a.dist(&s);
        ((&d.mean * &rm).sum(Kind::Float) + (&d.log_std * &rs).sum(Kind::Float)).backward();
        let mut grads: Vec<(String, Tensor)> = vs.variables().into_iter().map(|(n, t)| (n, t.grad())).collect();
        grads.sort_by(|a, b| a.0.cmp(&b.0));
        (TanhGaussian { mean: d.mean.detach(), log_std: d.log_std.detach() }, grads)
    };
    let ((d32, g32), (d16, g16)) = (pass(Precision::Fp32), pass(Precision::Bf16));
    let (lo, hi) = (d32.log_std.min().double_value(&[]), d32.log_std.max().double_value(&[]));
    assert!(lo > -19.0 && hi < 1.5, "log-std in [{lo}, {hi}] reaches the clip: the model lacks that kink");
    for (name, a, b) in [("mean", &d16.mean, &d32.mean), ("log_std", &d16.log_std, &d32.log_std)] {
        let (e, tol) = check(name, a, b, model(ACTOR_OUT, &[]));
        assert!(4.0 * e > tol, "{name}: four times the error passes, the tolerance is loose");
    }
    for ((name, a), (_, b)) in g16.iter().zip(&g32) {
        let (e, tol) = check(&format!("grad {name}"), a, b, actor_gradient(layer_of(name)));
        if name == "trunk.l0.weight" {
            assert!(4.0 * e > tol, "grad {name}: four times the error passes, the tolerance is loose");
        }
    }
    // The sample and its log-density are fp32 arithmetic on the (fp32) heads' outputs.
    let (skill, log_prob) = d16.sample_with_noise(&eps);
    assert_eq!((skill.kind(), log_prob.kind()), (Kind::Float, Kind::Float));
}

/// Without autograd (the planner's terminal value, the critic targets) the bf16 critics take
/// one fused LayerNorm + affine + ReLU pass from the fp32 masters (`mosaud_nn::norm_relu`):
/// fewer roundings than the eager chain, so the same bound holds, and the result is not the
/// eager chain's (the fused pass ran).
#[test]
fn critic_inference_in_bf16_takes_the_fused_pass_within_the_rounding_model() {
    let _turn = torch_turn();
    let x = Tensor::randn([BATCH, OBS + SKILL], (Kind::Float, Device::Cpu));
    // The same weights in both (same seed, same perturbation).
    let build = |p: Precision| {
        tch::manual_seed(7);
        let vs = VarStore::new(Device::Cpu);
        let c = CriticEnsemble::new(&vs.root(), OBS + SKILL, &HIDDEN, 10, Some(1e-6)).with_precision(p);
        perturb(&vs);
        (vs, c)
    };
    let ((_v32, fp32), (_v16, bf16)) = (build(Precision::Fp32), build(Precision::Bf16));
    let q32 = tch::no_grad(|| fp32.forward(&x));
    let fused = tch::no_grad(|| bf16.forward(&x));
    let eager = bf16.forward(&x).detach();
    check("Q, fused bf16 inference", &fused, &q32, model(CRITIC_OUT, &[]));
    assert!(!fused.equal(&eager), "without autograd the fused pass must run");
    let members = Tensor::from_slice(&[3i64, 8]);
    let pair = tch::no_grad(|| bf16.forward_members(&x, &members));
    assert!(pair.equal(&fused.index_select(0, &members)), "a subset's fused pass picks its members' scale and offset");
}

/// The bf16 critic step's hand-written loss gradient (`CriticEnsemble::mse_backward`, fused
/// LayerNorm + affine + ReLU tails): in fp32 it is autograd's up to f32 rounding (its
/// algebra), in bf16 within the rounding model of fp32 autograd, as eager bf16 is.
#[test]
fn the_hand_written_critic_loss_gradient_is_autograds_within_rounding() {
    let _turn = torch_turn();
    let x = Tensor::randn([BATCH, OBS + SKILL], (Kind::Float, Device::Cpu));
    let y = Tensor::randn([BATCH], (Kind::Float, Device::Cpu));
    // The same weights every time; (loss, Q, gradients by name) of mean (Q − y)².
    let pass = |p: Precision, by_hand: bool| {
        tch::manual_seed(7);
        let vs = VarStore::new(Device::Cpu);
        let c = CriticEnsemble::new(&vs.root(), OBS + SKILL, &HIDDEN, 10, Some(1e-6)).with_precision(p);
        perturb(&vs);
        let (loss, q) = if by_hand {
            c.mse_backward(&x, &y)
        } else {
            let q = c.forward(&x);
            let loss = (&q - y.unsqueeze(0)).square().mean(Kind::Float);
            loss.backward();
            (loss.detach(), q.detach())
        };
        let mut grads: Vec<(String, Tensor)> = vs.variables().into_iter().map(|(n, t)| (n, t.grad())).collect();
        grads.sort_by(|a, b| a.0.cmp(&b.0));
        (loss, q, grads)
    };
    let (l32, q32, g32) = pass(Precision::Fp32, false);
    let (l_hand, q_hand, g_hand) = pass(Precision::Fp32, true);
    assert!(relative_error(&l_hand, &l32) < 1e-6 && relative_error(&q_hand, &q32) < 1e-6, "fp32 loss and Q");
    for ((name, a), (_, b)) in g_hand.iter().zip(&g32) {
        let e = relative_error(a, b);
        println!("{:<40} fp32 by hand against autograd {e:.2e}", format!("grad {name}"));
        assert!(e < 1e-5, "grad {name}: the hand-written fp32 gradient is {e:.2e} off autograd's");
    }
    let (_, q16, g16) = pass(Precision::Bf16, true);
    check("Q, bf16 by hand", &q16, &q32, model(CRITIC_OUT, &[]));
    for ((name, a), (_, b)) in g16.iter().zip(&g32) {
        check(&format!("grad {name}, bf16 by hand"), a, b, critic_gradient(layer_of(name)));
    }
}
