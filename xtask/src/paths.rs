//! Where set-up puts things, and the pinned versions. One place, so setup and doctor agree.

use std::path::{Path, PathBuf};

/// Pinned Python packages: torch must equal tch 0.27's libtorch, mujoco mujoco-rs 7's.
pub const TORCH_VERSION: &str = "2.15.0";
pub const MUJOCO_VERSION: &str = "3.17.0";
pub const PIP_PACKAGES: [(&str, &str); 4] =
    [("torch", TORCH_VERSION), ("mujoco", MUJOCO_VERSION), ("numpy", "2.4.6"), ("h5py", "3.16.0")];

/// Repository root (the xtask crate sits one level below it).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask has a parent").to_path_buf()
}

pub struct Layout {
    pub root: PathBuf,
    pub venv: PathBuf,
    pub deps: PathBuf,
    pub wheels: PathBuf,
    pub assets: PathBuf,
    pub libtorch_link: PathBuf,
    pub mujoco_dir: PathBuf,
}

impl Layout {
    pub fn new() -> Self {
        let root = root();
        let deps = root.join(".deps");
        Self {
            venv: root.join(".venv"),
            wheels: deps.join("wheels"),
            assets: deps.join("kitchen_franka"),
            libtorch_link: deps.join("libtorch"),
            mujoco_dir: deps.join("mujoco"),
            deps,
            root,
        }
    }

    pub fn venv_python(&self) -> PathBuf {
        self.venv.join("bin").join("python")
    }

    /// `.venv/lib/pythonX.Y/site-packages`, if the venv exists.
    pub fn site_packages(&self) -> Option<PathBuf> {
        let lib = self.venv.join("lib");
        let mut found: Vec<PathBuf> = std::fs::read_dir(&lib)
            .ok()?
            .filter_map(|e| e.ok())
            .map(|e| e.path().join("site-packages"))
            .filter(|p| p.is_dir())
            .collect();
        found.sort();
        found.pop()
    }

    /// Whether `name==version` is installed in the venv (by its dist-info folder).
    pub fn has_package(&self, name: &str, version: &str) -> bool {
        self.site_packages().is_some_and(|sp| sp.join(format!("{name}-{version}.dist-info")).is_dir())
    }

    /// Versions of `name` installed in the venv (for messages about mismatches).
    pub fn installed_versions(&self, name: &str) -> Vec<String> {
        let Some(sp) = self.site_packages() else { return vec![] };
        let prefix = format!("{name}-");
        let mut v: Vec<String> = std::fs::read_dir(sp)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .filter_map(|e| e.file_name().into_string().ok())
                    .filter_map(|n| n.strip_prefix(&prefix)?.strip_suffix(".dist-info").map(str::to_string))
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    }
}

/// Checks the asset folder against the manifest (crate `mosaud-assets`); `Err` names the
/// folder and the file that is wrong.
pub fn verify_assets(dir: &Path) -> Result<usize, String> {
    mosaud_assets::verify(dir).map_err(|e| format!("{}: {e}", dir.display()))
}
