//! The planner registry: `online.planner` names one of [`PLANNERS`], and [`build_planner`]
//! makes it from its `[planner.<name>]` table. A new planner is a crate implementing
//! `mosaud_core::Planner` (+ `Checkpointable`), a table in [`PlannerSection`] and one arm
//! here; the online loop only ever sees `Box<dyn CheckpointedPlanner>`.

use crate::MosaudConfig;
use mosaud_online::CheckpointedPlanner;
use mosaud_plan::{Cem, CemSection};
use mosaud_plan_mppi::{Mppi, MppiConfig};
use serde::{Deserialize, Serialize};

/// The names `online.planner` accepts; `none` is SUPE (the actor picks every skill).
pub const PLANNERS: &[&str] = &["none", "cem", "mppi"];

/// `[planner]`: one table per planner; only the one `online.planner` names is used.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSection {
    /// `[planner.cem]`: the CEM planner of reference §9 (`profile = "reference" | "tdmpc" |
    /// "paper"` and any key overriding it).
    #[serde(default)]
    pub cem: CemSection,
    /// `[planner.mppi]`: MPPI as in TD-MPC2 (every key optional, defaults in
    /// `mosaud_plan_mppi::config`).
    #[serde(default)]
    pub mppi: MppiConfig,
}

/// A bad `online.planner` or planner table, naming the key.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    #[error("`online.planner` = {0:?} is not a planner; choose one of {PLANNERS:?}")]
    Unknown(String),
    #[error(transparent)]
    Cem(#[from] mosaud_plan::InvalidCemConfig),
    #[error(transparent)]
    Mppi(#[from] mosaud_plan_mppi::InvalidMppiConfig),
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
        "mppi" => Ok(Some(Box::new(Mppi::new(resolved_mppi(cfg))?))),
        other => Err(PlannerError::Unknown(other.to_string())),
    }
}

/// `[planner.mppi]` with Z the SAC actor's unless the table sets `skill_dim`.
fn resolved_mppi(cfg: &MosaudConfig) -> MppiConfig {
    let mut c = cfg.planner.mppi.clone();
    c.skill_dim.get_or_insert(cfg.sac.skill_dim);
    c
}

/// The smoke preset's planners (`--preset smoke`): 64 candidates instead of 537 (CEM) or
/// 536 (MPPI), 8 elites. A test exercises the same code paths (every iteration, the policy
/// trajectories, the elites, MPPI's warm start) at an eighth of the cost; horizon,
/// iterations and the profile's rules stay as configured.
pub fn smoke_planners(section: &mut PlannerSection) {
    let cem = &mut section.cem;
    (cem.samples, cem.policy_trajectories, cem.elites) = (Some(56), Some(8), Some(8));
    let mppi = &mut section.mppi;
    (mppi.samples, mppi.policy_trajectories, mppi.elites) = (56, 8, 8);
}

/// What a MoSAUD run's checkpoint records of its planning settings: the resolved planner
/// config and `[dynamics]` (a resume with other values is refused by key).
pub fn planning_settings(cfg: &MosaudConfig) -> serde_json::Value {
    let planner = match cfg.online.planner.as_str() {
        "cem" => serde_json::to_value(CemSection::from(cfg.planner.cem.resolve())).expect("serialisable"),
        "mppi" => serde_json::to_value(resolved_mppi(cfg)).expect("serialisable"),
        _ => serde_json::Value::Null,
    };
    serde_json::json!({
        "planner": { cfg.online.planner.clone(): planner },
        "dynamics": serde_json::to_value(&cfg.dynamics).expect("serialisable"),
    })
}

/// The keys of [`planning_settings`] that may change on resume (dotted paths): the
/// components' own [`ResumeRules`](mosaud_base::config::ResumeRules) lists, prefixed.
pub fn planning_settings_may_change() -> Vec<String> {
    use mosaud_base::config::ResumeRules;
    let dynamics = <mosaud_dynamics::DynamicsConfig as ResumeRules>::MAY_CHANGE_ON_RESUME;
    dynamics.iter().map(|k| format!("dynamics.{k}")).collect()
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

    #[test]
    fn the_smoke_planners_are_small_and_valid() {
        let mut cfg = MosaudConfig::default();
        smoke_planners(&mut cfg.planner);
        let cem = cfg.planner.cem.resolve();
        assert_eq!((cem.candidates(), cem.elites, cem.iterations), (64, 8, 6));
        let mppi = resolved_mppi(&cfg);
        assert_eq!((mppi.candidates(), mppi.weighted(), mppi.iterations), (64, 8, 6));
        for planner in ["cem", "mppi"] {
            cfg.online.planner = planner.into();
            assert!(build_planner(&cfg).unwrap().is_some(), "{planner}");
        }
    }

    #[test]
    fn mppi_builds_with_the_actors_skill_dim_and_records_its_table() {
        let mut cfg = MosaudConfig::default();
        cfg.online.planner = "mppi".into();
        cfg.sac.skill_dim = 5;
        assert!(build_planner(&cfg).unwrap().is_some());
        let recorded = &planning_settings(&cfg)["planner"]["mppi"];
        assert_eq!(recorded["skill_dim"], 5, "Z from sac.skill_dim: {recorded}");
        assert_eq!((recorded["elites"].as_u64(), recorded["discount"].as_f64()), (Some(64), Some(0.99)), "{recorded}");
        assert!(recorded.get("momentum").is_none(), "the MPPI table, not the CEM's: {recorded}");
        cfg.planner.mppi.skill_dim = Some(3);
        assert_eq!(planning_settings(&cfg)["planner"]["mppi"]["skill_dim"], 3);
        cfg.planner.mppi.elites = 0;
        assert!(build_planner(&cfg).is_ok(), "elites = 0 weights every candidate");

        cfg.planner.mppi.elites = 10_000;
        let e = build_planner(&cfg).err().unwrap().to_string();
        assert!(e.contains("planner.mppi.elites"), "{e}");
        let e = toml::from_str::<PlannerSection>("[mppi]\nnum_elites = 3").unwrap_err().to_string();
        assert!(e.contains("num_elites"), "{e}");
        let e = toml::from_str::<PlannerSection>("[mpi]").unwrap_err().to_string();
        assert!(e.contains("mpi") && e.contains("mppi"), "{e}");
    }
}
