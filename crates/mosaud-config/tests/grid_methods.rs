//! The grid's built-in methods (`cargo xtask reproduce-figure1 --methods`) are `--set`
//! overrides of `mosaud train`; each must apply to the shipped config, build its planner, and
//! change exactly what its name says.

use mosaud_config::{MosaudConfig, apply_sets, build_planner};
use mosaud_grid::Method;
use mosaud_plan::{CemConfig, Profile};
use std::path::Path;

fn shipped() -> MosaudConfig {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/kitchen-complete.toml");
    MosaudConfig::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

fn with(method: &str) -> MosaudConfig {
    let m = Method::builtin(method).unwrap();
    apply_sets(&shipped(), &m.sets).unwrap_or_else(|e| panic!("{method}: {e}"))
}

#[test]
fn every_builtin_method_applies_and_builds_its_planner() {
    for name in Method::builtin_names() {
        let c = with(name);
        let planner = build_planner(&c).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(planner.is_some(), Method::builtin(name).unwrap().plans(), "{name}");
    }
}

#[test]
fn noise_free_is_mosaud_without_the_output_noise() {
    let (reference, quiet) = (with("mosaud"), with("mosaud-noise-free"));
    let (r, q) = (reference.planner.cem.resolve(), quiet.planner.cem.resolve());
    assert_eq!(r.output_noise_scale, 1.0, "the reference's noise");
    assert_eq!(q.output_noise_scale, 0.0);
    let mut back = quiet.clone();
    back.planner.cem.output_noise_scale = reference.planner.cem.output_noise_scale;
    assert_eq!(back, reference, "nothing else may differ");
}

#[test]
fn tdmpc_takes_the_tdmpc_profile() {
    let c = with("mosaud-tdmpc").planner.cem.resolve();
    assert_eq!(c, CemConfig { skill_dim: c.skill_dim, ..CemConfig::profile(Profile::Tdmpc) });
}
