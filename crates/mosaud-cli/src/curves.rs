//! `mosaud curves`: learning curves (eval return against env steps) of one or more runs as a
//! PNG, and their results table in markdown. Parses the flags; the work is `mosaud-plot`'s.

use anyhow::Result;
use clap::Args;
use mosaud_plot::{CurveSpec, RunSpec, draw_curves, load_groups, markdown_table};
use std::path::PathBuf;

/// Shown after the flags in `mosaud curves --help`.
const EXAMPLES: &str = "\
Examples:
  # one run, labelled SUPE (without =SUPE its label would be the folder's name, online)
  mosaud curves --run runs/kitchen-mixed/online=SUPE --out curves.png

  # three seeds of SUPE against a baseline, with the table also in a file
  mosaud curves --run runs/s0/online=SUPE --run runs/s1/online=SUPE --run runs/s2/online=SUPE \\
      --run runs/base/online=baseline --title \"kitchen-mixed\" --out plots/mixed.png --table plots/mixed.md";

#[derive(Args)]
#[command(after_help = EXAMPLES)]
pub struct CurvesArgs {
    /// A run folder (the one holding eval.csv, i.e. `online.out_dir`, e.g. runs/kitchen-mixed/online), optionally
    /// with a label: `--run runs/s0/online=SUPE`. Repeat the flag for more runs; runs with the same label form one
    /// group (e.g. three seeds), drawn in one colour with their mean as a thick line. Without `=LABEL` the label is
    /// the folder's name, so give labels when folder names repeat (`mosaud train` names every run folder `online`).
    #[arg(long = "run", value_name = "DIR[=LABEL]", required = true)]
    runs: Vec<RunSpec>,
    /// The PNG to write (its folder is created), e.g. `--out plots/kitchen-mixed.png`.
    #[arg(long, value_name = "FILE.png")]
    out: PathBuf,
    /// The title above the plot, e.g. `--title "kitchen-mixed, 3 seeds"`.
    #[arg(long, value_name = "TEXT", default_value = "eval return")]
    title: String,
    /// Also write the results table (final return, mean of the last 3 evals, area under the
    /// curve as a mean return, env steps to reach 1 / 2 / 3 tasks; mean ± std over each group's
    /// runs) to this markdown file, e.g. `--table plots/kitchen-mixed.md`; it is always printed to stdout.
    #[arg(long, value_name = "FILE.md")]
    table: Option<PathBuf>,
    /// Use only the evaluations up to this env step (e.g. the env step every run has reached),
    /// so that the table's area under the curve and final return compare equal spans.
    #[arg(long, value_name = "ENV_STEP")]
    until: Option<u64>,
}

pub fn run(args: &CurvesArgs) -> Result<()> {
    let mut groups = load_groups(&args.runs)?;
    if let Some(until) = args.until {
        for (_, points) in groups.iter_mut().flat_map(|g| g.runs.iter_mut()) {
            points.retain(|p| p.env_step <= until);
        }
    }
    let spec = CurveSpec::kitchen(args.title.clone(), groups.iter().map(|g| g.curves()).collect());
    draw_curves(&args.out, &spec)?;
    let table = markdown_table(&groups.iter().filter_map(|g| g.summary()).collect::<Vec<_>>());
    print!("{table}");
    if let Some(path) = &args.table {
        mosaud_base::atomic::atomic_write(path, table.as_bytes())?;
    }
    tracing::info!("wrote {}", args.out.display());
    Ok(())
}
