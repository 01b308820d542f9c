//! Config loading: TOML into `serde` structs that reject unknown keys
//! (`#[serde(deny_unknown_fields)]` on every component struct).

use crate::error::ConfigError;
use serde::de::DeserializeOwned;
use std::path::Path;

/// Parses `text` (read from `path`, used in messages) into `T`.
pub fn parse_toml<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: path.to_path_buf(),
        // toml's message already carries the line, the column and the key path.
        message: e.to_string().trim_end().to_string(),
    })
}

/// Reads and parses a TOML config file.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
    parse_toml(path, &text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Demo {
        #[serde(default = "default_steps")]
        steps: usize,
    }
    fn default_steps() -> usize {
        10
    }

    #[test]
    fn defaults_and_unknown_keys() {
        let p = Path::new("configs/demo.toml");
        assert_eq!(parse_toml::<Demo>(p, "").unwrap(), Demo { steps: 10 });
        let e = parse_toml::<Demo>(p, "stepz = 3").unwrap_err().to_string();
        assert!(e.contains("configs/demo.toml") && e.contains("stepz"), "{e}");
        let e = load_toml::<Demo>(Path::new("/nonexistent/x.toml")).unwrap_err().to_string();
        assert!(e.contains("/nonexistent/x.toml"), "{e}");
    }
}
