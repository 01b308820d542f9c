//! Shared fixtures: one model per test process, env builders, hand-set states.

use mosaud_env::layout::{INIT_QPOS, NQ, NV};
use mosaud_env::{KitchenConfig, KitchenEnv, KitchenTask, RewardMode, TaskSelection, load_shared_model};
use mujoco_rs::prelude::MjModel;
use std::sync::{Arc, OnceLock};

/// The kitchen model, loaded once for all tests of this binary.
pub fn model() -> Arc<MjModel> {
    static MODEL: OnceLock<Arc<MjModel>> = OnceLock::new();
    MODEL.get_or_init(|| load_shared_model().expect("run `cargo xtask setup` first")).clone()
}

pub fn config(tasks: &[KitchenTask], mode: RewardMode, noise: bool) -> KitchenConfig {
    KitchenConfig {
        tasks: TaskSelection::List(tasks.to_vec()),
        reward_mode: mode,
        observation_noise: noise,
        ..KitchenConfig::default()
    }
}

pub fn env(config: KitchenConfig) -> KitchenEnv {
    KitchenEnv::with_model(model(), config).unwrap()
}

/// `INIT_QPOS` with `task`'s joints moved to `goal + offset` along its first index: the
/// L2 distance to the goal is then exactly |offset| (up to rounding).
pub fn qpos_at_distance(task: KitchenTask, offset: f64) -> [f64; NQ] {
    let mut q = INIT_QPOS;
    for (&i, &g) in task.indices().iter().zip(task.goal()) {
        q[i] = g;
    }
    q[task.indices()[0]] += offset;
    q
}

/// `INIT_QPOS` with the given tasks' joints at their goals, zero velocity.
pub fn state_with_goals(tasks: &[KitchenTask]) -> ([f64; NQ], [f64; NV]) {
    let mut q = INIT_QPOS;
    for t in tasks {
        for (&i, &g) in t.indices().iter().zip(t.goal()) {
            q[i] = g;
        }
    }
    (q, [0.0; NV])
}

pub const ZERO_ACTION: [f32; 9] = [0.0; 9];
