//! Parity with the official MuJoCo 3.17 Python bindings: the same XML, the same D4RL control
//! law (transcribed independently in `tests/parity_mujoco.py`), the same action sequence,
//! observation noise off. qpos must agree to 1e-9 after every one of 280 env steps.

use super::common::{config, env};
use mosaud_base::Env;
use mosaud_base::rng::{RandomStream, Xoshiro256};
use mosaud_env::layout::NQ;
use mosaud_env::{AssetDir, KITCHEN_MODEL_XML, KitchenTask, RewardMode};
use std::path::PathBuf;
use std::process::Command;

const STEPS: usize = 280;
const TOLERANCE: f64 = 1e-9;

/// A fixed, varied action sequence: random values in [-1.25, 1.25] (so clipping is
/// exercised), with stretches that drive joint 6 into its [0, 2.1817] ctrl limit and the
/// fingers into theirs.
fn actions() -> Vec<[f32; 9]> {
    let mut rng = Xoshiro256::seed_from_u64(2024);
    (0..STEPS)
        .map(|t| {
            let mut a = [0f32; 9];
            for x in &mut a {
                *x = (1.25 * rng.next_signed()) as f32;
            }
            if (20..60).contains(&t) {
                a[5] = 1.0; // joint 6 up to the 2.1817 ctrlrange end
                a[7] = 1.0;
                a[8] = 1.0;
            }
            if (60..90).contains(&t) {
                a[5] = -1.0; // and down to the pos_bound of 0
            }
            a
        })
        .collect()
}

/// Rust rollout: qpos after every step, and the noisy robot qpos each step's ctrl was based on.
fn rust_rollout(actions: &[[f32; 9]], noise: bool) -> (Vec<[f64; NQ]>, Vec<[f64; 9]>) {
    let mut env = env(config(&[KitchenTask::Microwave], RewardMode::Dataset, noise));
    env.reset(0).unwrap();
    let mut bases = Vec::new();
    let qpos = actions
        .iter()
        .map(|a| {
            bases.push(env.full_observation()[..9].try_into().unwrap());
            env.step(a).unwrap();
            env.data().qpos().try_into().unwrap()
        })
        .collect();
    (qpos, bases)
}

fn rust_qpos(actions: &[[f32; 9]]) -> Vec<[f64; NQ]> {
    rust_rollout(actions, false).0
}

fn python_qpos(actions: &[[f32; 9]], bases: Option<&[[f64; 9]]>) -> Vec<[f64; NQ]> {
    let venv = std::env::var_os("MOSAUD_VENV")
        .map(PathBuf::from)
        .or_else(|| option_env!("MOSAUD_VENV").map(PathBuf::from))
        .expect("MOSAUD_VENV is unset: run through cargo (set by .cargo/config.toml)");
    let python = venv.join("bin/python");
    assert!(python.exists(), "{} is missing: run `cargo xtask setup`", python.display());
    let xml = AssetDir::locate().unwrap().file(KITCHEN_MODEL_XML);
    let dir = tempfile::tempdir().unwrap();
    let actions_path = dir.path().join("actions.txt");
    let out_path = dir.path().join("qpos.bin");
    // `{:?}` of an f64 prints the shortest text that parses back to the same value, and the
    // f32 -> f64 conversion is exact, so Python reads exactly the actions Rust applies.
    let text: String = actions
        .iter()
        .map(|a| a.iter().map(|&x| format!("{:?}", f64::from(x))).collect::<Vec<_>>().join(" ") + "\n")
        .collect();
    std::fs::write(&actions_path, text).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/parity_mujoco.py");
    let mut cmd = Command::new(&python);
    cmd.arg(script).arg(&xml).arg(&actions_path).arg(&out_path);
    if let Some(bases) = bases {
        let base_path = dir.path().join("bases.bin");
        let bytes: Vec<u8> = bases.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
        std::fs::write(&base_path, bytes).unwrap();
        cmd.arg(&base_path);
    }
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "parity script failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&out_path).unwrap();
    assert_eq!(bytes.len(), actions.len() * NQ * 8);
    bytes
        .chunks_exact(NQ * 8)
        .map(|row| {
            let mut q = [0.0; NQ];
            for (x, b) in q.iter_mut().zip(row.chunks_exact(8)) {
                *x = f64::from_le_bytes(b.try_into().unwrap());
            }
            q
        })
        .collect()
}

/// Largest |difference| over all steps and entries, with the first step above tolerance.
fn compare(a: &[[f64; NQ]], b: &[[f64; NQ]]) -> (f64, Option<(usize, usize)>) {
    let mut worst = 0.0f64;
    let mut first_bad = None;
    for (t, (qa, qb)) in a.iter().zip(b).enumerate() {
        for i in 0..NQ {
            let d = (qa[i] - qb[i]).abs();
            // NaN counts as a mismatch.
            if (d.is_nan() || d > TOLERANCE) && first_bad.is_none() {
                first_bad = Some((t + 1, i));
            }
            worst = worst.max(if d.is_nan() { f64::INFINITY } else { d });
        }
    }
    (worst, first_bad)
}

#[test]
fn qpos_matches_mujoco_python_bindings_every_step() {
    let actions = actions();
    let reference = python_qpos(&actions, None);
    let ours = rust_qpos(&actions);
    assert_eq!(ours.len(), STEPS);
    let (worst, first_bad) = compare(&ours, &reference);
    assert!(
        first_bad.is_none(),
        "qpos differs by more than {TOLERANCE} at (step, index) {first_bad:?}; max |diff| {worst:e}"
    );
    eprintln!("parity: max |qpos diff| over {STEPS} steps = {worst:e}");

    // The sequence really exercises the joint-6 limit: the effective ctrl range is [0, 2.1817].
    let max_q5 = ours.iter().map(|q| q[5]).fold(f64::MIN, f64::max);
    assert!(max_q5 > 2.0, "joint 6 never approached its 2.1817 limit (max {max_q5})");

    // Negative control: a 1e-3 change of one (unclipped) action at step 100 must be detected.
    let mut perturbed = actions.clone();
    perturbed[100][2] = perturbed[100][2].clamp(-0.9, 0.9) + 1e-3;
    let (_, first_bad) = compare(&rust_qpos(&perturbed), &reference);
    let (step, _) = first_bad.expect("the comparison cannot see a perturbed action");
    assert_eq!(step, 101, "the perturbation should show right after step 100");
}

#[test]
fn with_noise_the_servo_base_is_the_noisy_observation() {
    // Python steps from the noisy robot qpos Rust observed before each step; if Rust based
    // ctrl on anything else (e.g. the true qpos) the trajectories would split at step 1.
    let actions = actions();
    let (ours, bases) = rust_rollout(&actions, true);
    let reference = python_qpos(&actions, Some(&bases));
    let (worst, first_bad) = compare(&ours, &reference);
    assert!(first_bad.is_none(), "noisy-base rollout differs at (step, index) {first_bad:?}; max |diff| {worst:e}");
    // And the noise matters: the noise-free rollout is a different trajectory.
    let (_, differs) = compare(&rust_qpos(&actions), &reference);
    assert_eq!(differs.map(|(step, _)| step), Some(1));
}
