//! What the figure reads of a run's resolved `config.toml`: the planner and its switch-on
//! step, and the skill pretraining the run used.

use std::path::Path;

/// The resolved config a run folder holds.
pub const CONFIG_FILE: &str = "config.toml";

/// The planner of a run (`online.planner` other than `none`) and the env step it acts from.
#[derive(Clone, Debug, PartialEq)]
pub struct Planner {
    pub name: String,
    pub start: u64,
}

/// What a run's config says.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunConfig {
    pub planner: Option<Planner>,
    /// `pretrain.out_dir`'s last two components (`kitchen-mixed/pretrain-seed1`).
    pub pretraining: Option<String>,
}

/// The planner and the pretraining in `dir/config.toml`; an error names the file.
pub fn read_run_config(dir: &Path) -> Result<RunConfig, String> {
    let path = dir.join(CONFIG_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| format!("{} is not TOML: {e}", path.display()))?;
    let pretraining = table.get("pretrain").and_then(|p| p.get("out_dir")).and_then(|v| v.as_str()).map(|d| {
        let parts: Vec<&str> = Path::new(d).iter().filter_map(|c| c.to_str()).collect();
        parts[parts.len().saturating_sub(2)..].join("/")
    });
    let online = table.get("online").and_then(|v| v.as_table());
    let name = online.and_then(|o| o.get("planner")).and_then(|v| v.as_str()).unwrap_or("none");
    if name == "none" {
        return Ok(RunConfig { planner: None, pretraining });
    }
    let start = online.and_then(|o| o.get("planner_start")).and_then(|v| v.as_integer());
    let start = start
        .and_then(|s| u64::try_from(s).ok())
        .ok_or_else(|| format!("{} has `online.planner = \"{name}\"` but no `online.planner_start`", path.display()))?;
    Ok(RunConfig { planner: Some(Planner { name: name.into(), start }), pretraining })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_planner_and_the_pretraining_folder_are_read() {
        let dir = tempfile::tempdir().unwrap();
        let write = |text: &str| std::fs::write(dir.path().join(CONFIG_FILE), text).unwrap();
        write("[pretrain]\nout_dir = \"results/figure1/kitchen-mixed/pretrain-seed1\"\n[online]\nplanner = \"none\"\n");
        let c = read_run_config(dir.path()).unwrap();
        assert_eq!((c.planner, c.pretraining.as_deref()), (None, Some("kitchen-mixed/pretrain-seed1")));
        write("[online]\nplanner = \"cem\"\nplanner_start = 20000\n");
        let c = read_run_config(dir.path()).unwrap();
        assert_eq!((c.planner, c.pretraining), (Some(Planner { name: "cem".into(), start: 20000 }), None));
        write("[online]\nplanner = \"cem\"\n");
        assert!(read_run_config(dir.path()).unwrap_err().contains("planner_start"));
    }
}
