//! The SAC agent's state: actor, critic ensemble, target critics, temperature and their
//! optimisers. The updates are in [`crate::update`].

use crate::actor::Actor;
use crate::config::SacConfig;
use crate::ensemble::CriticEnsemble;
use mosaud_core::state::{Checkpointable, StateReader, read_state, u64_tensor, var_store_tensors};
use mosaud_core::{CheckpointError, SkillPolicy, ValueFunction};
use mosaud_nn::{Adam, Precision};
use tch::nn::{self, VarStore};
use tch::{Device, Kind, Tensor};

/// Everything the high-level SAC learns.
pub struct SacAgent {
    pub(crate) config: SacConfig,
    pub(crate) actor_vs: VarStore,
    pub(crate) actor: Actor,
    pub(crate) critic_vs: VarStore,
    pub(crate) critic: CriticEnsemble,
    pub(crate) target_vs: VarStore,
    pub(crate) target: CriticEnsemble,
    pub(crate) temp_vs: VarStore,
    pub(crate) log_alpha: Tensor,
    pub(crate) actor_opt: Adam,
    pub(crate) critic_opt: Adam,
    pub(crate) temp_opt: Adam,
    /// Critic steps done (target updates follow each).
    pub(crate) critic_steps: u64,
    /// The precision the networks compute in (`config.precision`, or fp32 where bf16 cannot
    /// run).
    pub(crate) precision: Precision,
}

impl SacAgent {
    /// Fresh networks (draws from torch's RNG: actor, then critics; the targets start as
    /// copies of the critics). The config must have passed [`SacConfig::validate`]. bf16 on a
    /// CPU without AMX runs in fp32, with a note on stderr ([`Precision::resolve`]); the
    /// draws and the parameters are the same in either precision.
    pub fn new(config: &SacConfig, device: Device) -> Self {
        let precision = config.precision().resolve(device, "sac.precision");
        let (s, z) = (config.obs_dim as i64, config.skill_dim as i64);
        let actor_vs = VarStore::new(device);
        let actor = Actor::new(&actor_vs.root(), s, z, &config.actor_hidden, (config.log_std_min, config.log_std_max))
            .with_precision(precision);
        let ln = config.critic_layer_norm.then_some(config.layer_norm_eps);
        let critic_vs = VarStore::new(device);
        let critic = CriticEnsemble::new(&critic_vs.root(), s + z, &config.critic_hidden, config.num_qs, ln)
            .with_precision(precision);
        let mut target_vs = VarStore::new(device);
        let target = CriticEnsemble::new(&target_vs.root(), s + z, &config.critic_hidden, config.num_qs, ln)
            .with_precision(precision);
        target_vs.copy(&critic_vs).expect("same constructor");
        target_vs.freeze();
        let temp_vs = VarStore::new(device);
        let log_alpha = temp_vs.root().var("log_alpha", &[], nn::Init::Const(config.init_temperature.ln()));
        let actor_opt = Adam::new(&actor_vs, config.actor_adam.clone());
        let critic_opt = Adam::new(&critic_vs, config.critic_adam.clone());
        let temp_opt = Adam::new(&temp_vs, config.temperature_adam.clone());
        Self {
            config: config.clone(),
            actor_vs,
            actor,
            critic_vs,
            critic,
            target_vs,
            target,
            temp_vs,
            log_alpha,
            actor_opt,
            critic_opt,
            temp_opt,
            critic_steps: 0,
            precision,
        }
    }

    pub fn config(&self) -> &SacConfig {
        &self.config
    }

    /// The precision the networks compute in: `config().precision` where it can run.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// α = exp(log α).
    pub fn alpha(&self) -> f64 {
        self.log_alpha.exp().double_value(&[])
    }

    /// The actor network.
    pub fn actor(&self) -> &Actor {
        &self.actor
    }

    /// The online critics.
    pub fn critic(&self) -> &CriticEnsemble {
        &self.critic
    }

    /// The target critics.
    pub fn target_critic(&self) -> &CriticEnsemble {
        &self.target
    }

    /// Named variable stores, for loading fixed weights (golden tests) and inspection.
    pub fn var_stores_mut(&mut self) -> [(&'static str, &mut VarStore); 4] {
        [
            ("actor", &mut self.actor_vs),
            ("critic", &mut self.critic_vs),
            ("target_critic", &mut self.target_vs),
            ("temperature", &mut self.temp_vs),
        ]
    }

    /// Critic steps done so far.
    pub fn critic_steps(&self) -> u64 {
        self.critic_steps
    }
}

impl SkillPolicy for SacAgent {
    fn sample(&self, s: &Tensor) -> Tensor {
        tch::no_grad(|| self.actor.dist(s).sample().0)
    }
    fn mode(&self, s: &Tensor) -> Tensor {
        tch::no_grad(|| self.actor.dist(s).mode())
    }
}

impl ValueFunction for SacAgent {
    fn q_values(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        tch::no_grad(|| self.critic.q(s, skill))
    }
}

/// `actor.*`, `critic.*`, `target_critic.*`, `temperature.log_alpha`, the three optimisers
/// (`opt.actor.*`, `opt.critic.*`, `opt.temperature.*`) and `critic_steps`.
impl Checkpointable for SacAgent {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = var_store_tensors(&self.actor_vs, "actor.");
        out.extend(var_store_tensors(&self.critic_vs, "critic."));
        out.extend(var_store_tensors(&self.target_vs, "target_critic."));
        out.extend(var_store_tensors(&self.temp_vs, "temperature."));
        for (name, opt) in [("actor", &self.actor_opt), ("critic", &self.critic_opt), ("temperature", &self.temp_opt)] {
            out.extend(opt.state_tensors().into_iter().map(|(n, t)| (format!("opt.{name}.{n}"), t)));
        }
        out.push(("critic_steps".into(), u64_tensor(self.critic_steps)));
        out
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        // Every network, optimiser and counter checked before anything is copied.
        reader.check_all(&self.state_tensors())?;
        reader.copy_var_store(&self.actor_vs, "actor.")?;
        reader.copy_var_store(&self.critic_vs, "critic.")?;
        reader.copy_var_store(&self.target_vs, "target_critic.")?;
        reader.copy_var_store(&self.temp_vs, "temperature.")?;
        read_state(
            reader,
            &mut [
                ("opt.actor.", &mut self.actor_opt),
                ("opt.critic.", &mut self.critic_opt),
                ("opt.temperature.", &mut self.temp_opt),
            ],
        )?;
        self.critic_steps = reader.get_u64("critic_steps")?;
        Ok(())
    }
}

/// A 0-d tensor's value as f64 (metrics).
pub(crate) fn scalar(t: &Tensor) -> f64 {
    t.to_kind(Kind::Double).double_value(&[])
}
