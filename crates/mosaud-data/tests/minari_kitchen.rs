//! Minari's kitchen datasets as the `minari` library writes them: gymnasium-robotics dict
//! observations (`observations/observation` 59-d, `desired_goal/<task>`, `achieved_goal/<task>`).
//!
//! `data/minari_kitchen_tiny.hdf5` was recorded by `minari.DataCollector` over
//! gymnasium-robotics' FrankaKitchen-v1 (`make_minari_kitchen.py` beside this file, which also
//! wrote `data/minari_kitchen_tiny.json` with the values read back by h5py).

use mosaud_data::{FileLayout, Semantics, read_dataset};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// Goal-block columns (after the 30 qpos columns) of each task, as gymnasium-robotics indexes
/// them (`OBS_ELEMENT_INDICES`), and its goal (`OBS_ELEMENT_GOALS`, `kitchen-env.md` §7).
const GOALS: [(&str, &[usize], &[f64]); 4] = [
    ("microwave", &[22], &[-0.75]),
    ("kettle", &[23, 24, 25, 26, 27, 28, 29], &[-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06]),
    ("light switch", &[17, 18], &[-0.69, -0.05]),
    ("slide cabinet", &[19], &[0.37]),
];

#[test]
fn a_file_written_by_minari_reads_as_60d_rows_with_the_goal_block() {
    let path = data("minari_kitchen_tiny.hdf5");
    let expected: Value =
        serde_json::from_str(&std::fs::read_to_string(data("minari_kitchen_tiny.json")).unwrap()).unwrap();
    let episodes = expected["episodes"].as_array().unwrap();
    let f = read_dataset(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(f.layout, FileLayout::Minari);
    assert_eq!(f.semantics, Semantics::GymnasiumRobotics);
    assert!(f.semantics.describe().contains("true qpos"), "{}", f.semantics.describe());
    assert!(f.plausibility.is_clean(), "{}", f.plausibility.summary());
    let d = &f.dataset;
    // 3 + 5 + 5 steps: the trailing observation of each episode is dropped.
    assert_eq!(d.episode_ends, vec![3, 8, 13]);
    assert_eq!(d.len(), 13);
    assert_eq!(d.observations.len(), 13 * 60);

    for (e, (range, ep)) in d.episodes().into_iter().zip(episodes).enumerate() {
        let obs = ep["observation"].as_array().unwrap();
        assert_eq!(obs.len(), range.len() + 1, "episode {e}: T + 1 observations in the file");
        for (t, row) in range.clone().enumerate() {
            let gym = floats(&obs[t]);
            assert_eq!(gym.len(), 59);
            let got = d.observation(row);
            // Robot qpos, then object qpos (after the 9 robot velocities); velocities dropped.
            for i in 0..9 {
                assert_eq!(got[i], gym[i] as f32, "episode {e} step {t} robot qpos {i}");
            }
            for i in 0..21 {
                assert_eq!(got[9 + i], gym[18 + i] as f32, "episode {e} step {t} object qpos {i}");
            }
            // Goal block: each task's desired_goal at its qpos index, zeros elsewhere.
            let mut want = [0.0f32; 30];
            for (task, idx, goal) in GOALS {
                let stored = floats(&ep["desired_goal"][task]);
                assert_eq!(stored.len(), goal.len());
                for ((&i, &g), &s) in idx.iter().zip(goal).zip(&stored) {
                    assert!((s - g).abs() < 1e-12, "{task}: desired_goal {s} vs gymnasium-robotics' {g}");
                    want[i] = s as f32;
                }
            }
            assert_eq!(&got[30..], &want, "episode {e} step {t} goal block");
            let act = floats(&ep["actions"][t]);
            assert_eq!(d.action(row), act.iter().map(|&a| a as f32).collect::<Vec<_>>().as_slice());
        }
        let rewards: Vec<f32> = floats(&ep["rewards"]).iter().map(|&r| r as f32).collect();
        assert_eq!(&d.rewards[range.clone()], rewards.as_slice(), "episode {e} rewards");
        let flags = |k: &str| ep[k].as_array().unwrap().iter().map(|b| b.as_bool().unwrap()).collect::<Vec<_>>();
        assert_eq!(&d.terminals[range.clone()], flags("terminations").as_slice(), "episode {e} terminations");
        assert_eq!(&d.timeouts[range.clone()], flags("truncations").as_slice(), "episode {e} truncations");
    }
    // What the script set up: episode 0 puts the four objects at their goals, so its third
    // step pays 4 (on the true qpos) and terminates; episodes 1 and 2 are truncated at 5 steps.
    assert_eq!(&d.rewards[..3], &[0.0, 0.0, 4.0]);
    assert_eq!((d.terminals[2], d.timeouts[2]), (true, false));
    assert_eq!((d.terminals[7], d.timeouts[7], d.timeouts[12]), (false, true, true));
    // The kettle starts where gymnasium-robotics' init state has it (`kitchen-env.md` §6).
    let kettle = &d.observation(0)[23..26];
    for (k, want) in kettle.iter().zip([-0.269, 0.350, 1.619]) {
        assert!((k - want).abs() < 2e-3, "{kettle:?}");
    }
}
