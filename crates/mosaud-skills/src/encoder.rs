//! The posterior q(z | s_{0:H-1}, a_{0:H-1}).

use crate::config::SkillsConfig;
use crate::gaussian_mlp::dense_in;
use crate::gru::BiGru;
use mosaud_nn::precision::Precision;
use mosaud_nn::{Init, Mlp, MlpConfig};
use tch::Tensor;
use tch::nn::{self, Module, ModuleT};

/// Per-step observation MLP (ReLU after every layer) → `[mlp(s_t) ‖ a_t]` → stacked
/// bidirectional GRU → flatten over the H steps → one Dense to `[μ ‖ log-variance]`.
///
/// The posterior σ is `exp(0.5 · out)`, **unclipped** (SUPE reads the second half as a
/// log-variance although it calls it `log_std`).
#[derive(Debug)]
pub struct Encoder {
    obs_mlp: Mlp,
    pub(crate) gru: BiGru,
    proj: nn::Linear,
    skill_dim: i64,
}

impl Encoder {
    /// Builds the encoder of `c` (validated) under `path`.
    pub fn new(path: &nn::Path, c: &SkillsConfig) -> Self {
        let (obs_dim, action_dim, horizon, skill_dim) =
            (c.obs_dim as i64, c.action_dim as i64, c.horizon as i64, c.skill_dim as i64);
        let (gru_hidden, gru_layers) = (c.gru_hidden, c.gru_layers);
        let (last, inner) = c.encoder_obs_hidden.split_last().expect("encoder needs at least one observation layer");
        let cfg = MlpConfig { activate_output: true, ..MlpConfig::relu(inner) };
        let obs_mlp = Mlp::new(&(path / "obs_mlp"), obs_dim, *last, &cfg, Init::XAVIER_UNIFORM, Init::XAVIER_UNIFORM);
        let gru = BiGru::new(&(path / "gru"), last + action_dim, gru_hidden, gru_layers);
        let mut proj = nn::linear(path / "proj", horizon * 2 * gru_hidden, 2 * skill_dim, Default::default());
        Init::XAVIER_UNIFORM.fill(&mut proj.ws);
        if let Some(b) = proj.bs.as_mut() {
            tch::no_grad(|| {
                let _ = b.zero_();
            });
        }
        Self { obs_mlp, gru, proj, skill_dim }
    }

    /// `obs [B,H,S]`, `actions [B,H,A]` → `(mean [B,Z], log_std [B,Z])` with
    /// `log_std = 0.5 · out` (unclipped).
    pub fn forward(&self, obs: &Tensor, actions: &Tensor) -> (Tensor, Tensor) {
        self.head(&self.gru.forward(&self.gru_input(obs, actions)))
    }

    /// [`Encoder::forward`] with its matmuls in `precision` (runnable here); outputs f32.
    /// fp32 is exactly `forward`.
    pub fn forward_in(&self, obs: &Tensor, actions: &Tensor, precision: Precision) -> (Tensor, Tensor) {
        if precision == Precision::Fp32 {
            return self.forward(obs, actions);
        }
        let y = self.gru.forward_in(&self.gru_input_in(obs, actions, precision), precision);
        self.head_in(&y, precision)
    }

    /// [`Encoder::gru_input`] with the observation MLP's matmuls in `precision`.
    pub fn gru_input_in(&self, obs: &Tensor, actions: &Tensor, precision: Precision) -> Tensor {
        Tensor::cat(&[self.obs_mlp.forward_in(obs, false, precision), actions.shallow_clone()], 2)
    }

    /// [`Encoder::head`] with the projection's matmul in `precision`.
    pub fn head_in(&self, gru_out: &Tensor, precision: Precision) -> (Tensor, Tensor) {
        if precision == Precision::Fp32 {
            return self.head(gru_out);
        }
        let b = gru_out.size()[0];
        self.split_head(dense_in(&gru_out.reshape([b, -1]), &self.proj, precision))
    }

    /// The GRU's input `[mlp(s_t) ‖ a_t]`, `[B,H,obs_hidden + A]`.
    pub fn gru_input(&self, obs: &Tensor, actions: &Tensor) -> Tensor {
        Tensor::cat(&[self.obs_mlp.forward_t(obs, false), actions.shallow_clone()], 2)
    }

    /// GRU output `[B,H,2·gru_hidden]` → `(mean, log_std)`.
    pub fn head(&self, gru_out: &Tensor) -> (Tensor, Tensor) {
        let b = gru_out.size()[0];
        self.split_head(self.proj.forward(&gru_out.reshape([b, -1])))
    }

    /// The projection's output → `(mean, 0.5 · second half)`.
    fn split_head(&self, out: Tensor) -> (Tensor, Tensor) {
        let mut halves = out.split(self.skill_dim, 1);
        let log_std = halves.pop().expect("two halves") * 0.5;
        (halves.pop().expect("two halves"), log_std)
    }
}
