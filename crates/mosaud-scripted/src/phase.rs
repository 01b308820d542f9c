//! A phase: "move toward a target for at most N steps, with gripper g, orientation R and
//! speed limit v" (`kitchen-env.md` §14.2); the target may track moving parts.

use crate::scene::Scene;
use nalgebra::{Matrix3, Vector3};

/// Target as a function of the current scene and the scene when the phase began.
pub type TargetFn = Box<dyn Fn(&Scene, &Scene) -> Vector3<f64> + Send + Sync>;
/// Orientation target as a function of the current scene.
pub type RotFn = Box<dyn Fn(&Scene) -> Matrix3<f64> + Send + Sync>;
/// Early exit test on the current scene.
pub type ExitFn = Box<dyn Fn(&Scene) -> bool + Send + Sync>;

pub const OPEN: f64 = 0.04;
pub const CLOSED: f64 = 0.0;

pub struct Phase {
    pub name: &'static str,
    pub target: TargetFn,
    pub max_steps: usize,
    pub gripper: f64,
    pub vmax: f64,
    /// Orientation target; `None` = the reset orientation R₀.
    pub rot: Option<RotFn>,
    /// Ends the phase once the end effector is this close to the target.
    pub tol: Option<f64>,
    pub exit: Option<ExitFn>,
}

impl Phase {
    /// A phase toward `target`, open gripper, v_max 0.6, no early exit.
    pub fn to(
        name: &'static str,
        max_steps: usize,
        target: impl Fn(&Scene, &Scene) -> Vector3<f64> + Send + Sync + 'static,
    ) -> Self {
        Self { name, target: Box::new(target), max_steps, gripper: OPEN, vmax: 0.6, rot: None, tol: None, exit: None }
    }

    /// A phase toward a fixed point.
    pub fn fixed(name: &'static str, max_steps: usize, p: Vector3<f64>) -> Self {
        Self::to(name, max_steps, move |_, _| p)
    }

    pub fn gripper(mut self, g: f64) -> Self {
        self.gripper = g;
        self
    }

    pub fn vmax(mut self, v: f64) -> Self {
        self.vmax = v;
        self
    }

    pub fn tol(mut self, t: f64) -> Self {
        self.tol = Some(t);
        self
    }

    pub fn rot(mut self, r: Matrix3<f64>) -> Self {
        self.rot = Some(Box::new(move |_| r));
        self
    }

    /// An orientation target that follows the scene (e.g. a door being opened).
    pub fn rot_with(mut self, f: impl Fn(&Scene) -> Matrix3<f64> + Send + Sync + 'static) -> Self {
        self.rot = Some(Box::new(f));
        self
    }

    /// The orientation target at this scene (`r0` when the phase sets none).
    pub fn rotation(&self, scene: &Scene, r0: Matrix3<f64>) -> Matrix3<f64> {
        self.rot.as_ref().map_or(r0, |f| f(scene))
    }

    pub fn until(mut self, f: impl Fn(&Scene) -> bool + Send + Sync + 'static) -> Self {
        self.exit = Some(Box::new(f));
        self
    }

    /// Whether the phase is over at this scene (before acting on it).
    pub fn finished(&self, scene: &Scene, start: &Scene, steps: usize) -> bool {
        if steps >= self.max_steps {
            return true;
        }
        if let Some(t) = self.tol
            && (scene.ee_pos - (self.target)(scene, start)).norm() < t
        {
            return true;
        }
        self.exit.as_ref().is_some_and(|f| f(scene))
    }
}
