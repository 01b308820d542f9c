//! D4RL's `Robot_VelAct` controller: a 9-d velocity action in [-1, 1] becomes position-servo
//! targets (`kitchen-env.md` §5).
//!
//! One env step: `v = 0 + 2·clip(a, -1, 1)`, `v = clip(v, ±10)`, `ctrl = q̃ + dt·v`,
//! `ctrl = clip(ctrl, pos_bound)`, where `q̃` is the robot qpos of the most recent (noisy)
//! observation and `dt = substeps · timestep` (0.08 s). MuJoCo then clamps `ctrl` to the
//! actuator ctrlrange (`ctrllimited`), which narrows joint 6 to [0, 2.1817]; the clamp is
//! repeated here so the stored ctrl is the effective one.

use crate::layout::N_ROBOT;

/// D4RL `act_mid` / `act_amp`: action = mid + a·amp after clipping to [-1, 1].
pub const ACT_MID: f64 = 0.0;
pub const ACT_AMP: f64 = 2.0;
/// D4RL `robot_vel_bound` (±10 rad/s or m/s; inactive because |v| ≤ 2).
pub const VEL_BOUND: f64 = 10.0;

/// D4RL `robot_pos_bound` per robot joint, `[low, high]`.
pub const POS_BOUND: [[f64; 2]; N_ROBOT] = [
    [-2.9, 2.9],
    [-1.8, 1.8],
    [-2.9, 2.9],
    [-3.1, 0.0],
    [-2.9, 2.9],
    [0.0, 3.8],
    [-2.9, 2.9],
    [0.0, 0.04],
    [0.0, 0.04],
];

/// Servo targets for `action` from the noisy robot qpos `base` held over `dt` seconds.
///
/// `ctrlrange` is the actuator range from the model (MuJoCo clamps to it too); passing it makes
/// the written ctrl equal to what the servo actually uses. The arithmetic order matches D4RL
/// (and the parity script) so results agree bit for bit.
pub fn servo_targets(action: &[f32], base: &[f64], dt: f64, ctrlrange: &[[f64; 2]; N_ROBOT], out: &mut [f64]) {
    debug_assert!(action.len() == N_ROBOT && base.len() >= N_ROBOT && out.len() == N_ROBOT);
    for i in 0..N_ROBOT {
        let a = f64::from(action[i]).clamp(-1.0, 1.0);
        let v = (ACT_MID + a * ACT_AMP).clamp(-VEL_BOUND, VEL_BOUND);
        let target = base[i] + v * dt;
        let [lo, hi] = POS_BOUND[i];
        let [clo, chi] = ctrlrange[i];
        out[i] = target.clamp(lo, hi).clamp(clo, chi);
    }
}

/// Inverse map used to turn recorded servo targets into actions (D4RL `parse_demos.py`):
/// `a = clip((ctrl − q̃) / dt / 2, ±0.999)`.
pub fn action_from_servo_targets(ctrl: &[f64], base: &[f64], dt: f64) -> Vec<f32> {
    ctrl.iter().zip(base).map(|(c, q)| (((c - q) / dt - ACT_MID) / ACT_AMP).clamp(-0.999, 0.999) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    // The MJCF's actuator ctrlrange, verbatim (its 3.1416 is not meant as π).
    #[allow(clippy::approx_constant)]
    const RANGE: [[f64; 2]; N_ROBOT] = [
        [-2.9671, 2.9671],
        [-1.8326, 1.8326],
        [-2.9671, 2.9671],
        [-3.1416, 0.0],
        [-2.9671, 2.9671],
        [-3.7525, 2.1817],
        [-2.9671, 2.9671],
        [0.0, 0.04],
        [0.0, 0.04],
    ];

    #[test]
    fn velocity_scaling_clipping_and_bounds() {
        let base = [0.1, 0.0, 0.0, -1.0, 0.0, 2.15, 2.85, 0.02, 0.039];
        let action = [0.5, -3.0, 1.0, 0.25, 0.0, 1.0, 1.0, -1.0, 1.0];
        let mut out = [0.0; N_ROBOT];
        servo_targets(&action, &base, 0.08, &RANGE, &mut out);
        assert!((out[0] - (0.1 + 0.08)).abs() < 1e-15); // 2·0.5·0.08
        assert!((out[1] - (-0.16)).abs() < 1e-15); // a clipped to -1 first
        assert!((out[3] - (-1.0 + 0.04)).abs() < 1e-15);
        assert_eq!(out[5], 2.1817); // joint 6: pos_bound allows 3.8, ctrlrange stops at 2.1817
        assert_eq!(out[6], 2.9); // pos_bound tighter than ctrlrange
        assert_eq!(out[7], 0.0);
        assert_eq!(out[8], 0.04);
        let back = action_from_servo_targets(&out[..1], &base[..1], 0.08);
        assert!((back[0] - 0.5).abs() < 1e-6);
    }
}
