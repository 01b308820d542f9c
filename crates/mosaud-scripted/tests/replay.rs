//! `kitchen-env.md` §14.7: "Replaying an episode's actions from its recorded start state and
//! noise seed in the project env reproduces the recorded observations." Generated, written
//! and read back, then replayed in fresh envs: bit for bit with the stored seed, different
//! with any other.

use mosaud_base::Env;
use mosaud_data::{AGENT_OBS_DIM, Dataset, WriteOptions, read_dataset, write_d4rl};
use mosaud_env::{KitchenConfig, KitchenEnv, KitchenTask, RewardMode, TaskSelection, TaskSetName, load_shared_model};
use mosaud_scripted::episode::generator_env_config;
use mosaud_scripted::generate::{GenerateSpec, generate};

/// Resets `env` with `seed`, steps the recorded actions of episode `span`, and returns the
/// rows (within the episode) whose observation `[..30]` is not bit-identical to the recorded
/// one, and the rows whose reward differs (`None` when the env's targets are not the
/// dataset's, so its rewards are not comparable).
fn replay(
    env: &mut KitchenEnv,
    ds: &Dataset,
    span: std::ops::Range<usize>,
    seed: u64,
    compare_rewards: bool,
) -> (Vec<usize>, Vec<usize>) {
    let same = |obs: &[f32], row: usize| {
        obs.iter().zip(&ds.observation(row)[..AGENT_OBS_DIM]).all(|(a, b)| a.to_bits() == b.to_bits())
    };
    let first = env.reset(seed).unwrap();
    let (mut obs_diff, mut rew_diff) = (vec![], vec![]);
    if !same(&first, span.start) {
        obs_diff.push(0);
    }
    for row in span.clone() {
        let step = env.step(ds.action(row)).unwrap();
        assert!(!step.done() || row + 1 == span.end, "the replay env ended the episode at row {row}");
        if compare_rewards && step.reward != ds.rewards[row] {
            rew_diff.push(row - span.start);
        }
        if row + 1 < span.end && !same(&step.observation, row + 1) {
            obs_diff.push(row + 1 - span.start);
        }
    }
    (obs_diff, rew_diff)
}

#[test]
fn replay_from_the_noise_seed_reproduces_the_observations() {
    let model = load_shared_model().expect("kitchen assets: run `cargo xtask setup`");
    let mut spec = GenerateSpec::new(TaskSetName::Complete, 3);
    spec.episodes = Some(2);
    let (ds, meta, _) = generate(&spec, model.clone(), &|| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("complete.hdf5");
    write_d4rl(&path, &ds, &meta, &WriteOptions::default()).unwrap();
    let file = read_dataset(&path).unwrap();
    let (ds, seeds) = (&file.dataset, &file.meta.episode_noise_seeds);
    assert_eq!(seeds.len(), 2, "one noise seed per episode");
    assert_ne!(seeds[0], seeds[1]);

    // The generator's own config, and the one `mosaud skills replay` uses (all seven tasks as
    // targets, the time limit just past the episode): tasks and limit leave the trajectory alone.
    let longest = ds.episodes().iter().map(|r| r.len()).max().unwrap();
    let skills_replay = KitchenConfig {
        tasks: TaskSelection::List(KitchenTask::ALL.to_vec()),
        reward_mode: RewardMode::Dataset,
        max_episode_steps: longest + 4,
        ..Default::default()
    };
    for (config, compare_rewards) in [(generator_env_config(spec.step_cap), true), (skills_replay, false)] {
        let mut env = KitchenEnv::with_model(model.clone(), config).unwrap();
        for (e, span) in ds.episodes().into_iter().enumerate() {
            let (obs_diff, rew_diff) = replay(&mut env, ds, span.clone(), seeds[e], compare_rewards);
            assert!(
                obs_diff.is_empty(),
                "episode {e}: {} of {} observations differ, first at row {:?}",
                obs_diff.len(),
                span.len(),
                obs_diff.first()
            );
            assert!(rew_diff.is_empty(), "episode {e}: rewards differ at rows {rew_diff:?}");
        }
    }

    // Any other seed (here: the other episode's) gives other noise, hence other observations
    // from the first row on.
    let mut env = KitchenEnv::with_model(model, generator_env_config(spec.step_cap)).unwrap();
    let span = ds.episodes()[0].clone();
    let (obs_diff, _) = replay(&mut env, ds, span.clone(), seeds[1], false);
    assert_eq!(obs_diff.first(), Some(&0));
    assert!(obs_diff.len() > span.len() * 9 / 10, "only {} of {} observations differ", obs_diff.len(), span.len());
}
