//! Pretraining on a small synthetic dataset lowers the held-out loss; a learning-rate schedule
//! reaches the optimiser.

use mosaud_nn::{LrSchedule, LrScheduleKind};
use mosaud_skills::synthetic::{SyntheticSpec, synthetic_dataset};
use mosaud_skills::trainer::METRICS_FILE;
use mosaud_skills::{PretrainConfig, Pretrainer, SkillsConfig};

#[test]
fn validation_loss_drops_and_the_csv_records_it() {
    let ds = synthetic_dataset(&SyntheticSpec { episodes: 40, episode_len: 50, code_len: 8, noise: 0.3, seed: 3 });
    let skills = SkillsConfig {
        encoder_obs_hidden: vec![64, 64],
        gru_hidden: 32,
        prior_hidden: vec![64, 64],
        decoder_hidden: vec![64, 64],
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = PretrainConfig {
        out_dir: dir.path().to_path_buf(),
        steps: 200,
        batch_size: 64,
        log_every: 50,
        checkpoint_every: 200,
        val_fraction: 0.2,
        ..Default::default()
    };
    cfg.adam.lr = 1e-3;
    let mut run = Pretrainer::open(&ds, &skills, &cfg).unwrap();
    let (n_train, n_val) = run.chunk_counts();
    assert!(n_train > 0 && n_val > 0);
    let (nll0, kl0) = run.validate();
    let rows = run.run(None, &mut |_, _| {}).unwrap();
    let last = rows.last().unwrap();
    let (l0, l1) = (nll0 + 0.1 * kl0, last.val_nll + 0.1 * last.val_kl);
    // Measured here: ≈ 10.5 → 5.8 (factor 0.55); held-out episodes, posterior-mean z.
    assert!(l1 < 0.7 * l0, "validation loss {l0:.3} → {l1:.3}, expected a drop of at least 30 %");
    let csv = std::fs::read_to_string(dir.path().join(METRICS_FILE)).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "step,train_loss,train_nll,train_kl,val_nll,val_kl,elapsed_s");
    assert_eq!(lines.len(), 1 + 5, "step 0 and four log rows");
    assert!(lines[5].starts_with("200,"));
    assert!(dir.path().join("checkpoint/checkpoint.json").exists());
}

#[test]
fn a_schedule_down_to_zero_freezes_the_weights_after_its_window() {
    let ds = synthetic_dataset(&SyntheticSpec { episodes: 8, episode_len: 40, ..Default::default() });
    let skills = SkillsConfig {
        encoder_obs_hidden: vec![16],
        gru_hidden: 8,
        prior_hidden: vec![16],
        decoder_hidden: vec![16],
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let cfg = PretrainConfig {
        out_dir: dir.path().to_path_buf(),
        steps: 10,
        batch_size: 16,
        log_every: 5,
        checkpoint_every: 10,
        val_fraction: 0.2,
        lr_schedule: LrSchedule::decay(LrScheduleKind::Linear, 2, 4, 0.0),
        ..Default::default()
    };
    let mut run = Pretrainer::open(&ds, &skills, &cfg).unwrap();
    let weights = |run: &Pretrainer| run.vae().named_tensors().into_iter().map(|(_, t)| t.copy()).collect::<Vec<_>>();
    let changed = |a: &[tch::Tensor], b: &[tch::Tensor]| a.iter().zip(b).any(|(x, y)| !x.equal(y));
    let mut history = vec![weights(&run)];
    for _ in 0..6 {
        run.train_step();
        history.push(weights(&run));
    }
    // Updates 0-3 have factors 1, 1, 1, 0.5; from update 4 on the rate is 0.
    for (step, pair) in history.windows(2).enumerate() {
        assert_eq!(changed(&pair[0], &pair[1]), step < 4, "update {step}");
    }
}
