//! The planner registry: `online.planner` names one of [`PLANNERS`], and [`build_planner`]
//! makes it from its `[planner.<name>]` table. A new planner is a crate implementing
//! `mosaud_core::Planner` (+ `Checkpointable`), a table in [`PlannerSection`] and one arm
//! here; the online loop only ever sees `Box<dyn CheckpointedPlanner>`.

use crate::MosaudConfig;
use mosaud_online::CheckpointedPlanner;
use mosaud_plan::{Cem, CemSection};
use serde::{Deserialize, Serialize};

/// The names `online.planner` accepts; `none` is SUPE (the actor picks every skill).
pub const PLANNERS: &[&str] = &["none", "cem"];

/// `[planner]`: one table per planner; only the one `online.planner` names is used.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSection {
    /// `[planner.cem]`: the CEM planner of reference §9 (`profile = "reference" | "tdmpc" |
    /// "paper"` and any key overriding it).
    #[serde(default)]
    pub cem: CemSection,
}

/// A bad `online.planner` or planner table, naming the key.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    #[error("`online.planner` = {0:?} is not a planner; choose one of {PLANNERS:?}")]
    Unknown(String),
    #[error(transparent)]
    Cem(#[from] mosaud_plan::InvalidCemConfig),
}

/// The planner `online.planner` names, or `None` for SUPE.
pub fn build_planner(cfg: &MosaudConfig) -> Result<Option<Box<dyn CheckpointedPlanner>>, PlannerError> {
    match cfg.online.planner.as_str() {
        "none" => Ok(None),
        "cem" => {
            // Z is the SAC actor's unless the table says otherwise.
            let mut c = cfg.planner.cem.resolve();
            if cfg.planner.cem.skill_dim.is_none() {
                c.skill_dim = cfg.sac.skill_dim;
            }
            Ok(Some(Box::new(Cem::new(c)?)))
        }
        other => Err(PlannerError::Unknown(other.to_string())),
    }
}

/// What a MoSAUD run's checkpoint records of its planning settings: the resolved planner
/// config and `[dynamics]` (a resume with other values is refused by key).
pub fn planning_settings(cfg: &MosaudConfig) -> serde_json::Value {
    let planner = match cfg.online.planner.as_str() {
        "cem" => serde_json::to_value(CemSection::from(cfg.planner.cem.resolve())).expect("serialisable"),
        _ => serde_json::Value::Null,
    };
    serde_json::json!({
        "planner": { cfg.online.planner.clone(): planner },
        "dynamics": serde_json::to_value(&cfg.dynamics).expect("serialisable"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_and_unknown_ones_are_refused() {
        let mut cfg = MosaudConfig::default();
        assert!(build_planner(&cfg).unwrap().is_none(), "the default is SUPE");
        cfg.online.planner = "cem".into();
        assert!(build_planner(&cfg).unwrap().is_some());
        cfg.online.planner = "mpc".into();
        let e = build_planner(&cfg).err().unwrap().to_string();
        assert!(e.contains("online.planner") && e.contains("cem"), "{e}");
        cfg.online.planner = "cem".into();
        cfg.planner.cem.elites = Some(0);
        let e = build_planner(&cfg).err().unwrap().to_string();
        assert!(e.contains("planner.cem.elites"), "{e}");
    }
}
