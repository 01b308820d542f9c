//! The common control law (`kitchen-env.md` §14.2): damped-least-squares Jacobian control of
//! the `end_effector` site, with gravity/Coriolis and joint-damping feed-forward, turned into
//! a D4RL velocity action.
//!
//! D4RL's servo target is `ctrl = q̃ + 0.08 · 2a` with `q̃` the *noisy* observed qpos. The
//! law first decides the servo target it wants from the true state, then solves for the
//! action from `q̃`: exactly how D4RL turned teleop servo targets into actions
//! (`parse_demos.py`: `a = (ctrl − q̃) / 0.08 / 2`), so observation noise does not jitter the arm.

use crate::scene::{Scene, SceneIds};
use mosaud_env::layout::INIT_QPOS;
use mujoco_rs::prelude::{MjData, MjModel};
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};
use std::sync::Arc;

/// Env step duration (40 × 2 ms).
pub const CONTROL_DT: f64 = 0.08;
/// Arm joints driven by the Jacobian.
const ARM: usize = 7;
/// Damping of the least-squares solve.
const DLS_LAMBDA: f64 = 0.01;
/// How close to a joint limit (rad) a joint counts as blocked in that direction.
const LIMIT_MARGIN: f64 = 0.01;
/// Gain of the null-space pull toward the reset posture, 1/s.
const NULL_GAIN: f64 = 0.3;

/// What one step asks of the arm.
#[derive(Debug, Clone, Copy)]
pub struct ArmCommand {
    pub target: Vector3<f64>,
    pub rot: Matrix3<f64>,
    /// Proportional gain, 1/s.
    pub kp: f64,
    /// Speed limit, m/s.
    pub vmax: f64,
    /// Finger opening target: 0.04 open, 0 closed.
    pub gripper: f64,
}

/// Per-model constants of the law.
#[derive(Debug, Clone)]
pub struct ArmModel {
    /// Servo gain per robot actuator.
    kp: [f64; 9],
    /// Joint damping per robot dof.
    damping: [f64; 9],
    /// Joint ranges of the arm joints.
    range: [[f64; 2]; ARM],
}

impl ArmModel {
    pub fn new(model: &MjModel) -> Self {
        let gain = model.actuator_gainprm();
        let damp = model.dof_damping();
        let range = model.jnt_range();
        Self {
            kp: std::array::from_fn(|i| gain[i][0]),
            damping: std::array::from_fn(|i| damp[i]),
            range: std::array::from_fn(|i| range[i]),
        }
    }
}

/// Rotation error as an angular velocity direction: ½ vee(R_e − R_eᵀ), R_e = R* Rᵀ.
pub fn rotation_error(target: &Matrix3<f64>, current: &Matrix3<f64>) -> Vector3<f64> {
    let e = target * current.transpose();
    let s = e - e.transpose();
    0.5 * Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)])
}

/// The action in [−0.999, 0.999]⁹ for `cmd`; `noisy_q` is the robot qpos of the latest
/// observation (the base of D4RL's servo target).
pub fn arm_action(
    data: &MjData<Arc<MjModel>>,
    ids: &SceneIds,
    arm: &ArmModel,
    scene: &Scene,
    cmd: &ArmCommand,
    noisy_q: &[f64],
) -> [f64; 9] {
    let mut v = cmd.kp * (cmd.target - scene.ee_pos);
    let speed = v.norm();
    if speed > cmd.vmax {
        v *= cmd.vmax / speed;
    }
    let w = (3.0 * rotation_error(&cmd.rot, &scene.ee_rot)).map(|x| x.clamp(-2.0, 2.0));
    let twist = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);

    let (jp, jr) = data.jac_site(true, true, ids.end_effector);
    let nv = jp.len() / 3;
    let mut j = SMatrix::<f64, 6, ARM>::zeros();
    for c in 0..ARM {
        for r in 0..3 {
            j[(r, c)] = jp[r * nv + c];
            j[(r + 3, c)] = jr[r * nv + c];
        }
    }
    // A joint at its limit cannot take its share of the motion (joint 2 starts past its
    // range in D4RL's init_qpos): drop such joints from the solve and spread the rest.
    // Redundancy: the null-space motion pulls the arm toward the reset posture, so the same
    // hand pose is reached with the same arm shape whatever came before (a drifting elbow
    // or wrist ends up against limits or furniture).
    let posture = SVector::<f64, ARM>::from_fn(|i, _| {
        let [lo, hi] = arm.range[i];
        (INIT_QPOS[i].clamp(lo + 0.1, hi - 0.1) - scene.qpos[i]) * NULL_GAIN
    });
    let mut qdot = SVector::<f64, ARM>::zeros();
    for _ in 0..3 {
        let jjt: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * DLS_LAMBDA;
        let Some(ch) = jjt.cholesky() else { break };
        let task = j.transpose() * ch.solve(&twist);
        let null = posture - j.transpose() * ch.solve(&(j * posture));
        qdot = task + null;
        let mut blocked = false;
        for i in 0..ARM {
            let [lo, hi] = arm.range[i];
            let q = scene.qpos[i];
            if (q <= lo + LIMIT_MARGIN && qdot[i] < 0.0) || (q >= hi - LIMIT_MARGIN && qdot[i] > 0.0) {
                if j.column(i).iter().any(|&x| x != 0.0) {
                    j.set_column(i, &Vector6::zeros());
                    blocked = true;
                }
                qdot[i] = 0.0;
            }
        }
        if !blocked {
            break;
        }
    }
    let bias = data.qfrc_bias();
    // Servo target = fixed part + s · motion part; the largest s ≤ 1 that keeps every arm
    // action inside ±0.999 scales the whole joint motion, which keeps its Cartesian direction
    // (clipping joints one by one would bend the path and twist the hand).
    let mut fixed = [0.0; ARM];
    let mut motion = [0.0; ARM];
    let mut s = 1.0f64;
    let lim = 0.999 * 2.0 * CONTROL_DT;
    for i in 0..ARM {
        // Held over one step the servo must supply damping·q̇ and cancel the bias force.
        fixed[i] = scene.qpos[i] + bias[i] / arm.kp[i] - noisy_q[i];
        motion[i] = qdot[i] * (CONTROL_DT + arm.damping[i] / arm.kp[i]);
        if motion[i].abs() > 1e-12 {
            let room = if motion[i] > 0.0 { lim - fixed[i] } else { -lim - fixed[i] };
            s = s.min((room / motion[i]).max(0.0));
        }
    }
    let mut out = [0.0; 9];
    for i in 0..9 {
        let offset = if i < ARM {
            fixed[i] + s * motion[i]
        } else {
            // Fingers: aim straight at the opening; the servo's full force holds a grasp.
            cmd.gripper - noisy_q[i]
        };
        out[i] = (offset / (2.0 * CONTROL_DT)).clamp(-0.999, 0.999);
    }
    out
}
