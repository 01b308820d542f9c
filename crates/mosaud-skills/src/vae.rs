//! The SUPE/OPAL trajectory VAE: posterior (encoder), state prior, skill decoder and loss.

use crate::config::SkillsConfig;
use crate::encoder::Encoder;
use crate::gaussian::{kl, log_prob};
use crate::gaussian_mlp::GaussianMlp;
use mosaud_core::state::{Checkpointable, StateReader};
use mosaud_core::tanh_space::{from_tanh, to_tanh};
use mosaud_core::{CheckpointError, SkillModel};
use mosaud_nn::Precision;
use tch::{Device, Kind, Tensor, nn};

/// The three networks, with their parameters in one `VarStore` under `encoder.`, `prior.`
/// and `decoder.`.
#[derive(Debug)]
pub struct SkillVae {
    vs: nn::VarStore,
    config: SkillsConfig,
    encoder: Encoder,
    prior: GaussianMlp,
    decoder: GaussianMlp,
    /// [`SkillVae::loss_backward`] uses the fused GRU where it can (default); off, plain
    /// autograd (the benchmark's baseline).
    fused_gru: bool,
    /// What the training loss's matmuls compute in (`config.precision`, or fp32 where bf16
    /// cannot run); everything else runs in fp32.
    precision: Precision,
}

/// Scalar loss terms of one batch (0-d tensors; `loss` carries gradients).
#[derive(Debug)]
pub struct VaeLoss {
    /// `nll + kl_coef · kl`.
    pub loss: Tensor,
    /// −mean over (B, H) of Σ_a log π(a_t | s_t, z).
    pub nll: Tensor,
    /// mean over B of Σ_d KL(q(z|chunk) ‖ p(z|s_0)).
    pub kl: Tensor,
}

impl SkillVae {
    /// Builds freshly initialised networks (draws from torch's RNG). The config must have
    /// passed [`SkillsConfig::validate`].
    pub fn new(config: &SkillsConfig, device: Device) -> Self {
        let vs = nn::VarStore::new(device);
        let c = config;
        let (s, a, z) = (c.obs_dim as i64, c.action_dim as i64, c.skill_dim as i64);
        let clip = (c.log_std_min, c.log_std_max);
        let root = vs.root();
        let encoder = Encoder::new(&(&root / "encoder"), c);
        let prior = GaussianMlp::new(&(&root / "prior"), s, &c.prior_hidden, z, c.head_init_scale, clip);
        let decoder = GaussianMlp::new(&(&root / "decoder"), s + z, &c.decoder_hidden, a, c.head_init_scale, clip);
        let precision = config.precision().resolve(device, "skills.precision");
        Self { vs, config: config.clone(), encoder, prior, decoder, fused_gru: true, precision }
    }

    /// What the training loss's matmuls compute in: `config().precision` where it can run.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Chooses the fused GRU (true, the default) or plain autograd in
    /// [`SkillVae::loss_backward`]; both compute the same function and gradients.
    pub fn set_fused_gru(&mut self, on: bool) {
        self.fused_gru = on;
    }

    pub fn config(&self) -> &SkillsConfig {
        &self.config
    }

    pub fn var_store(&self) -> &nn::VarStore {
        &self.vs
    }

    pub fn device(&self) -> Device {
        self.vs.device()
    }

    /// q(z | chunk): `obs [B,H,S]`, `actions [B,H,A]` → `(mean, log_std)`, each `[B,Z]`.
    pub fn posterior(&self, obs: &Tensor, actions: &Tensor) -> (Tensor, Tensor) {
        self.encoder.forward(obs, actions)
    }

    /// p(z | s0): `s0 [B,S]` → `(mean, log_std)`, each `[B,Z]`.
    pub fn prior(&self, s0: &Tensor) -> (Tensor, Tensor) {
        self.prior.forward(s0)
    }

    /// π(a | s, z) for raw latents: `s [..,S]`, `z [..,Z]` → `(mean, log_std)` `[..,A]`.
    pub fn decode(&self, s: &Tensor, z: &Tensor) -> (Tensor, Tensor) {
        self.decoder.forward(&Tensor::cat(&[s.shallow_clone(), z.shallow_clone()], -1))
    }

    /// π(a | s, z) for a raw latent `z [B,Z]` (not tanh space): the mean action, or a sample
    /// with torch's RNG, clamped to [−1, 1]; `[B,A]`, no gradients.
    pub fn act_latent(&self, s: &Tensor, z: &Tensor, deterministic: bool) -> Tensor {
        tch::no_grad(|| {
            let (m, ls) = self.decode(s, z);
            let a = if deterministic { m } else { &m + ls.exp() * m.randn_like() };
            a.clamp(-1.0, 1.0)
        })
    }

    /// Loss of a batch with the given reparameterisation noise `eps [B,Z]`
    /// (z = μ + σ·eps, one z per chunk held over its H steps).
    pub fn loss_with_noise(&self, obs: &Tensor, actions: &Tensor, eps: &Tensor) -> VaeLoss {
        let (mq, lq) = self.encoder.forward_in(obs, actions, self.precision);
        let z = &mq + lq.exp() * eps;
        self.loss_terms(obs, actions, &z, &mq, &lq, self.precision)
    }

    /// Training loss with noise from torch's RNG.
    pub fn loss(&self, obs: &Tensor, actions: &Tensor) -> VaeLoss {
        let (mq, lq) = self.encoder.forward_in(obs, actions, self.precision);
        let z = &mq + lq.exp() * mq.randn_like();
        self.loss_terms(obs, actions, &z, &mq, &lq, self.precision)
    }

    /// The training loss with its gradients **added** into the parameters' `.grad()` (the
    /// caller zeroes them first), noise from torch's RNG: the same function and the same
    /// random draws as `loss(..).loss.backward()`. On the CPU the GRU runs fused
    /// ([`crate::gru::BiGru::forward_taped`]): autograd covers the rest of the graph, the GRU's
    /// gradient is hand-written, and ∂L/∂(GRU input) is then pushed into the observation MLP.
    pub fn loss_backward(&self, obs: &Tensor, actions: &Tensor) -> VaeLoss {
        // The encoder draws nothing, so drawing ε first gives the same stream as `loss`.
        let eps = Tensor::randn([obs.size()[0], self.config.skill_dim as i64], (Kind::Float, obs.device()));
        self.loss_backward_with_noise(obs, actions, &eps)
    }

    /// [`SkillVae::loss_backward`] with the given reparameterisation noise `eps [B,Z]`.
    pub fn loss_backward_with_noise(&self, obs: &Tensor, actions: &Tensor, eps: &Tensor) -> VaeLoss {
        if !self.fused_gru || !crate::gru::BiGru::fused_supported(obs) {
            let l = self.loss_with_noise(obs, actions, eps);
            l.loss.backward();
            return l;
        }
        let p = self.precision;
        let x = self.encoder.gru_input_in(obs, actions, p);
        let (y, tape) = self.encoder.gru.forward_taped_in(&x, p);
        let y = y.set_requires_grad(true);
        let (mq, lq) = self.encoder.head_in(&y, p);
        let z = &mq + lq.exp() * eps;
        let l = self.loss_terms(obs, actions, &z, &mq, &lq, p);
        l.loss.backward();
        let dx = self.encoder.gru.backward_taped(tape, &y.grad());
        // Only the observation-MLP part of x has a history; ⟨x, dx⟩ back-propagates dx into it.
        (&x * dx).sum(Kind::Float).backward();
        VaeLoss { loss: l.loss.detach(), nll: l.nll.detach(), kl: l.kl.detach() }
    }

    /// Validation terms with z = posterior mean (no noise, no gradients).
    pub fn eval_terms(&self, obs: &Tensor, actions: &Tensor) -> VaeLoss {
        tch::no_grad(|| {
            let (mq, lq) = self.posterior(obs, actions);
            self.loss_terms(obs, actions, &mq, &mq, &lq, Precision::Fp32)
        })
    }

    /// The loss from the posterior's `z`, `mq`, `lq`, with the decoder's and the prior's
    /// matmuls in `p`; the log-densities, the KL and the sums are f32.
    fn loss_terms(
        &self,
        obs: &Tensor,
        actions: &Tensor,
        z: &Tensor,
        mq: &Tensor,
        lq: &Tensor,
        p: Precision,
    ) -> VaeLoss {
        let h = obs.size()[1];
        let zs = z.unsqueeze(1).expand([-1, h, -1], false);
        let (ma, la) = self.decoder.forward_in(&Tensor::cat(&[obs.shallow_clone(), zs], -1), p);
        let nll = -log_prob(actions, &ma, &la).mean(Kind::Float);
        let (mp, lp) = self.prior.forward_in(&obs.select(1, 0), p);
        let kl = kl(mq, lq, &mp, &lp).mean(Kind::Float);
        let loss = &nll + &kl * self.config.kl_coef;
        VaeLoss { loss, nll, kl }
    }

    /// Every parameter, by name, sorted (what a checkpoint stores).
    pub fn named_tensors(&self) -> Vec<(String, Tensor)> {
        mosaud_core::state::var_store_tensors(&self.vs, "")
    }

    /// Mutable access to the encoder's GRU (golden tests load torch weights into it).
    pub fn gru_mut(&mut self) -> &mut crate::gru::BiGru {
        &mut self.encoder.gru
    }
}

/// Every parameter by its `VarStore` name (sorted).
impl Checkpointable for SkillVae {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        self.named_tensors()
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        reader.copy_var_store(&self.vs, "")
    }
}

impl SkillModel for SkillVae {
    fn skill_dim(&self) -> usize {
        self.config.skill_dim
    }
    fn horizon(&self) -> usize {
        self.config.horizon
    }
    fn observation_dim(&self) -> usize {
        self.config.obs_dim
    }
    fn action_dim(&self) -> usize {
        self.config.action_dim
    }

    fn label(&self, obs: &Tensor, actions: &Tensor) -> Tensor {
        tch::no_grad(|| to_tanh(&self.posterior(obs, actions).0))
    }

    fn prior_skill(&self, s: &Tensor, deterministic: bool) -> Tensor {
        tch::no_grad(|| {
            let (m, ls) = self.prior(s);
            let z = if deterministic { m } else { &m + ls.exp() * m.randn_like() };
            to_tanh(&z)
        })
    }

    fn act(&self, s: &Tensor, skill: &Tensor, deterministic: bool) -> Tensor {
        self.act_latent(s, &from_tanh(skill), deterministic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> SkillsConfig {
        SkillsConfig {
            encoder_obs_hidden: vec![16, 16],
            gru_hidden: 8,
            prior_hidden: vec![16, 16],
            decoder_hidden: vec![16, 16],
            ..Default::default()
        }
    }

    #[test]
    fn shapes_and_trait_bounds() {
        tch::manual_seed(0);
        let vae = SkillVae::new(&small(), Device::Cpu);
        let obs = Tensor::randn([5, 4, 30], (Kind::Float, Device::Cpu));
        let act = Tensor::randn([5, 4, 9], (Kind::Float, Device::Cpu)).clamp(-1.0, 1.0);
        let l = vae.loss(&obs, &act);
        assert_eq!(l.loss.size(), Vec::<i64>::new());
        let skill = vae.label(&obs, &act);
        assert_eq!(skill.size(), vec![5, 8]);
        let bound = skill.abs().max().double_value(&[]);
        assert!(bound <= 1.0 - 1e-5 + 1e-7);
        assert_eq!(vae.prior_skill(&obs.select(1, 0), false).size(), vec![5, 8]);
        let a = vae.act(&obs.select(1, 0), &skill, false);
        assert_eq!(a.size(), vec![5, 9]);
        assert!(a.abs().max().double_value(&[]) <= 1.0);
    }

    #[test]
    fn weights_round_trip_and_errors_name_the_tensor() {
        tch::manual_seed(1);
        let a = SkillVae::new(&small(), Device::Cpu);
        let mut b = SkillVae::new(&small(), Device::Cpu);
        let named = || -> Vec<(String, Tensor)> {
            a.named_tensors().into_iter().map(|(n, t)| (format!("model.{n}"), t)).collect()
        };
        let path = std::path::Path::new("w.safetensors");
        StateReader::new(path, named()).scoped("model.", |r| b.load_state(r)).unwrap();
        for ((_, x), (_, y)) in a.named_tensors().iter().zip(b.named_tensors().iter()) {
            assert!(x.equal(y));
        }
        let first = named()[0].0.clone();
        let e = StateReader::new(path, named().into_iter().skip(1).collect())
            .scoped("model.", |r| b.load_state(r))
            .unwrap_err()
            .to_string();
        assert!(e.contains(&first) && e.contains("w.safetensors"), "{e}");
    }

    #[test]
    fn fused_loss_backward_equals_autograd() {
        tch::set_num_threads(1);
        tch::manual_seed(2);
        let cfg = small();
        let mut fused = SkillVae::new(&cfg, Device::Cpu);
        let mut plain = SkillVae::new(&cfg, Device::Cpu);
        mosaud_core::state::copy_state(&fused, &mut plain).unwrap();
        fused.set_fused_gru(true);
        plain.set_fused_gru(false);
        let obs = Tensor::randn([6, 4, 30], (Kind::Float, Device::Cpu));
        let act = Tensor::randn([6, 4, 9], (Kind::Float, Device::Cpu)).clamp(-1.0, 1.0);
        // The same noise for both, passed in (torch's RNG is shared with the tests running
        // beside this one).
        let eps = Tensor::randn([6, 8], (Kind::Float, Device::Cpu));
        let lf = fused.loss_backward_with_noise(&obs, &act, &eps);
        let lp = plain.loss_backward_with_noise(&obs, &act, &eps);
        assert!((lf.loss.double_value(&[]) - lp.loss.double_value(&[])).abs() < 1e-5);
        for ((name, a), (_, b)) in fused.named_tensors().iter().zip(plain.named_tensors().iter()) {
            let (ga, gb) = (a.grad(), b.grad());
            assert!(ga.defined() && gb.defined(), "{name}: no gradient");
            // Relative to the gradient's own size (the observation MLP's are ~1e-2).
            let d = (&ga - &gb).abs().max().double_value(&[]);
            let scale = gb.abs().max().double_value(&[]).max(1e-12);
            assert!(d < 1e-5 * scale, "{name}: fused and autograd gradients differ by {d} (largest {scale})");
        }
    }
}
