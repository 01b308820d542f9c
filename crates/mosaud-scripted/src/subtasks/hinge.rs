//! Hinge cabinet (right door, qpos 21): grasp the right door's handle (`hinge_site2`), pull it
//! along the door's arc about the hinge (z axis) while the wrist turns with the door, until the
//! door is past the goal side of the threshold; release and back off.

use super::Ctx;
use crate::phase::{CLOSED, Phase};
use crate::scene::Scene;
use nalgebra::{Rotation3, Unit, Vector3};

/// Horizontal unit vectors at the door's handle: radial (hinge → handle) and the direction
/// the handle moves as the door opens.
fn frame(sc: &Scene) -> (Vector3<f64>, Vector3<f64>) {
    let mut r = sc.hinge_sites[1] - sc.right_hinge_anchor;
    r.z = 0.0;
    let r = r.normalize();
    // q21 grows as the door opens, so the opening direction is axis × radial (no sign flip:
    // past ~70° it points away from the robot).
    (r, sc.right_hinge_axis.cross(&r).normalize())
}

pub fn phases(ctx: &mut Ctx) -> Vec<Phase> {
    let s = ctx.style.speed;
    let h0 = ctx.start.hinge_sites[1];
    let q0 = ctx.start.qpos[21];
    let r0 = ctx.r0;
    let pre = h0 + Vector3::new(0.0, -0.14, 0.0) + ctx.style.jitter(0.01);
    let pull_to = ctx.style.uniform(0.9, 1.0);
    // Past the threshold (1.15) with a margin, but not wide: a door at its 1.45 goal blocks
    // the way to the slide cabinet next to it.
    let open_to = ctx.style.uniform(1.22, 1.3);
    let follow = move |sc: &crate::scene::Scene| {
        Rotation3::from_axis_angle(&Unit::new_normalize(sc.right_hinge_axis), sc.qpos[21] - q0).into_inner() * r0
    };
    vec![
        Phase::fixed("hinge: pre-grasp", 30, pre).vmax(0.9 * s).tol(0.03),
        Phase::to("hinge: approach", 15, |sc, _| sc.hinge_sites[1]).tol(0.015),
        Phase::to("hinge: grasp", 5, |sc, _| sc.hinge_sites[1]).gripper(CLOSED),
        Phase::to("hinge: pull", 90, move |sc, _| {
            let (_, t) = frame(sc);
            let mut p = 0.5 * (sc.ee_pos + sc.hinge_sites[1]) + 0.1 * t;
            p.z = h0.z;
            p
        })
        .gripper(CLOSED)
        .vmax(0.7 * s)
        .rot_with(follow)
        .until(move |sc| sc.qpos[21] > pull_to),
        Phase::to("hinge: release", 4, |_, st| st.ee_pos).rot_with(follow),
        // The door stalls short of the goal when only pulled; finish it from the inside:
        // past the free edge, behind the door, then push it along its arc.
        Phase::to("hinge: past the edge", 15, move |sc, _| {
            let (r, t) = frame(sc);
            sc.hinge_sites[1] + 0.12 * r + 0.06 * t
        })
        .rot_with(follow)
        .tol(0.03),
        Phase::to("hinge: behind the door", 15, move |sc, _| {
            let (r, t) = frame(sc);
            sc.hinge_sites[1] + 0.13 * r - 0.1 * t
        })
        .rot_with(follow)
        .gripper(CLOSED)
        .tol(0.025),
        Phase::to("hinge: onto the inside face", 10, move |sc, _| {
            let (r, t) = frame(sc);
            sc.hinge_sites[1] - 0.05 * r - 0.07 * t
        })
        .rot_with(follow)
        .gripper(CLOSED)
        .tol(0.02),
        Phase::to("hinge: push", 50, move |sc, _| {
            let (r, t) = frame(sc);
            sc.hinge_sites[1] - 0.05 * r + 0.15 * t
        })
        .rot_with(follow)
        .gripper(CLOSED)
        .vmax(0.5 * s)
        .until(move |sc| sc.qpos[21] > open_to),
        Phase::to("hinge: back off", 10, |sc, st| {
            let (r, _) = frame(sc);
            st.ee_pos + 0.08 * r + Vector3::new(0.0, -0.05, -0.05)
        })
        .vmax(0.9 * s)
        .tol(0.04),
    ]
}
