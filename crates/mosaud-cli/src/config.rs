//! The run configuration: one TOML file per dataset under `configs/`, one section per
//! component, each section the component crate's own struct (unknown keys rejected).

use mosaud_env::KitchenConfig;
use mosaud_skills::{PretrainConfig, SkillsConfig};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `configs/<dataset>.toml`. Missing sections take their defaults (the reference values).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MosaudConfig {
    /// `[env]`: the kitchen environment.
    #[serde(default)]
    pub env: KitchenConfig,
    /// `[skills]`: the skill VAE, its chunk rule and labels.
    #[serde(default)]
    pub skills: SkillsConfig,
    /// `[pretrain]`: offline skill pretraining.
    #[serde(default)]
    pub pretrain: PretrainConfig,
}

impl MosaudConfig {
    /// Reads `path`; errors name the file, the line and the key.
    pub fn load(path: &Path) -> Result<Self, mosaud_core::ConfigError> {
        mosaud_core::config::load_toml(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_configs_parse() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
        for name in ["kitchen-complete", "kitchen-partial", "kitchen-mixed"] {
            let p = dir.join(format!("{name}.toml"));
            let c = MosaudConfig::load(&p).unwrap_or_else(|e| panic!("{e}"));
            c.skills.validate().unwrap();
            c.pretrain.validate().unwrap();
            assert_eq!(c.pretrain.lr_schedule, mosaud_nn::LrSchedule::default(), "{name}: the reference's constant rate");
            assert_eq!(c.pretrain.ema_decay, 0.0, "{name}: the reference hands on the last weights");
        }
    }

    #[test]
    fn unknown_sections_and_keys_are_named() {
        let p = Path::new("configs/x.toml");
        let e = mosaud_core::config::parse_toml::<MosaudConfig>(p, "[skils]\nhorizon = 4").unwrap_err().to_string();
        assert!(e.contains("configs/x.toml") && e.contains("skils"), "{e}");
        let e = mosaud_core::config::parse_toml::<MosaudConfig>(p, "[pretrain]\nstep = 4").unwrap_err().to_string();
        assert!(e.contains("step"), "{e}");
    }
}
