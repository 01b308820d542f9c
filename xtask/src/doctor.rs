//! `cargo xtask doctor`: is the installation complete and consistent?
//!
//! File-level checks run here (they need no libtorch or MuJoCo); then the `mosaud doctor`
//! probe is built and run, which reports what the *linked* libraries say about themselves.

use crate::paths::{self, Layout};
use anyhow::Result;
use serde_json::{Value, json};
use std::path::PathBuf;
use std::process::Command;

#[derive(clap::Args)]
pub struct DoctorArgs {
    /// Print the report as one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Cargo profile to build the runtime probe with (`--probe` runs a built one instead).
    #[arg(long, default_value = "dev")]
    profile: String,
    /// Run this `mosaud` binary as the runtime probe instead of building one (e.g. the one
    /// `cargo test` built: a `cargo run -p mosaud-cli` after `cargo test --workspace`
    /// resolves other dependency features and recompiles half the workspace).
    #[arg(long, value_name = "PATH", conflicts_with = "profile")]
    probe: Option<PathBuf>,
}

struct Check {
    name: &'static str,
    ok: bool,
    detail: String,
    fix: Option<String>,
}

const FIX_SETUP: &str = "run `cargo xtask setup`";

pub fn run(args: &DoctorArgs) -> Result<()> {
    let l = Layout::new();
    let mut checks = Vec::new();

    let py = l.venv_python();
    checks.push(Check { name: "venv", ok: py.exists(), detail: py.display().to_string(), fix: Some(FIX_SETUP.into()) });
    for (name, version) in [("torch", paths::TORCH_VERSION), ("mujoco", paths::MUJOCO_VERSION)] {
        let ok = l.has_package(name, version);
        let found = l.installed_versions(name);
        checks.push(Check {
            name: if name == "torch" { "python torch" } else { "python mujoco" },
            ok,
            detail: format!(
                "want {version}, found {}",
                if found.is_empty() { "none".into() } else { found.join(", ") }
            ),
            fix: Some(if found.is_empty() {
                FIX_SETUP.into()
            } else {
                format!("{FIX_SETUP} (it installs {name}=={version} into the venv)")
            }),
        });
    }

    let libtorch = env_path("LIBTORCH", l.libtorch_link.clone());
    let torch_version = mosaud_base::torch_version::torch_version_at(&libtorch);
    let lib_ok = libtorch.join("lib").join("libtorch_cpu.so").exists();
    checks.push(Check {
        name: "libtorch",
        ok: lib_ok
            && torch_version.as_deref().is_some_and(|v| mosaud_base::torch_version::release(v) == paths::TORCH_VERSION),
        detail: format!("{} (version {})", libtorch.display(), torch_version.as_deref().unwrap_or("unknown")),
        fix: Some(format!("{FIX_SETUP}; LIBTORCH must name a libtorch {} folder", paths::TORCH_VERSION)),
    });
    let mujoco_dir = env_path("MUJOCO_DYNAMIC_LINK_DIR", l.mujoco_dir.clone());
    checks.push(Check {
        name: "libmujoco",
        ok: mujoco_dir.join("libmujoco.so").exists(),
        detail: mujoco_dir.join("libmujoco.so").display().to_string(),
        fix: Some(format!("{FIX_SETUP}; MUJOCO_DYNAMIC_LINK_DIR must name a folder holding libmujoco.so")),
    });
    let assets = env_path("MOSAUD_ASSETS", l.assets.clone());
    let asset_check = paths::verify_assets(&assets);
    let fingerprint = mosaud_assets::fingerprint();
    checks.push(Check {
        name: "kitchen assets",
        ok: asset_check.is_ok(),
        detail: match &asset_check {
            Ok(n) => format!("{} ({n} files, manifest sha256 {})", assets.display(), &fingerprint[..16]),
            Err(e) => e.clone(),
        },
        fix: Some(format!("{FIX_SETUP} (it re-extracts the folder); or unset MOSAUD_ASSETS")),
    });

    // The runtime probe only makes sense when the files are there.
    let files_ok = checks.iter().all(|c| c.ok);
    let probe = if files_ok { Some(run_probe(&l, args)) } else { None };
    let mut probe_json = Value::Null;
    match &probe {
        None => checks.push(Check {
            name: "runtime probe",
            ok: false,
            detail: "skipped: fix the checks above first".into(),
            fix: Some(FIX_SETUP.into()),
        }),
        Some(Err(e)) => checks.push(Check {
            name: "runtime probe",
            ok: false,
            detail: e.clone(),
            fix: Some("run `cargo run -p mosaud-cli -- doctor` to see the full error; then `cargo xtask setup`".into()),
        }),
        Some(Ok(v)) => {
            probe_json = v.clone();
            let linked_torch = v["libtorch_version"].as_str().unwrap_or("?");
            checks.push(Check {
                name: "linked libtorch",
                ok: linked_torch.split('+').next() == Some(paths::TORCH_VERSION) && v["tensor_check"] == json!(true),
                detail: format!("{linked_torch} at {}", v["libtorch_path"].as_str().unwrap_or("?")),
                fix: Some(
                    "`cargo clean -p torch-sys` then `cargo xtask setup` (the build linked another libtorch)".into(),
                ),
            });
            let linked_mj = v["mujoco_version"].as_str().unwrap_or("?");
            checks.push(Check {
                name: "linked MuJoCo",
                ok: linked_mj == paths::MUJOCO_VERSION,
                detail: linked_mj.to_string(),
                fix: Some("`cargo clean -p mujoco-rs` then `cargo xtask setup`".into()),
            });
            let k = &v["kitchen"];
            checks.push(Check {
                name: "kitchen model",
                ok: k["nq"] == json!(30) && k["nv"] == json!(29) && k["nu"] == json!(9),
                detail: format!("nq {} nv {} nu {}", k["nq"], k["nv"], k["nu"]),
                fix: Some(format!("{FIX_SETUP} (the asset folder is not the gymnasium-robotics 1.4.2 kitchen)")),
            });
        }
    }

    checks.push(headless_rendering());

    let ok = checks.iter().all(|c| c.ok);
    if args.json {
        let list: Vec<Value> = checks
            .iter()
            .map(|c| json!({"name": c.name, "ok": c.ok, "detail": c.detail, "fix": if c.ok { Value::Null } else { json!(c.fix) }}))
            .collect();
        println!("{}", json!({"ok": ok, "checks": list, "runtime": probe_json}));
    } else {
        for c in &checks {
            println!("{} {:<16} {}", if c.ok { "ok  " } else { "FAIL" }, c.name, c.detail);
            if !c.ok
                && let Some(fix) = &c.fix
            {
                println!("     {:<16} fix: {fix}", "");
            }
        }
        if let Some(Ok(v)) = &probe {
            println!(
                "     threads          torch intra-op {}, inter-op {}, cores {}; MKL {}",
                v["torch_threads"], v["torch_interop_threads"], v["cores"], v["mkl"]
            );
            let b = &v["bf16"];
            let (fp32, bf16) =
                (b["fp32_bmm_gflops"].as_f64().unwrap_or(0.0), b["bf16_bmm_gflops"].as_f64().unwrap_or(0.0));
            println!(
                "     bf16             {}",
                if b["amx_bf16"] == json!(true) {
                    format!(
                        "AMX-BF16: a [10,256,256] batched matmul runs at {bf16:.0} GFLOP/s in bf16, {fp32:.0} in fp32 ({:.1}×): `precision = \"bf16\"` runs on it (docs/precision.md)",
                        bf16 / fp32.max(1.0)
                    )
                } else {
                    format!(
                        "no AMX-BF16 units: `precision = \"bf16\"` runs as fp32 (emulated bf16 matmuls: {bf16:.0} GFLOP/s against {fp32:.0} in fp32)"
                    )
                }
            );
            println!(
                "     CUDA             {}",
                if v["cuda_available"] == json!(true) {
                    format!("usable ({} device(s))", v["cuda_devices"])
                } else {
                    "not usable (CPU only)".into()
                }
            );
        }
        println!(
            "{}",
            if ok { "doctor: all checks passed" } else { "doctor: some checks failed (see fix lines above)" }
        );
    }
    if !ok {
        std::process::exit(2);
    }
    Ok(())
}

/// The one line that installs what headless rendering needs (`mosaud render`,
/// `online.video_every`); the same as `mosaud_render::egl::INSTALL`.
pub const RENDER_INSTALL: &str = "apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri";

/// Mesa's software rendering through EGL: glvnd's EGL loader, Mesa's EGL driver and the
/// software rasteriser. The same files `mosaud_render::egl::check_libraries` loads (this
/// crate builds before MuJoCo, so it only looks for them).
fn headless_rendering() -> Check {
    let triple = format!("{}-linux-gnu", std::env::consts::ARCH);
    let mut lib_dirs: Vec<PathBuf> =
        std::env::var_os("LD_LIBRARY_PATH").map(|p| std::env::split_paths(&p).collect()).unwrap_or_default();
    for d in [format!("/usr/lib/{triple}"), format!("/lib/{triple}"), "/usr/lib64".into(), "/usr/lib".into()] {
        lib_dirs.push(PathBuf::from(d));
    }
    let mut dri_dirs: Vec<PathBuf> =
        std::env::var_os("LIBGL_DRIVERS_PATH").map(|p| std::env::split_paths(&p).collect()).unwrap_or_default();
    dri_dirs.extend(lib_dirs.iter().map(|d| d.join("dri")));
    headless_rendering_in(&lib_dirs, &dri_dirs)
}

/// [`headless_rendering`] looking in the given library and DRI driver folders.
fn headless_rendering_in(lib_dirs: &[PathBuf], dri_dirs: &[PathBuf]) -> Check {
    let wanted = [
        ("libEGL.so.1", "libegl1", lib_dirs),
        ("libEGL_mesa.so.0", "libegl-mesa0", lib_dirs),
        ("swrast_dri.so", "libgl1-mesa-dri", dri_dirs),
    ];
    let missing: Vec<String> = wanted
        .iter()
        .filter(|(file, _, dirs)| !dirs.iter().any(|d| d.join(file).exists()))
        .map(|(file, package, _)| format!("{file} (Debian {package})"))
        .collect();
    Check {
        name: "headless render",
        ok: missing.is_empty(),
        detail: if missing.is_empty() {
            "EGL with Mesa's software renderer (libEGL.so.1, libEGL_mesa.so.0, swrast_dri.so)".into()
        } else {
            format!("missing {}: `mosaud render` and `online.video_every` cannot draw", missing.join(", "))
        },
        fix: Some(RENDER_INSTALL.into()),
    }
}

fn env_path(var: &str, default: PathBuf) -> PathBuf {
    std::env::var_os(var).map(PathBuf::from).unwrap_or(default)
}

/// Builds (unless `--probe` names a binary) and runs `mosaud doctor --json` (the first
/// build compiles tch: a few minutes).
fn run_probe(l: &Layout, args: &DoctorArgs) -> Result<Value, String> {
    let out = match &args.probe {
        Some(bin) => {
            if !bin.is_file() {
                return Err(format!(
                    "--probe {}: no such file; build it with `cargo build --bin mosaud`",
                    bin.display()
                ));
            }
            eprintln!("doctor: running the runtime probe `{} doctor --json`...", bin.display());
            Command::new(bin).args(["doctor", "--json"]).output()
        }
        None => {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            eprintln!("doctor: building and running the runtime probe (`mosaud doctor --json`)...");
            Command::new(cargo)
                .current_dir(&l.root)
                .args(["run", "--quiet", "--profile", &args.profile, "--package", "mosaud-cli", "--bin", "mosaud"])
                .args(["--", "doctor", "--json"])
                .output()
        }
    }
    .map_err(|e| format!("cannot run the probe: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().rev().take(8).collect();
        return Err(format!("probe failed: {}", tail.into_iter().rev().collect::<Vec<_>>().join(" | ")));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim()).map_err(|e| format!("probe printed no JSON ({e}): {text}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_render_libraries_are_named_with_the_install_line() {
        let c = headless_rendering_in(&[], &[]);
        assert!(!c.ok);
        for name in ["libEGL.so.1 (Debian libegl1)", "libEGL_mesa.so.0", "swrast_dri.so (Debian libgl1-mesa-dri)"] {
            assert!(c.detail.contains(name), "{}", c.detail);
        }
        assert_eq!(c.fix.as_deref(), Some(RENDER_INSTALL));
    }
}
