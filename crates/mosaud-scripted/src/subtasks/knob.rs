//! Burner knobs (bottom burner = knob 2, qpos 11; top burner = knob 4, qpos 15): the hand comes
//! in along +y (its approach axis at the reset orientation), closes the fingers on the knob
//! and turns the wrist about the knob axis (−y) until the knob is past the goal side.

use super::Ctx;
use crate::phase::{CLOSED, OPEN, Phase};
use nalgebra::{Rotation3, Unit, Vector3};

/// `knob` indexes [`crate::scene::Scene::knobs`] (0-based: 1 = knob 2, 3 = knob 4);
/// `qpos_index` is the knob's joint in qpos.
pub fn phases(ctx: &mut Ctx, knob: usize, qpos_index: usize) -> Vec<Phase> {
    let s = ctx.style.speed;
    let k = ctx.start.knobs[knob];
    let pre = k + Vector3::new(0.0, -0.12, 0.0) + ctx.style.jitter(0.01);
    let grip = k + Vector3::new(0.0, 0.012, 0.0);
    // Knob joints turn about world −y; a turn of −θ about −y is +θ about +y.
    let turn = ctx.style.uniform(0.95, 1.15);
    let turned = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::y()), turn).into_inner() * ctx.r0;
    let done_at = ctx.style.uniform(-0.85, -0.7);
    vec![
        Phase::fixed("knob: in front", 30, pre).vmax(0.9 * s).tol(0.03).gripper(OPEN),
        Phase::fixed("knob: approach", 15, grip).vmax(0.5 * s).tol(0.012),
        Phase::fixed("knob: grasp", 5, grip).gripper(CLOSED),
        Phase::fixed("knob: turn", 30, grip).gripper(CLOSED).rot(turned).until(move |sc| sc.qpos[qpos_index] < done_at),
        Phase::to("knob: release", 4, |_, st| st.ee_pos).rot(turned),
        Phase::to("knob: back off", 10, |_, st| st.ee_pos + Vector3::new(0.0, -0.12, 0.0)).vmax(0.9 * s).tol(0.03),
    ]
}
