//! Microwave (`kitchen-env.md` §14.3): grasp the handle, pull it along the door's arc until
//! the door (qpos 22) is past the goal side of the threshold, release, back off.

use super::Ctx;
use crate::phase::{CLOSED, Phase};
use nalgebra::Vector3;

pub fn phases(ctx: &mut Ctx) -> Vec<Phase> {
    let h0 = ctx.start.micro_handle;
    let s = ctx.style.speed;
    let pre = h0 + Vector3::new(0.0, -0.15, 0.0) + ctx.style.jitter(0.02);
    let open_to = ctx.style.uniform(-0.65, -0.52);
    vec![
        Phase::fixed("microwave: pre-grasp", 30, pre).vmax(0.9 * s).tol(0.03),
        Phase::to("microwave: approach", 15, |sc, _| sc.micro_handle).vmax(0.6 * s).tol(0.02),
        Phase::to("microwave: grasp", 5, |sc, _| sc.micro_handle).gripper(CLOSED),
        Phase::to("microwave: pull", 45, move |sc, _| {
            // Tangent of the handle's circle about the hinge, signed toward the robot (−y).
            let radial = sc.micro_handle - sc.microwave_anchor;
            let mut t = sc.microwave_axis.cross(&radial).normalize();
            if t.y > 0.0 {
                t = -t;
            }
            let mut p = 0.5 * (sc.ee_pos + sc.micro_handle) + 0.06 * t;
            p.z = h0.z;
            p
        })
        .gripper(CLOSED)
        .vmax(0.6 * s)
        .until(move |sc| sc.qpos[22] < open_to),
        Phase::to("microwave: release", 4, |_, st| st.ee_pos),
        Phase::to("microwave: retreat", 12, |_, st| st.ee_pos + Vector3::new(0.03, -0.1, 0.03)).vmax(0.9 * s).tol(0.04),
    ]
}
