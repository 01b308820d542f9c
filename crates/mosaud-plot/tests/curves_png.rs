//! From eval.csv files on disk to the PNG and the table, as `mosaud curves` does it: the
//! picture is a real, non-blank PNG, the table's numbers are those of the CSV rows, and bad
//! files get errors naming them.

use mosaud_plot::summary::{LAST_K, final_return, mean_last};
use mosaud_plot::{CurveSpec, PlotError, RunSpec, draw_curves, load_groups, markdown_table, read_eval_csv};
use std::path::{Path, PathBuf};

const HEADER: &str =
    "env_step,skill_step,return,microwave,kettle,bottom_burner,top_burner,light_switch,slide_cabinet,hinge_cabinet";

/// A run folder `root/name` whose eval.csv has `rets` every 5000 env steps (40 skill steps).
fn write_run(root: &Path, name: &str, rets: &[f64]) -> PathBuf {
    let dir = root.join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = format!("{HEADER}\n");
    for (i, r) in rets.iter().enumerate() {
        let (env, skill) = (5000 * (i + 1), 40 * (i + 1));
        text.push_str(&format!("{env},{skill},{r},{},,0.5,,,{},\n", r / 4.0, (r / 4.0).min(1.0)));
    }
    std::fs::write(dir.join("eval.csv"), text).unwrap();
    dir
}

const SEED0: [f64; 8] = [0.0, 0.2, 0.6, 1.0, 1.4, 2.0, 2.2, 2.6];
const SEED1: [f64; 8] = [0.0, 0.4, 0.8, 1.2, 1.8, 2.4, 2.8, 3.2];
const BASELINE: [f64; 6] = [0.0, 0.0, 0.2, 0.2, 0.4, 0.6];

#[test]
fn three_runs_in_two_groups_make_a_png_and_a_table() {
    let dir = tempfile::tempdir().unwrap();
    let specs = vec![
        RunSpec { dir: write_run(dir.path(), "s0", &SEED0), label: "SUPE".into() },
        RunSpec { dir: write_run(dir.path(), "s1", &SEED1), label: "SUPE".into() },
        RunSpec::unlabelled(write_run(dir.path(), "baseline", &BASELINE)),
    ];
    let groups = load_groups(&specs).unwrap();
    assert_eq!(
        groups.iter().map(|g| (g.label.as_str(), g.runs.len())).collect::<Vec<_>>(),
        [("SUPE", 2), ("baseline", 1)]
    );

    let png = dir.path().join("plots/curves.png");
    let spec = CurveSpec::kitchen("kitchen-mixed: SUPE vs baseline", groups.iter().map(|g| g.curves()).collect());
    draw_curves(&png, &spec).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    // A blank 1000×640 PNG compresses to ~2 KB; lines, glyphs and the legend make far more.
    assert!(bytes.len() > 8_000, "only {} bytes: a blank picture?", bytes.len());
    let left: Vec<_> = std::fs::read_dir(png.parent().unwrap()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, ["curves.png"], "temporary files left behind");
    if let Ok(keep) = std::env::var("MOSAUD_PLOT_KEEP") {
        std::fs::copy(&png, keep).unwrap();
    }

    // The table's numbers, against a direct computation from the rows.
    let table = markdown_table(&groups.iter().filter_map(|g| g.summary()).collect::<Vec<_>>());
    let finals = [SEED0[7], SEED1[7]];
    let lasts = [SEED0[5..].iter().sum::<f64>() / 3.0, SEED1[5..].iter().sum::<f64>() / 3.0];
    let mean_std = |v: [f64; 2]| {
        let m = (v[0] + v[1]) / 2.0;
        (m, ((v[0] - m).powi(2) + (v[1] - m).powi(2)).sqrt()) // divisor n − 1 = 1
    };
    // Evaluations are equally spaced: the area over the span is the trapezoid rule's mean.
    let auc = |v: &[f64]| (v.iter().sum::<f64>() - (v[0] + v[v.len() - 1]) / 2.0) / (v.len() - 1) as f64;
    let ((fm, fs), (lm, ls), (am, s_)) = (mean_std(finals), mean_std(lasts), mean_std([auc(&SEED0), auc(&SEED1)]));
    // Both seeds reach 1 task at their 4th evaluation and 2 at their 6th; only seed 1 reaches 3 (8th).
    let supe = format!(
        "| SUPE | 2 | {fm:.2} ± {fs:.2} | {lm:.2} ± {ls:.2} | {am:.2} ± {s_:.2} | 20000 / 30000 / 40000 (1/2) | 40000 |"
    );
    let base_last = BASELINE[3..].iter().sum::<f64>() / 3.0;
    let base = format!(
        "| baseline | 1 | {:.2} ± – | {base_last:.2} ± – | {:.2} ± – | – / – / – | 30000 |",
        BASELINE[5],
        auc(&BASELINE)
    );
    assert!(table.contains(&supe) && table.contains(&base), "{table}\nexpected:\n{supe}\n{base}");
    // The same numbers through the per-run functions, from the file itself.
    let rows = read_eval_csv(&specs[0].dir.join("eval.csv")).unwrap();
    assert_eq!(final_return(&rows), Some(SEED0[7]));
    assert!((mean_last(&rows, LAST_K).unwrap() - lasts[0]).abs() < 1e-12);
}

#[test]
fn errors_name_the_file_or_folder() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nowhere/eval.csv");
    let e = read_eval_csv(&missing).unwrap_err();
    assert!(matches!(e, PlotError::Read { .. }) && e.to_string().contains(&missing.display().to_string()), "{e}");

    let run = write_run(dir.path(), "bad", &[0.0, 1.0]);
    let csv = run.join("eval.csv");
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text.push_str("15000,120,oops,,,,,,,\n");
    std::fs::write(&csv, text).unwrap();
    let e = read_eval_csv(&csv).unwrap_err().to_string();
    assert!(e.contains(&csv.display().to_string()) && e.contains("line 4") && e.contains("`oops`"), "{e}");

    let fresh = dir.path().join("fresh");
    std::fs::create_dir_all(&fresh).unwrap();
    let e = load_groups(&[RunSpec::unlabelled(&fresh)]).unwrap_err().to_string();
    assert!(e.contains(&fresh.display().to_string()) && e.contains("not evaluated yet"), "{e}");
    std::fs::write(fresh.join("eval.csv"), format!("{HEADER}\n")).unwrap();
    let e = load_groups(&[RunSpec::unlabelled(&fresh)]).unwrap_err().to_string();
    assert!(e.contains("without rows") && e.contains("not evaluated yet"), "{e}");

    let spec = CurveSpec::kitchen("x", Vec::new());
    let e = draw_curves(&dir.path().join("curves.jpg"), &spec).unwrap_err().to_string();
    assert!(e.contains("curves.jpg") && e.contains(".png"), "{e}");
}
