//! `mosaud figure` on a synthetic results grid laid out as `cargo xtask reproduce-figure1`
//! writes it: 2 datasets × 2 methods × up to 3 seeds, one seed still running (a shorter
//! curve), one seed missing, a run folder without evaluations, and folders that are not runs.
//! The table's numbers are checked against a computation straight from the CSV values, the
//! bands against their definition, and the PNG and SVG for real content.

use mosaud_plot::bootstrap::mean_interval;
use mosaud_plot::figure::{Figure, draw_figure, render_rgb};
use mosaud_plot::figure_table::figure_table;
use mosaud_plot::grid_runs::load_grid;
use std::path::Path;

/// The header `mosaud-online` writes (as in a real run's eval.csv).
const HEADER: &str =
    "env_step,skill_step,return,bottom_burner,top_burner,light_switch,slide_cabinet,hinge_cabinet,microwave,kettle";
const EVERY: u64 = 5000;

/// `root/<dataset>/<method>-seed<seed>/` with `eval.csv` (`rets` at 0, 5000, … env steps)
/// and a `config.toml` whose planner is `planner` (switching on at 20000).
fn run(root: &Path, dataset: &str, method: &str, seed: u64, rets: &[f64], planner: &str) {
    let dir = root.join(dataset).join(format!("{method}-seed{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut csv = format!("{HEADER}\n");
    for (i, r) in rets.iter().enumerate() {
        let env = EVERY * i as u64;
        csv.push_str(&format!("{env},{},{r},,,{},{},,{},{}\n", 1 + env / 4, r / 4.0, r / 4.0, r / 4.0, r / 4.0));
    }
    std::fs::write(dir.join("eval.csv"), csv).unwrap();
    let config = format!(
        "[online]\nout_dir = \"{}\"\nplanner = \"{planner}\"\nplanner_start = 20000\neval_interval = 5000\n\n[planner.cem]\nsamples = 64\n",
        dir.display()
    );
    std::fs::write(dir.join("config.toml"), config).unwrap();
}

const MIX_SUPE: [[f64; 10]; 3] = [
    [0.0, 0.0, 0.5, 1.0, 1.0, 1.5, 2.0, 2.0, 2.5, 2.5],
    [0.0, 0.5, 0.5, 1.0, 1.5, 1.5, 2.0, 2.5, 2.5, 3.0],
    [0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.5, 1.5, 2.0, 2.0],
];
const MIX_MOSAUD: [&[f64]; 3] = [
    &[0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.0, 3.5, 3.5],
    &[0.0, 0.5, 1.0, 1.0, 2.0, 2.5, 2.5, 3.0, 3.0, 3.5],
    &[0.0, 0.0, 1.0, 1.5, 1.5, 2.0], // still running: six evaluations
];
/// kitchen-complete: SUPE's two seeds are identical (a zero-width band), seed 3 is missing.
const COMPLETE_SUPE: [f64; 10] = [0.0, 0.5, 1.0, 1.0, 1.5, 1.5, 2.0, 2.0, 2.0, 2.5];
const COMPLETE_MOSAUD: [[f64; 10]; 3] = [
    [0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 3.0, 3.5, 4.0],
    [0.0, 0.5, 1.0, 1.5, 2.5, 2.5, 3.0, 3.5, 3.5, 3.5],
    [0.0, 0.5, 1.5, 2.0, 2.0, 2.5, 3.0, 3.0, 3.0, 3.5],
];

fn grid(root: &Path) {
    for (s, rets) in MIX_SUPE.iter().enumerate() {
        run(root, "kitchen-mixed", "supe", s as u64 + 1, rets, "none");
    }
    for (s, rets) in MIX_MOSAUD.iter().enumerate() {
        run(root, "kitchen-mixed", "mosaud", s as u64 + 1, rets, "cem");
    }
    for s in [1, 2] {
        run(root, "kitchen-complete", "supe", s, &COMPLETE_SUPE, "none");
    }
    for (s, rets) in COMPLETE_MOSAUD.iter().enumerate() {
        run(root, "kitchen-complete", "mosaud", s as u64 + 1, rets, "cem");
    }
    // Not runs: a pretraining folder, the grid's logs and configs.
    for d in ["kitchen-mixed/pretrain-seed1/checkpoint", "logs", "configs"] {
        std::fs::create_dir_all(root.join(d)).unwrap();
    }
}

/// The table row computed straight from the values: the return and the area at the common
/// step `at` (an index into the values), the steps to 1, 2, 3 tasks, the last env step.
fn expected_row(dataset: &str, method: &str, seeds: &[&[f64]], at: usize) -> String {
    let finals: Vec<f64> = seeds.iter().map(|r| r[at]).collect();
    // Trapezoids over equal spacing, divided by the span: the mean of the trapezoid heights.
    let aucs: Vec<f64> =
        seeds.iter().map(|r| (1..=at).map(|i| (r[i - 1] + r[i]) / 2.0).sum::<f64>() / at as f64).collect();
    let on = (20_000 / EVERY) as usize;
    let after: Vec<f64> =
        seeds.iter().map(|r| (on + 1..=at).map(|i| (r[i - 1] + r[i]) / 2.0).sum::<f64>() / (at - on) as f64).collect();
    let cell = |xs: &[f64]| {
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let ci = mean_interval(xs).unwrap();
        assert!((ci.mean - mean).abs() < 1e-12 && ci.lo <= mean && mean <= ci.hi, "{ci:?} vs {mean}");
        format!("{mean:.2} [{:.2}, {:.2}]", ci.lo, ci.hi)
    };
    let n = seeds.len();
    let reach: Vec<String> = [1.0, 2.0, 3.0]
        .iter()
        .map(|&k| {
            let steps: Vec<f64> = seeds
                .iter()
                .filter_map(|r| r.iter().position(|&x| x >= k))
                .map(|i| (i as u64 * EVERY) as f64)
                .collect();
            if steps.is_empty() {
                format!("– (0/{n})")
            } else {
                format!("{:.0} ({}/{n})", steps.iter().sum::<f64>() / steps.len() as f64, steps.len())
            }
        })
        .collect();
    let lasts: Vec<u64> = seeds.iter().map(|r| (r.len() as u64 - 1) * EVERY).collect();
    let (lo, hi) = (*lasts.iter().min().unwrap(), *lasts.iter().max().unwrap());
    let last = if lo == hi { lo.to_string() } else { format!("{lo}–{hi}") };
    format!(
        "| {dataset} | {method} | {n} | {} | {} | {} | {} | {} | {last} |",
        at as u64 * EVERY,
        cell(&finals),
        cell(&aucs),
        if at > on { cell(&after) } else { "–".into() },
        reach.join(" | ")
    )
}

#[test]
fn a_partial_grid_gives_the_table_the_bands_and_both_pictures() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("figure1");
    grid(&root);
    // A run that has started but not evaluated yet (config.toml only).
    let started = root.join("kitchen-complete/supe-seed4");
    std::fs::create_dir_all(&started).unwrap();
    std::fs::write(started.join("config.toml"), "[online]\nplanner = \"none\"\n").unwrap();

    let g = load_grid(&root).unwrap();
    let names: Vec<&str> = g.datasets.iter().map(|d| d.dataset.as_str()).collect();
    assert_eq!(names, ["kitchen-mixed", "kitchen-complete"], "the paper's panel order");
    assert!(!g.from_manifest);
    let table = figure_table(&g);

    // kitchen-mixed compares at the running seed's last step (index 5, 25000 env steps).
    let mix_supe: Vec<&[f64]> = MIX_SUPE.iter().map(|r| &r[..]).collect();
    let complete_mosaud: Vec<&[f64]> = COMPLETE_MOSAUD.iter().map(|r| &r[..]).collect();
    for row in [
        expected_row("kitchen-mixed", "supe", &mix_supe, 5),
        expected_row("kitchen-mixed", "mosaud", &MIX_MOSAUD, 5),
        expected_row("kitchen-complete", "supe", &[&COMPLETE_SUPE, &COMPLETE_SUPE], 9),
        expected_row("kitchen-complete", "mosaud", &complete_mosaud, 9),
    ] {
        assert!(table.contains(&row), "{table}\nexpected the row\n{row}");
    }
    // The two identical seeds: a zero-width interval.
    assert!(table.contains("| kitchen-complete | supe | 2 | 45000 | 2.50 [2.50, 2.50] |"), "{table}");
    // Rows in panel order, SUPE before MoSAUD.
    let at = |s: &str| table.find(s).unwrap();
    assert!(
        at("| kitchen-mixed | supe") < at("| kitchen-mixed | mosaud")
            && at("| kitchen-mixed | mosaud") < at("| kitchen-complete | supe")
    );
    // Missing: seed 3 of SUPE on kitchen-complete (present for MoSAUD), and seed 4, started
    // on kitchen-complete, is expected everywhere (no manifest: every seed seen).
    assert!(table.contains("### Missing runs (no manifest.json"), "{table}");
    assert!(table.contains("- kitchen-complete / supe / seed 3: no run folder\n"), "{table}");
    assert!(table.contains("- kitchen-complete / supe / seed 4: no evaluations yet (no eval.csv)\n"), "{table}");
    assert!(table.contains("- kitchen-mixed / mosaud / seed 4: no run folder\n"), "{table}");
    // The pretraining folder is no method: neither a row nor a missing run.
    assert!(!table.contains("| pretrain |") && !table.contains("/ pretrain /"), "{table}");
    if let Ok(keep) = std::env::var("MOSAUD_PLOT_KEEP") {
        std::fs::write(format!("{keep}.md"), &table).unwrap();
    }

    // Bands: the mean over the seeds that reached each step, inside its interval; zero width
    // for identical seeds; the planner switch-on from config.toml for MoSAUD only.
    let fig = Figure::of(&g);
    assert_eq!(fig, Figure::of(&g), "deterministic");
    assert_eq!(fig.methods, ["supe", "mosaud"]);
    let mix = &fig.panels[0];
    let mosaud = &mix.series[1];
    assert_eq!((mosaud.method.as_str(), mosaud.seeds, mosaud.planner_starts.as_slice()), ("mosaud", 3, &[20000][..]));
    assert!(mix.series[0].planner_starts.is_empty());
    for (i, b) in mosaud.band.iter().enumerate() {
        let values: Vec<f64> = MIX_MOSAUD.iter().filter_map(|r| r.get(i).copied()).collect();
        assert_eq!(b.env_step, i as u64 * EVERY);
        assert_eq!(b.interval.n, values.len());
        assert!((b.interval.mean - values.iter().sum::<f64>() / values.len() as f64).abs() < 1e-12);
        assert!(b.interval.lo <= b.interval.mean && b.interval.mean <= b.interval.hi, "{b:?}");
    }
    assert!(mosaud.band[3].interval.hi > mosaud.band[3].interval.lo, "seeds differ at 15000: a real interval");
    for b in &fig.panels[1].series[0].band {
        assert_eq!((b.interval.lo, b.interval.hi), (b.interval.mean, b.interval.mean), "identical seeds");
    }

    // The pictures.
    let (png, svg) = (tmp.path().join("out/figure1.png"), tmp.path().join("out/figure1.svg"));
    draw_figure(&png, &svg, &fig).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 20_000, "{} bytes", bytes.len());
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.contains("kitchen-mixed") && text.contains("env steps"), "{text:.300}");
    assert!(text.contains("font-family=\"sans-serif\""));
    let left: Vec<_> = std::fs::read_dir(png.parent().unwrap()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 2, "temporary files left behind: {left:?}");
    if let Ok(keep) = std::env::var("MOSAUD_PLOT_KEEP") {
        std::fs::copy(&png, format!("{keep}.png")).unwrap();
        std::fs::copy(&svg, format!("{keep}.svg")).unwrap();
    }
    let (rgb, (w, h)) = render_rgb(&fig).unwrap();
    assert_eq!(rgb.len(), (w * h * 3) as usize);
    let pixels: Vec<&[u8]> = rgb.chunks(3).collect();
    let inked = pixels.iter().filter(|p| p.iter().any(|&c| c < 200)).count() as f64 / pixels.len() as f64;
    assert!((0.01..0.5).contains(&inked), "{:.1} % of the pixels are dark", 100.0 * inked);
    for colour in [[31u8, 119, 180], [255, 127, 14]] {
        assert!(pixels.iter().any(|p| *p == colour), "no line in {colour:?}");
    }
    assert_eq!(render_rgb(&fig).unwrap().0, rgb, "deterministic");
}

#[test]
fn a_manifest_names_the_expected_runs_and_the_unfinished_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    grid(root);
    let mut steps = Vec::new();
    for d in ["kitchen-mixed", "kitchen-complete"] {
        for m in ["supe", "mosaud"] {
            for s in 1..=3 {
                let state = if (d, m, s) == ("kitchen-mixed", "mosaud", 3) { "running" } else { "done" };
                let failed = (d, m, s) == ("kitchen-complete", "supe", 3);
                let state = if failed {
                    r#""failed", "exit_code": 1, "detail": "exited with 1""#.into()
                } else {
                    format!("{state:?}")
                };
                steps.push(format!(
                    r#"{{"id": "online-{d}-{m}-seed{s}", "kind": "online", "dataset": "{d}", "method": "{m}", "seed": {s},
                       "state": {state}, "log": "logs/online-{d}-{m}-seed{s}.log",
                       "done_when": {{"check": "online_run", "run_dir": "x", "max_env_steps": 45000}}}}"#
                ));
            }
        }
    }
    let manifest = format!(r#"{{"format": "mosaud-grid/1", "spec": {{}}, "steps": [{}]}}"#, steps.join(",\n"));
    std::fs::write(root.join("manifest.json"), manifest).unwrap();
    let table = figure_table(&load_grid(root).unwrap());
    assert!(table.contains("### Missing runs (expected from manifest.json)"), "{table}");
    assert!(
        table.contains("- kitchen-complete / supe / seed 3: no run folder; manifest: failed (exit 1: exited with 1; log: logs/online-kitchen-complete-supe-seed3.log)\n"),
        "{table}"
    );
    assert!(
        table.contains("- kitchen-mixed / mosaud / seed 3: at 25000 of 45000 env steps; manifest: running\n"),
        "{table}"
    );
    assert!(!table.contains("seed 4"), "{table}");

    // A broken manifest is a note, and the figure falls back to the folders.
    std::fs::write(root.join("manifest.json"), "{ not json").unwrap();
    let g = load_grid(root).unwrap();
    assert!(!g.from_manifest && g.notes.iter().any(|n| n.contains("manifest.json")), "{:?}", g.notes);
}

#[test]
fn folders_without_runs_are_refused_with_the_expected_layout() {
    let tmp = tempfile::tempdir().unwrap();
    let e = load_grid(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("no runs found") && e.contains("<dataset>/<method>-seed<S>/eval.csv"), "{e}");
    let e = load_grid(&tmp.path().join("nowhere")).unwrap_err().to_string();
    assert!(e.contains("nowhere") && e.contains("does not exist"), "{e}");
    // A dataset folder passed instead of the grid's.
    run(tmp.path(), "kitchen-mixed", "supe", 1, &[0.0, 1.0], "none");
    let e = load_grid(&tmp.path().join("kitchen-mixed")).unwrap_err().to_string();
    assert!(e.contains("pass the grid's folder"), "{e}");
    // Run folders, none evaluated yet.
    let fresh = tmp.path().join("fresh/kitchen-mixed/supe-seed1");
    std::fs::create_dir_all(&fresh).unwrap();
    std::fs::write(fresh.join("eval.csv"), format!("{HEADER}\n")).unwrap();
    let e = load_grid(&tmp.path().join("fresh")).unwrap_err().to_string();
    assert!(e.contains("none with evaluations yet") && e.contains("only its header"), "{e}");
}
