//! Which datasets a skill checkpoint may serve: its own; one with other rewards or goal
//! columns (kitchen-partial for a kitchen-mixed pretraining); nothing else, and for a
//! checkpoint without the training-inputs fingerprint, its own only.

use mosaud_data::{Dataset, FULL_OBS_DIM};
use mosaud_skills::checkpoint::CheckpointMeta;
use mosaud_skills::data_match::{DataMatch, check_training_data};
use mosaud_skills::fingerprint::{dataset_fingerprint, training_inputs_fingerprint};
use mosaud_skills::synthetic::{SyntheticSpec, synthetic_dataset};
use mosaud_skills::{PretrainConfig, SkillsConfig};
use std::path::Path;

fn meta_of(ds: &Dataset, with_inputs: bool) -> CheckpointMeta {
    let skills = SkillsConfig::default();
    CheckpointMeta {
        format: String::new(),
        step: 1,
        weights_file: String::new(),
        weights_sha256: String::new(),
        inputs_fingerprint: with_inputs.then(|| training_inputs_fingerprint(ds, skills.obs_dim)),
        skills,
        pretrain: PretrainConfig::default(),
        dataset_fingerprint: dataset_fingerprint(ds),
        dataset_name: ds.name.clone(),
    }
}

fn data() -> Dataset {
    synthetic_dataset(&SyntheticSpec { episodes: 3, episode_len: 30, ..Default::default() })
}

#[test]
fn the_same_data_and_data_with_other_rewards_or_goals_are_served() {
    let ds = data();
    let meta = meta_of(&ds, true);
    let dir = Path::new("runs/x/checkpoint");
    assert_eq!(check_training_data(&meta, dir, &ds, &dataset_fingerprint(&ds)).unwrap(), DataMatch::Same);

    let mut other_tasks = ds.clone();
    other_tasks.name = "other-tasks".into();
    other_tasks.rewards.iter_mut().for_each(|r| *r = 4.0 - *r);
    let obs_dim = meta.skills.obs_dim;
    assert!(obs_dim < FULL_OBS_DIM, "the test changes a goal column");
    for row in other_tasks.observations.chunks_mut(FULL_OBS_DIM) {
        row[FULL_OBS_DIM - 1] += 1.0;
    }
    assert_ne!(dataset_fingerprint(&other_tasks), meta.dataset_fingerprint);
    assert_eq!(
        check_training_data(&meta, dir, &other_tasks, &dataset_fingerprint(&other_tasks)).unwrap(),
        DataMatch::SameInputs
    );
}

#[test]
fn other_states_actions_or_episodes_are_refused_naming_the_folder_and_both_datasets() {
    let ds = data();
    let meta = meta_of(&ds, true);
    let dir = Path::new("runs/x/checkpoint");
    let mut changed: Vec<Dataset> = Vec::new();
    let mut d = ds.clone();
    d.observations[3] += 1e-3; // a state column of row 0
    changed.push(d);
    let mut d = ds.clone();
    d.actions[5] = -d.actions[5] - 0.5;
    changed.push(d);
    let mut d = ds.clone();
    d.timeouts[10] = true;
    changed.push(d);
    for (i, mut d) in changed.into_iter().enumerate() {
        d.name = format!("changed-{i}");
        let e = check_training_data(&meta, dir, &d, &dataset_fingerprint(&d)).unwrap_err().to_string();
        for part in ["runs/x/checkpoint", &ds.name, &d.name, "other observations, actions or episode boundaries"] {
            assert!(e.contains(part), "case {i}: {part:?} not in {e}");
        }
    }
}

#[test]
fn a_checkpoint_from_before_the_inputs_fingerprint_serves_its_own_data_only() {
    let ds = data();
    let meta = meta_of(&ds, false);
    let dir = Path::new("old/checkpoint");
    assert_eq!(check_training_data(&meta, dir, &ds, &dataset_fingerprint(&ds)).unwrap(), DataMatch::Same);
    let mut other_rewards = ds.clone();
    other_rewards.rewards[0] += 1.0;
    let e =
        check_training_data(&meta, dir, &other_rewards, &dataset_fingerprint(&other_rewards)).unwrap_err().to_string();
    assert!(e.contains("predates the training-inputs fingerprint"), "{e}");
    // And it reads back from JSON without the field.
    let json = serde_json::to_string(&meta).unwrap();
    assert!(!json.contains("inputs_fingerprint"), "{json}");
    let back: CheckpointMeta = serde_json::from_str(&json).unwrap();
    assert_eq!(back, meta);
}
