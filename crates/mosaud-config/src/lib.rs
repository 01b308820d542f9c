//! # mosaud-config
//!
//! The run configuration: one TOML file per dataset under `configs/`, one section per
//! component, each section the component crate's own struct (unknown keys rejected, every key
//! defaulted to the reference).
//!
//! The shipped files share `configs/base.toml`, which lists every key at its reference
//! default with its meaning; a per-dataset file starts with `extends = "base.toml"` and holds
//! only what differs (`mosaud_base::config::load_toml` resolves the chain).
//!
//! ```toml
//! extends = "base.toml"
//!
//! [env]
//! tasks = "kitchen-partial"
//!
//! [pretrain]
//! dataset = "data/kitchen-partial.hdf5"
//! out_dir = "runs/kitchen-partial/pretrain"
//! ```

use mosaud_base::ConfigError;
use mosaud_dynamics::DynamicsConfig;
use mosaud_env::KitchenConfig;
use mosaud_explore::ExploreConfig;
use mosaud_nn::precision::Precision;
use mosaud_online::OnlineConfig;
use mosaud_sac::SacConfig;
use mosaud_skills::{PretrainConfig, SkillsConfig};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub mod overrides;
pub mod planners;
pub use overrides::apply_sets;
pub use planners::{
    PLANNERS, PlannerSection, build_planner, planning_settings, planning_settings_may_change, smoke_planners,
};

/// `configs/<dataset>.toml`. Missing sections take their defaults (the reference values).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MosaudConfig {
    /// The run's matmul precision (`"fp32"`, the reference; `"bf16"`: AMX, docs/precision.md):
    /// the value of every component's `precision` key that its section leaves unset
    /// (`[skills]`' pretraining steps, `[sac]`, `[explore]`, `[dynamics]`; the planner computes
    /// in its models' precisions).
    /// Left out of saved configs while fp32.
    #[serde(default, skip_serializing_if = "Precision::is_fp32")]
    pub precision: Precision,
    /// `[env]`: the kitchen environment.
    #[serde(default)]
    pub env: KitchenConfig,
    /// `[skills]`: the skill VAE, its chunk rule and labels.
    #[serde(default)]
    pub skills: SkillsConfig,
    /// `[pretrain]`: offline skill pretraining.
    #[serde(default)]
    pub pretrain: PretrainConfig,
    /// `[sac]`: the high-level SAC over skills.
    #[serde(default)]
    pub sac: SacConfig,
    /// `[explore]`: the reward model, mask model, RND bonus and relabelling.
    #[serde(default)]
    pub explore: ExploreConfig,
    /// `[online]`: the online loop's schedule and run folder.
    #[serde(default)]
    pub online: OnlineConfig,
    /// `[dynamics]`: the skill dynamics model and its offline pretraining.
    #[serde(default)]
    pub dynamics: DynamicsConfig,
    /// `[planner]`: the planners' tables (`online.planner` picks one).
    #[serde(default)]
    pub planner: PlannerSection,
}

impl MosaudConfig {
    /// Reads `path` and the files it `extends`; errors name the file, the line and the key.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        mosaud_base::config::load_toml(path)
    }

    /// The config with every unset component `precision` set to the run's `precision`; the
    /// last step of resolving a config (after presets and `--set`s), so that
    /// `--set precision=bf16` reaches each component whose section does not say otherwise.
    pub fn with_component_precisions(mut self) -> Self {
        let run = self.precision;
        for key in [
            &mut self.skills.precision,
            &mut self.sac.precision,
            &mut self.explore.precision,
            &mut self.dynamics.precision,
        ] {
            key.get_or_insert(run);
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mosaud_base::config::parse_toml;

    #[test]
    fn unknown_sections_and_keys_are_named() {
        let p = Path::new("configs/x.toml");
        let e = parse_toml::<MosaudConfig>(p, "[skils]\nhorizon = 4").unwrap_err().to_string();
        assert!(e.contains("configs/x.toml") && e.contains("skils"), "{e}");
        let e = parse_toml::<MosaudConfig>(p, "[pretrain]\nstep = 4").unwrap_err().to_string();
        assert!(e.contains("step"), "{e}");
    }

    #[test]
    fn the_run_precision_fills_the_components_that_leave_theirs_unset() {
        let p = Path::new("x.toml");
        let c = parse_toml::<MosaudConfig>(p, "precision = \"bf16\"\n[sac]\nprecision = \"fp32\"").unwrap();
        let c = c.with_component_precisions();
        assert_eq!(c.sac.precision, Some(Precision::Fp32), "a component's own key wins");
        assert_eq!((c.explore.precision, c.dynamics.precision), (Some(Precision::Bf16), Some(Precision::Bf16)));
        let d = MosaudConfig::default().with_component_precisions();
        assert_eq!([d.sac.precision(), d.explore.precision(), d.dynamics.precision()], [Precision::Fp32; 3]);
        let e = parse_toml::<MosaudConfig>(p, "precision = \"fp16\"").unwrap_err().to_string();
        assert!(e.contains("fp16") && e.contains("bf16"), "{e}");
    }

    #[test]
    fn missing_sections_take_the_reference_defaults() {
        let c = parse_toml::<MosaudConfig>(Path::new("empty.toml"), "").unwrap();
        assert_eq!(c, MosaudConfig::default());
    }
}
