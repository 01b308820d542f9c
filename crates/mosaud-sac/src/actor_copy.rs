//! Frozen, thread-movable copies of Gaussian-head networks: the SAC actor ([`ActorCopy`],
//! from [`SacAgent::actor_copy`]) and, through [`FrozenGaussianMlp`], any network of the same
//! shape (e.g. the skill VAE's decoder).
//!
//! A copy owns deep copies of the weights (detached, no gradients, on the CPU), so later
//! updates of the source never reach it, and it is `Send` (tch tensors are `Send`, not
//! `Sync`): build one per thread. Building a copy draws nothing from torch's RNG (no
//! constructor with initialisers runs), so how many copies a caller makes, e.g. one per
//! evaluation thread, leaves the training run's torch stream unchanged.

use crate::actor::TanhGaussian;
use crate::agent::SacAgent;
use mosaud_core::SkillPolicy;
use std::collections::BTreeMap;
use tch::{Device, Tensor};

/// A tensor the copied network needs is absent from the source's named tensors.
#[derive(Debug, thiserror::Error)]
#[error("cannot copy the network: no tensor `{0}` in the source")]
pub struct MissingTensor(pub String);

/// One dense layer `y = x Wᵀ + b`, `W [out, in]`, `b [out]`.
#[derive(Debug)]
struct Dense {
    weight: Tensor,
    bias: Tensor,
}

/// Deep: a clone owns new storage (draws nothing).
impl Clone for Dense {
    fn clone(&self) -> Self {
        tch::no_grad(|| Self { weight: self.weight.copy(), bias: self.bias.copy() })
    }
}

impl Dense {
    fn forward(&self, x: &Tensor) -> Tensor {
        x.linear(&self.weight, Some(&self.bias))
    }
}

/// A frozen copy of the `trunk → (mean, log_std)` network shared by the SAC actor
/// ([`crate::actor::Actor`]) and the skill VAE's prior and decoder: Dense → ReLU for every
/// trunk layer (the last one activated too), then two Dense heads, log-std clipped.
///
/// Parameter names under `prefix`: `trunk.l{i}.weight`, `trunk.l{i}.bias` (i = 0, 1, …),
/// `mean.{weight,bias}`, `log_std.{weight,bias}`. Inputs go to the CPU. `clone` is a deep
/// copy (one per thread).
#[derive(Debug, Clone)]
pub struct FrozenGaussianMlp {
    trunk: Vec<Dense>,
    mean: Dense,
    log_std: Dense,
    log_std_range: (f64, f64),
}

impl FrozenGaussianMlp {
    /// Deep-copies the network stored under `prefix` in `named` (e.g. `SkillVae::named_tensors`
    /// with prefix `"decoder."`); `log_std_range` is the source's clip. Draws no random numbers.
    pub fn from_named(
        named: &[(String, Tensor)],
        prefix: &str,
        log_std_range: (f64, f64),
    ) -> Result<Self, MissingTensor> {
        let map: BTreeMap<&str, &Tensor> = named.iter().map(|(n, t)| (n.as_str(), t)).collect();
        let take = |name: String| -> Result<Tensor, MissingTensor> {
            let t = map.get(name.as_str()).ok_or(MissingTensor(name.clone()))?;
            Ok(tch::no_grad(|| t.detach().to_device(Device::Cpu).copy()))
        };
        let dense = |base: String| -> Result<Dense, MissingTensor> {
            Ok(Dense { weight: take(format!("{base}.weight"))?, bias: take(format!("{base}.bias"))? })
        };
        let mut trunk = Vec::new();
        while map.contains_key(format!("{prefix}trunk.l{}.weight", trunk.len()).as_str()) {
            trunk.push(dense(format!("{prefix}trunk.l{}", trunk.len()))?);
        }
        if trunk.is_empty() {
            return Err(MissingTensor(format!("{prefix}trunk.l0.weight")));
        }
        Ok(Self {
            trunk,
            mean: dense(format!("{prefix}mean"))?,
            log_std: dense(format!("{prefix}log_std"))?,
            log_std_range,
        })
    }

    fn features(&self, x: &Tensor) -> Tensor {
        let x = x.to_device(Device::Cpu);
        self.trunk.iter().fold(x, |h, layer| layer.forward(&h).relu())
    }

    /// `x [.., in]` → `(mean [.., out], log_std [.., out])`, no gradients.
    pub fn forward(&self, x: &Tensor) -> (Tensor, Tensor) {
        tch::no_grad(|| {
            let h = self.features(x);
            let (lo, hi) = self.log_std_range;
            (self.mean.forward(&h), self.log_std.forward(&h).clamp(lo, hi))
        })
    }

    /// The mean head only, `[.., out]`, no gradients.
    pub fn mean(&self, x: &Tensor) -> Tensor {
        tch::no_grad(|| self.mean.forward(&self.features(x)))
    }

    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.trunk[0].weight.size()[1] as usize
    }

    /// Output width (of each head).
    pub fn output_dim(&self) -> usize {
        self.mean.weight.size()[0] as usize
    }
}

/// A frozen copy of the SAC actor π_hi(ã | s), from [`SacAgent::actor_copy`]: `s [B, S]` →
/// skills `[B, Z]` in tanh space. Owns its weights (CPU); `Send`, not `Sync`; `clone` is a
/// deep copy (one per thread).
#[derive(Debug, Clone)]
pub struct ActorCopy {
    net: FrozenGaussianMlp,
}

impl ActorCopy {
    /// The deterministic skill tanh(μ(s)) `[B, Z]`, tanh space, no gradients; draws nothing.
    pub fn mode(&self, s: &Tensor) -> Tensor {
        tch::no_grad(|| self.net.mean(s).tanh())
    }

    /// The tanh-Gaussian at `s [B, S]` (no gradients).
    pub fn dist(&self, s: &Tensor) -> TanhGaussian {
        let (mean, log_std) = self.net.forward(s);
        TanhGaussian { mean, log_std }
    }

    /// S.
    pub fn obs_dim(&self) -> usize {
        self.net.input_dim()
    }

    /// Z.
    pub fn skill_dim(&self) -> usize {
        self.net.output_dim()
    }
}

impl SkillPolicy for ActorCopy {
    /// A sample with torch's (global) RNG.
    fn sample(&self, s: &Tensor) -> Tensor {
        tch::no_grad(|| self.dist(s).sample().0)
    }
    fn mode(&self, s: &Tensor) -> Tensor {
        ActorCopy::mode(self, s)
    }
}

impl SacAgent {
    /// An independent copy of the actor's current weights (see [`ActorCopy`]); draws nothing
    /// from torch's RNG.
    pub fn actor_copy(&self) -> ActorCopy {
        let named = mosaud_core::state::var_store_tensors(&self.actor_vs, "");
        let range = (self.config.log_std_min, self.config.log_std_max);
        let net = FrozenGaussianMlp::from_named(&named, "", range).expect("the actor's own parameter names");
        ActorCopy { net }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SacConfig;
    use tch::Kind;

    fn small() -> SacConfig {
        SacConfig {
            obs_dim: 30,
            skill_dim: 8,
            actor_hidden: vec![32, 32],
            critic_hidden: vec![32, 32],
            ..Default::default()
        }
    }

    fn assert_send<T: Send>(_: &T) {}

    #[test]
    fn copy_equals_the_actor_and_is_independent_of_later_updates() {
        tch::manual_seed(3);
        let mut agent = SacAgent::new(&small(), Device::Cpu);
        let s = Tensor::randn([5, 30], (Kind::Float, Device::Cpu));
        let copy = agent.actor_copy();
        assert_send(&copy);
        assert_eq!((copy.obs_dim(), copy.skill_dim()), (30, 8));
        let before = SkillPolicy::mode(&agent, &s);
        assert!(copy.mode(&s).equal(&before), "copy's mode differs from the agent's");
        let (d_agent, d_copy) = (agent.actor().dist(&s), copy.dist(&s));
        assert!(d_copy.mean.equal(&d_agent.mean.detach()) && d_copy.log_std.equal(&d_agent.log_std.detach()));
        assert!(!copy.mode(&s).requires_grad());

        // Change every actor weight in place: the agent moves, the copy does not.
        for (name, vs) in agent.var_stores_mut() {
            if name == "actor" {
                tch::no_grad(|| {
                    for (_, mut t) in vs.variables() {
                        let _ = t.g_add_scalar_(0.1);
                    }
                });
            }
        }
        assert!(!SkillPolicy::mode(&agent, &s).equal(&before), "the perturbation must change the agent");
        assert!(copy.mode(&s).equal(&before), "an agent update reached the copy");
        let twin = copy.clone();
        assert!(twin.mode(&s).equal(&before));
        std::thread::spawn(move || twin.mode(&s).size()).join().unwrap();
        assert!(copy.mode(&Tensor::zeros([1, 30], (Kind::Float, Device::Cpu))).size() == [1, 8]);
    }

    #[test]
    fn missing_tensors_are_named() {
        let e = FrozenGaussianMlp::from_named(&[], "decoder.", (-5.0, 2.0)).unwrap_err();
        assert!(e.to_string().contains("decoder.trunk.l0.weight"), "{e}");
    }
}
