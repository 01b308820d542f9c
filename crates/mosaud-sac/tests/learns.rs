//! SAC learns a problem with a known answer. In its own test binary, so that torch's global
//! RNG is not shared with concurrently running tests and the run is deterministic.

use mosaud_core::{SkillBatch, SkillPolicy};
use mosaud_nn::Precision;
use mosaud_sac::update::update_round;
use mosaud_sac::{SacAgent, SacConfig};
use tch::{Device, Kind, Tensor};

/// A one-step problem (mask 0: Q = r) whose best skill is known: r = −‖ã − c(s)‖² with
/// c(s) = 0.5·tanh(s[..2]). SAC must move the actor's mode towards c(s) and the critics
/// towards r. In both precisions (bf16: issue 20; fp32 where the CPU has no AMX), one after
/// the other.
#[test]
fn sac_learns_a_known_optimum() {
    for precision in [Precision::Fp32, Precision::Bf16] {
        learns(precision);
    }
}

fn learns(precision: Precision) {
    tch::manual_seed(5);
    tch::set_num_threads(1);
    let fast = mosaud_nn::AdamConfig { lr: 1e-3, ..Default::default() };
    let c = SacConfig {
        init_temperature: 0.05,
        actor_adam: fast.clone(),
        critic_adam: fast.clone(),
        temperature_adam: fast,
        precision: Some(precision),
        obs_dim: 4,
        skill_dim: 2,
        actor_hidden: vec![32, 32],
        critic_hidden: vec![32, 32],
        ..SacConfig::default()
    };
    let mut a = SacAgent::new(&c, Device::Cpu);
    let opts = (Kind::Float, Device::Cpu);
    let best = |s: &Tensor| s.narrow(1, 0, 2).tanh() * 0.5;
    let error = |a: &SacAgent, s: &Tensor| {
        (a.mode(s) - best(s)).square().sum_dim_intlist(1, false, Kind::Float).mean(Kind::Float).double_value(&[])
    };
    let probe = Tensor::randn([256, 4], opts);
    let before = error(&a, &probe);
    for _ in 0..300 {
        let obs = Tensor::randn([128, 4], opts);
        let skills = Tensor::rand([128, 2], opts) * 2.0 - 1.0;
        let rewards = -(&skills - best(&obs)).square().sum_dim_intlist(1, false, Kind::Float);
        let batch = SkillBatch { next_obs: obs.randn_like(), obs, skills, rewards, masks: Tensor::zeros([128], opts) };
        update_round(&mut a, &[batch.slice(0, 64), batch.slice(64, 64)]);
    }
    let after = error(&a, &probe);
    assert!(
        after < 0.1 * before && after < 0.02,
        "{precision:?}: squared distance of the mode to the optimum: {before:.4} → {after:.4}"
    );
}
