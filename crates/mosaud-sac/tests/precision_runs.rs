//! bf16 runs (issue 20): the same seed in the same precision on one thread repeats bit for
//! bit, and a checkpoint written in one precision continues in the other (the state is the
//! fp32 master weights and Adam moments in both). In its own test binary, its tests taking
//! turns: torch's global RNG and thread count are not shared with other tests.

use mosaud_core::state::{Checkpointable, StateReader, read_state, write_state};
use mosaud_core::{SkillBatch, ValueFunction};
use mosaud_nn::Precision;
use mosaud_sac::update::update_round;
use mosaud_sac::{SacAgent, SacConfig};
use tch::{Device, Kind};

fn config(precision: Precision) -> SacConfig {
    SacConfig {
        obs_dim: 6,
        skill_dim: 2,
        actor_hidden: vec![64, 64],
        critic_hidden: vec![64, 64],
        precision: Some(precision),
        ..SacConfig::default()
    }
}

/// An agent after three rounds of two critic steps, from `seed`.
fn trained(precision: Precision, seed: i64) -> (SacAgent, SkillBatch) {
    tch::manual_seed(seed);
    let c = config(precision);
    let mut a = SacAgent::new(&c, Device::Cpu);
    let batch = SkillBatch::random(64, c.obs_dim, c.skill_dim, Device::Cpu);
    for _ in 0..3 {
        update_round(&mut a, &[batch.slice(0, 32), batch.slice(32, 32)]);
    }
    (a, batch)
}

/// Torch's RNG and thread count are global: the tests here take turns.
static TORCH: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn torch_turn() -> std::sync::MutexGuard<'static, ()> {
    TORCH.lock().unwrap_or_else(|e| e.into_inner())
}

fn same_state(a: &SacAgent, b: &SacAgent) -> bool {
    a.state_tensors().iter().zip(b.state_tensors()).all(|((n, x), (m, y))| *n == m && x.equal(&y))
}

#[test]
fn same_seed_same_precision_is_bit_identical_and_checkpoints_cross_precisions() {
    let _turn = torch_turn();
    tch::set_num_threads(1);
    let amx = mosaud_nn::precision::amx_bf16_available();
    let (a, batch) = trained(Precision::Bf16, 4);
    // Without AMX the agent runs in fp32 (and says so on stderr).
    assert_eq!(a.precision(), if amx { Precision::Bf16 } else { Precision::Fp32 });
    let (b, _) = trained(Precision::Bf16, 4);
    assert!(same_state(&a, &b), "two bf16 runs of one seed differ");
    let (f, _) = trained(Precision::Fp32, 4);
    assert_eq!(f.precision(), Precision::Fp32);
    assert_eq!(same_state(&a, &f), !amx, "bf16 must round differently from fp32 where it runs");

    // The state is fp32 in both precisions, under the same names and shapes.
    for ((n, x), (m, y)) in a.state_tensors().iter().zip(f.state_tensors()) {
        assert_eq!((n, x.kind(), x.size()), (&m, y.kind(), y.size()));
        assert_ne!(x.kind(), Kind::BFloat16, "{n}");
    }

    // bf16 → fp32 and fp32 → bf16: the loaded agent has the saved state and carries on.
    let dir = tempfile::tempdir().unwrap();
    for (saved, into) in [(&a, Precision::Fp32), (&f, Precision::Bf16)] {
        let path = dir.path().join("sac.safetensors");
        write_state(&path, &[("sac.", saved)], Vec::new()).unwrap();
        tch::manual_seed(99);
        let mut resumed = SacAgent::new(&config(into), Device::Cpu);
        read_state(&mut StateReader::open(&path).unwrap(), &mut [("sac.", &mut resumed)]).unwrap();
        assert!(same_state(saved, &resumed));
        let q = resumed.q_values(&batch.obs, &batch.skills);
        assert_eq!(q.kind(), Kind::Float);
        let m = update_round(&mut resumed, &[batch.slice(0, 32)]);
        assert!(m.get("training/critic_loss").is_some_and(f64::is_finite));
    }
}

/// A bf16 round samples the actor's target actions for all its minibatches in one call, with
/// the per-step draws made up front in their order: the round equals critic steps one by one
/// (each drawing its own noise and members), then the actor and temperature steps, bit for
/// bit on one thread. A changed draw order would change every target. (On a CPU without AMX
/// the agent runs in fp32 and both take the per-step path.)
#[test]
fn a_bf16_round_with_one_actor_call_equals_its_steps_one_by_one() {
    use mosaud_sac::update::{actor_step, critic_step, temperature_step};
    let _turn = torch_turn();
    tch::set_num_threads(1);
    let c = config(Precision::Bf16);
    let batch = SkillBatch::random(96, c.obs_dim, c.skill_dim, Device::Cpu);
    let parts = [batch.slice(0, 32), batch.slice(32, 32), batch.slice(64, 32)];
    let agent = || {
        tch::manual_seed(5);
        SacAgent::new(&c, Device::Cpu)
    };
    let mut batched = agent();
    tch::manual_seed(6);
    update_round(&mut batched, &parts);
    let mut stepped = agent();
    tch::manual_seed(6);
    for b in &parts {
        critic_step(&mut stepped, b);
    }
    let entropy = actor_step(&mut stepped, &parts[2]).get("training/entropy").unwrap();
    temperature_step(&mut stepped, entropy);
    assert!(same_state(&batched, &stepped), "the batched round differs from its steps one by one");
    // The check can fail: another draw order for the same steps changes the state.
    let mut reordered = agent();
    tch::manual_seed(6);
    for b in parts.iter().rev() {
        critic_step(&mut reordered, b);
    }
    let entropy = actor_step(&mut reordered, &parts[2]).get("training/entropy").unwrap();
    temperature_step(&mut reordered, entropy);
    assert!(!same_state(&batched, &reordered));
}
