//! The kitchen's dimensions, in one place (`kitchen-env.md` §2–§4). The environment, the
//! dataset readers and the model configs' defaults all take them from here.

/// Robot joints: 7 arm + 2 gripper fingers (qpos entries and actuators).
pub const N_ROBOT: usize = 9;
/// Object qpos entries (microwave, kettle, knobs, light switch, cabinets).
pub const N_OBJECT: usize = 21;
/// Full qpos length.
pub const NQ: usize = N_ROBOT + N_OBJECT;
/// Full qvel length (the kettle's free joint has 7 qpos entries but 6 velocities).
pub const NV: usize = 29;
/// D4RL's observation: qpos (30) followed by the goal block (30).
pub const FULL_OBS_DIM: usize = 2 * NQ;
/// The agent's observation: the first 30 entries (goal block dropped).
pub const AGENT_OBS_DIM: usize = NQ;
/// Low-level action: one velocity target per robot joint, in `[-1, 1]`.
pub const ACTION_DIM: usize = N_ROBOT;
