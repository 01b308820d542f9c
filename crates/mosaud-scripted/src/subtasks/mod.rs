//! One small state machine (a list of [`Phase`]s) per kitchen subtask, built from the scene at
//! the moment the subtask starts.

mod hinge;
mod kettle;
mod knob;
mod light;
mod microwave;
mod slide;

use crate::phase::Phase;
use crate::scene::Scene;
use crate::style::Style;
use mosaud_env::KitchenTask;
use nalgebra::Matrix3;

/// What a subtask's phases are built from.
pub struct Ctx<'a> {
    /// The scene when the subtask starts.
    pub start: &'a Scene,
    /// End-effector orientation at reset, the default orientation target.
    pub r0: Matrix3<f64>,
    pub style: &'a mut Style,
}

/// Subtasks with a controller: all seven.
pub const SCRIPTED: [KitchenTask; 7] = KitchenTask::ALL;

/// The phases that perform `task` from the current scene; `None` for a task without a controller.
pub fn phases(task: KitchenTask, ctx: &mut Ctx) -> Option<Vec<Phase>> {
    Some(match task {
        KitchenTask::Microwave => microwave::phases(ctx),
        KitchenTask::Kettle => kettle::phases(ctx),
        KitchenTask::LightSwitch => light::phases(ctx),
        KitchenTask::SlideCabinet => slide::phases(ctx),
        KitchenTask::HingeCabinet => hinge::phases(ctx),
        KitchenTask::BottomBurner => knob::phases(ctx, 1, 11),
        KitchenTask::TopBurner => knob::phases(ctx, 3, 15),
    })
}
