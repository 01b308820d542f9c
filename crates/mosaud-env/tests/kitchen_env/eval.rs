//! Parallel evaluation equals serial; seeding.

use super::common::{ZERO_ACTION, env, model};
use mosaud_base::Env;
use mosaud_base::rng::{RandomStream, Xoshiro256};
use mosaud_env::eval::EvalOptions;
use mosaud_env::eval::mean_return;
use mosaud_env::layout::{NQ, OBS_NOISE_AMP};
use mosaud_env::skill::skill_policy;
use mosaud_env::{KitchenConfig, evaluate};

/// A per-episode stateful policy: a feedback term on the observation plus seeded noise, so
/// each episode's trajectory depends on both its seed and its observations.
fn make_policy(seed: u64) -> impl FnMut(&[f32]) -> Vec<f32> {
    let mut rng = Xoshiro256::seed_from_u64(seed ^ 0xA5A5);
    move |obs: &[f32]| (0..9).map(|i| (0.5 * rng.next_signed()) as f32 - 0.3 * obs[i]).collect()
}

#[test]
fn parallel_evaluation_equals_serial() {
    let cfg = KitchenConfig { max_episode_steps: 25, ..KitchenConfig::default() };
    let seeds = [42, 43, 44, 45, 46];
    let m = model();
    let serial = evaluate(&m, &cfg, &seeds, EvalOptions { threads: 1 }, || make_policy).unwrap();
    let parallel = evaluate(&m, &cfg, &seeds, EvalOptions { threads: 2 }, || make_policy).unwrap();
    assert_eq!(serial, parallel);
    assert_eq!(serial.iter().map(|r| r.seed).collect::<Vec<_>>(), seeds.to_vec());
    assert!(serial.iter().all(|r| r.steps == 25 && r.truncated && !r.terminated));
    // Distinct seeds give distinct episodes.
    assert_ne!(serial[0].final_observation, serial[1].final_observation);
    assert_eq!(mean_return(&serial), 0.0, "random motion completes no task in 25 steps");
}

#[test]
fn parallel_evaluation_of_a_skill_policy_equals_serial() {
    // High level: a seeded random skill every 4 steps; decoder: a fixed linear map of
    // (obs, skill), as a learned decoder would be, just cheaper.
    let make = |seed: u64| {
        let mut rng = Xoshiro256::seed_from_u64(seed);
        skill_policy(
            4,
            move |_obs: &[f32]| (0..8).map(|_| rng.next_signed() as f32).collect(),
            |obs: &[f32], z: &[f32]| (0..9).map(|i| 0.6 * z[i % 8] - 0.2 * obs[i]).collect(),
        )
    };
    let cfg = KitchenConfig { max_episode_steps: 14, ..KitchenConfig::default() };
    let seeds = [1, 2, 3];
    let m = model();
    let serial = evaluate(&m, &cfg, &seeds, EvalOptions { threads: 1 }, || make).unwrap();
    let parallel = evaluate(&m, &cfg, &seeds, EvalOptions { threads: 3 }, || make).unwrap();
    assert_eq!(serial, parallel);
    let all_cores = evaluate(&m, &cfg, &seeds, EvalOptions { threads: 0 }, || make).unwrap();
    assert_eq!(serial, all_cores);
    assert!(serial.iter().all(|r| r.steps == 14));
}

#[test]
fn same_seed_same_episode_different_seed_different_noise() {
    let mut e = env(KitchenConfig::default());
    let run = |e: &mut mosaud_env::KitchenEnv, seed: u64| {
        let mut obs = vec![e.reset(seed).unwrap()];
        let mut full = vec![e.full_observation().to_vec()];
        let mut pi = make_policy(7);
        for _ in 0..15 {
            let a = pi(obs.last().unwrap());
            obs.push(e.step(&a).unwrap().observation);
            full.push(e.full_observation().to_vec());
        }
        (obs, full)
    };
    let a = run(&mut e, 5);
    let b = run(&mut e, 5); // same env, after another episode: still bit for bit equal
    let c = run(&mut env(KitchenConfig::default()), 5); // fresh env
    let d = run(&mut e, 6);
    assert_eq!(a, b);
    assert_eq!(a, c);
    assert_ne!(a.0[0], d.0[0], "a different seed must change the very first observation noise");

    // Noise within D4RL's amplitudes and really present; the goal block is exact.
    e.reset(8).unwrap();
    let qpos = e.data().qpos().to_vec();
    let full = e.full_observation();
    for i in 0..NQ {
        let dev = (full[i] - qpos[i]).abs();
        assert!(dev <= OBS_NOISE_AMP[i], "obs[{i}] off by {dev} > {}", OBS_NOISE_AMP[i]);
    }
    assert!((0..9).any(|i| (full[i] - qpos[i]).abs() > 1e-4), "robot noise missing");
    assert_eq!(full[NQ + 22], -0.75);

    // Noise off: the observation is the qpos (the first one holds the raw init quaternion).
    let mut quiet = env(KitchenConfig { observation_noise: false, ..KitchenConfig::default() });
    let obs = quiet.reset(1).unwrap();
    let want: Vec<f32> = quiet.data().qpos().iter().map(|&x| x as f32).collect();
    assert_eq!(obs, want);
    assert!((f64::from(obs[26]) - 1.006_187_64).abs() < 1e-6);
    let s = quiet.step(&ZERO_ACTION).unwrap();
    let q = quiet.data().qpos();
    let norm = (q[26] * q[26] + q[27] * q[27] + q[28] * q[28] + q[29] * q[29]).sqrt();
    assert!((norm - 1.0).abs() < 1e-9, "MuJoCo normalises the kettle quaternion on stepping");
    assert_eq!(s.observation.len(), quiet.observation_dim());
    assert_eq!(quiet.full_observation_f32().len(), 60);
}

/// The usage example of the crate docs (`src/lib.rs`), kept compiling and running here.
#[test]
fn usage_example() -> Result<(), mosaud_base::EnvError> {
    use mosaud_env::{KitchenEnv, execute_skill, load_shared_model};
    let model = load_shared_model()?; // verified assets, loaded once, shared by every env
    let mut env = KitchenEnv::with_model(model.clone(), KitchenConfig::default())?;
    let s0 = env.reset(7)?; // 30-d agent observation (goal block masked)
    let decoder = |obs: &[f32], skill: &[f32]| vec![0.1 * skill[0] - 0.01 * obs[0]; 9];
    let out = execute_skill(&mut env, &s0, &[0.5; 8], 4, 0.99, decoder)?;
    println!("R = {}, mask = {}, done = {}", out.transition.reward, out.transition.mask, out.transition.done);

    // Ten eval episodes on two threads, one policy worker each; identical to `threads: 1`.
    let seeds: Vec<u64> = (43..45).collect(); // the docs use 43..53; two keep the test quick
    let results = evaluate(&model, &KitchenConfig::default(), &seeds, EvalOptions { threads: 2 }, || {
        |_seed| |_obs: &[f32]| vec![0.0f32; 9]
    })?;
    println!("mean return {}", mosaud_env::eval::mean_return(&results));
    assert_eq!(results.len(), 2);
    Ok(())
}
