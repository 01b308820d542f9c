//! Random network distillation over `(s, ã)` (SUPE's `RND`, `reference-algorithm.md` §4,
//! §5.3, §7.2 step 7).
//!
//! A predictor f and a frozen target g, both `[s ‖ ã] (S+Z) → hidden… (ReLU after each, the
//! last included) → Dense(feature_dim)`, separately initialised (xavier-uniform, zero bias).
//! The novelty is b(s, ã) = mean_j (f_j − g_j)², unscaled: the `bonus_coef` (8) is applied
//! by [`mosaud_core::OptimisticReward`]. Only f is trained (Adam), to regress g.

use crate::config::ExploreConfig;
use crate::net::StateActionNet;
use mosaud_core::state::{Checkpointable, StateReader};
use mosaud_core::{CheckpointError, Metrics, NoveltyBonus, SkillBatch};
use mosaud_nn::Adam;
use tch::{Device, Kind, Tensor};

/// Predictor `predictor.l{i}.*` with its Adam, frozen target `target.l{i}.*`.
#[derive(Debug)]
pub struct Rnd {
    obs_dim: usize,
    skill_dim: usize,
    predictor: StateActionNet,
    target: StateActionNet,
    adam: Adam,
}

impl Rnd {
    /// Fresh networks (predictor drawn first, then target, from torch's RNG). The config must
    /// have passed [`ExploreConfig::validate`].
    pub fn new(config: &ExploreConfig, device: Device) -> Self {
        let input = (config.obs_dim + config.skill_dim) as i64;
        let (hidden, features) = (&config.rnd_hidden, config.rnd_feature_dim);
        let precision = config.precision().resolve(device, "explore.precision");
        let predictor = StateActionNet::new("predictor", input, hidden, features, device).with_precision(precision);
        let mut target = StateActionNet::new("target", input, hidden, features, device).with_precision(precision);
        target.var_store_mut().freeze();
        let adam = Adam::new(predictor.var_store(), config.rnd_adam.clone());
        Self { obs_dim: config.obs_dim, skill_dim: config.skill_dim, predictor, target, adam }
    }

    /// `(f(s, ã), g(s, ã))`, each `[B, feature_dim]`; f with gradients, g without.
    pub fn features(&self, s: &Tensor, skill: &Tensor) -> (Tensor, Tensor) {
        let g = tch::no_grad(|| self.target.forward(s, skill));
        (self.predictor.forward(s, skill), g)
    }

    /// mean over batch and features of (f − g)², 0-d, with gradients into f only.
    pub fn loss(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        let (f, g) = self.features(s, skill);
        (f - g).square().mean(Kind::Float)
    }

    /// One predictor step on `s [B,S]`, `skill [B,Z]` (the reference: B = 1, the newest
    /// transition). Metric `training/rnd_loss`: the loss before the step.
    pub fn step(&mut self, s: &Tensor, skill: &Tensor) -> Metrics {
        assert_eq!(s.size().last(), Some(&(self.obs_dim as i64)), "Rnd: s must be [B, {}]", self.obs_dim);
        assert_eq!(skill.size().last(), Some(&(self.skill_dim as i64)), "Rnd: skill must be [B, {}]", self.skill_dim);
        let loss = self.loss(s, skill);
        self.adam.backward_step(&loss);
        let mut m = Metrics::new();
        m.insert("training/rnd_loss", loss.double_value(&[]));
        m
    }

    /// The predictor's parameters by name, sorted (handles to the live tensors).
    pub fn predictor_parameters(&self) -> Vec<(String, Tensor)> {
        self.predictor.parameters()
    }

    /// The frozen target's parameters by name, sorted (handles to the live tensors).
    pub fn target_parameters(&self) -> Vec<(String, Tensor)> {
        self.target.parameters()
    }

    /// Adam steps taken by the predictor.
    pub fn step_count(&self) -> u64 {
        self.adam.step_count()
    }
}

impl NoveltyBonus for Rnd {
    /// b(s, ã) = mean over features of (f − g)², `[B]` for `s [B,S]`, `skill [B,Z]` (tanh
    /// space), without gradients.
    fn novelty(&self, s: &Tensor, skill: &Tensor) -> Tensor {
        tch::no_grad(|| {
            let (f, g) = self.features(s, skill);
            (f - g).square().mean_dim(-1, false, Kind::Float)
        })
    }

    /// One predictor step on the batch's `(obs, skills)`; see [`Rnd::step`].
    fn update(&mut self, batch: &SkillBatch) -> Metrics {
        self.step(&batch.obs, &batch.skills)
    }
}

/// Predictor and target weights under their names (the target too, so a resumed run has the
/// same bonus) and the predictor's Adam under `adam.`.
impl Checkpointable for Rnd {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let mut out = self.predictor.parameters();
        out.extend(self.target.parameters());
        out.extend(self.adam.state_tensors().into_iter().map(|(n, t)| (format!("adam.{n}"), t)));
        out
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        reader.check_all(&self.state_tensors())?;
        let mut params = self.predictor.parameters();
        params.extend(self.target.parameters());
        let mut pairs: Vec<(&str, &mut Tensor)> = params.iter_mut().map(|(n, t)| (n.as_str(), t)).collect();
        reader.copy_all(&mut pairs)?;
        reader.scoped("adam.", |r| self.adam.load_state(r))
    }
}
