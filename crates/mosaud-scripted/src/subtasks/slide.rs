//! Slide cabinet (`kitchen-env.md` §14.3): come in from the front to the left of the handle
//! at z 2.45, push the door toward +x until it (qpos 19) is well open.

use super::Ctx;
use crate::phase::{CLOSED, Phase};
use nalgebra::Vector3;

pub fn phases(ctx: &mut Ctx) -> Vec<Phase> {
    let s = ctx.style.speed;
    let sl = ctx.start.slide;
    let z = 2.46 + ctx.style.uniform(-0.01, 0.01);
    // An open right hinge door stands where the usual run-up is; start closer to the handle then.
    let hinge_open = ctx.start.qpos[21] > 0.3;
    let run_up = if hinge_open { 0.035 } else { 0.12 };
    let behind = Vector3::new(sl.x - run_up, sl.y - 0.035, z) + ctx.style.jitter(0.008);
    let in_front = Vector3::new(behind.x, sl.y - 0.25, z);
    // With the hinge door open its free edge reaches y ≈ 0.38: cross over well in front of it.
    let clear_y = 0.2;
    let open_to = ctx.style.uniform(0.3, 0.4);
    vec![
        Phase::to("slide: up to push height", 10, move |sc, _| Vector3::new(sc.ee_pos.x, sc.ee_pos.y, z))
            .vmax(0.9 * s)
            .tol(0.04),
        Phase::to("slide: clear of the doors", 20, move |sc, _| {
            if hinge_open { Vector3::new(in_front.x, clear_y, z) } else { sc.ee_pos }
        })
        .gripper(CLOSED)
        .vmax(0.9 * s)
        .tol(0.03),
        Phase::fixed("slide: in front", 25, in_front).gripper(CLOSED).vmax(0.9 * s).tol(0.03),
        // Closed fingers make the hand narrow enough to pass an open hinge door.
        Phase::fixed("slide: left of the handle", 25, behind).gripper(CLOSED).vmax(0.5 * s).tol(0.02),
        Phase::fixed("slide: push", 40, Vector3::new(sl.x + 0.45, sl.y - 0.015, z))
            .gripper(CLOSED)
            .vmax(0.6 * s)
            .until(move |sc| sc.qpos[19] > open_to),
        Phase::to("slide: back off", 5, |_, st| st.ee_pos + Vector3::new(-0.02, -0.08, 0.0)).tol(0.03),
    ]
}
