//! `--set key=value`: overriding any config key by its dotted path after the file (and a
//! preset) are applied. The value is read as TOML (`0.01`, `true`, `[256, 256]`, `"text"`),
//! or as a plain string when it is not TOML (`--set env.tasks=kitchen-mixed`). A key that no
//! section has is rejected by name, as an unknown key in a file is.

use crate::MosaudConfig;
use mosaud_base::ConfigError;

fn invalid(set: &str, message: String) -> ConfigError {
    ConfigError::Override { set: set.to_string(), message }
}

/// Parses `value` as a TOML value, else as a string.
fn parse_value(value: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()))
}

/// Applies `sets` (`key.path=value`) to `config`; each error names the `--set` at fault.
pub fn apply_sets(config: &MosaudConfig, sets: &[String]) -> Result<MosaudConfig, ConfigError> {
    let mut table = toml::Table::try_from(config).expect("configs serialise to TOML");
    for set in sets {
        let (key, value) =
            set.split_once('=').ok_or_else(|| invalid(set, "expected KEY=VALUE, e.g. `--set sac.tau=0.01`".into()))?;
        let path: Vec<&str> = key.trim().split('.').collect();
        if path.iter().any(|p| p.is_empty()) {
            return Err(invalid(set, format!("`{key}` is not a key path like `online.seed`")));
        }
        let mut node = &mut table;
        for (depth, part) in path[..path.len() - 1].iter().enumerate() {
            let entry = node.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            node = entry
                .as_table_mut()
                .ok_or_else(|| invalid(set, format!("`{}` is a value, not a section", path[..=depth].join("."))))?;
        }
        let parsed = parse_value(value.trim());
        let mut one = toml::Table::new();
        one.insert("v".into(), parsed.clone());
        if let Some((_, v)) = mosaud_base::config::first_non_finite(&one) {
            return Err(invalid(set, format!("`{key}` {}", mosaud_base::config::non_finite_message(v))));
        }
        node.insert(path[path.len() - 1].to_string(), parsed);
        // Check each override alone, so the message names it.
        toml::Value::Table(table.clone())
            .try_into::<MosaudConfig>()
            .map_err(|e| invalid(set, format!("{} (keys are those of configs/base.toml)", e.to_string().trim_end())))?;
    }
    toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| invalid("", e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_override_keys_and_unknown_ones_are_named() {
        let c = MosaudConfig::default();
        let sets = ["sac.tau=0.01", "online.seed=7", "env.tasks=kitchen-mixed", "sac.target_entropy=-2.5"];
        let got = apply_sets(&c, &sets.map(String::from)).unwrap();
        assert_eq!((got.sac.tau, got.online.seed, got.sac.target_entropy), (0.01, 7, Some(-2.5)));
        assert_eq!(got.env.tasks, mosaud_env::TaskSelection::Named(mosaud_env::TaskSetName::Mixed));
        for (bad, words) in [
            ("sac.tauu=1", vec!["sac.tauu", "tauu"]),
            ("foo.bar=1", vec!["foo"]),
            ("online.seed", vec!["KEY=VALUE"]),
            ("sac.tau=fast", vec!["sac.tau"]),
            ("online.seed.x=1", vec!["online.seed", "not a section"]),
            ("sac.tau=nan", vec!["sac.tau", "finite"]),
            ("sac.actor_hidden=[256, inf]", vec!["sac.actor_hidden", "finite"]),
        ] {
            let e = apply_sets(&c, &[bad.to_string()]).unwrap_err().to_string();
            assert!(words.iter().all(|w| e.contains(w)), "{bad}: {e}");
        }
    }
}
