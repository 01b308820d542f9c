//! Reading torch's `version.py` (`__version__ = '2.15.0+cpu'`), for `cargo xtask doctor`
//! and `mosaud doctor`. Plain file reading: no libtorch needed.

use std::path::Path;

/// The `__version__` string of `<torch_dir>/version.py`, or `None` if the file or the line
/// is missing.
pub fn torch_version_at(torch_dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(torch_dir.join("version.py")).ok()?;
    parse_version_py(&text)
}

/// The `__version__` value of a `version.py` text.
pub fn parse_version_py(text: &str) -> Option<String> {
    text.lines().find_map(|l| {
        let v = l.strip_prefix("__version__")?.trim_start().strip_prefix('=')?;
        Some(v.trim().trim_matches(['\'', '"']).to_string())
    })
}

/// The release without the local build tag: `2.15.0+cpu` → `2.15.0`.
pub fn release(version: &str) -> &str {
    version.split('+').next().unwrap_or(version)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_torch_version_files() {
        let text = "from typing import Optional\n__version__ = '2.15.0+cpu'\ndebug = False\n";
        assert_eq!(parse_version_py(text).as_deref(), Some("2.15.0+cpu"));
        assert_eq!(parse_version_py("__version__=\"2.1\"").as_deref(), Some("2.1"));
        assert_eq!(parse_version_py("version = 1"), None);
        assert_eq!(release("2.15.0+cpu"), "2.15.0");
        assert_eq!(release("2.15.0"), "2.15.0");
        assert_eq!(torch_version_at(Path::new("/nonexistent")), None);
    }
}
