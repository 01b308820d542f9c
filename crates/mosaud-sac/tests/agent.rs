//! The agent as a whole: an exact checkpoint round trip.

use mosaud_core::state::{StateReader, read_state, write_state};
use mosaud_core::{SkillBatch, SkillPolicy, ValueFunction};
use mosaud_sac::update::{actor_step_with, critic_step_with, update_round};
use mosaud_sac::{SacAgent, SacConfig};
use tch::{Device, Kind, Tensor};

fn small() -> SacConfig {
    SacConfig {
        obs_dim: 4,
        skill_dim: 2,
        actor_hidden: vec![32, 32],
        critic_hidden: vec![32, 32],
        ..SacConfig::default()
    }
}

#[test]
fn a_restored_agent_continues_exactly() {
    tch::manual_seed(3);
    let c = small();
    let mut a = SacAgent::new(&c, Device::Cpu);
    let batch = SkillBatch::random(64, c.obs_dim, c.skill_dim, Device::Cpu);
    for _ in 0..3 {
        update_round(&mut a, &[batch.slice(0, 32), batch.slice(32, 32)]);
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sac.safetensors");
    write_state(&path, &[("sac.", &a)], Vec::new()).unwrap();
    tch::manual_seed(99);
    let mut b = SacAgent::new(&c, Device::Cpu);
    read_state(&mut StateReader::open(&path).unwrap(), &mut [("sac.", &mut b)]).unwrap();
    assert_eq!(b.critic_steps(), a.critic_steps());
    assert_eq!(a.alpha(), b.alpha());
    // The same next updates (same noise, same target members) give the same weights.
    let noise = Tensor::randn([64, 2], (Kind::Float, Device::Cpu));
    let members = Tensor::from_slice(&[1i64, 6]);
    for agent in [&mut a, &mut b] {
        critic_step_with(agent, &batch, &noise, &members);
        actor_step_with(agent, &batch, &noise);
    }
    assert!(a.q_values(&batch.obs, &batch.skills).equal(&b.q_values(&batch.obs, &batch.skills)));
    assert!(a.mode(&batch.obs).equal(&b.mode(&batch.obs)));

    // A checkpoint of another size is refused by name, and the agent is left unchanged.
    let wide = SacConfig { critic_hidden: vec![64, 32], ..c.clone() };
    let mut w = SacAgent::new(&wide, Device::Cpu);
    let before = w.q_values(&batch.obs, &batch.skills);
    let e = read_state(&mut StateReader::open(&path).unwrap(), &mut [("sac.", &mut w)]).unwrap_err().to_string();
    assert!(e.contains("`sac.critic.l0.bias`") && e.contains("sac.safetensors"), "{e}");
    assert!(w.q_values(&batch.obs, &batch.skills).equal(&before));
}
