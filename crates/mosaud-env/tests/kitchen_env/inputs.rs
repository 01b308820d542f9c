//! Bad input: actions, state, configs, models, and a diverging simulation.

use super::common::{ZERO_ACTION, env, model};
use mosaud_base::{Env, EnvError};
use mosaud_env::layout::{INIT_QPOS, NV};
use mosaud_env::model::check_kitchen_sizes;
use mosaud_env::{AssetDir, KitchenConfig, KitchenEnv, TaskSelection};
use mujoco_rs::prelude::MjModel;
use std::sync::{Arc, Mutex};

/// Collects formatted `tracing` output of the current thread.
#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl std::io::Write for Captured {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for Captured {
    type Writer = Captured;
    fn make_writer(&'a self) -> Captured {
        self.clone()
    }
}

#[test]
fn bad_actions_name_the_problem() {
    let mut e = env(KitchenConfig::default());
    assert!(matches!(e.step(&ZERO_ACTION), Err(EnvError::EpisodeOver)), "step before reset");
    e.reset(0).unwrap();
    let msg = e.step(&[0.0; 7]).unwrap_err().to_string();
    assert!(msg.contains("7 entries") && msg.contains("expected 9"), "{msg}");
    let mut a = ZERO_ACTION;
    a[3] = f32::NAN;
    let msg = e.step(&a).unwrap_err().to_string();
    assert!(msg.contains("action[3]") && msg.contains("NaN"), "{msg}");
    a[3] = f32::INFINITY;
    let msg = e.step(&a).unwrap_err().to_string();
    assert!(msg.contains("action[3]") && msg.contains("inf"), "{msg}");
    // Rejected actions do not advance the episode; out-of-range values are clipped.
    let s = e.step(&[5.0; 9]).unwrap();
    assert_eq!(s.info.step, 1);
    assert!(e.step(&[-5.0; 9]).is_ok());
}

#[test]
fn bad_states_and_configs_are_refused() {
    let mut e = env(KitchenConfig::default());
    e.reset(0).unwrap();
    let msg = e.set_state(&INIT_QPOS[..29], &[0.0; NV]).unwrap_err().to_string();
    assert!(msg.contains("qpos has 29 entries, expected 30"), "{msg}");
    let mut q = INIT_QPOS;
    q[4] = f64::NAN;
    assert!(e.set_state(&q, &[0.0; NV]).unwrap_err().to_string().contains("not finite"));

    let bad = KitchenConfig { substeps: 0, ..KitchenConfig::default() };
    let msg = KitchenEnv::with_model(model(), bad).unwrap_err().to_string();
    assert!(msg.contains("substeps"), "{msg}");
    let bad = KitchenConfig { tasks: TaskSelection::List(vec![]), ..KitchenConfig::default() };
    assert!(KitchenEnv::with_model(model(), bad).is_err());

    let pendulum = MjModel::from_xml_string(
        "<mujoco><worldbody><body><joint type='hinge'/><geom size='0.1'/></body></worldbody></mujoco>",
    )
    .unwrap();
    let msg = check_kitchen_sizes(&pendulum).unwrap_err().to_string();
    assert!(msg.contains("nq 1") && msg.contains("nq 30"), "{msg}");

    let msg = AssetDir::open(std::path::Path::new("/nonexistent/kitchen_franka")).unwrap_err().to_string();
    assert!(msg.contains("cargo xtask setup"), "{msg}");
}

#[test]
fn a_diverged_simulation_ends_the_episode_with_an_error() {
    let mut e = env(KitchenConfig::default());
    e.reset(0).unwrap();
    // A finite but absurd velocity: MuJoCo's mj_checkVel flags it (> 1e10) and resets the data.
    let mut v = [0.0; NV];
    v[0] = 1e11;
    e.set_state(&INIT_QPOS, &v).unwrap();
    let logs = Captured::default();
    let subscriber = tracing_subscriber::fmt().with_writer(logs.clone()).with_ansi(false).finish();
    let result = tracing::subscriber::with_default(subscriber, || e.step(&ZERO_ACTION));
    let text = String::from_utf8(logs.0.lock().unwrap().clone()).unwrap();
    // MuJoCo's own message (through the log handler) and the env's report, as tracing warnings.
    assert!(text.contains("WARN") && text.contains("mujoco"), "{text}");
    assert!(text.contains("kitchen episode ended"), "{text}");
    match result {
        Err(EnvError::Diverged { step, detail }) => {
            assert_eq!(step, 1);
            assert!(detail.contains("qvel"), "{detail}");
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
    assert!(matches!(e.step(&ZERO_ACTION), Err(EnvError::EpisodeOver)));
    // The env recovers on reset.
    e.reset(0).unwrap();
    let s = e.step(&ZERO_ACTION).unwrap();
    assert!(s.observation.iter().all(|x| x.is_finite()));
}
