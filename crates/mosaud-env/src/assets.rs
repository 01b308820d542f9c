//! The kitchen asset folder: where it is and whether it is intact.
//!
//! `cargo xtask setup` extracts `gymnasium_robotics/envs/assets/kitchen_franka/` from the
//! gymnasium-robotics 1.4.2 wheel into `.deps/kitchen_franka` and checks it against
//! [`KITCHEN_ASSET_MANIFEST`] (80 files, SHA-256 each; crate `mosaud-assets`). The same manifest is checked here, so
//! an edited or partial folder is refused with the fix instead of loading a different model.

use mosaud_base::EnvError;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

pub use mosaud_assets::{KITCHEN_ASSET_MANIFEST, fingerprint as asset_fingerprint, manifest_entries};

/// A verified kitchen asset folder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AssetDir {
    pub root: PathBuf,
}

impl AssetDir {
    /// The folder from `MOSAUD_ASSETS` at run time, else the one the build saw (the
    /// project's `.deps/kitchen_franka`, set by `.cargo/config.toml`), verified.
    pub fn locate() -> Result<Self, EnvError> {
        let root = std::env::var_os("MOSAUD_ASSETS")
            .map(PathBuf::from)
            .or_else(|| option_env!("MOSAUD_ASSETS").map(PathBuf::from))
            .ok_or_else(|| EnvError::Assets {
                path: PathBuf::from("<unset>"),
                detail: "MOSAUD_ASSETS is not set and the build did not record an asset folder".into(),
            })?;
        Self::open(&root)
    }

    /// Verifies `root` against the manifest (hashed once per process and folder).
    pub fn open(root: &Path) -> Result<Self, EnvError> {
        static VERIFIED: OnceLock<Mutex<HashMap<PathBuf, ()>>> = OnceLock::new();
        let cache = VERIFIED.get_or_init(|| Mutex::new(HashMap::new()));
        let key = root.canonicalize().unwrap_or_else(|_| root.to_path_buf());
        if cache.lock().unwrap().contains_key(&key) {
            return Ok(Self { root: root.to_path_buf() });
        }
        verify(root)?;
        cache.lock().unwrap().insert(key, ());
        Ok(Self { root: root.to_path_buf() })
    }

    /// Path of a file inside the folder.
    pub fn file(&self, relative: &str) -> PathBuf {
        self.root.join(relative)
    }
}

/// Checks every manifest file exists with the recorded hash.
pub fn verify(root: &Path) -> Result<(), EnvError> {
    mosaud_assets::verify(root).map(|_| ()).map_err(|detail| EnvError::Assets { path: root.to_path_buf(), detail })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_and_altered_folders_are_refused_with_the_fix() {
        let dir = tempfile::tempdir().unwrap();
        let e = AssetDir::open(&dir.path().join("nope")).unwrap_err().to_string();
        assert!(e.contains("does not exist") && e.contains("cargo xtask setup"), "{e}");

        // A copy of the real folder with one byte changed.
        let real = AssetDir::locate().expect("run `cargo xtask setup` first");
        let copy = dir.path().join("kitchen_franka");
        for (rel, _) in manifest_entries() {
            let dst = copy.join(rel);
            std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
            std::fs::copy(real.file(rel), &dst).unwrap();
        }
        verify(&copy).unwrap();
        let xml = copy.join("franka_assets/actuator.xml");
        let mut text = std::fs::read_to_string(&xml).unwrap();
        text.push(' ');
        std::fs::write(&xml, text).unwrap();
        let e = verify(&copy).unwrap_err().to_string();
        assert!(e.contains("franka_assets/actuator.xml") && e.contains("altered"), "{e}");
    }
}
