//! `Pretrainer`'s two modes: a run bound to `pretrain.out_dir`, whose resume refuses a changed
//! key that may not change on resume (naming it) and accepts one that may; and the in-memory
//! state for benchmarks, which trains exactly as a fresh run starts but writes nothing.
//! The tests share torch's global generator, so they take turns.

use mosaud_skills::synthetic::{SyntheticSpec, synthetic_dataset};
use mosaud_skills::trainer::CHECKPOINT_DIR;
use mosaud_skills::{PretrainConfig, PretrainError, Pretrainer, SkillsConfig};
use std::path::Path;
use std::sync::Mutex;

static TORCH: Mutex<()> = Mutex::new(());

fn tiny() -> SkillsConfig {
    SkillsConfig {
        encoder_obs_hidden: vec![16],
        gru_hidden: 8,
        gru_layers: 1,
        prior_hidden: vec![16],
        decoder_hidden: vec![16],
        ..Default::default()
    }
}

fn cfg(dir: &Path) -> PretrainConfig {
    PretrainConfig {
        out_dir: dir.to_path_buf(),
        steps: 4,
        batch_size: 16,
        log_every: 2,
        checkpoint_every: 2,
        val_fraction: 0.2,
        ..Default::default()
    }
}

#[test]
fn resume_names_the_keys_that_may_not_change() {
    let _turn = TORCH.lock().unwrap_or_else(|e| e.into_inner());
    tch::set_num_threads(1);
    let ds = synthetic_dataset(&SyntheticSpec { episodes: 4, episode_len: 40, ..Default::default() });
    let dir = tempfile::tempdir().unwrap();
    Pretrainer::open(&ds, &tiny(), &cfg(dir.path())).unwrap().run(None, &mut |_, _| {}).unwrap();

    let refused = |skills: &SkillsConfig, c: &PretrainConfig| match Pretrainer::open(&ds, skills, c) {
        Err(e @ PretrainError::Mismatch { .. }) => e.to_string(),
        other => panic!("expected a refused resume, got {other:?}"),
    };
    let e = refused(&tiny(), &PretrainConfig { batch_size: 8, ..cfg(dir.path()) });
    assert!(
        e.contains("`pretrain.batch_size`") && e.contains("checkpoint.json") && e.contains("`pretrain.steps`"),
        "{e}"
    );
    let mut c = cfg(dir.path());
    c.adam.lr = 1e-3;
    c.max_val_chunks = 7;
    let e = refused(&tiny(), &c);
    assert!(e.contains("`pretrain.adam.lr`, `pretrain.max_val_chunks` differ from"), "{e}");
    let e = refused(&SkillsConfig { kl_coef: 0.5, ..tiny() }, &cfg(dir.path()));
    assert!(
        e.contains("`[skills]`") && e.contains("`skills.kl_coef`") && e.contains("`skills.labels.block_size`"),
        "{e}"
    );

    // Keys that may change on resume: more steps, other intervals of logging, threads, the
    // label block size.
    let more = PretrainConfig { steps: 6, log_every: 3, threads: 1, flush_subnormals: false, ..cfg(dir.path()) };
    let mut skills = tiny();
    skills.labels.block_size = 64;
    let mut run = Pretrainer::open(&ds, &skills, &more).unwrap();
    assert_eq!(run.step(), 4, "resumed at the saved step");
    run.run(None, &mut |_, _| {}).unwrap();
    assert_eq!(run.step(), 6);
}

#[test]
fn in_memory_trains_as_a_fresh_run_and_writes_nothing() {
    let _turn = TORCH.lock().unwrap_or_else(|e| e.into_inner());
    tch::set_num_threads(1);
    let ds = synthetic_dataset(&SyntheticSpec { episodes: 4, episode_len: 40, ..Default::default() });
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    // One after the other: both draw from torch's one generator.
    let losses = |run: &mut Pretrainer| {
        (0..3).map(|_| run.train_step()).map(|(l, n, k)| [l, n, k].map(f64::to_bits)).collect::<Vec<_>>()
    };
    let bound = losses(&mut Pretrainer::open(&ds, &tiny(), &cfg(a.path())).unwrap());
    let mut held = Pretrainer::in_memory(&ds, &tiny(), &cfg(b.path())).unwrap();
    assert_eq!(losses(&mut held), bound, "the in-memory state trains as `mosaud pretrain` starts");
    for e in [held.save_checkpoint().unwrap_err(), held.run(None, &mut |_, _| {}).unwrap_err()] {
        assert!(matches!(e, PretrainError::InMemory { .. }) && e.to_string().contains("Pretrainer::open"), "{e}");
    }
    assert_eq!(std::fs::read_dir(b.path()).unwrap().count(), 0, "the in-memory state wrote into out_dir");
    assert!(!b.path().join(CHECKPOINT_DIR).exists());
}

#[test]
fn a_diverging_run_stops_naming_the_step_and_writes_no_checkpoint_after_it() {
    let _turn = TORCH.lock().unwrap_or_else(|e| e.into_inner());
    tch::set_num_threads(1);
    let ds = synthetic_dataset(&SyntheticSpec { episodes: 4, episode_len: 40, ..Default::default() });
    let dir = tempfile::tempdir().unwrap();
    let mut c = PretrainConfig { steps: 40, ..cfg(dir.path()) };
    // Adam moves every weight by about the learning rate per step: at 1e30 the losses
    // overflow f32 within a few steps.
    c.adam.lr = 1e30;
    let e = Pretrainer::open(&ds, &tiny(), &c).unwrap().run(None, &mut |_, _| {}).unwrap_err();
    let PretrainError::Diverged { step, quantity, .. } = &e else { panic!("expected a divergence, got {e:?}") };
    let text = e.to_string();
    assert!(text.contains(&format!("`{quantity}`")) && text.contains(&format!("at step {step}")), "{text}");
    assert!(text.contains("pretrain.adam.lr"), "{text}");
    assert!(*step > 1 && *step < 40, "stopped at its step, before the end: {step}");
    // Checkpoints come every 2 steps here: none holds the diverged state.
    let meta = dir.path().join(CHECKPOINT_DIR).join("checkpoint.json");
    if let Ok(text) = std::fs::read_to_string(&meta) {
        let saved: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert!(saved["step"].as_u64().unwrap() < *step, "{saved}");
    }
}
