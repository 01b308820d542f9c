//! `--emit slurm DIR`: the grid written as Slurm job arrays instead of run here.

use super::{EMITTERS, Figure1Args, adopt, grid_spec};
use anyhow::{Result, bail};
use mosaud_grid::shell::quote;
use mosaud_grid::slurm::Stage;
use mosaud_grid::states::STATES_DIR;
use mosaud_grid::{SlurmOptions, expand};
use std::path::Path;

/// `--emit slurm DIR`: the scripts, with absolute paths (a cluster runs them from elsewhere).
pub(super) fn emit_scripts(args: &Figure1Args, root: &Path, cwd: &Path, emitter: &str, dir: &Path) -> Result<()> {
    if !EMITTERS.contains(&emitter) {
        bail!("--emit `{emitter}` is not known: use {} (as in `--emit slurm DIR`)", EMITTERS.join(", "));
    }
    if args.dry_run {
        bail!("--emit and --dry-run do not go together: --emit runs nothing already");
    }
    if args.jobs.is_some() {
        bail!("--jobs is for the local runner; with --emit slurm, Slurm decides how many tasks run at once");
    }
    if args.prepare_only {
        bail!("--prepare-only is for the local runner; with --emit slurm the stages run in order already");
    }
    if args.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let out = cwd.join(&args.out);
    let mut spec = grid_spec(args, out.clone(), &out)?;
    spec.config_dir = root.join("configs");
    let plan = expand(&spec)?;
    if let Some(record) = &args.adopt {
        adopt(&plan, &cwd.join(record), root, false)?;
    }
    let mosaud = match &args.mosaud {
        Some(p) => cwd.join(p),
        None => root.join("target/release/mosaud"),
    };
    let opts = SlurmOptions { dir: cwd.join(dir), mosaud, workdir: root.to_path_buf() };
    let e = mosaud_grid::emit(&plan, &opts)?;
    println!("wrote {} stage scripts, lib.sh and submit.sh into {}:", e.stages.len(), e.dir.display());
    for st in &e.stages {
        let what = match st.stage {
            Stage::Step(_) => format!("{} array tasks", st.steps.len()),
            Stage::Collect => "one job: mosaud figure".into(),
        };
        println!("  {:<9} {} ({what})", st.stage.name(), st.script.display());
    }
    println!(
        "manifest: {}; each task writes {}/<step>.json",
        e.manifest.display(),
        spec.out.join(STATES_DIR).display()
    );
    println!(
        "submit with:
  {}",
        quote(&e.submit.to_string_lossy())
    );
    println!("(extra sbatch options go after it, e.g. --partition=NAME --account=NAME)");
    Ok(())
}
