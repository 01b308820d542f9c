//! Light switch (`kitchen-env.md` §14.3): closed fingers as a pusher, come in beside the lever
//! and push its tip toward −x until the switch (qpos 17) is past the goal side.

use super::Ctx;
use crate::phase::{CLOSED, Phase};
use nalgebra::Vector3;

pub fn phases(ctx: &mut Ctx) -> Vec<Phase> {
    let s = ctx.style.speed;
    let l = ctx.start.light;
    let side = l + Vector3::new(0.10, -0.12, 0.0) + ctx.style.jitter(0.015);
    let contact = l + Vector3::new(0.08, -0.02, 0.0) + Vector3::new(0.0, 0.0, ctx.style.uniform(-0.01, 0.01));
    let done_at = ctx.style.uniform(-0.7, -0.55);
    vec![
        Phase::fixed("light: beside the lever", 30, side).gripper(CLOSED).vmax(0.9 * s).tol(0.03),
        Phase::fixed("light: contact", 15, contact).gripper(CLOSED).tol(0.02),
        // Follow the lever tip as it swings, so the fingers stay on it.
        Phase::to("light: push", 30, move |sc, _| Vector3::new(sc.light.x - 0.12, contact.y, contact.z))
            .gripper(CLOSED)
            .vmax(0.4 * s)
            .until(move |sc| sc.qpos[17] < done_at),
        Phase::to("light: back off", 6, |_, st| st.ee_pos + Vector3::new(0.0, -0.1, 0.0)).gripper(CLOSED).tol(0.03),
    ]
}
