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

/// Median GFLOP/s of a `[10, 256, 256]²` batched matmul in `kind` (the critic ensemble's
/// hidden layer at batch 256), over 15 calls after 3 untimed ones: a few milliseconds where
/// the kind is native. Past 0.3 s it stops at the first timed call: without AMX a bf16 call
/// is emulated and takes about 0.3 s, which 18 of would make the doctor slow.
fn bmm_gflops(kind: tch::Kind) -> f64 {
    let a = tch::Tensor::randn([10, 256, 256], (tch::Kind::Float, tch::Device::Cpu)).to_kind(kind);
    let (start, budget) = (std::time::Instant::now(), std::time::Duration::from_millis(300));
    let mut times = Vec::new();
    for call in 0..18 {
        let timed = call >= 3 || start.elapsed() > budget;
        let t = std::time::Instant::now();
        let _ = a.bmm(&a);
        if timed {
            times.push(t.elapsed().as_secs_f64());
        }
        if timed && start.elapsed() > budget {
            break;
        }
    }
    times.sort_by(f64::total_cmp);
    2.0 * 10.0 * 256f64.powi(3) / times[times.len() / 2] / 1e9
}

/// Whether `precision = "bf16"` runs on AMX here, and what a bf16 matmul gains over fp32.
fn bf16_report() -> serde_json::Value {
    let amx = mosaud_nn::precision::amx_bf16_available();
    let (fp32, bf16) = (bmm_gflops(tch::Kind::Float), bmm_gflops(tch::Kind::BFloat16));
    json!({"amx_bf16": amx, "fp32_bmm_gflops": fp32.round(), "bf16_bmm_gflops": bf16.round()})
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
        "bf16": bf16_report(),
    });
    if args.json {
        println!("{report}");
    } else {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(())
}
