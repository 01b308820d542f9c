//! MPPI on toy problems with known answers: convergence to an analytic optimum (top-K and
//! all-candidate weighting), the discounted value with a known critic, warm start, reset,
//! checkpoints, seeding, the batching contract and the config's errors.

mod common;

use common::{AbsBonus, CPU, LinearCritics, NoisyPolicy, ReachReward, Shift, torch_rng};
use mosaud_core::state::{StateReader, read_state, write_state};
use mosaud_core::{Optimism, Plan, Planner, PlanningModels};
use mosaud_plan_mppi::{Mppi, MppiConfig, MppiTrace, PlanReward, Terminal};
use tch::{Kind, Tensor};

const GOAL: [f32; 2] = [0.5, -0.3];

fn max_abs(t: &Tensor) -> f64 {
    t.abs().max().double_value(&[])
}

fn floats(t: &Tensor) -> Vec<f64> {
    Vec::try_from(t.to_kind(Kind::Double).reshape([-1])).unwrap()
}

/// S = Z = 2, D(s, ã) = s + ã, r = −|D(s, ã) − g|², critics Q = 0 unless replaced, a
/// random policy tanh(0.5 ε). From s = 0 the unique optimum is ã_0 = g, then ã_t = 0
/// (V* = 0 for any γ).
struct Reach {
    dynamics: Shift,
    reward: Optimism<ReachReward, AbsBonus>,
    policy: NoisyPolicy,
    value: LinearCritics,
}

fn reach() -> Reach {
    Reach {
        dynamics: Shift::default(),
        reward: Optimism {
            reward: ReachReward { goal: Tensor::from_slice(&GOAL) },
            novelty: AbsBonus,
            bonus_coef: 8.0,
        },
        policy: NoisyPolicy { b: Tensor::zeros([2], CPU), noise: 0.5, calls: Default::default() },
        value: LinearCritics::zero(2, 2, 2),
    }
}

impl Reach {
    fn models(&self) -> PlanningModels<'_> {
        PlanningModels { dynamics: &self.dynamics, reward: &self.reward, policy: &self.policy, value: &self.value }
    }
}

/// The defaults with Z = 2.
fn cfg() -> MppiConfig {
    MppiConfig { skill_dim: Some(2), ..MppiConfig::default() }
}

fn plan(mppi: &mut Mppi, models: &PlanningModels<'_>, s: &Tensor, seed: i64) -> (Plan, MppiTrace) {
    let _rng = torch_rng();
    tch::manual_seed(seed);
    mppi.plan_traced(s, models)
}

/// Seen (seeds 1–3, temperature 0.5): Σ w·V rises from ≈ −3.6 to ≈ −0.015 in about 10
/// iterations, then fluctuates by ≈ 0.003 once the std sits at its floor of 0.05 (the
/// samples are fresh each iteration); a drop of more than 0.01 between iterations would be
/// a bug (a sign error, a momentum, a weight on the wrong candidates).
#[test]
fn the_plan_value_rises_and_the_first_skill_reaches_the_optimum() {
    let r = reach();
    let goal = Tensor::from_slice(&GOAL);
    let s0 = Tensor::zeros([2], CPU);
    for seed in 1..=3 {
        let mut mppi = Mppi::new(MppiConfig { iterations: 20, ..cfg() }).unwrap();
        let (p, trace) = plan(&mut mppi, &r.models(), &s0, seed);
        let v = trace.weighted_elite_values();
        assert!(v.windows(2).all(|w| w[1] >= w[0] - 0.01), "seed {seed}: Σ w·V per iteration {v:?}");
        assert!(v[..8].windows(2).all(|w| w[1] > w[0]), "seed {seed}: Σ w·V rises at first {v:?}");
        assert!(v[0] < -2.0 && v[19] > -0.03, "seed {seed}: Σ w·V per iteration {v:?}");
        for it in &trace.iterations {
            // The K best, best first, weighted by softmax(temperature · V).
            let top = it.values.topk(64, 0, true, true).0;
            assert!(it.elite_values.equal(&top) && it.weights.size() == [64]);
            let want = (&it.elite_values * 0.5).softmax(0, Kind::Float);
            assert!(max_abs(&(&it.weights - want)) < 1e-6, "weights {:?}", floats(&it.weights));
        }
        let elite_mean = p.metrics.get("planner/elite_value_mean").unwrap();
        assert!(elite_mean > -0.05, "seed {seed}: {:?}", p.metrics);

        // The mean: g at step 0, 0 after (seen: within 0.035); the std at its floor.
        let last = trace.last();
        assert!(max_abs(&(last.mean.get(0) - &goal)) < 0.03, "mean[0] {:?}", floats(&last.mean.get(0)));
        assert!(max_abs(&last.mean.narrow(0, 1, 4)) < 0.05, "mean {:?}", floats(&last.mean));
        assert!(max_abs(&(&last.std - 0.05)) < 1e-3, "std {:?}", floats(&last.std));
        // The executed skill: an elite's first step (within 0.03 + 3·0.05 of g) plus
        // N(0, 0.05²) noise (3·0.05·√2 more at most, in practice).
        assert!(max_abs(&(&trace.centre - &goal)) < 0.18, "centre {:?}", floats(&trace.centre));
        assert!(max_abs(&(&p.skill - &goal)) < 0.25, "skill {:?}", floats(&p.skill));
    }
}

/// `elites = 0` weights all 536 candidates; with `min_std = max_std` the std never moves
/// (Williams' MPPI). With a small fixed std and a sharp temperature the mean moves from 0 to
/// g (seen: within 0.02 after 10 iterations).
#[test]
fn all_candidate_weighting_with_a_fixed_std_finds_the_optimum() {
    let r = reach();
    let goal = Tensor::from_slice(&GOAL);
    let c = MppiConfig { elites: 0, min_std: 0.2, max_std: 0.2, temperature: 20.0, iterations: 10, ..cfg() };
    let mut mppi = Mppi::new(c).unwrap();
    let (p, trace) = plan(&mut mppi, &r.models(), &Tensor::zeros([2], CPU), 4);
    for it in &trace.iterations {
        assert_eq!(it.weights.size(), [536]);
        let mut idx = floats(&it.elite_indices);
        idx.sort_by(f64::total_cmp);
        assert!(idx.iter().enumerate().all(|(i, &j)| j == i as f64), "every candidate is weighted");
        assert!(max_abs(&(&it.std - 0.2)) < 1e-7, "the std is fixed");
    }
    // The mean value of the candidates: ≈ −3.1 around mean 0, ≈ −1.45 around g (seen).
    let vm: Vec<f64> = trace.iterations.iter().map(|it| it.values.mean(Kind::Float).double_value(&[])).collect();
    assert!(vm[9] > vm[0] + 1.0, "mean candidate value per iteration {vm:?}");
    assert!(max_abs(&(trace.last().mean.get(0) - &goal)) < 0.05, "mean[0] {:?}", floats(&trace.last().mean));
    assert_eq!(p.metrics.get("planner/elite_value_mean"), p.metrics.get("planner/value_mean"));
    let ess = p.metrics.get("planner/weight_ess").unwrap();
    assert!(ess > 1.0 && ess < 536.0, "{ess}");
}

/// H = 1, a deterministic policy ã′ = tanh(b) and critics Q_e = A_e·s + bias_e: every
/// candidate's value is r(s, ã) + γ·Q̄(s + ã, ã′), with Q̄ the critics' mean (`mean_all`)
/// or their minimum (`min_two` with E = 2), and the bonus only with `optimistic`.
#[test]
fn the_value_is_the_discounted_reward_plus_the_terminal_critic() {
    let mut r = reach();
    r.policy = NoisyPolicy { b: Tensor::from_slice(&[0.3f32, 0.1]), noise: 0.0, calls: Default::default() };
    r.value.a = Tensor::from_slice(&[1.0f32, 0.0, 0.0, 2.0]).view([2, 2]);
    r.value.bias = Tensor::from_slice(&[0.5f32, -1.0]);
    let s = Tensor::from_slice(&[0.1f32, 0.2]);
    for (terminal, reward) in [
        (Terminal::MeanAll, PlanReward::Model),
        (Terminal::MinTwo, PlanReward::Model),
        (Terminal::MeanAll, PlanReward::Optimistic),
    ] {
        let c = MppiConfig { horizon: 1, iterations: 1, discount: 0.9, terminal, reward, ..cfg() };
        let (_, trace) = plan(&mut Mppi::new(c).unwrap(), &r.models(), &s, 5);
        let it = trace.last();
        let a = it.candidates.get(0); // [N, Z]
        let next = &s + &a;
        let mut want = -(&next - Tensor::from_slice(&GOAL)).square().sum_dim_intlist(1, false, None::<Kind>);
        if reward == PlanReward::Optimistic {
            want += a.abs().sum_dim_intlist(1, false, None::<Kind>) * 8.0;
        }
        let q = r.value.a.matmul(&next.tr()) + r.value.bias.unsqueeze(1); // [2, N]
        let q = match terminal {
            Terminal::MeanAll => q.mean_dim(0, false, None::<Kind>),
            Terminal::MinTwo => q.min_dim(0, false).0,
        };
        want += q * 0.9;
        assert!(max_abs(&(&it.values - want)) < 1e-5, "{terminal:?} {reward:?}");
    }
}

#[test]
fn warm_start_shifts_the_previous_mean_and_reset_clears_it() {
    let r = reach();
    let s0 = Tensor::zeros([2], CPU);
    let mut mppi = Mppi::new(cfg()).unwrap();
    let (p1, first) = plan(&mut mppi, &r.models(), &s0, 6);
    assert!(!first.warm_started && p1.metrics.get("planner/warm_started") == Some(0.0));
    assert!(first.init_mean.equal(&Tensor::zeros([5, 2], CPU)));
    let prev = first.last().mean.shallow_clone();
    assert!(mppi.warm_start_mean().unwrap().equal(&prev));
    assert!(max_abs(&prev.get(0)) > 0.2, "the first mean moved towards g: {:?}", floats(&prev));

    let (p2, second) = plan(&mut mppi, &r.models(), &s0, 7);
    assert!(second.warm_started && p2.metrics.get("planner/warm_started") == Some(1.0));
    let shifted = Tensor::cat(&[prev.narrow(0, 1, 4), Tensor::zeros([1, 2], CPU)], 0);
    assert!(second.init_mean.equal(&shifted));
    // The first iteration samples around the shifted mean with std = max_std.
    let samples = second.iterations[0].candidates.narrow(1, 0, 512);
    let centred = samples.mean_dim(1, false, None::<Kind>);
    assert!(max_abs(&(centred - &shifted)) < 0.3, "Gaussian samples centred on the shifted mean");

    mppi.reset();
    assert!(mppi.warm_start_mean().is_none());
    let (_, third) = plan(&mut mppi, &r.models(), &s0, 8);
    assert!(!third.warm_started && third.init_mean.equal(&Tensor::zeros([5, 2], CPU)));

    // Without warm start nothing is kept.
    let mut cold = Mppi::new(MppiConfig { warm_start: false, ..cfg() }).unwrap();
    plan(&mut cold, &r.models(), &s0, 6);
    assert!(cold.warm_start_mean().is_none());
}

#[test]
fn same_seed_same_skill_and_a_resumed_planner_continues_exactly() {
    let r = reach();
    let (s0, s1) = (Tensor::zeros([2], CPU), Tensor::from_slice(&[0.2f32, 0.1]));
    let mut a = Mppi::new(cfg()).unwrap();
    let mut twin = Mppi::new(cfg()).unwrap();
    let (pa, _) = plan(&mut a, &r.models(), &s0, 9);
    let (pt, _) = plan(&mut twin, &r.models(), &s0, 9);
    assert!(pa.skill.equal(&pt.skill) && pa.metrics == pt.metrics, "same seed, same skill");
    let (po, _) = plan(&mut Mppi::new(cfg()).unwrap(), &r.models(), &s0, 99);
    assert!(!pa.skill.equal(&po.skill), "another seed, another skill");

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("planner.safetensors");
    write_state(&path, &[("planner.", &a)], vec![]).unwrap();
    let mut b = Mppi::new(cfg()).unwrap();
    read_state(&mut StateReader::open(&path).unwrap(), &mut [("planner.", &mut b)]).unwrap();
    assert!(b.warm_start_mean().unwrap().equal(a.warm_start_mean().unwrap()));
    let (pa, ta) = plan(&mut a, &r.models(), &s1, 10);
    let (pb, tb) = plan(&mut b, &r.models(), &s1, 10);
    assert!(tb.warm_started && ta.init_mean.equal(&tb.init_mean));
    assert!(pa.skill.equal(&pb.skill) && pa.metrics == pb.metrics);
    // A fresh planner (no warm start) plans differently from the same seed.
    let (pf, _) = plan(&mut Mppi::new(cfg()).unwrap(), &r.models(), &s1, 10);
    assert!(!pf.skill.equal(&pa.skill));

    // Another horizon refuses the file, names the tensor and stays as it was.
    let mut other = Mppi::new(MppiConfig { horizon: 3, ..cfg() }).unwrap();
    let e = read_state(&mut StateReader::open(&path).unwrap(), &mut [("planner.", &mut other)]).unwrap_err();
    assert!(e.to_string().contains("planner.warm_start.mean"), "{e}");
    assert!(other.warm_start_mean().is_none());

    // Without a kept mean the state says so, and loading it clears a kept one.
    write_state(&path, &[("planner.", &Mppi::new(cfg()).unwrap())], vec![]).unwrap();
    read_state(&mut StateReader::open(&path).unwrap(), &mut [("planner.", &mut a)]).unwrap();
    assert!(a.warm_start_mean().is_none());
}

#[test]
fn defaults_batch_all_536_candidates_and_report_planner_metrics() {
    let r = reach();
    let mut mppi = Mppi::new(cfg()).unwrap();
    let (p, _) = plan(&mut mppi, &r.models(), &Tensor::zeros([2], CPU), 12);
    // Policy rollout: 5 samples and 4 dynamics calls on [24, S]; then 6 × (5 dynamics calls
    // and one terminal policy sample and critic call) on [536, S].
    assert_eq!(r.dynamics.calls.take(), [vec![24; 4], vec![536; 30]].concat());
    assert_eq!(r.policy.calls.take(), [vec![24; 5], vec![536; 6]].concat());
    assert_eq!(r.value.calls.take(), [536; 6]);
    for name in [
        "planner/value_max",
        "planner/value_mean",
        "planner/elite_value_mean",
        "planner/elite_value_min",
        "planner/policy_value_max",
        "planner/policy_elite_fraction",
        "planner/weight_max",
        "planner/weight_ess",
        "planner/std_mean",
        "planner/std_first",
        "planner/warm_started",
    ] {
        assert!(p.metrics.get(name).is_some_and(f64::is_finite), "{name} in {:?}", p.metrics);
    }
    assert_eq!(p.skill.size(), [2]);
    assert!(max_abs(&p.skill) <= 0.999 + 1e-7);
}

#[test]
#[should_panic(expected = "planner.mppi.terminal = \"min_two\" needs at least 2 critics")]
fn min_two_needs_two_critics() {
    let mut r = reach();
    r.value = LinearCritics::zero(1, 2, 2);
    let mut mppi = Mppi::new(MppiConfig { terminal: Terminal::MinTwo, ..cfg() }).unwrap();
    plan(&mut mppi, &r.models(), &Tensor::zeros([2], CPU), 13);
}

#[test]
fn the_config_reads_its_defaults_and_names_bad_keys() {
    let d: MppiConfig = toml::from_str("").unwrap();
    assert_eq!(d, MppiConfig::default());
    assert_eq!(
        (d.skill_dim, d.effective_skill_dim(), d.horizon, d.iterations, d.samples, d.policy_trajectories, d.elites),
        (None, 8, 5, 6, 512, 24, 64)
    );
    assert_eq!((d.temperature, d.min_std, d.max_std, d.sample_clip, d.discount), (0.5, 0.05, 2.0, 0.999, 0.99));
    assert_eq!((d.terminal, d.reward, d.warm_start), (Terminal::MeanAll, PlanReward::Model, true));
    let c: MppiConfig = toml::from_str("elites = 0\nterminal = \"min_two\"\nskill_dim = 4").unwrap();
    assert_eq!((c.elites, c.terminal, c.skill_dim, c.weighted()), (0, Terminal::MinTwo, Some(4), 536));
    assert_eq!(toml::from_str::<MppiConfig>(&toml::to_string(&c).unwrap()).unwrap(), c);

    let e = toml::from_str::<MppiConfig>("num_elites = 32").unwrap_err().to_string();
    assert!(e.contains("num_elites"), "{e}");
    let e = toml::from_str::<MppiConfig>("terminal = \"min\"").unwrap_err().to_string();
    assert!(e.contains("mean_all") && e.contains("min_two"), "{e}");

    let key = |c: MppiConfig| Mppi::new(c).unwrap_err().key;
    let d = MppiConfig::default;
    assert_eq!(key(MppiConfig { skill_dim: Some(0), ..d() }), "planner.mppi.skill_dim");
    assert_eq!(key(MppiConfig { horizon: 0, ..d() }), "planner.mppi.horizon");
    assert_eq!(key(MppiConfig { iterations: 0, ..d() }), "planner.mppi.iterations");
    assert_eq!(key(MppiConfig { samples: 0, ..d() }), "planner.mppi.samples");
    assert_eq!(key(MppiConfig { temperature: 0.0, ..d() }), "planner.mppi.temperature");
    assert_eq!(key(MppiConfig { min_std: f64::NAN, ..d() }), "planner.mppi.min_std");
    assert_eq!(key(MppiConfig { max_std: 0.01, ..d() }), "planner.mppi.max_std");
    assert_eq!(key(MppiConfig { sample_clip: 1.0, ..d() }), "planner.mppi.sample_clip");
    assert_eq!(key(MppiConfig { discount: 1.5, ..d() }), "planner.mppi.discount");
    let e = Mppi::new(MppiConfig { elites: 537, ..d() }).unwrap_err().to_string();
    assert!(e.starts_with("`planner.mppi.elites` = 537: must be at most samples + policy_trajectories = 536"), "{e}");
    Mppi::new(MppiConfig { elites: 536, min_std: 2.0, ..d() }).unwrap();
}
