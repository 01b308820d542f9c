//! Golden test: the planner against a torch transcription of `reference-algorithm.md` §9
//! (`cem_golden.py` beside this file; `$MOSAUD_VENV/bin/python
//! crates/mosaud-plan/tests/cem_golden.py` regenerates the fixture), for the `reference`,
//! `tdmpc` and `paper` profiles, two consecutive decisions each (the second one is the
//! `tdmpc` warm start), iteration by iteration.
//!
//! Both sides run the same libtorch with the same seeds and the same sequence of random
//! calls (the draw order of `mosaud_plan::cem`), so the numbers agree to rounding; the
//! elite indices and the chosen elite must agree exactly. Tolerance 1e-5 absolute on
//! O(1)–O(10) f32 values: the same kernels give bit-identical results, and any difference
//! in the procedure (a missed momentum, a wrong elite set, a shifted RNG draw) moves them by
//! ≥ 1e-2.

mod common;

use common::{CPU, Calls, LinearCritics, LinearDynamics, LinearQuadReward, NoisyLinearPolicy, SquaredBonus, torch_rng};
use mosaud_core::{Optimism, Planner, PlanningModels};
use mosaud_plan::{Cem, CemConfig, Profile};
use std::collections::HashMap;
use tch::{Kind, Tensor};

const TOL: f64 = 1e-5;

fn fixture() -> HashMap<String, Tensor> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/cem_golden.npz");
    Tensor::read_npz(path).unwrap_or_else(|e| panic!("reading {path}: {e}")).into_iter().collect()
}

fn get<'a>(f: &'a HashMap<String, Tensor>, key: &str) -> &'a Tensor {
    f.get(key).unwrap_or_else(|| panic!("fixture lacks {key}"))
}

fn assert_close(what: &str, got: &Tensor, want: &Tensor) {
    assert_eq!(got.size(), want.size(), "{what}: shape");
    let d = (got - want).abs().max().double_value(&[]);
    assert!(d < TOL, "{what}: max |Δ| = {d:e}\n got {got}\nwant {want}");
}

fn assert_same_indices(what: &str, got: &Tensor, want: &Tensor) {
    let got: Vec<i64> = Vec::try_from(got.to_kind(Kind::Int64)).unwrap();
    let want: Vec<i64> = Vec::try_from(want.to_kind(Kind::Int64)).unwrap();
    assert_eq!(got, want, "{what}");
}

struct Toys {
    dynamics: LinearDynamics,
    reward: Optimism<LinearQuadReward, SquaredBonus>,
    policy: NoisyLinearPolicy,
    value: LinearCritics,
}

/// The toy models of `cem_golden.py` with its parameters.
fn toys(f: &HashMap<String, Tensor>) -> Toys {
    let w = |k: &str| get(f, &format!("w.{k}")).shallow_clone();
    Toys {
        dynamics: LinearDynamics { w: w("dyn.W"), calls: Calls::default() },
        reward: Optimism {
            reward: LinearQuadReward { v: w("rew.v"), quad: 2.0, calls: Calls::default() },
            novelty: SquaredBonus { c: Some(w("bonus.c")) },
            bonus_coef: 0.5,
        },
        policy: NoisyLinearPolicy { w: w("pi.W"), b: w("pi.b"), noise: 0.3, calls: Calls::default() },
        value: LinearCritics { a: w("q.A"), b: w("q.B"), bias: w("q.bias"), calls: Calls::default() },
    }
}

fn config(profile: Profile) -> CemConfig {
    CemConfig {
        skill_dim: 2,
        horizon: 3,
        samples: 40,
        policy_trajectories: 5,
        elites: 8,
        iterations: 3,
        ..CemConfig::profile(profile)
    }
}

fn check_profile(profile: Profile, name: &str, seed: i64) {
    let f = fixture();
    let t = toys(&f);
    let models = PlanningModels { dynamics: &t.dynamics, reward: &t.reward, policy: &t.policy, value: &t.value };
    let mut cem = Cem::new(config(profile)).unwrap();
    let _rng = torch_rng();
    tch::manual_seed(seed);
    for call in 0..2 {
        let tag = format!("{name}.{call}");
        let s = get(&f, &format!("io.s{call}"));
        let (plan, trace) = cem.plan_traced(s, &models);
        assert_close(&format!("{tag} policy skills"), &trace.policy_skills, get(&f, &format!("{tag}.policy_skills")));
        assert_close(&format!("{tag} initial mean"), &trace.init_mean, get(&f, &format!("{tag}.init_mean")));
        assert_eq!(trace.iterations.len(), 3);
        for (i, it) in trace.iterations.iter().enumerate() {
            let key = |k: &str| format!("{tag}.it{i}.{k}");
            assert_close(&key("values"), &it.values, get(&f, &key("values")));
            assert_same_indices(&key("elite_indices"), &it.elite_indices, get(&f, &key("elite_indices")));
            assert_close(&key("weights"), &it.weights, get(&f, &key("weights")));
            assert_close(&key("mean"), &it.mean, get(&f, &key("mean")));
            assert_close(&key("std"), &it.std, get(&f, &key("std")));
        }
        match (&trace.chosen_elite, f.get(&format!("{tag}.chosen"))) {
            (Some(got), Some(want)) => assert_same_indices(&format!("{tag} chosen elite"), got, want),
            (None, None) => {}
            (got, want) => panic!("{tag}: chosen elite {got:?} vs fixture {want:?}"),
        }
        assert_close(&format!("{tag} centre"), &plan.centre, get(&f, &format!("{tag}.centre")));
        assert_close(&format!("{tag} skill"), &plan.skill, get(&f, &format!("{tag}.skill")));
        assert_eq!(plan.skill.size(), [2]);

        // The metrics are the last iteration's.
        let last = trace.last();
        let value_max = get(&f, &format!("{tag}.it2.values")).max().double_value(&[]);
        assert!((plan.metrics.get("planner/value_max").unwrap() - value_max).abs() < TOL);
        let std_mean = last.std.mean(Kind::Float).double_value(&[]);
        assert!((plan.metrics.get("planner/std_mean").unwrap() - std_mean).abs() < 1e-6);
    }
    // Every model call was batched over all 45 candidates (policy rollout: 5 trajectories).
    let dyn_calls = t.dynamics.calls.take();
    assert_eq!(dyn_calls, [[5, 5].as_slice(), &[45; 9]].concat().repeat(2), "dynamics calls");
    assert_eq!(t.reward.reward.calls.take(), [45; 9].repeat(2), "reward calls");
    assert_eq!(t.value.calls.take(), [45; 3].repeat(2), "critic calls");
    assert_eq!(t.policy.calls.take(), [5, 5, 5, 45, 45, 45].repeat(2), "policy calls");
    cem.reset();
    assert!(cem.warm_start_mean().is_none());
}

#[test]
fn reference_profile_matches_torch() {
    check_profile(Profile::Reference, "reference", 11);
}

#[test]
fn tdmpc_profile_matches_torch_with_its_warm_start() {
    check_profile(Profile::Tdmpc, "tdmpc", 12);
}

#[test]
fn paper_profile_matches_torch() {
    check_profile(Profile::Paper, "paper", 13);
}

#[test]
fn warm_start_only_with_tdmpc() {
    let f = fixture();
    // The second reference decision starts from 0 again; the tdmpc one from the shifted mean.
    let zeros = Tensor::zeros([3, 2], CPU);
    assert_close("reference second initial mean", get(&f, "reference.1.init_mean"), &zeros);
    let prev = get(&f, "tdmpc.0.it2.mean");
    let shifted = Tensor::cat(&[prev.narrow(0, 1, 2), Tensor::zeros([1, 2], CPU)], 0);
    assert_close("tdmpc second initial mean", get(&f, "tdmpc.1.init_mean"), &shifted);
}
