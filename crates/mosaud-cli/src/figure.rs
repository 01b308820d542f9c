//! `mosaud figure`: the paper's Figure 1 from the output folder of
//! `cargo xtask reproduce-figure1` (PNG, SVG and a markdown table). Parses the flags; the
//! work is `mosaud-plot`'s.

use anyhow::{Result, bail};
use clap::Args;
use mosaud_plot::figure::{Figure, draw_figure};
use mosaud_plot::figure_table::figure_table;
use mosaud_plot::grid_record::copy_grid_record;
use mosaud_plot::grid_runs::load_grid;
use std::path::{Path, PathBuf};

/// Shown after the flags in `mosaud figure --help`.
const EXAMPLES: &str = "\
What it draws: one panel per dataset (kitchen-mixed, kitchen-partial, kitchen-complete, as in the
paper), eval return (tasks completed, 0 to 4) against env steps. Per method the mean over its seeds,
and shaded the 95% percentile-bootstrap interval of that mean at each evaluation (4000 resamples,
fixed seed: the same runs always give the same picture); a dashed vertical line at the env step
where a planning method's planner switches on (`online.planner_start` in the run's config.toml).
Where a seed is still running and the others are ahead, the line is thin.

The table (printed, and written as <stem>.md) gives per dataset and method the seeds found, the
return and the area under the curve at the dataset's common env step (the last step all its runs
have reached), the same area from the planner's switch-on step only (every method alike), the env
steps to 1 / 2 / 3 tasks, and the last env step reached; below it the runs
that are missing (expected from DIR/manifest.json, or seeds found for another method or dataset)
and those not finished.

Examples:
  # the grid of `cargo xtask reproduce-figure1` (writes results/figure1/figure1.{png,svg,md})
  mosaud figure --runs results/figure1

  # elsewhere, under another name (writes plots/fig1.png, plots/fig1.svg, plots/fig1.md)
  mosaud figure --runs results/figure1 --out plots/fig1.png

  # the figure in docs/, with its record (each run's eval.csv, config.toml, provenance.json) to commit
  # beside it; drawn from the record after the copy
  mosaud figure --runs results/figure1 --out docs/figure1.png --copy-runs docs/figure1-runs
  mosaud figure --runs docs/figure1-runs --out /tmp/figure1.png    # redrawn from the record alone";

#[derive(Args)]
#[command(after_help = EXAMPLES)]
pub struct FigureArgs {
    /// The grid's output folder (`cargo xtask reproduce-figure1 --out DIR`), holding
    /// DIR/<dataset>/<method>-seed<S>/eval.csv and config.toml, and DIR/manifest.json if the grid
    /// wrote one. A grid still running is fine: the figure shows what is there.
    #[arg(long, value_name = "DIR")]
    runs: PathBuf,
    /// Where to write: PATH.png or PATH.svg or PATH without an extension all write PATH.png,
    /// PATH.svg and PATH.md (folders are created). Default: DIR/figure1.png.
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// Also copy the files the figure is drawn from (each drawn run's eval.csv, config.toml and
    /// provenance.json, the skill weights it was trained on, and manifest.json) into DIR, in
    /// the grid's layout: a few kilobytes per run, to keep in version control beside the
    /// figure, from which `mosaud figure --runs DIR` redraws it when the results folder
    /// (checkpoints, replays) is gone. A run whose curve in DIR is longer than the grid's (a
    /// run started again) keeps DIR's files. The figure and table are then drawn from DIR.
    #[arg(long, value_name = "DIR")]
    copy_runs: Option<PathBuf>,
}

/// The stem of the outputs: `out` without its `.png` or `.svg`; another extension is refused.
fn stem(out: &Path) -> Result<PathBuf> {
    match out.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()) {
        None => Ok(out.to_path_buf()),
        Some(e) if e == "png" || e == "svg" => Ok(out.with_extension("")),
        Some(e) => bail!(
            "--out {}: `.{e}` is not an output of the figure; give PATH.png, PATH.svg or PATH without an extension \
             (each writes PATH.png, PATH.svg and PATH.md)",
            out.display()
        ),
    }
}

/// `stem` with `ext` appended (a stem like `fig.v2` keeps its dot).
fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_os_string();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

pub fn run(args: &FigureArgs) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(|| args.runs.join("figure1.png"));
    let stem = stem(&out)?;
    if stem.file_name().is_none() {
        bail!("--out {}: name a file, e.g. --out plots/figure1.png", out.display());
    }
    let mut grid = load_grid(&args.runs).map_err(|e| anyhow::anyhow!("--runs: {e}"))?;
    if let Some(dest) = &args.copy_runs {
        // The figure is drawn from the record after the copy, so that the two agree where
        // the record keeps a longer curve than the grid has.
        let copy = copy_grid_record(&grid, dest).map_err(|e| anyhow::anyhow!("--copy-runs: {e}"))?;
        println!("copied the record ({} files) to {}", copy.written.len(), dest.display());
        for k in &copy.kept {
            println!(
                "  kept the record's {}: {} evaluations there, {} in the grid (a run started again?); \
                 it is copied once the grid's run has caught up",
                k.run, k.record_evaluations, k.grid_evaluations
            );
        }
        grid = load_grid(dest).map_err(|e| anyhow::anyhow!("--copy-runs: {e}"))?;
    }
    let (png, svg, md) = (with_ext(&stem, "png"), with_ext(&stem, "svg"), with_ext(&stem, "md"));
    draw_figure(&png, &svg, &Figure::of(&grid))?;
    let table = figure_table(&grid);
    mosaud_base::atomic::atomic_write(&md, table.as_bytes())?;
    println!("wrote {}, {} and {}", png.display(), svg.display(), md.display());
    println!();
    print!("{table}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_out_extension_picks_the_stem() {
        assert_eq!(stem(Path::new("a/fig.png")).unwrap(), Path::new("a/fig"));
        assert_eq!(stem(Path::new("a/fig.SVG")).unwrap(), Path::new("a/fig"));
        assert_eq!(stem(Path::new("a/fig")).unwrap(), Path::new("a/fig"));
        let e = stem(Path::new("fig.jpg")).unwrap_err().to_string();
        assert!(e.contains("--out fig.jpg") && e.contains(".png"), "{e}");
        assert_eq!(with_ext(Path::new("a/fig.v2"), "md"), Path::new("a/fig.v2.md"));
    }

    /// mosaud-plot cannot see the grid's methods (it does not link mosaud-grid): this holds its
    /// fixed order and colours to the built-in list, so a method added there gets one here.
    #[test]
    fn the_figure_has_a_place_for_every_built_in_method_of_the_grid() {
        let grid = mosaud_grid::Method::builtin_names();
        assert_eq!(
            mosaud_plot::grid_runs::METHOD_ORDER.to_vec(),
            grid,
            "extend mosaud_plot::grid_runs::METHOD_ORDER with the grid's built-in methods, in their order"
        );
    }
}
