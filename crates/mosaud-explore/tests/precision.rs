//! bf16 (issue 20) against fp32 for r̂, m̂ and RND at the reference sizes (30 + 8 inputs,
//! 3 × 256, batch 256): outputs and gradients agree within the error that bf16's rounding
//! predicts (`mosaud_nn::precision`, derivation in docs/precision.md), and the bound is
//! tight (four times the measured error fails it). The RND bonus is a difference of two
//! networks' outputs, so its error grows as the predictor learns the target (cancellation);
//! the test measures it at the start and after the predictor has learnt. In its own test
//! binary: torch's global RNG and thread count are not shared with other tests.

use mosaud_core::{NoveltyBonus, SkillBatch};
use mosaud_explore::{ExploreConfig, RewardMaskModel, Rnd};
use mosaud_nn::Precision;
use mosaud_nn::precision::bf16_rms_relative_error;
use mosaud_nn::precision_check::{
    MODEL_SAFETY, assert_within_model, compare_bf16_with_fp32, dense_forward_roundings, dense_gradient_error,
    dense_layer_of, relative_error,
};
use tch::{Device, Kind, Tensor};

/// The hidden layers' bias gradients of these one-output networks measure 0.75–1.7 × the
/// model (r̂ and m̂, four seeds, bias scales 0.05–0.5; their weight gradients 0.6–1.25 ×):
/// a gap the model does not explain (docs/precision.md), allowed here rather than hidden.
const BIAS_SAFETY: f64 = 2.0;
/// Dense layers of each network (3 hidden + the output layer) and their width.
const LAYERS: usize = 4;
const WIDTH: usize = 256;
const BATCH: usize = 256;

static TORCH: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Without AMX-BF16, `explore.precision = "bf16"` runs as fp32: nothing to compare.
fn no_amx() -> bool {
    let none = !mosaud_nn::precision::amx_bf16_available();
    if none {
        eprintln!("no AMX-BF16 on this CPU: bf16 runs as fp32, nothing to compare");
    }
    none
}

fn torch_turn() -> std::sync::MutexGuard<'static, ()> {
    let guard = TORCH.lock().unwrap_or_else(|e| e.into_inner());
    tch::set_num_threads(1);
    tch::manual_seed(1);
    guard
}

fn config(precision: Precision) -> ExploreConfig {
    ExploreConfig { precision: Some(precision), ..ExploreConfig::default() }
}

fn check(name: &str, e: f64, model: f64) -> f64 {
    assert_within_model(name, e, model, MODEL_SAFETY)
}

/// Moves the (zero) biases off their initial values, in name order, so that no rounding is exact.
fn perturb(params: &[(String, Tensor)]) {
    tch::no_grad(|| {
        for (name, t) in params {
            if name.ends_with("bias") {
                let _ = t.shallow_clone().g_add_(&(t.randn_like() * 0.2));
            }
        }
    });
}

/// Checks a network's output and its gradients (`compare_bf16_with_fp32`) against the model
/// of a 4-layer `Dense → ReLU` network; the first layer's weight gradient must fail at four
/// times its error.
fn check_network(name: &str, pass: impl Fn(Precision) -> (Tensor, Vec<(String, Tensor)>)) {
    let c = compare_bf16_with_fp32(pass);
    // One output unit: its few roundings (the output layer's 256 weights, shared by all rows)
    // do not average, so the output's error scatters around the model (0.3–0.9 × measured);
    // tightness is asserted on the first layer's weight gradient.
    check(name, c.output, bf16_rms_relative_error(dense_forward_roundings(LAYERS), WIDTH));
    for (n, e) in &c.gradients {
        let l = dense_layer_of(n);
        let safety = if n.ends_with("bias") && l + 1 < LAYERS { BIAS_SAFETY } else { MODEL_SAFETY };
        let tol = assert_within_model(&format!("grad {n}"), *e, dense_gradient_error(l, LAYERS, WIDTH), safety);
        if n.ends_with("l0.weight") {
            assert!(4.0 * e > tol, "grad {n}: four times the error passes, the tolerance is loose");
        }
    }
}

fn inputs() -> (Tensor, Tensor) {
    let s = Tensor::randn([BATCH as i64, 30], (Kind::Float, Device::Cpu));
    let z = (Tensor::rand([BATCH as i64, 8], (Kind::Float, Device::Cpu)) * 1.8 - 0.9).detach();
    (s, z)
}

#[test]
fn reward_and_mask_models_in_bf16_match_fp32_within_the_rounding_model() {
    if no_amx() {
        return;
    }
    let _turn = torch_turn();
    let (s, z) = inputs();
    let model = |p| {
        tch::manual_seed(7);
        let m = RewardMaskModel::new(&config(p), Device::Cpu);
        perturb(&m.parameters());
        m
    };
    let only = |params: Vec<(String, Tensor)>, prefix: &str| -> Vec<(String, Tensor)> {
        params.into_iter().filter(|(n, _)| n.starts_with(prefix)).collect()
    };
    check_network("r̂", |p| {
        let m = model(p);
        (m.reward_t(&s, &z), only(m.parameters(), "reward."))
    });
    check_network("m̂ logit", |p| {
        let m = model(p);
        (m.mask_logit(&s, &z), only(m.parameters(), "mask."))
    });
}

#[test]
fn rnd_features_in_bf16_match_fp32_and_the_bonus_error_follows_the_cancellation() {
    if no_amx() {
        return;
    }
    let _turn = torch_turn();
    let (s, z) = inputs();
    let rnd = |p| {
        tch::manual_seed(7);
        let r = Rnd::new(&config(p), Device::Cpu);
        perturb(&r.predictor_parameters());
        perturb(&r.target_parameters());
        r
    };
    check_network("RND predictor f", |p| {
        let r = rnd(p);
        (r.features(&s, &z).0, r.predictor_parameters())
    });

    // The bonus b = mean_j (f_j − g_j)²: d = f − g carries the errors of f and g, which do not
    // shrink with d, ρ_d = ρ_out·√(‖f‖² + ‖g‖²)/‖d‖ (the cancellation factor, which training
    // raises as f learns g); squaring doubles it, and the mean over F features averages
    // independent errors by √(E d⁴ / F (E d²)²) = √(3/F) for Gaussian d.
    let (mut r32, r16) = (rnd(Precision::Fp32), rnd(Precision::Bf16));
    let rho_out = bf16_rms_relative_error(dense_forward_roundings(LAYERS), WIDTH);
    let bonus_at = |r32: &Rnd, stage: &str| {
        let (f, g) = tch::no_grad(|| r32.features(&s, &z));
        let cancellation = ((f.square().sum(Kind::Float) + g.square().sum(Kind::Float)).sqrt()
            / (&f - &g).square().sum(Kind::Float).sqrt())
        .double_value(&[]);
        // r16 carries the fp32 run's current predictor weights.
        for ((_, a), (_, b)) in r16.predictor_parameters().iter().zip(&r32.predictor_parameters()) {
            tch::no_grad(|| a.shallow_clone().copy_(b));
        }
        let model = 2.0 * rho_out * cancellation * (3.0 / WIDTH as f64).sqrt();
        println!("{stage}: ‖(f, g)‖ / ‖f − g‖ = {cancellation:.2}");
        let e = relative_error(&r16.novelty(&s, &z), &r32.novelty(&s, &z));
        let tol = check(&format!("bonus b, {stage}"), e, model);
        assert!(4.0 * e > tol, "bonus, {stage}: four times the error passes, the tolerance is loose");
        cancellation
    };
    let before = bonus_at(&r32, "at the start");
    let batch = SkillBatch {
        obs: s.shallow_clone(),
        skills: z.shallow_clone(),
        ..SkillBatch::random(BATCH, 30, 8, Device::Cpu)
    };
    for _ in 0..300 {
        r32.update(&batch);
    }
    let after = bonus_at(&r32, "after 300 steps");
    assert!(after > 3.0 * before, "the predictor did not learn the target ({before:.2} → {after:.2})");
}
