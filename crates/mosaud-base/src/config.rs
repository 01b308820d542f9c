//! Config loading: TOML into `serde` structs that reject unknown keys
//! (`#[serde(deny_unknown_fields)]` on every component struct, every field defaulted).
//!
//! **Inheritance.** A file may start with `extends = "base.toml"` (a path relative to the
//! file): the base is loaded first (it may extend another), and the file's keys override its
//! keys table by table, so a per-dataset file holds only what differs. Each file of the chain
//! is also parsed on its own, so an unknown key or a wrong type is reported with the file and
//! line where it is written.
//!
//! **Numbers are finite.** TOML has `nan` and `inf`; no config key means them, and several
//! range checks (`x <= 0.0`, `min >= max`) let a NaN through, so [`load_toml`] refuses any
//! non-finite float, naming the file and the key.

use crate::error::ConfigError;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// The key that names a base file.
pub const EXTENDS_KEY: &str = "extends";
/// Longest `extends` chain accepted (a cycle is reported before this is reached).
const MAX_CHAIN: usize = 16;

/// Parses `text` (read from `path`, used in messages) into `T`. No `extends` resolution.
pub fn parse_toml<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: path.to_path_buf(),
        // toml's message already carries the line, the column and the key path.
        message: e.to_string().trim_end().to_string(),
    })
}

/// The dotted key and value of the first non-finite float in `table` (arrays by index).
pub fn first_non_finite(table: &toml::Table) -> Option<(String, f64)> {
    fn walk(v: &toml::Value, path: String) -> Option<(String, f64)> {
        match v {
            toml::Value::Float(f) if !f.is_finite() => Some((path, *f)),
            toml::Value::Table(t) => t.iter().find_map(|(k, x)| walk(x, join(&path, k))),
            toml::Value::Array(a) => a.iter().enumerate().find_map(|(i, x)| walk(x, format!("{path}[{i}]"))),
            _ => None,
        }
    }
    fn join(prefix: &str, key: &str) -> String {
        if prefix.is_empty() { key.to_string() } else { format!("{prefix}.{key}") }
    }
    table.iter().find_map(|(k, v)| walk(v, k.clone()))
}

/// The message for a non-finite config value.
pub fn non_finite_message(value: f64) -> String {
    format!("is {value}: every number in a config must be finite (TOML's nan and inf are refused)")
}

/// Reads a TOML config file into `T`, resolving `extends` chains.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let mut chain: Vec<PathBuf> = Vec::new();
    let merged = load_table::<T>(path, &mut chain)?;
    T::deserialize(toml::Value::Table(merged)).map_err(|e| ConfigError::Parse {
        path: path.to_path_buf(),
        message: format!("after merging {}: {}", describe_chain(&chain), e.to_string().trim_end()),
    })
}

fn describe_chain(chain: &[PathBuf]) -> String {
    chain.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(" ← ")
}

/// The file's table with its bases merged under it; `chain` collects the files read.
fn load_table<T: DeserializeOwned>(path: &Path, chain: &mut Vec<PathBuf>) -> Result<toml::Table, ConfigError> {
    if chain.iter().any(|p| p == path) || chain.len() >= MAX_CHAIN {
        chain.push(path.to_path_buf());
        return Err(ConfigError::Invalid {
            path: path.to_path_buf(),
            field: EXTENDS_KEY.into(),
            message: format!("the `extends` chain loops or is too long: {}", describe_chain(chain)),
        });
    }
    chain.push(path.to_path_buf());
    let text =
        std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
    let mut table: toml::Table = parse_toml(path, &text)?;
    if let Some((field, value)) = first_non_finite(&table) {
        return Err(ConfigError::Invalid { path: path.to_path_buf(), field, message: non_finite_message(value) });
    }
    let base = match table.remove(EXTENDS_KEY) {
        None => None,
        Some(toml::Value::String(rel)) => Some(path.parent().unwrap_or(Path::new("")).join(rel)),
        Some(other) => {
            return Err(ConfigError::Invalid {
                path: path.to_path_buf(),
                field: EXTENDS_KEY.into(),
                message: format!("must be a file name in quotes, e.g. `extends = \"base.toml\"`, not `{other}`"),
            });
        }
    };
    // The file alone must be a valid (partial) config: this names its own unknown keys.
    let _: T = T::deserialize(toml::Value::Table(table.clone())).map_err(|unlocated| {
        // Re-parse the text for toml's located message (line, column, key); should that parse
        // succeed after all, the unlocated message still says what is wrong.
        let own = strip_extends(&text);
        match parse_toml::<T>(path, &own) {
            Err(e) => e,
            Ok(_) => {
                ConfigError::Parse { path: path.to_path_buf(), message: unlocated.to_string().trim_end().to_string() }
            }
        }
    })?;
    let Some(base) = base else { return Ok(table) };
    if !base.exists() {
        return Err(ConfigError::Invalid {
            path: path.to_path_buf(),
            field: EXTENDS_KEY.into(),
            message: format!("base file {} does not exist (the path is relative to this file)", base.display()),
        });
    }
    let mut merged = load_table::<T>(&base, chain)?;
    merge_into(&mut merged, table);
    Ok(merged)
}

/// The text without its top-level `extends = …` line(s) (those before the first table
/// header: an `extends` inside a table is a key of that table, and an unknown one), with the
/// line count kept so toml's line numbers still point into the file.
fn strip_extends(text: &str) -> String {
    let mut top = true;
    text.lines()
        .map(|l| {
            top &= !l.trim_start().starts_with('[');
            if top && l.trim_start().starts_with(EXTENDS_KEY) && l.contains('=') { "" } else { l }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Deep merge: tables merge key by key, every other value of `over` replaces `base`'s.
pub fn merge_into(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_into(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// A config whose saved copy in a checkpoint is compared with the current one on resume.
///
/// [`ResumeRules::MAY_CHANGE_ON_RESUME`] names the fields (dotted paths, as in the TOML file)
/// that may differ between the run that wrote a checkpoint and the run that continues it,
/// e.g. the step count of a run being extended; every other difference refuses the resume.
pub trait ResumeRules: Serialize {
    const MAY_CHANGE_ON_RESUME: &'static [&'static str];
}

/// The dotted paths of the leaves where `a` and `b` differ (in key order).
pub fn changed_fields<T: Serialize>(a: &T, b: &T) -> Vec<String> {
    fn walk(prefix: &str, a: Option<&toml::Value>, b: Option<&toml::Value>, out: &mut Vec<String>) {
        match (a, b) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    walk(&p, x.get(k), y.get(k), out);
                }
            }
            (x, y) if x != y => out.push(prefix.to_string()),
            _ => {}
        }
    }
    let to_value = |v: &T| toml::Value::try_from(v).expect("configs serialise to TOML");
    let mut out = Vec::new();
    walk("", Some(&to_value(a)), Some(&to_value(b)), &mut out);
    out
}

/// The fields that differ between `saved` and `now` and may not change on resume; empty when
/// the resume is allowed.
pub fn forbidden_changes<T: ResumeRules>(saved: &T, now: &T) -> Vec<String> {
    changed_fields(saved, now)
        .into_iter()
        .filter(|f| !T::MAY_CHANGE_ON_RESUME.iter().any(|m| f == m || f.starts_with(&format!("{m}."))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Demo {
        #[serde(default = "default_steps")]
        steps: usize,
        #[serde(default)]
        name: String,
        #[serde(default)]
        inner: Inner,
    }
    #[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        #[serde(default)]
        a: i64,
        #[serde(default)]
        b: i64,
    }
    fn default_steps() -> usize {
        10
    }
    impl ResumeRules for Demo {
        const MAY_CHANGE_ON_RESUME: &'static [&'static str] = &["steps"];
    }

    #[test]
    fn defaults_and_unknown_keys() {
        let p = Path::new("configs/demo.toml");
        assert_eq!(parse_toml::<Demo>(p, "").unwrap().steps, 10);
        let e = parse_toml::<Demo>(p, "stepz = 3").unwrap_err().to_string();
        assert!(e.contains("configs/demo.toml") && e.contains("stepz"), "{e}");
        let e = load_toml::<Demo>(Path::new("/nonexistent/x.toml")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/x.toml"), "{e}");
    }

    #[test]
    fn extends_merges_tables_and_names_the_file_at_fault() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("base.toml");
        let child = dir.path().join("child.toml");
        std::fs::write(&base, "steps = 5\nname = \"base\"\n[inner]\na = 1\nb = 2\n").unwrap();
        std::fs::write(&child, "extends = \"base.toml\"\nname = \"child\"\n[inner]\nb = 3\n").unwrap();
        let c: Demo = load_toml(&child).unwrap();
        assert_eq!(c, Demo { steps: 5, name: "child".into(), inner: Inner { a: 1, b: 3 } });

        std::fs::write(&child, "extends = \"base.toml\"\n\n[inner]\nc = 3\n").unwrap();
        let e = load_toml::<Demo>(&child).unwrap_err().to_string();
        assert!(e.contains("child.toml") && e.contains("line 4") && e.contains('c'), "{e}");
        std::fs::write(&base, "stepz = 5\n").unwrap();
        std::fs::write(&child, "extends = \"base.toml\"\n").unwrap();
        let e = load_toml::<Demo>(&child).unwrap_err().to_string();
        assert!(e.contains("base.toml") && e.contains("stepz"), "{e}");

        std::fs::write(&base, "extends = \"child.toml\"\n").unwrap();
        let e = load_toml::<Demo>(&child).unwrap_err().to_string();
        assert!(e.contains("loops"), "{e}");
        std::fs::write(&child, "extends = \"missing.toml\"\n").unwrap();
        let e = load_toml::<Demo>(&child).unwrap_err().to_string();
        assert!(e.contains("missing.toml") && e.contains("does not exist"), "{e}");
        std::fs::write(&child, "extends = 3\n").unwrap();
        let e = load_toml::<Demo>(&child).unwrap_err().to_string();
        assert!(e.contains("`extends`") && e.contains("in quotes"), "{e}");
        // An `extends` inside a table is that table's (unknown) key, named with its line; it
        // once gave a bare "invalid config" (found by fuzzing).
        std::fs::write(&base, "steps = 5\n").unwrap();
        std::fs::write(&child, "extends = \"base.toml\"\n[inner]\na = 1\nextends = \"base.toml\"\n").unwrap();
        let e = load_toml::<Demo>(&child).unwrap_err().to_string();
        assert!(e.contains("child.toml") && e.contains("line 4") && e.contains("extends"), "{e}");
    }

    #[test]
    fn non_finite_numbers_are_refused_naming_file_and_key() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("base.toml");
        let child = dir.path().join("child.toml");
        std::fs::write(&base, "steps = 5\n[inner]\na = 1\n").unwrap();
        for (text, key, shown) in [
            ("[inner]\nx = nan\n", "inner.x", "NaN"),
            ("w = [1.0, -inf]\n", "w[1]", "-inf"),
            ("z = +inf\n", "z", "inf"),
        ] {
            std::fs::write(&child, format!("extends = \"base.toml\"\n{text}")).unwrap();
            // The non-finite check comes before the struct's, so even an unknown key is named for it.
            let e = load_toml::<Demo>(&child).unwrap_err().to_string();
            assert!(e.contains("child.toml") && e.contains(&format!("`{key}`")) && e.contains(shown), "{text}: {e}");
        }
        let t: toml::Table = toml::from_str("a = 1.5\n[b]\nc = [2.0, 3]").unwrap();
        assert_eq!(first_non_finite(&t), None);
    }

    #[test]
    fn resume_rules_name_the_changed_field() {
        let a = Demo { steps: 1, name: "x".into(), inner: Inner { a: 1, b: 2 } };
        let mut b = a.clone();
        b.steps = 9;
        assert!(forbidden_changes(&a, &b).is_empty());
        b.inner.b = 3;
        assert_eq!(changed_fields(&a, &b), ["inner.b", "steps"]);
        assert_eq!(forbidden_changes(&a, &b), ["inner.b"]);
    }
}
