//! `pretrain.ema_decay`: the run keeps a Polyak average of its weights, validates it, stores it
//! in the checkpoint and hands it on through `load_skill_model`; with the default 0 nothing of
//! that exists and the trained weights are the model.

use mosaud_skills::checkpoint::{open_weights, read_meta};
use mosaud_skills::synthetic::{SyntheticSpec, synthetic_dataset};
use mosaud_skills::trainer::{CHECKPOINT_DIR, EMA_PREFIX};
use mosaud_skills::{PretrainConfig, Pretrainer, SkillsConfig, load_skill_model};
use tch::{Device, Kind, Tensor};

fn small() -> (mosaud_data::Dataset, SkillsConfig) {
    let ds = synthetic_dataset(&SyntheticSpec { episodes: 8, episode_len: 40, ..Default::default() });
    let skills = SkillsConfig {
        encoder_obs_hidden: vec![16],
        gru_hidden: 8,
        prior_hidden: vec![16],
        decoder_hidden: vec![16],
        ..Default::default()
    };
    (ds, skills)
}

fn cfg(dir: &std::path::Path, ema_decay: f64) -> PretrainConfig {
    PretrainConfig {
        out_dir: dir.to_path_buf(),
        steps: 12,
        batch_size: 16,
        log_every: 6,
        checkpoint_every: 12,
        val_fraction: 0.2,
        ema_decay,
        ..Default::default()
    }
}

fn as_f64(ts: Vec<(String, Tensor)>) -> Vec<(String, Tensor)> {
    ts.into_iter().map(|(n, t)| (n, t.to_kind(Kind::Double))).collect()
}

#[test]
fn the_average_follows_the_formula_and_is_the_model_handed_on() {
    let (ds, skills) = small();
    let dir = tempfile::tempdir().unwrap();
    let d = 0.8;
    let mut run = Pretrainer::open(&ds, &skills, &cfg(dir.path(), d)).unwrap();
    // Recompute the average independently, in f64, from the trained weights after each step.
    let mut want = as_f64(run.vae().named_tensors());
    for _ in 0..12 {
        run.train_step();
        for ((_, a), (_, w)) in want.iter_mut().zip(as_f64(run.vae().named_tensors())) {
            *a = &*a * d + w * (1.0 - d);
        }
    }
    let got = as_f64(run.model().named_tensors());
    for ((name, a), (_, g)) in want.iter().zip(&got) {
        let err = (a - g).abs().max().double_value(&[]);
        assert!(err < 1e-6, "`{name}`: average off by {err}");
    }
    let trained = as_f64(run.vae().named_tensors());
    assert!(
        got.iter().zip(&trained).any(|((_, g), (_, w))| !g.allclose(w, 1e-7, 1e-9, false)),
        "the average differs from the last iterate"
    );

    // Validation scores the average; the checkpoint stores it; the loader hands it on.
    run.save_checkpoint().unwrap();
    let dir_c = dir.path().join(CHECKPOINT_DIR);
    let meta = read_meta(&dir_c).unwrap().unwrap();
    let stored = open_weights(&dir_c, &meta).unwrap().into_tensors();
    let (vae, _) = load_skill_model(&dir_c, Device::Cpu).unwrap();
    for (name, t) in vae.named_tensors() {
        let ema = &stored
            .iter()
            .find(|(n, _)| *n == format!("{EMA_PREFIX}{name}"))
            .unwrap_or_else(|| panic!("no `{EMA_PREFIX}{name}` stored"))
            .1;
        assert!(t.equal(ema), "`{name}`: load_skill_model does not hand on the average");
    }
    let (v_model, _) = run.validate();
    let plain_dir = tempfile::tempdir().unwrap();
    let mut plain = Pretrainer::open(&ds, &skills, &cfg(plain_dir.path(), 0.0)).unwrap();
    plain.warm_start(&dir_c).unwrap();
    let (v_trained, _) = plain.validate();
    assert_ne!(v_model, v_trained, "validation scores the average, not the trained weights");
}

#[test]
fn without_an_average_the_checkpoint_has_none() {
    let (ds, skills) = small();
    let dir = tempfile::tempdir().unwrap();
    let mut run = Pretrainer::open(&ds, &skills, &cfg(dir.path(), 0.0)).unwrap();
    run.run(None, &mut |_, _| {}).unwrap();
    let dir_c = dir.path().join(CHECKPOINT_DIR);
    let meta = read_meta(&dir_c).unwrap().unwrap();
    assert!(open_weights(&dir_c, &meta).unwrap().into_tensors().iter().all(|(n, _)| !n.starts_with(EMA_PREFIX)));
    let (vae, _) = load_skill_model(&dir_c, Device::Cpu).unwrap();
    for ((_, a), (_, b)) in vae.named_tensors().iter().zip(run.vae().named_tensors()) {
        assert!(a.equal(&b));
    }
}

#[test]
fn a_decay_outside_zero_to_one_is_refused_by_name() {
    let (ds, skills) = small();
    let e = Pretrainer::open(&ds, &skills, &cfg(tempfile::tempdir().unwrap().path(), 1.0)).unwrap_err().to_string();
    assert!(e.contains("pretrain.ema_decay"), "{e}");
}
