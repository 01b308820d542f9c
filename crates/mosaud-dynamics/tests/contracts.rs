//! The crate's contracts: dropout only in training, offline pretraining beats the copy-state
//! baseline on held-out episodes and returns its best state, and checkpoints round-trip and
//! refuse the wrong skills or a damaged file with an error, never a panic.

use mosaud_core::rng::{RandomStream, Xoshiro256};
use mosaud_core::state::{Checkpointable, copy_state};
use mosaud_core::{SkillBatch, SkillDynamics};
use mosaud_dynamics::{
    DynamicsCheckpointError, DynamicsCheckpointMeta, DynamicsConfig, EvalPoint, OfflineError, OfflinePretrainConfig,
    OfflineReport, ResidualDynamics, load_checkpoint, load_checkpoint_into, pretrain_offline, save_checkpoint,
    split_batch,
};
use mosaud_nn::AdamConfig;
use std::fs;
use tch::{Device, Kind, Tensor};

const S: usize = 6;
const Z: usize = 3;

fn small(dropout: f64, lr: f64) -> DynamicsConfig {
    DynamicsConfig {
        obs_dim: S,
        skill_dim: Z,
        hidden: vec![32, 32],
        dropout,
        adam: AdamConfig { lr, ..AdamConfig::default() },
        ..Default::default()
    }
}

fn state(c: &dyn Checkpointable) -> Vec<(String, Tensor)> {
    let mut v: Vec<(String, Tensor)> = c.state_tensors().into_iter().map(|(n, t)| (n, t.detach().copy())).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

fn assert_same_state(a: &dyn Checkpointable, b: &dyn Checkpointable) {
    let (a, b) = (state(a), state(b));
    assert_eq!(a.len(), b.len());
    for ((na, ta), (nb, tb)) in a.iter().zip(&b) {
        assert!(na == nb && ta.equal(tb), "`{na}` differs");
    }
}

/// `episodes × per_episode` chunks of a synthetic skill world: s₀ ~ N(0, 1), ã uniform in
/// (−0.99, 0.99) (tanh space), s_H = s₀ + ã·M for a fixed random M `[Z,S]`, plus N(0, 0.01²)
/// noise; the chunks of episode e get label e. All draws from a seeded Xoshiro stream.
fn synthetic(episodes: usize, per_episode: usize, seed: u64) -> (SkillBatch, Vec<usize>) {
    let mut rng = Xoshiro256::seed_from_u64(seed);
    let n = episodes * per_episode;
    let mut draw = |len: usize, f: &mut dyn FnMut(&mut Xoshiro256) -> f64| -> Vec<f32> {
        (0..len).map(|_| f(&mut rng) as f32).collect()
    };
    let map = Tensor::from_slice(&draw(Z * S, &mut |r| r.normal())).view([Z as i64, S as i64]);
    let obs = Tensor::from_slice(&draw(n * S, &mut |r| r.normal())).view([n as i64, S as i64]);
    let skills = Tensor::from_slice(&draw(n * Z, &mut |r| r.uniform(-0.99, 0.99))).view([n as i64, Z as i64]);
    let noise = Tensor::from_slice(&draw(n * S, &mut |r| 0.01 * r.normal())).view([n as i64, S as i64]);
    let next_obs = &obs + skills.matmul(&map) + noise;
    let o = (Kind::Float, Device::Cpu);
    let batch =
        SkillBatch { obs, skills, rewards: Tensor::zeros([n as i64], o), masks: Tensor::ones([n as i64], o), next_obs };
    (batch, (0..n).map(|i| i / per_episode).collect())
}

#[test]
fn predict_is_deterministic_and_update_uses_dropout() {
    let (b, _) = synthetic(2, 32, 7);
    let with = ResidualDynamics::new(&small(0.3, 1e-3), Device::Cpu).unwrap();
    let mut without = ResidualDynamics::new(&small(0.0, 1e-3), Device::Cpu).unwrap();
    copy_state(&with, &mut without).unwrap();
    let p = with.predict(&b.obs, &b.skills);
    assert!(p.equal(&with.predict(&b.obs, &b.skills)), "predict is not deterministic");
    assert!(p.equal(&without.predict(&b.obs, &b.skills)), "predict differs from the no-dropout forward");
    assert!(p.equal(&tch::no_grad(|| with.forward_t(&b.obs, &b.skills, false))));
    // Train mode draws a fresh mask each call.
    let (d1, d2) = tch::no_grad(|| (with.delta(&b.obs, &b.skills, true), with.delta(&b.obs, &b.skills, true)));
    assert!(!d1.equal(&d2), "two train-mode passes gave the same Δ");

    let mut with = with;
    let l_with = with.update(&b).get("training/dynamics_loss").unwrap();
    let l_without = without.update(&b).get("training/dynamics_loss").unwrap();
    let exact = without.loss(&b, false).double_value(&[]);
    assert!((l_with - l_without).abs() > 1e-6, "dropout 0.3 and 0 gave the same loss {l_with}");
    assert!(l_without.is_finite() && exact < l_without, "one step lowers the no-dropout loss");
}

fn run(
    cfg: &DynamicsConfig,
    pre: &OfflinePretrainConfig,
    data: &(SkillBatch, Vec<usize>),
) -> (ResidualDynamics, OfflineReport, SkillBatch, Vec<EvalPoint>) {
    let (train, val) = split_batch(&data.0, &data.1, pre.val_fraction, pre.seed).unwrap();
    let mut model = ResidualDynamics::new(cfg, Device::Cpu).unwrap();
    let mut seen = Vec::new();
    let report = pretrain_offline(&mut model, &train, &val, pre, &mut |p| seen.push(p.clone())).unwrap();
    (model, report, val, seen)
}

#[test]
fn offline_pretraining_beats_the_copy_baseline_and_keeps_the_best_state() {
    let data = synthetic(40, 25, 11);
    let pre = OfflinePretrainConfig {
        max_steps: 400,
        batch_size: 64,
        val_fraction: 0.2,
        eval_every: 50,
        patience: 5,
        seed: 3,
    };
    let (model, report, val, seen) = run(&small(0.1, 1e-3), &pre, &data);
    assert_eq!((report.val_rows, report.train_rows), (8 * 25, 32 * 25), "8 of 40 episodes held out");
    let key = |h: &[EvalPoint]| h.iter().map(|p| (p.step, p.val_mse, p.improved)).collect::<Vec<_>>();
    assert_eq!(key(&seen), key(&report.history), "on_eval saw every measurement");
    assert_eq!(report.history[0].step, 0);
    assert_eq!(report.initial_val_mse, report.history[0].val_mse);
    assert!(report.history[0].groups.is_empty(), "groups only for the kitchen's 30-d observation");
    let copy =
        tch::no_grad(|| (&val.obs - &val.next_obs).to_kind(Kind::Double).square().mean(Kind::Double).double_value(&[]));
    assert!(
        (report.copy_baseline_mse - copy).abs() < 1e-12 * copy,
        "copy baseline {} vs {copy}",
        report.copy_baseline_mse
    );
    // The margin: at 400 steps the held-out MSE is 24–32× below the copy baseline (≈ 1.4, the
    // variance of ã·M) over torch's init and dropout draws; 5× is reached by step ~150, so the
    // factor holds with room to spare.
    assert!(
        report.best_val_mse * 5.0 < report.copy_baseline_mse,
        "held-out MSE {} is not 5× below the copy baseline {} (history {:?})",
        report.best_val_mse,
        report.copy_baseline_mse,
        report.history.iter().map(|p| (p.step, p.val_mse)).collect::<Vec<_>>()
    );
    assert_eq!(model.mse(&val), report.best_val_mse, "the returned model is not the best one");
    assert_eq!(model.step_count(), report.best_step as u64, "the optimiser state of the best step");
    let best = report.history.iter().find(|p| p.step == report.best_step).unwrap();
    assert_eq!(best.val_mse, report.best_val_mse);
    assert!(report.history.iter().all(|p| p.val_mse >= report.best_val_mse));
}

#[test]
fn early_stopping_restores_the_best_weights() {
    // Measured every 2 steps with a noisy high learning rate and patience 2: the held-out MSE
    // fails to improve twice in a row long before 2,000 steps.
    let data = synthetic(10, 20, 5);
    let pre = OfflinePretrainConfig {
        max_steps: 2_000,
        batch_size: 8,
        val_fraction: 0.2,
        eval_every: 2,
        patience: 2,
        seed: 1,
    };
    let (model, report, val, _) = run(&small(0.1, 1e-2), &pre, &data);
    assert!(report.stopped_early && report.steps < pre.max_steps, "{report:?}");
    assert_eq!(report.steps, report.best_step + pre.patience * pre.eval_every);
    let last = report.history.last().unwrap();
    assert!(!last.improved && last.val_mse >= report.best_val_mse);
    assert_eq!(model.mse(&val), report.best_val_mse);
    assert_eq!(model.step_count(), report.best_step as u64);
}

#[test]
fn checkpoints_round_trip_and_refuse_other_skills_or_damage() {
    let dir = tempfile::tempdir().unwrap();
    let data = synthetic(6, 10, 2);
    let cfg = small(0.0, 1e-3); // no dropout: the step after a load must match exactly
    let pre = OfflinePretrainConfig { max_steps: 12, batch_size: 16, eval_every: 4, ..Default::default() };
    let (model, report, val, _) = run(&cfg, &pre, &data);
    let meta = save_checkpoint(dir.path(), &model, &report, "a1b2c3d4e5f6a7b8").unwrap();
    assert_eq!((meta.adam_steps, meta.steps_run, meta.best_val_mse), (model.step_count(), 12, report.best_val_mse));

    let (mut loaded, meta2) = load_checkpoint(dir.path(), "a1b2c3d4e5f6a7b8", Device::Cpu).unwrap();
    // serde_json may round the last bit of an f64 (its exact parser is an opt-in feature); the
    // numbers in the JSON are for reading, the state itself is in the tensor file.
    let floats = |m: &DynamicsCheckpointMeta| [m.best_val_mse, m.initial_val_mse, m.copy_baseline_mse];
    for (a, b) in floats(&meta2).iter().zip(floats(&meta)) {
        assert!((a - b).abs() <= 1e-15 * b.abs(), "{a} vs {b}");
    }
    let no_floats = |m: &DynamicsCheckpointMeta| DynamicsCheckpointMeta {
        best_val_mse: 0.0,
        initial_val_mse: 0.0,
        copy_baseline_mse: 0.0,
        ..m.clone()
    };
    assert_eq!(no_floats(&meta2), no_floats(&meta));
    assert_same_state(&model, &loaded);
    assert_eq!(loaded.mse(&val), report.best_val_mse);
    let mut into = ResidualDynamics::new(&cfg, Device::Cpu).unwrap();
    load_checkpoint_into(dir.path(), "a1b2c3d4e5f6a7b8", &mut into).unwrap();
    let mut model = model;
    let b = data.0.slice(0, 16);
    let next = model.update(&b);
    assert_eq!(loaded.update(&b), next);
    assert_eq!(into.update(&b), next);

    // A second save replaces the first tensor file.
    save_checkpoint(dir.path(), &model, &report, "a1b2c3d4e5f6a7b8").unwrap();
    let files: Vec<String> =
        fs::read_dir(dir.path()).unwrap().flatten().map(|e| e.file_name().into_string().unwrap()).collect();
    assert_eq!(files.len(), 2, "{files:?}");

    let e = load_checkpoint(dir.path(), "ffff00001111", Device::Cpu).err().unwrap();
    assert!(matches!(e, DynamicsCheckpointError::Fingerprint { .. }));
    let e = e.to_string();
    assert!(e.contains("dynamics.json") && e.contains("mosaud dynamics pretrain") && e.contains("a1b2c3d4e5f6"), "{e}");

    // A model of another width: the tensor is named.
    let mut wide = ResidualDynamics::new(&DynamicsConfig { hidden: vec![16, 32], ..cfg.clone() }, Device::Cpu).unwrap();
    let e = load_checkpoint_into(dir.path(), "a1b2c3d4e5f6a7b8", &mut wide).unwrap_err().to_string();
    assert!(e.contains("model.dynamics.l0.bias"), "{e}");

    // A truncated tensor file: the SHA-256 check, and with a forged SHA the reader, say so.
    let meta = mosaud_dynamics::read_meta(dir.path(), "a1b2c3d4e5f6a7b8").unwrap();
    let weights = dir.path().join(&meta.weights_file);
    let bytes = fs::read(&weights).unwrap();
    fs::write(&weights, &bytes[..bytes.len() / 2]).unwrap();
    let e = load_checkpoint(dir.path(), "a1b2c3d4e5f6a7b8", Device::Cpu).err().unwrap().to_string();
    assert!(e.contains(&meta.weights_file) && e.contains("truncated"), "{e}");
    let forged = DynamicsCheckpointMeta {
        weights_sha256: mosaud_core::checkpoint::sha256_file(&weights).unwrap(),
        ..meta.clone()
    };
    fs::write(dir.path().join("dynamics.json"), serde_json::to_vec(&forged).unwrap()).unwrap();
    let e = load_checkpoint(dir.path(), "a1b2c3d4e5f6a7b8", Device::Cpu).err().unwrap().to_string();
    assert!(e.contains(&meta.weights_file) && e.contains("truncated"), "{e}");

    // A truncated metadata file.
    let json = fs::read(dir.path().join("dynamics.json")).unwrap();
    fs::write(dir.path().join("dynamics.json"), &json[..json.len() / 2]).unwrap();
    let e = load_checkpoint(dir.path(), "a1b2c3d4e5f6a7b8", Device::Cpu).err().unwrap().to_string();
    assert!(e.contains("dynamics.json") && e.contains("truncated"), "{e}");

    let e = load_checkpoint(&dir.path().join("none"), "x", Device::Cpu).err().unwrap().to_string();
    assert!(e.contains("none") && e.contains("mosaud dynamics pretrain"), "{e}");
}

#[test]
fn a_diverging_pretraining_stops_naming_the_step_and_the_loss() {
    let data = synthetic(10, 25, 5);
    let pre = OfflinePretrainConfig {
        max_steps: 200,
        batch_size: 32,
        val_fraction: 0.2,
        eval_every: 10,
        patience: 50,
        seed: 1,
    };
    let (train, val) = split_batch(&data.0, &data.1, pre.val_fraction, pre.seed).unwrap();
    // Adam moves every weight by about the learning rate per step: at 1e30 the loss
    // overflows f32 within a few steps.
    let mut model = ResidualDynamics::new(&small(0.0, 1e30), Device::Cpu).unwrap();
    let e = pretrain_offline(&mut model, &train, &val, &pre, &mut |_| {}).unwrap_err();
    let OfflineError::Diverged { step, .. } = &e else { panic!("expected a divergence, got {e:?}") };
    let text = e.to_string();
    assert!(*step > 1 && *step < 200, "{text}");
    assert!(text.contains(&format!("at step {step}")) && text.contains("dynamics.adam.lr"), "{text}");
}
