//! Where set-up puts things, and the pinned versions. One place, so setup and doctor agree.

use std::path::{Path, PathBuf};

/// Pinned Python packages: torch must equal tch 0.27's libtorch, mujoco mujoco-rs 7's.
pub const TORCH_VERSION: &str = "2.15.0";
pub const MUJOCO_VERSION: &str = "3.17.0";
pub const PIP_PACKAGES: [(&str, &str); 4] =
    [("torch", TORCH_VERSION), ("mujoco", MUJOCO_VERSION), ("numpy", "2.4.6"), ("h5py", "3.16.0")];

/// The wheel the kitchen assets come from, and its SHA-256 (`kitchen-env.md` §11).
pub const ROBOTICS_WHEEL: &str = "gymnasium_robotics-1.4.2-py3-none-any.whl";
pub const ROBOTICS_REQUIREMENT: &str = "gymnasium-robotics==1.4.2";
pub const ROBOTICS_WHEEL_SHA256: &str = "a1743530431cb377e6b3b956d284bc96436fc68bac1648ef205054c178e7dc4b";
pub const ASSET_PREFIX_IN_WHEEL: &str = "gymnasium_robotics/envs/assets/kitchen_franka/";

/// The kitchen asset manifest, shared with mosaud-env.
pub const ASSET_MANIFEST: &str = include_str!("../../crates/mosaud-env/kitchen_assets.sha256");

pub fn manifest() -> Vec<(&'static str, &'static str)> {
    ASSET_MANIFEST
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let (hash, path) = l.split_once("  ").expect("manifest lines are `hash  path`");
            (path, hash)
        })
        .collect()
}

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

/// Streams a file through SHA-256.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    use sha2::{Digest, Sha256};
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    std::io::copy(&mut f, &mut h)?;
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// Checks the asset folder against the manifest; `Err` says which file is wrong.
pub fn verify_assets(dir: &Path) -> Result<usize, String> {
    if !dir.is_dir() {
        return Err(format!("{} does not exist", dir.display()));
    }
    let entries = manifest();
    for (rel, want) in &entries {
        let p = dir.join(rel);
        match sha256_file(&p) {
            Ok(got) if got == *want => {}
            Ok(got) => return Err(format!("{} was altered (sha256 {got}, expected {want})", p.display())),
            Err(e) => return Err(format!("cannot read {} ({e})", p.display())),
        }
    }
    Ok(entries.len())
}
