//! The reference's skill dynamics model D (`DynamicsModel` in `train_finetuning_mosaud.py`,
//! `reference-algorithm.md` §4 row "Dynamics D", §5.4).
//!
//! ```text
//! [s ‖ ã] (S+Z = 38) → Dense 256 → ReLU → Dropout(p) → Dense 256 → ReLU → Dropout(p) → Dense(S) = Δ
//! ŝ_{t+H} = s + Δ
//! ```
//!
//! Deterministic, one network, no ensemble, no normalisation of inputs or outputs (§2).
//! Skills enter in **tanh space** (ã ∈ [−1+1e-5, 1−1e-5]^Z), never as raw latents.
//!
//! **Initialisation** (Flax `nn.Dense` defaults): every kernel, the output layer's included,
//! is `lecun_normal` = `variance_scaling(1.0, "fan_in", "truncated_normal")`: a standard
//! normal truncated to ±2, rescaled to std `sqrt(1/fan_in) / 0.87962566103423978` (0.8796…
//! is the std of the ±2-truncated standard normal, so the kernel's variance is exactly
//! 1/fan_in); samples therefore lie within ±2 · sqrt(1/fan_in) / 0.8796. It is drawn by
//! inverse CDF from torch's RNG ([`mosaud_nn::Init::LecunNormal`]); biases are 0.
//!
//! **Dropout** uses torch's generator (the reference uses `PRNGKey(step)`; the streams
//! cannot match across frameworks, so only the distribution does).

use crate::config::{DynamicsConfig, InvalidDynamicsConfig};
use mosaud_core::state::{Checkpointable, StateReader, var_store_tensors};
use mosaud_core::{CheckpointError, Metrics, SkillBatch, SkillDynamics};
use mosaud_nn::precision::Precision;
use mosaud_nn::{Adam, Init, Mlp, MlpConfig};
use tch::nn;
use tch::{Device, Kind, Tensor};

/// Rows per forward pass when measuring a large set ([`ResidualDynamics::mse`]), so that a
/// validation set of any size fits in memory.
const EVAL_BLOCK: i64 = 8192;

/// D with its own Adam. Parameters are named `dynamics.l{i}.weight` / `.bias`; the
/// optimiser's state is `adam.m.*`, `adam.v.*`, `adam.step` in checkpoints.
#[derive(Debug)]
pub struct ResidualDynamics {
    config: DynamicsConfig,
    vs: nn::VarStore,
    mlp: Mlp,
    adam: Adam,
    /// What the matmuls compute in: `config.precision`, or fp32 where bf16 cannot run.
    precision: Precision,
}

impl ResidualDynamics {
    /// A fresh model (weights from torch's RNG, layer by layer) after validating `config`.
    pub fn new(config: &DynamicsConfig, device: Device) -> Result<Self, InvalidDynamicsConfig> {
        config.validate()?;
        let vs = nn::VarStore::new(device);
        let mlp_cfg = MlpConfig { dropout: config.dropout, ..MlpConfig::relu(&config.hidden) };
        let (input, output) = ((config.obs_dim + config.skill_dim) as i64, config.obs_dim as i64);
        let mlp = Mlp::new(&(vs.root() / "dynamics"), input, output, &mlp_cfg, Init::LecunNormal, Init::LecunNormal);
        let adam = Adam::new(&vs, config.adam.clone());
        let precision = config.precision().resolve(device, "dynamics.precision");
        Ok(Self { config: config.clone(), vs, mlp, adam, precision })
    }

    pub fn config(&self) -> &DynamicsConfig {
        &self.config
    }

    pub fn device(&self) -> Device {
        self.vs.device()
    }

    /// What the matmuls compute in: `config().precision` where it can run.
    pub fn precision(&self) -> Precision {
        self.precision
    }

    /// Δ(s, ã) `[B,S]` for `s [B,S]`, `skill [B,Z]` (tanh space), with gradients; dropout is
    /// active when `train`.
    pub fn delta(&self, s: &Tensor, skill: &Tensor, train: bool) -> Tensor {
        self.check_inputs(s, skill);
        self.mlp.forward_in(&Tensor::cat(&[s, skill], -1), train, self.precision)
    }

    /// ŝ_{t+H} = s + Δ(s, ã) `[B,S]`, with gradients.
    pub fn forward_t(&self, s: &Tensor, skill: &Tensor, train: bool) -> Tensor {
        s + self.delta(s, skill, train)
    }

    /// The reference's loss (§5.4): mean over the batch and the S dims of
    /// (s + Δ(s, ã) − s_{t+H})², 0-d, with gradients. `batch.next_obs` is s_{t+H}.
    pub fn loss(&self, batch: &SkillBatch, train: bool) -> Tensor {
        self.check_batch(batch);
        (self.forward_t(&batch.obs, &batch.skills, train) - &batch.next_obs).square().mean(Kind::Float)
    }

    /// Per observation dim, the mean over the rows of `set` of (ŝ − s_{t+H})², in eval mode
    /// (no dropout, no gradients), computed in blocks of 8,192 rows and summed in f64, so a
    /// set of any size fits in memory. `[S]` values; NaN for an empty set.
    pub fn squared_error_per_dim(&self, set: &SkillBatch) -> Vec<f64> {
        self.check_batch(set);
        let n = set.len() as i64;
        let mut sum = Tensor::zeros([self.config.obs_dim as i64], (Kind::Double, self.device()));
        tch::no_grad(|| {
            for start in (0..n).step_by(EVAL_BLOCK as usize) {
                let b = set.slice(start as usize, EVAL_BLOCK.min(n - start) as usize);
                let err = self.forward_t(&b.obs, &b.skills, false) - &b.next_obs;
                sum += err.to_kind(Kind::Double).square().sum_dim_intlist([0i64].as_slice(), false, Kind::Double);
            }
        });
        let sum = Vec::<f64>::try_from(sum.to_device(Device::Cpu)).expect("f64 vector");
        sum.into_iter().map(|x| x / n as f64).collect()
    }

    /// The loss (§5.4) in eval mode over a set of any size: the mean of
    /// [`Self::squared_error_per_dim`], as f64. Offline validation uses exactly this number.
    pub fn mse(&self, set: &SkillBatch) -> f64 {
        mean(&self.squared_error_per_dim(set))
    }

    /// The parameters by name, sorted (handles to the live tensors).
    pub fn parameters(&self) -> Vec<(String, Tensor)> {
        var_store_tensors(&self.vs, "")
    }

    /// Adam steps taken so far.
    pub fn step_count(&self) -> u64 {
        self.adam.step_count()
    }

    fn check_inputs(&self, s: &Tensor, skill: &Tensor) {
        let (sd, zd) = (self.config.obs_dim as i64, self.config.skill_dim as i64);
        let (ss, zs) = (s.size(), skill.size());
        let ok = ss.len() == 2 && zs.len() == 2 && ss[1] == sd && zs[1] == zd && ss[0] == zs[0];
        assert!(ok, "ResidualDynamics: s {ss:?} and skill {zs:?} must be [B,{sd}] and [B,{zd}] (tanh space)");
    }

    fn check_batch(&self, batch: &SkillBatch) {
        if let Err(e) = batch.check(self.config.obs_dim, self.config.skill_dim) {
            panic!("ResidualDynamics: {e}");
        }
    }
}

/// Mean of a slice (NaN when empty), summed left to right so equal inputs give equal bits.
pub(crate) fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

impl SkillDynamics for ResidualDynamics {
    /// ŝ_{t+H} `[B,S]` in eval mode (dropout off), without gradients.
    fn predict(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        tch::no_grad(|| self.forward_t(s, skill, false))
    }

    /// One Adam step on the batch's `(obs, skills) → next_obs` in train mode (dropout on, from
    /// torch's RNG). Metrics, all measured on this batch before the step:
    /// - `training/dynamics_loss`: the loss (§5.4), with dropout, as the reference logs it;
    /// - `training/dynamics_delta_norm`: mean over rows of ‖Δ‖₂ (how far D moves the state);
    /// - `training/dynamics_copy_loss`: the same loss for ŝ = s (the copy-state baseline), so
    ///   that a log shows whether D beats doing nothing.
    fn update(&mut self, batch: &SkillBatch) -> Metrics {
        self.check_batch(batch);
        let delta = self.delta(&batch.obs, &batch.skills, true);
        let loss = (&batch.obs + &delta - &batch.next_obs).square().mean(Kind::Float);
        self.adam.backward_step(&loss);
        // One read-back for the three numbers (each read is a device sync on a GPU).
        let stats = tch::no_grad(|| {
            let norm = delta.detach().square().sum_dim_intlist([1i64].as_slice(), false, Kind::Float).sqrt();
            let copy = (&batch.obs - &batch.next_obs).square().mean(Kind::Float);
            Tensor::stack(&[loss.detach(), norm.mean(Kind::Float), copy], 0).to_kind(Kind::Double)
        });
        let v = Vec::<f64>::try_from(stats.to_device(Device::Cpu)).expect("three f64 metrics");
        let mut m = Metrics::new();
        m.insert("training/dynamics_loss", v[0]);
        m.insert("training/dynamics_delta_norm", v[1]);
        m.insert("training/dynamics_copy_loss", v[2]);
        m
    }
}

/// The weights under their names and the optimiser's state under `adam.`.
impl Checkpointable for ResidualDynamics {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = self.parameters();
        out.extend(self.adam.state_tensors().into_iter().map(|(n, t)| (format!("adam.{n}"), t)));
        out
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        // Everything is checked before anything is copied: a failed load changes nothing.
        reader.check_all(&self.state_tensors())?;
        let mut params = self.parameters();
        let mut pairs: Vec<(&str, &mut Tensor)> = params.iter_mut().map(|(n, t)| (n.as_str(), t)).collect();
        reader.copy_all(&mut pairs)?;
        reader.scoped("adam.", |r| self.adam.load_state(r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mosaud_core::state::copy_state;
    use std::path::Path;

    fn small(hidden: Vec<i64>) -> DynamicsConfig {
        DynamicsConfig { obs_dim: 5, skill_dim: 3, hidden, ..Default::default() }
    }

    #[test]
    fn init_is_lecun_normal_with_zero_biases() {
        let m = ResidualDynamics::new(&DynamicsConfig::default(), Device::Cpu).unwrap();
        let p: std::collections::HashMap<String, Tensor> = m.parameters().into_iter().collect();
        assert_eq!(p.len(), 6);
        for (i, fan_in, out) in [(0, 38.0, 256), (1, 256.0, 256), (2, 256.0, 30)] {
            let w = &p[&format!("dynamics.l{i}.weight")];
            assert_eq!(w.size(), vec![out, fan_in as i64]);
            let std = w.std(true).double_value(&[]) * f64::sqrt(fan_in);
            assert!((std - 1.0).abs() < 0.06, "layer {i}: std × sqrt(fan_in) = {std}");
            let max = w.abs().max().double_value(&[]) * f64::sqrt(fan_in);
            assert!(max <= 2.0 / 0.879_625_661_034_239_8 + 1e-5, "layer {i}: truncation, max {max}");
            assert_eq!(p[&format!("dynamics.l{i}.bias")].abs().max().double_value(&[]), 0.0);
        }
    }

    #[test]
    fn prediction_is_residual() {
        let m = ResidualDynamics::new(&small(vec![8]), Device::Cpu).unwrap();
        for (name, mut t) in m.parameters() {
            if name.starts_with("dynamics.l1.") {
                let _ = tch::no_grad(|| t.zero_());
            }
        }
        let s = Tensor::randn([4, 5], (Kind::Float, Device::Cpu));
        let a = Tensor::rand([4, 3], (Kind::Float, Device::Cpu)) * 1.8 - 0.9;
        assert!(m.predict(&s, &a).equal(&s), "a zero output layer predicts ŝ = s");
        assert!(!m.predict(&s, &a).requires_grad());
    }

    #[test]
    fn state_round_trips_and_a_wrong_shape_names_the_tensor() {
        let c = small(vec![16, 16]);
        let mut a = ResidualDynamics::new(&c, Device::Cpu).unwrap();
        let batch = SkillBatch::random(32, 5, 3, Device::Cpu);
        a.update(&batch);
        a.update(&batch);
        let mut b = ResidualDynamics::new(&c, Device::Cpu).unwrap();
        copy_state(&a, &mut b).unwrap();
        assert_eq!(b.step_count(), 2);
        for ((na, ta), (nb, tb)) in a.state_tensors().iter().zip(&b.state_tensors()) {
            assert!(na == nb && ta.equal(tb), "`{na}` differs after the copy");
        }
        // Identical next steps (dropout off so torch's RNG plays no part).
        let c0 = DynamicsConfig { dropout: 0.0, ..c.clone() };
        let (mut x, mut y) =
            (ResidualDynamics::new(&c0, Device::Cpu).unwrap(), ResidualDynamics::new(&c0, Device::Cpu).unwrap());
        copy_state(&a, &mut x).unwrap();
        copy_state(&a, &mut y).unwrap();
        assert_eq!(x.update(&batch), y.update(&batch));

        let mut wide = ResidualDynamics::new(&small(vec![32, 16]), Device::Cpu).unwrap();
        let before = wide.parameters()[0].1.copy();
        let state = a.state_tensors().into_iter().map(|(n, t)| (n, t.copy())).collect();
        let e = wide.load_state(&mut StateReader::new(Path::new("dyn.safetensors"), state)).unwrap_err().to_string();
        assert!(e.contains("dyn.safetensors") && e.contains("`dynamics.l0.bias`") && e.contains("[16]"), "{e}");
        assert!(wide.parameters()[0].1.equal(&before), "a failed load changed the weights");
    }
}
