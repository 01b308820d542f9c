//! The k-step error plot and tables of `mosaud dynamics report`: a real PNG, the tables'
//! numbers and layout, and shapes that do not fit refused with an error.

use mosaud_plot::{Dash, ErrorPanel, ErrorSeries, ErrorSpec, PlotError, draw_errors, error_tables};

fn spec(panels: usize) -> ErrorSpec {
    let series = vec![
        ErrorSeries { label: "copy state".into(), colour: None, dash: Dash::Dotted },
        ErrorSeries { label: "offline".into(), colour: Some(0), dash: Dash::Solid },
        ErrorSeries { label: "env: offline".into(), colour: Some(0), dash: Dash::Dashed },
    ];
    let panels = (0..panels)
        .map(|p| ErrorPanel {
            title: if p == 0 { "all 30 dims".into() } else { format!("group {p}") },
            values: vec![
                (1..=5).map(|k| 1e-3 * (k * k) as f64).collect(),
                (1..=5).map(|k| 1e-4 * (p + 1) as f64 * 3f64.powi(k)).collect(),
                vec![2e-2, f64::NAN, 0.0, 3e-2, 5e-2],
            ],
        })
        .collect();
    ErrorSpec {
        title: "kitchen-complete: k-step error of D".into(),
        y_label: "MSE (log scale)".into(),
        series,
        panels,
        counts: vec![("windows".into(), vec![486, 478, 470, 462, 454])],
    }
}

#[test]
fn ten_panels_make_a_png() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("plots/dynamics.png");
    draw_errors(&png, &spec(10)).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert!(bytes.len() > 20_000, "only {} bytes: a blank picture?", bytes.len());
    let left: Vec<_> = std::fs::read_dir(png.parent().unwrap()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, ["dynamics.png"], "temporary files left behind");
    if let Ok(keep) = std::env::var("MOSAUD_PLOT_KEEP") {
        std::fs::copy(&png, keep).unwrap();
    }
    // One panel and a panel without any positive value draw too.
    let mut one = spec(1);
    one.panels[0].values.iter_mut().for_each(|v| v.fill(0.0));
    draw_errors(&dir.path().join("one.png"), &one).unwrap();
}

#[test]
fn the_tables_have_one_section_per_panel_and_a_row_per_k() {
    let table = error_tables(&spec(2)).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines[0], "### all 30 dims");
    assert_eq!(lines[2], "| k | windows | copy state | offline | env: offline |");
    assert_eq!(lines[3], "|---:|---:|---:|---:|---:|");
    assert_eq!(lines[4], "| 1 | 486 | 1.000e-3 | 3.000e-4 | 2.000e-2 |");
    assert_eq!(lines[5], "| 2 | 478 | 4.000e-3 | 9.000e-4 | – |");
    assert_eq!(lines[6], "| 3 | 470 | 9.000e-3 | 2.700e-3 | 0.000e0 |");
    assert_eq!(lines[8], "| 5 | 454 | 2.500e-2 | 2.430e-2 | 5.000e-2 |");
    assert_eq!(lines[10], "### group 1");
    assert_eq!(table.matches("| 1 |").count(), 2);
}

#[test]
fn shapes_that_do_not_fit_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = spec(2);
    s.panels[1].values[2].pop();
    let e = draw_errors(&dir.path().join("x.png"), &s).unwrap_err();
    assert!(matches!(&e, PlotError::Invalid(m) if m.contains("group 1")), "{e}");
    let mut s = spec(1);
    s.counts[0].1.pop();
    assert!(error_tables(&s).unwrap_err().to_string().contains("windows"));
    assert!(draw_errors(&dir.path().join("x.svg"), &spec(1)).unwrap_err().to_string().contains(".png"));
    assert!(!dir.path().join("x.png").exists());
}
