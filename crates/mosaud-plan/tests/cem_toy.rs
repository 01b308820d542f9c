//! The planner on toy problems with known answers: convergence to an analytic optimum, the
//! reference's slow mean momentum, warm start, reset, checkpoints and the batching contract.

mod common;

use common::{CPU, Calls, LinearCritics, LinearDynamics, NoisyLinearPolicy, SquaredBonus, TargetReward, torch_rng};
use mosaud_core::state::{StateReader, read_state, write_state};
use mosaud_core::{Metrics, Optimism, Planner, PlanningModels, RewardModel, SkillBatch};
use mosaud_plan::{Cem, CemConfig, CemTrace, Profile};
use tch::{Kind, Tensor};

fn max_abs(t: &Tensor) -> f64 {
    t.abs().max().double_value(&[])
}

fn floats(t: &Tensor) -> Vec<f64> {
    Vec::try_from(t.to_kind(Kind::Double).reshape([-1])).unwrap()
}

/// S = Z = 2, D(s, ã) = s + ã, r = −|D(s, ã) − g|², zero critics, a random policy
/// tanh(0.5 ε). From s = 0 the unique optimum is ã_0 = g, then ã_t = 0 (V* = 0).
struct Reach {
    dynamics: LinearDynamics,
    reward: Optimism<TargetReward, SquaredBonus>,
    policy: NoisyLinearPolicy,
    value: LinearCritics,
}

const GOAL: [f32; 2] = [0.5, -0.3];

fn reach() -> Reach {
    let eye = Tensor::eye(2, CPU);
    Reach {
        dynamics: LinearDynamics { w: eye.shallow_clone(), calls: Calls::default() },
        reward: Optimism {
            reward: TargetReward { w: eye, target: Tensor::from_slice(&GOAL) },
            novelty: SquaredBonus { c: None },
            bonus_coef: 8.0,
        },
        policy: NoisyLinearPolicy {
            w: Tensor::zeros([2, 2], CPU),
            b: Tensor::zeros([2], CPU),
            noise: 0.5,
            calls: Calls::default(),
        },
        value: LinearCritics::zero(2, 2, 2),
    }
}

impl Reach {
    fn models(&self) -> PlanningModels<'_> {
        PlanningModels { dynamics: &self.dynamics, reward: &self.reward, policy: &self.policy, value: &self.value }
    }
}

fn cfg(profile: Profile) -> CemConfig {
    CemConfig { skill_dim: 2, ..CemConfig::profile(profile) }
}

fn plan(cem: &mut Cem, models: &PlanningModels<'_>, s: &Tensor, seed: i64) -> (mosaud_core::Plan, CemTrace) {
    let _rng = torch_rng();
    tch::manual_seed(seed);
    cem.plan_traced(s, models)
}

fn iteration_max(trace: &CemTrace) -> Vec<f64> {
    trace.iterations.iter().map(|it| it.values.max().double_value(&[])).collect()
}

/// Seen on this problem (seeds 3–5): the std reaches its floor min_std = 0.05 after about 10
/// iterations; from then on the values of the 512 samples around the optimum fluctuate at
/// ≈ 0.01, and even before, the best value of one iteration can drop a few per cent below
/// the previous one (the samples are fresh each time). So the test checks the running best
/// (non-decreasing by construction, and it must reach the optimum) and the elite value mean,
/// which rises in every iteration before the floor.
#[test]
fn tdmpc_converges_to_the_analytic_optimum() {
    let r = reach();
    let s0 = Tensor::zeros([2], CPU);
    let goal = Tensor::from_slice(&GOAL);
    let mut cem = Cem::new(CemConfig { iterations: 20, ..cfg(Profile::Tdmpc) }).unwrap();
    let (plan, trace) = plan(&mut cem, &r.models(), &s0, 3);

    let best: Vec<f64> = iteration_max(&trace)
        .into_iter()
        .scan(f64::NEG_INFINITY, |b, v| {
            *b = b.max(v);
            Some(*b)
        })
        .collect();
    assert!(best.windows(2).all(|w| w[1] >= w[0]), "best value so far {best:?}");
    assert!(best[0] < -0.5 && best[19] > -0.01, "best value so far {best:?}");
    let elite_mean: Vec<f64> =
        trace.iterations.iter().map(|it| it.elite_values.mean(Kind::Float).double_value(&[])).collect();
    assert!(elite_mean[..8].windows(2).all(|w| w[1] > w[0]), "elite value mean per iteration {elite_mean:?}");
    assert!(elite_mean[19] > -0.03, "elite value mean per iteration {elite_mean:?}");

    // The mean of the first step is at g, the later steps at 0; the std is at its floor.
    let mean = &trace.last().mean;
    assert!(max_abs(&(mean.get(0) - &goal)) < 0.03, "mean[0] = {:?}", floats(&mean.get(0)));
    assert!(max_abs(&mean.narrow(0, 1, 4)) < 0.03, "mean[1..] = {:?}", floats(&mean.narrow(0, 1, 4)));
    assert!(max_abs(&(&trace.last().std - 0.05)) < 1e-3, "std {:?}", floats(&trace.last().std));
    // The executed skill: an elite's first step (a sample of N(mean[0], 0.05²)) plus
    // N(0, std[0]²) noise with std[0] = 0.05: within 0.03 + 3·0.05 and 0.03 + 3·0.05·√2.
    assert!(max_abs(&(&trace.centre - &goal)) < 0.18, "centre {:?}", floats(&trace.centre));
    assert!(max_abs(&(&plan.skill - &goal)) < 0.25, "skill {:?}", floats(&plan.skill));
}

/// On the same problem the reference's mean lags far behind TD-MPC's after the 6
/// iterations: its std shrinks as fast, so the elites themselves stay near the slow mean
/// (seen: ≈ 0.4 vs ≈ 0.07 from g).
#[test]
fn reference_momentum_slows_the_mean_on_the_same_problem() {
    let r = reach();
    let s0 = Tensor::zeros([2], CPU);
    let goal = Tensor::from_slice(&GOAL);
    let dist = |p: Profile| {
        let mut cem = Cem::new(cfg(p)).unwrap();
        let (_, trace) = plan(&mut cem, &r.models(), &s0, 4);
        max_abs(&(trace.last().mean.get(0) - &goal))
    };
    let (reference, tdmpc) = (dist(Profile::Reference), dist(Profile::Tdmpc));
    assert!(reference > 0.3 && tdmpc < 0.1 && reference > 4.0 * tdmpc, "reference {reference}, tdmpc {tdmpc}");
}

/// r = −|ã − target|²: zero at the target.
struct SkillTarget {
    target: Tensor,
}

impl RewardModel for SkillTarget {
    fn reward(&self, _: &Tensor, skill: &Tensor) -> Tensor {
        -(skill - &self.target).square().sum_dim_intlist(-1, false, None::<Kind>)
    }
    fn mask(&self, s: &Tensor, _: &Tensor) -> Tensor {
        s.select(1, 0).ones_like()
    }
    fn update(&mut self, _: &SkillBatch) -> Metrics {
        Metrics::new()
    }
}

/// Every policy trajectory is the constant ã* and the only candidate with V = 0, so with
/// K ≤ P all elites agree on ã*: the weighted elite mean is ã* each iteration and the mean
/// after n iterations is exactly ã*·(1 − 0.9ⁿ) (reference) or ã*·(1 − 0.1ⁿ) (tdmpc).
#[test]
fn with_agreeing_elites_the_reference_mean_covers_one_minus_point_nine_to_the_n() {
    let star = Tensor::from_slice(&[0.6f32, -0.4]);
    let policy =
        NoisyLinearPolicy { w: Tensor::zeros([2, 2], CPU), b: star.atanh(), noise: 0.0, calls: Calls::default() };
    let target = policy.b.tanh(); // exactly what the policy returns
    let reward = Optimism {
        reward: SkillTarget { target: target.shallow_clone() },
        novelty: SquaredBonus { c: None },
        bonus_coef: 8.0,
    };
    let dynamics = LinearDynamics { w: Tensor::eye(2, CPU), calls: Calls::default() };
    let value = LinearCritics::zero(2, 2, 2);
    let models = PlanningModels { dynamics: &dynamics, reward: &reward, policy: &policy, value: &value };
    let s0 = Tensor::zeros([2], CPU);
    for (profile, keep) in [(Profile::Reference, 0.9f64), (Profile::Tdmpc, 0.1)] {
        let mut cem = Cem::new(CemConfig { elites: 16, ..cfg(profile) }).unwrap();
        let (plan, trace) = plan(&mut cem, &models, &s0, 5);
        for (n, it) in trace.iterations.iter().enumerate() {
            let covered = 1.0 - keep.powi(n as i32 + 1);
            let want = target.unsqueeze(0).expand([5, 2], false) * covered;
            assert!(max_abs(&(&it.mean - want)) < 1e-5, "{profile:?} iteration {n}: mean {:?}", floats(&it.mean));
            assert!(
                floats(&it.elite_indices).iter().all(|&i| i >= 512.0),
                "{profile:?}: elites are policy trajectories"
            );
            // Identical elites: std 0, clipped to min_std.
            assert!(max_abs(&(&it.std - 0.05)) < 1e-7);
        }
        assert_eq!(plan.metrics.get("planner/policy_elite_fraction"), Some(1.0));
        assert_eq!(plan.metrics.get("planner/value_max"), Some(0.0));
        if profile == Profile::Reference {
            // 1 − 0.9⁶ ≈ 0.469 of the way.
            let first = floats(&trace.last().mean.get(0));
            assert!((first[0] / 0.6 - 0.468_559).abs() < 1e-4, "{first:?}");
        }
    }
}

#[test]
fn warm_start_shifts_the_previous_mean_and_reset_clears_it() {
    let r = reach();
    let s0 = Tensor::zeros([2], CPU);
    let mut cem = Cem::new(cfg(Profile::Tdmpc)).unwrap();
    let (_, first) = plan(&mut cem, &r.models(), &s0, 6);
    assert!(!first.warm_started);
    let prev = first.last().mean.shallow_clone();
    assert!(cem.warm_start_mean().unwrap().equal(&prev));
    let (p2, second) = plan(&mut cem, &r.models(), &s0, 7);
    assert!(second.warm_started && p2.metrics.get("planner/warm_started") == Some(1.0));
    let shifted = Tensor::cat(&[prev.narrow(0, 1, 4), Tensor::zeros([1, 2], CPU)], 0);
    assert!(second.init_mean.equal(&shifted));
    cem.reset();
    let (_, third) = plan(&mut cem, &r.models(), &s0, 8);
    assert!(!third.warm_started && third.init_mean.equal(&Tensor::zeros([5, 2], CPU)));

    // The reference keeps nothing between decisions.
    let mut reference = Cem::new(cfg(Profile::Reference)).unwrap();
    plan(&mut reference, &r.models(), &s0, 6);
    assert!(reference.warm_start_mean().is_none());
}

#[test]
fn a_resumed_planner_continues_exactly() {
    let r = reach();
    let (s0, s1) = (Tensor::zeros([2], CPU), Tensor::from_slice(&[0.2f32, 0.1]));
    let mut a = Cem::new(cfg(Profile::Tdmpc)).unwrap();
    plan(&mut a, &r.models(), &s0, 9);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("planner.safetensors");
    write_state(&path, &[("planner.", &a)], vec![]).unwrap();

    let mut b = Cem::new(cfg(Profile::Tdmpc)).unwrap();
    read_state(&mut StateReader::open(&path).unwrap(), &mut [("planner.", &mut b)]).unwrap();
    let (pa, ta) = plan(&mut a, &r.models(), &s1, 10);
    let (pb, tb) = plan(&mut b, &r.models(), &s1, 10);
    assert!(tb.warm_started && ta.init_mean.equal(&tb.init_mean));
    assert!(pa.skill.equal(&pb.skill) && pa.metrics == pb.metrics);

    // A planner with another horizon refuses the file, names the tensor and stays as it was.
    let mut other = Cem::new(CemConfig { horizon: 3, ..cfg(Profile::Tdmpc) }).unwrap();
    let e = read_state(&mut StateReader::open(&path).unwrap(), &mut [("planner.", &mut other)]).unwrap_err();
    assert!(e.to_string().contains("planner.warm_start.mean"), "{e}");
    assert!(other.warm_start_mean().is_none());

    // Without a kept mean the state says so, and loading it clears a kept one.
    let fresh = Cem::new(cfg(Profile::Tdmpc)).unwrap();
    write_state(&path, &[("planner.", &fresh)], vec![]).unwrap();
    read_state(&mut StateReader::open(&path).unwrap(), &mut [("planner.", &mut a)]).unwrap();
    assert!(a.warm_start_mean().is_none());
}

#[test]
fn without_policy_trajectories_only_the_terminal_action_comes_from_the_policy() {
    let r = reach();
    let mut cem = Cem::new(CemConfig { policy_trajectories: 0, ..cfg(Profile::Reference) }).unwrap();
    let (plan, trace) = plan(&mut cem, &r.models(), &Tensor::zeros([2], CPU), 11);
    assert_eq!(trace.policy_skills.size(), [5, 0, 2]);
    assert_eq!(r.policy.calls.take(), [512; 6]);
    assert_eq!(plan.metrics.get("planner/policy_elite_fraction"), Some(0.0));
    assert!(plan.metrics.get("planner/policy_value_max").is_none());
    assert!(max_abs(&plan.skill) <= 0.999 + 1e-7);
}

#[test]
fn reference_sizes_batch_all_537_candidates() {
    let r = reach();
    let mut cem = Cem::new(cfg(Profile::Reference)).unwrap();
    let (plan, _) = plan(&mut cem, &r.models(), &Tensor::zeros([2], CPU), 12);
    // Policy rollout: 5 samples and 4 dynamics calls on [25, S]; then 6 × (5 dynamics calls
    // and one terminal policy sample and critic call) on [537, S].
    assert_eq!(r.dynamics.calls.take(), [vec![25; 4], vec![537; 30]].concat());
    assert_eq!(r.policy.calls.take(), [vec![25; 5], vec![537; 6]].concat());
    assert_eq!(r.value.calls.take(), [537; 6]);
    for name in [
        "planner/value_max",
        "planner/value_mean",
        "planner/elite_value_mean",
        "planner/elite_value_min",
        "planner/policy_value_max",
        "planner/policy_elite_fraction",
        "planner/weight_max",
        "planner/std_mean",
        "planner/std_first",
        "planner/warm_started",
    ] {
        assert!(plan.metrics.get(name).is_some_and(f64::is_finite), "{name} in {:?}", plan.metrics);
    }
    assert_eq!(plan.skill.size(), [2]);
}

#[test]
#[should_panic(expected = "planner.cem.terminal = \"min_two\" needs at least 2 critics")]
fn min_two_needs_two_critics() {
    let mut r = reach();
    r.value = LinearCritics::zero(1, 2, 2);
    let mut cem = Cem::new(cfg(Profile::Tdmpc)).unwrap();
    plan(&mut cem, &r.models(), &Tensor::zeros([2], CPU), 13);
}

/// At `output_noise_scale = 0` the planner executes its centre; the noise is still drawn, so
/// the decision and torch's generator afterwards are the same as at the reference's 1, and
/// any other scale moves the skill off the centre by that multiple of the reference's noise.
#[test]
fn output_noise_scale_scales_the_noise_around_the_same_centre() {
    let r = reach();
    let s0 = Tensor::zeros([2], CPU);
    let run = |scale: f64| {
        let mut cem = Cem::new(CemConfig { output_noise_scale: scale, ..cfg(Profile::Reference) }).unwrap();
        let _rng = torch_rng();
        tch::manual_seed(21);
        let (plan, trace) = cem.plan_traced(&s0, &r.models());
        let after = Tensor::randn([4], CPU);
        (floats(&plan.skill), floats(&trace.centre), floats(&after))
    };
    let (quiet, quiet_centre, quiet_after) = run(0.0);
    let (noisy, noisy_centre, noisy_after) = run(1.0);
    let (half, half_centre, _) = run(0.5);
    assert_eq!(quiet_centre, noisy_centre);
    assert_eq!(half_centre, noisy_centre);
    assert_eq!(quiet_after, noisy_after, "scale 0 must draw the same numbers as scale 1");
    assert_eq!(quiet, quiet_centre, "at scale 0 the skill is the centre");
    assert_ne!(noisy, noisy_centre, "at scale 1 the reference's noise moves the skill");
    for ((h, n), c) in half.iter().zip(&noisy).zip(&noisy_centre) {
        // Away from the clip, half the scale is half the offset.
        if n.abs() < 0.99 {
            assert!((h - c - 0.5 * (n - c)).abs() < 1e-6, "half {h}, full {n}, centre {c}");
        }
    }
}
