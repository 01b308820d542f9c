//! Fixed numbers of the D4RL kitchen: reset state and observation noise
//! (`shared/docs/kitchen-env.md` §3, §4, §6); the dimensions are
//! [`mosaud_base::kitchen_dims`], re-exported here.

pub use mosaud_base::kitchen_dims::{ACTION_DIM, AGENT_OBS_DIM, FULL_OBS_DIM, N_OBJECT, N_ROBOT, NQ, NV};

/// The state every episode starts from: `init_qpos` of D4RL's `kitchen_multitask_v0.py`
/// (not the MJCF keyframe). qvel is zero. The kettle quaternion (23..30 → w at 26) is stored
/// un-normalised (norm ≈ 1.00622) exactly as in D4RL; MuJoCo normalises it on the first step.
pub const INIT_QPOS: [f64; NQ] = [
    1.48388023e-01,
    -1.76848573e+00,
    1.84390296e+00,
    -2.47685760e+00,
    2.60252026e-01,
    7.12533105e-01,
    1.59515394e+00,
    4.79267505e-02,
    3.71350919e-02,
    -2.66279850e-04,
    -5.18043486e-05,
    3.12877220e-05,
    -4.51199853e-05,
    -3.90842156e-06,
    -4.22629655e-05,
    6.28065475e-05,
    4.04984708e-05,
    4.62730939e-04,
    -2.26906415e-04,
    -4.65501369e-04,
    -6.44129196e-03,
    -1.77048263e-03,
    1.08009684e-03,
    -2.69397440e-01,
    3.50383255e-01,
    1.61944683e+00,
    1.00618764e+00,
    4.06395120e-03,
    -6.62095997e-03,
    -2.68278933e-04,
];

/// Half-width of the uniform observation noise per qpos entry: 0.1 × `pos_noise_amp` of
/// D4RL's `franka_config.xml`. Drawn fresh for every observation; the goal block has none.
pub const OBS_NOISE_AMP: [f64; NQ] = [
    // arm joints 1-7, fingers
    0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, // knob 1, burner 1
    0.0005, 0.0005, // knobs / burners 2-4
    0.00005, 0.00005, 0.00005, 0.00005, 0.00005, 0.00005, // light switch, light slide, slide door
    0.0005, 0.0005, 0.0005, // left hinge, right hinge, microwave
    0.01, 0.01, 0.01, // kettle x, y, z
    0.0005, 0.0005, 0.0005, // kettle qw, qx, qy
    0.01, 0.01, 0.01, // kettle qz
    0.0005,
];
