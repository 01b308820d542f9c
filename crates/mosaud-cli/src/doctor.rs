//! `mosaud doctor`: what the linked libraries say about themselves.

use anyhow::Result;
use serde_json::json;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct DoctorArgs {
    /// Print one JSON object (what `cargo xtask doctor` reads).
    #[arg(long)]
    json: bool,
}

/// Folder of the libtorch that is actually mapped into this process.
fn loaded_libtorch_dir() -> Option<PathBuf> {
    let maps = std::fs::read_to_string("/proc/self/maps").ok()?;
    let line = maps.lines().find(|l| l.ends_with("/libtorch_cpu.so"))?;
    let path = PathBuf::from(line.split_whitespace().last()?);
    // <torch>/lib/libtorch_cpu.so → <torch>
    Some(path.parent()?.parent()?.to_path_buf())
}

pub fn run(args: &DoctorArgs) -> Result<()> {
    // A real computation first: it forces libtorch to load and proves it works.
    let a = tch::Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0]).view([2, 2]);
    let tensor_check = a.matmul(&a).sum(tch::Kind::Float).double_value(&[]) == 54.0;
    let torch_dir = loaded_libtorch_dir();
    let torch_version = torch_dir.as_deref().and_then(mosaud_base::torch_version::torch_version_at);

    let kitchen = match mosaud_env::AssetDir::locate().and_then(|a| mosaud_env::load_kitchen_model(&a)) {
        Ok(m) => {
            let f = m.ffi();
            json!({"nq": f.nq, "nv": f.nv, "nu": f.nu, "error": null})
        }
        Err(e) => json!({"nq": null, "nv": null, "nu": null, "error": e.to_string()}),
    };
    let report = json!({
        "libtorch_version": torch_version,
        "libtorch_path": torch_dir.map(|p| p.display().to_string()),
        "tensor_check": tensor_check,
        "mujoco_version": mosaud_env::mujoco_version(),
        "cuda_available": tch::Cuda::is_available(),
        "cuda_devices": tch::Cuda::device_count(),
        "torch_threads": tch::get_num_threads(),
        "torch_interop_threads": tch::get_num_interop_threads(),
        "mkl": tch::utils::has_mkl(),
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "kitchen": kitchen,
    });
    if args.json {
        println!("{report}");
    } else {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(())
}
