//! An interrupted pretraining, resumed from its checkpoint, ends with the same weights and
//! optimiser state and weight average as an uninterrupted run, in fp32 and in bf16 (and a
//! run continues in the other precision) (with a decaying learning rate,
//! whose factor must follow the global step across the restart). Its own test binary: one torch thread, and no
//! other test touching torch's global RNG meanwhile.

use mosaud_nn::{LrSchedule, LrScheduleKind, Precision};
use mosaud_skills::checkpoint::{open_weights, read_meta};
use mosaud_skills::synthetic::{SyntheticSpec, synthetic_dataset};
use mosaud_skills::trainer::CHECKPOINT_DIR;
use mosaud_skills::{PretrainConfig, Pretrainer, SkillsConfig, load_skill_model};
use tch::Device;

#[test]
fn resume_equals_uninterrupted() {
    tch::set_num_threads(1);
    resume_equals_uninterrupted_in(Precision::Fp32);
    // bf16 (issue 20): exact per precision, and a bf16 checkpoint continues in fp32.
    if mosaud_nn::precision::amx_bf16_available() {
        resume_equals_uninterrupted_in(Precision::Bf16);
    }
}

fn resume_equals_uninterrupted_in(precision: Precision) {
    let ds = synthetic_dataset(&SyntheticSpec { episodes: 6, episode_len: 60, ..Default::default() });
    let skills = SkillsConfig {
        encoder_obs_hidden: vec![32, 32],
        gru_hidden: 16,
        prior_hidden: vec![32, 32],
        decoder_hidden: vec![32, 32],
        precision: Some(precision),
        ..Default::default()
    };
    let cfg = |dir: &std::path::Path| PretrainConfig {
        out_dir: dir.to_path_buf(),
        steps: 25,
        batch_size: 32,
        log_every: 5,
        checkpoint_every: 10,
        val_fraction: 0.2,
        lr_schedule: LrSchedule::decay(LrScheduleKind::Cosine, 5, 20, 0.1),
        ema_decay: 0.9,
        ..Default::default()
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());

    let mut straight = Pretrainer::open(&ds, &skills, &cfg(a.path())).unwrap();
    straight.run(None, &mut |_, _| {}).unwrap();

    // Interrupted at step 17: the last checkpoint is step 10; steps 11..17 are lost.
    let mut first = Pretrainer::open(&ds, &skills, &cfg(b.path())).unwrap();
    first.run(Some(17), &mut |_, _| {}).unwrap();
    drop(first);
    let mut resumed = Pretrainer::open(&ds, &skills, &cfg(b.path())).unwrap();
    assert_eq!(resumed.step(), 10, "resumes from the last checkpoint");
    resumed.run(None, &mut |_, _| {}).unwrap();
    assert_eq!(resumed.step(), 25);

    let load = |dir: &std::path::Path| {
        let d = dir.join(CHECKPOINT_DIR);
        let meta = read_meta(&d).unwrap().unwrap();
        let t = open_weights(&d, &meta).unwrap().into_tensors();
        (meta, t)
    };
    let ((ma, ta), (mb, tb)) = (load(a.path()), load(b.path()));
    assert_eq!(ma.step, 25);
    assert_eq!(mb.step, 25);
    assert_eq!(ta.len(), tb.len());
    assert!(ta.iter().any(|(n, _)| n.starts_with("ema.")), "the weight average is checkpointed");
    for ((na, xa), (nb, xb)) in ta.iter().zip(&tb) {
        assert_eq!(na, nb);
        assert!(xa.equal(xb), "tensor `{na}` differs between the resumed and the uninterrupted run");
    }
    assert_eq!(ma.weights_sha256, mb.weights_sha256);

    // The CSV of the resumed run has no duplicated steps.
    let csv = std::fs::read_to_string(b.path().join("metrics.csv")).unwrap();
    let steps: Vec<&str> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(steps, ["0", "5", "10", "15", "20", "25"]);

    // A changed config refuses to resume, naming the folder.
    let mut other = cfg(b.path());
    other.adam.lr = 1e-2;
    let e = Pretrainer::open(&ds, &skills, &other).unwrap_err().to_string();
    assert!(e.contains("checkpoint") && e.contains("[pretrain]"), "{e}");
    let mut other = cfg(b.path());
    other.lr_schedule.decay_end = 30;
    let e = Pretrainer::open(&ds, &skills, &other).unwrap_err().to_string();
    assert!(e.contains("[pretrain]"), "a changed schedule refuses to resume: {e}");
    let mut other = cfg(b.path());
    other.ema_decay = 0.0;
    let e = Pretrainer::open(&ds, &skills, &other).unwrap_err().to_string();
    assert!(e.contains("[pretrain]"), "a changed ema_decay refuses to resume: {e}");

    // Another precision continues the same run (fp32 weights and Adam state either way).
    let other = SkillsConfig { precision: Some(Precision::Fp32), ..skills.clone() };
    let longer = PretrainConfig { steps: 30, ..cfg(b.path()) };
    let mut continued = Pretrainer::open(&ds, &other, &longer).unwrap();
    assert_eq!(continued.step(), 25);
    continued.run(None, &mut |_, _| {}).unwrap();
    assert_eq!(continued.step(), 30);
    drop(continued);

    // The frozen model loads for the online phase.
    let (vae, meta) = load_skill_model(&b.path().join(CHECKPOINT_DIR), Device::Cpu).unwrap();
    assert_eq!(meta.step, 30);
    assert_eq!(mosaud_core::SkillModel::horizon(&vae), 4);
}
