//! `cargo xtask setup`: everything the build needs, inside the project folder.
//!
//! Each step first checks whether its result is already in place and does nothing if so, so a
//! second run only verifies (a few seconds) and changes nothing. Every step is safe to
//! interrupt: the venv is repaired by re-running pip, the asset folder is extracted to a
//! `.partial` folder and renamed only after its checksums pass, and links are replaced by
//! rename.

use crate::paths::{self, Layout};
use anyhow::{Context, Result, bail};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[derive(clap::Args)]
pub struct SetupArgs {
    /// Python interpreter used to create the venv (3.10 or newer). Defaults to $MOSAUD_PYTHON,
    /// then `python3`.
    #[arg(long)]
    python: Option<PathBuf>,
}

pub fn run(args: &SetupArgs) -> Result<()> {
    let start = Instant::now();
    let l = Layout::new();
    fs::create_dir_all(&l.deps).with_context(|| format!("cannot create {}", l.deps.display()))?;
    let mut changed = Vec::new();

    if ensure_venv(&l, args)? {
        changed.push("venv");
    }
    if ensure_packages(&l)? {
        changed.push("python packages");
    }
    if ensure_assets(&l)? {
        changed.push("kitchen assets");
    }
    if ensure_links(&l)? {
        changed.push("library links");
    }
    let secs = start.elapsed().as_secs_f64();
    if changed.is_empty() {
        println!("setup: everything already in place, nothing changed ({secs:.1} s)");
    } else {
        println!("setup: done in {secs:.1} s (changed: {})", changed.join(", "));
        println!("       next: `cargo build`, `cargo test`, or `cargo xtask doctor` to check");
    }
    Ok(())
}

fn python_for_venv(args: &SetupArgs) -> PathBuf {
    args.python
        .clone()
        .or_else(|| std::env::var_os("MOSAUD_PYTHON").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("python3"))
}

fn ensure_venv(l: &Layout, args: &SetupArgs) -> Result<bool> {
    let py = l.venv_python();
    if py.exists() && Command::new(&py).arg("-c").arg("pass").output().is_ok_and(|o| o.status.success()) {
        println!("[1/4] venv {}: ok", rel(l, &l.venv));
        return Ok(false);
    }
    let base = python_for_venv(args);
    let out =
        Command::new(&base).args(["-c", "import sys; print('%d.%d' % sys.version_info[:2])"]).output().with_context(
            || format!("cannot run `{}`: install Python 3.10+ or pass --python /path/to/python3", base.display()),
        )?;
    let version = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let (major, minor) = version
        .split_once('.')
        .and_then(|(a, b)| Some((a.parse::<u32>().ok()?, b.parse::<u32>().ok()?)))
        .unwrap_or((0, 0));
    if (major, minor) < (3, 10) {
        bail!(
            "`{}` is Python {version}; torch {} needs 3.10 or newer: pass --python or set MOSAUD_PYTHON",
            base.display(),
            paths::TORCH_VERSION
        );
    }
    println!("[1/4] venv {}: creating with {} (Python {version})", rel(l, &l.venv), base.display());
    if l.venv.exists() {
        // A broken venv (e.g. interrupted creation, or its Python was removed): start over.
        fs::remove_dir_all(&l.venv).with_context(|| format!("cannot remove broken venv {}", l.venv.display()))?;
    }
    let status = Command::new(&base).args(["-m", "venv"]).arg(&l.venv).status()?;
    if !status.success() {
        bail!(
            "`{} -m venv {}` failed: on Debian/Ubuntu install the venv module (`apt-get install python3-venv`) and re-run",
            base.display(),
            l.venv.display()
        );
    }
    Ok(true)
}

fn ensure_packages(l: &Layout) -> Result<bool> {
    let missing: Vec<String> =
        paths::PIP_PACKAGES.iter().filter(|(n, v)| !l.has_package(n, v)).map(|(n, v)| format!("{n}=={v}")).collect();
    let all: Vec<String> = paths::PIP_PACKAGES.iter().map(|(n, v)| format!("{n}=={v}")).collect();
    if missing.is_empty() {
        println!("[2/4] python packages {}: ok", all.join(" "));
        return Ok(false);
    }
    println!(
        "[2/4] python packages: installing {} (torch with its CUDA libraries is about 5.5 GB; allow a few minutes)",
        missing.join(" ")
    );
    let status = Command::new(l.venv_python())
        .args(["-m", "pip", "install", "--disable-pip-version-check", "--no-input"])
        .args(&all)
        .status()
        .context("cannot run pip in the venv")?;
    if !status.success() {
        bail!(
            "pip could not install {}: check that the Python package index is reachable (or PIP_INDEX_URL), then re-run `cargo xtask setup`",
            missing.join(" ")
        );
    }
    for (n, v) in paths::PIP_PACKAGES {
        if !l.has_package(n, v) {
            bail!(
                "after pip install, {n}=={v} is still not in {} (found {:?}); remove .venv and re-run `cargo xtask setup`",
                l.venv.display(),
                l.installed_versions(n)
            );
        }
    }
    Ok(true)
}

fn ensure_assets(l: &Layout) -> Result<bool> {
    if let Ok(n) = paths::verify_assets(&l.assets) {
        println!("[3/4] kitchen assets {}: ok ({n} files verified)", rel(l, &l.assets));
        return Ok(false);
    }
    let wheel = ensure_wheel(l)?;
    println!("[3/4] kitchen assets: extracting {} from {}", mosaud_assets::PREFIX_IN_WHEEL, rel(l, &wheel));
    let partial = l.deps.join("kitchen_franka.partial");
    if partial.exists() {
        fs::remove_dir_all(&partial)?;
    }
    let file = fs::File::open(&wheel)?;
    let mut zip = zip::ZipArchive::new(file)
        .with_context(|| format!("{} is not a readable wheel; delete it and re-run", wheel.display()))?;
    let mut extracted = 0usize;
    for i in 0..zip.len() {
        let mut entry = zip.by_index(i)?;
        let Some(rel_path) = entry.name().strip_prefix(mosaud_assets::PREFIX_IN_WHEEL).map(str::to_string) else {
            continue;
        };
        if entry.is_dir() || rel_path.is_empty() {
            continue;
        }
        // enclosed_name guards against `..` in archive paths.
        if entry.enclosed_name().is_none() {
            bail!("{} holds an unsafe path `{}`", wheel.display(), entry.name());
        }
        let dst = partial.join(&rel_path);
        fs::create_dir_all(dst.parent().unwrap())?;
        let mut out = fs::File::create(&dst)?;
        std::io::copy(&mut entry, &mut out)?;
        extracted += 1;
    }
    let n = paths::verify_assets(&partial)
        .map_err(|e| anyhow::anyhow!("extracted assets do not match the manifest: {e}"))?;
    if extracted != n {
        bail!("the wheel holds {extracted} asset files, the manifest {n}: wrong wheel?");
    }
    if l.assets.exists() {
        fs::remove_dir_all(&l.assets)?;
    }
    fs::rename(&partial, &l.assets)?;
    println!("      {n} files verified");
    Ok(true)
}

fn ensure_wheel(l: &Layout) -> Result<PathBuf> {
    let wheel = l.wheels.join(mosaud_assets::WHEEL_FILE);
    if wheel.exists() && mosaud_assets::sha256_file(&wheel)? == mosaud_assets::WHEEL_SHA256 {
        return Ok(wheel);
    }
    fs::create_dir_all(&l.wheels)?;
    println!("      downloading {} (no dependencies)", mosaud_assets::WHEEL_REQUIREMENT);
    let status = Command::new(l.venv_python())
        .args(["-m", "pip", "download", "--disable-pip-version-check", "--no-input", "--no-deps", "--quiet", "-d"])
        .arg(&l.wheels)
        .arg(mosaud_assets::WHEEL_REQUIREMENT)
        .status()?;
    if !status.success() || !wheel.exists() {
        bail!(
            "pip could not download {}: check that the Python package index is reachable",
            mosaud_assets::WHEEL_REQUIREMENT
        );
    }
    let got = mosaud_assets::sha256_file(&wheel)?;
    if got != mosaud_assets::WHEEL_SHA256 {
        fs::remove_file(&wheel)?;
        bail!(
            "{} has sha256 {got}, expected {}; it was removed, re-run to download again",
            wheel.display(),
            mosaud_assets::WHEEL_SHA256
        );
    }
    Ok(wheel)
}

/// `.deps/libtorch` → the venv's torch package; `.deps/mujoco/libmujoco.so{,.3.17.0}` → the
/// wheel's versioned library (mujoco-rs wants a folder holding `libmujoco.so`; the linked
/// binary asks for the versioned name).
fn ensure_links(l: &Layout) -> Result<bool> {
    let sp = l.site_packages().context("the venv has no site-packages; re-run `cargo xtask setup`")?;
    let torch = sp.join("torch");
    let mujoco_lib = sp.join("mujoco").join(format!("libmujoco.so.{}", paths::MUJOCO_VERSION));
    if !torch.join("lib").join("libtorch_cpu.so").exists() {
        bail!("{} has no lib/libtorch_cpu.so: remove .venv and re-run `cargo xtask setup`", torch.display());
    }
    if !mujoco_lib.exists() {
        bail!("{} is missing: remove .venv and re-run `cargo xtask setup`", mujoco_lib.display());
    }
    fs::create_dir_all(&l.mujoco_dir)?;
    let mut changed = false;
    changed |= link(&l.libtorch_link, &relative_to(&torch, l.libtorch_link.parent().unwrap()))?;
    for name in ["libmujoco.so".to_string(), format!("libmujoco.so.{}", paths::MUJOCO_VERSION)] {
        let at = l.mujoco_dir.join(name);
        changed |= link(&at, &relative_to(&mujoco_lib, &l.mujoco_dir))?;
    }
    println!(
        "[4/4] links {} and {}: {}",
        rel(l, &l.libtorch_link),
        rel(l, &l.mujoco_dir),
        if changed { "created" } else { "ok" }
    );
    Ok(changed)
}

/// Points `at` to `target`; returns whether anything changed.
fn link(at: &Path, target: &Path) -> Result<bool> {
    if fs::read_link(at).is_ok_and(|t| t == target) {
        return Ok(false);
    }
    let tmp = at.with_extension("partial-link");
    let _ = fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp)?;
    if at.is_dir() && fs::symlink_metadata(at)?.file_type().is_dir() {
        fs::remove_dir_all(at)?;
    }
    fs::rename(&tmp, at).with_context(|| format!("cannot create link {}", at.display()))?;
    Ok(true)
}

/// `target` expressed relative to folder `from` (both under the repository root), so the
/// project folder can be moved without breaking links.
fn relative_to(target: &Path, from: &Path) -> PathBuf {
    let t: Vec<_> = target.components().collect();
    let f: Vec<_> = from.components().collect();
    let common = t.iter().zip(&f).take_while(|(a, b)| a == b).count();
    let mut p = PathBuf::new();
    for _ in common..f.len() {
        p.push("..");
    }
    for c in &t[common..] {
        p.push(c);
    }
    p
}

fn rel(l: &Layout, p: &Path) -> String {
    p.strip_prefix(&l.root).unwrap_or(p).display().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths() {
        let r = relative_to(Path::new("/r/.venv/lib/site/torch"), Path::new("/r/.deps"));
        assert_eq!(r, PathBuf::from("../.venv/lib/site/torch"));
        let r = relative_to(Path::new("/r/.venv/m/libmujoco.so.3"), Path::new("/r/.deps/mujoco"));
        assert_eq!(r, PathBuf::from("../../.venv/m/libmujoco.so.3"));
    }
}
