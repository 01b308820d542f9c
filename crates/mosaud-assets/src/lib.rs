//! # mosaud-assets
//!
//! What the kitchen asset folder must be, in one place for both its users: `cargo xtask
//! setup` (which extracts and checks it, before libtorch or MuJoCo are installed) and
//! `mosaud-env` (which refuses to load an altered folder).
//!
//! The folder is `gymnasium_robotics/envs/assets/kitchen_franka/` of the
//! `gymnasium-robotics==1.4.2` wheel (`kitchen-env.md` §11): 80 files, listed with their
//! SHA-256 in `kitchen_assets.sha256` beside this crate's manifest.

pub use mosaud_base::hash::sha256_file;
use std::path::Path;

/// `sha256  relative/path` lines for every file of the asset folder.
pub const KITCHEN_ASSET_MANIFEST: &str = include_str!("../kitchen_assets.sha256");
/// The wheel the assets come from.
pub const WHEEL_FILE: &str = "gymnasium_robotics-1.4.2-py3-none-any.whl";
/// pip requirement that downloads [`WHEEL_FILE`].
pub const WHEEL_REQUIREMENT: &str = "gymnasium-robotics==1.4.2";
/// SHA-256 of [`WHEEL_FILE`].
pub const WHEEL_SHA256: &str = "a1743530431cb377e6b3b956d284bc96436fc68bac1648ef205054c178e7dc4b";
/// The asset folder's path inside the wheel.
pub const PREFIX_IN_WHEEL: &str = "gymnasium_robotics/envs/assets/kitchen_franka/";

/// The manifest as (relative path, hex SHA-256) pairs.
pub fn manifest_entries() -> Vec<(&'static str, &'static str)> {
    KITCHEN_ASSET_MANIFEST
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let (hash, path) = l.split_once("  ").expect("manifest lines are `hash  path`");
            (path, hash)
        })
        .collect()
}

/// SHA-256 of the manifest itself: one fingerprint for the whole asset folder.
pub fn fingerprint() -> String {
    mosaud_base::hash::sha256_hex(KITCHEN_ASSET_MANIFEST.as_bytes())
}

/// Checks that every manifest file exists under `root` with its recorded hash; returns the
/// number of files checked, or what is wrong (naming the file, relative to `root`).
pub fn verify(root: &Path) -> Result<usize, String> {
    if !root.is_dir() {
        return Err("the folder does not exist".into());
    }
    let entries = manifest_entries();
    for (rel, want) in &entries {
        match sha256_file(&root.join(rel)) {
            Ok(got) if got == *want => {}
            Ok(got) => return Err(format!("`{rel}` was altered (sha256 {got}, expected {want})")),
            Err(e) => return Err(format!("cannot read `{rel}` ({e})")),
        }
    }
    Ok(entries.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manifest_has_all_80_files() {
        let e = manifest_entries();
        assert_eq!(e.len(), 80);
        assert!(e.iter().any(|(p, _)| *p == "kitchen_assets/kitchen_env_model.xml"));
        assert!(e.iter().all(|(_, h)| h.len() == 64 && h.bytes().all(|b| b.is_ascii_hexdigit())));
        assert_eq!(fingerprint().len(), 64);
    }

    #[test]
    fn verify_names_the_missing_file() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(verify(&dir.path().join("nope")).unwrap_err(), "the folder does not exist");
        let e = verify(dir.path()).unwrap_err();
        assert!(e.starts_with("cannot read `") && e.contains(manifest_entries()[0].0), "{e}");
    }
}
