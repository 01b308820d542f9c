//! Kettle (`kitchen-env.md` §14.3, sped up as §14.5 proposes): grasp the left side post, lift,
//! carry to the goal area, tilt the wrist −25° about world x while lowering, release, rise.

use super::Ctx;
use crate::phase::{CLOSED, Phase};
use nalgebra::{Rotation3, Vector3};

/// Kettle goal position (qpos 23–25 goal).
const GOAL: Vector3<f64> = Vector3::new(-0.23, 0.75, 1.62);

fn post(sc: &crate::scene::Scene) -> Vector3<f64> {
    sc.kettle_pos + sc.kettle_rot * Vector3::new(-0.092, 0.0, 0.2)
}

fn clip(v: Vector3<f64>, m: f64) -> Vector3<f64> {
    v.map(|x| x.clamp(-m, m))
}

pub fn phases(ctx: &mut Ctx) -> Vec<Phase> {
    let s = ctx.style.speed;
    let pre = post(ctx.start) + Vector3::new(0.0, -0.15, 0.02) + ctx.style.jitter(0.015);
    let tilt = Rotation3::from_axis_angle(&Vector3::x_axis(), -25f64.to_radians() + ctx.style.uniform(-0.05, 0.05))
        .into_inner()
        * ctx.r0;
    let goal = GOAL + Vector3::new(ctx.style.uniform(-0.02, 0.02), ctx.style.uniform(-0.02, 0.02), 0.0);
    let lift_z = 1.72 + ctx.style.uniform(0.0, 0.03);
    vec![
        Phase::fixed("kettle: pre-grasp", 30, pre).vmax(0.9 * s).tol(0.03),
        Phase::to("kettle: approach", 15, |sc, _| post(sc)).tol(0.02),
        Phase::to("kettle: grasp", 7, |sc, _| post(sc)).gripper(CLOSED),
        Phase::to("kettle: lift", 12, move |sc, _| sc.ee_pos + Vector3::new(0.0, 0.0, lift_z - sc.kettle_pos.z))
            .gripper(CLOSED)
            .until(move |sc| sc.kettle_pos.z > lift_z - 0.02),
        Phase::to("kettle: carry", 45, move |sc, _| {
            sc.ee_pos + clip(Vector3::new(goal.x, goal.y, 1.70) - sc.kettle_pos, 0.1)
        })
        .gripper(CLOSED)
        .vmax(0.45 * s)
        .rot(tilt)
        .until(move |sc| (sc.kettle_pos.xy() - goal.xy()).norm() < 0.05),
        Phase::to("kettle: lower", 16, move |sc, _| {
            sc.ee_pos + clip(Vector3::new(goal.x, goal.y, goal.z) - sc.kettle_pos, 0.05)
        })
        .gripper(CLOSED)
        .vmax(0.3 * s)
        .rot(tilt)
        .until(move |sc| sc.kettle_pos.z < goal.z + 0.005),
        Phase::to("kettle: release", 5, |_, st| st.ee_pos).rot(tilt),
        // Out the way the hand came in (the post sits between the fingers), then up.
        Phase::to("kettle: back out", 12, |_, st| st.ee_pos + Vector3::new(0.0, -0.12, 0.01)).rot(tilt).tol(0.03),
        Phase::to("kettle: rise", 6, |_, st| st.ee_pos + Vector3::new(0.0, -0.03, 0.08)).vmax(0.9 * s).tol(0.04),
    ]
}
