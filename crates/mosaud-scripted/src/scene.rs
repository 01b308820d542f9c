//! Privileged view of the kitchen for the controllers: the poses they aim at, read from the
//! simulator once per env step (`kitchen-env.md` §11 sites, §14.1).

use mosaud_base::EnvError;
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;

/// Ids resolved once per model.
#[derive(Debug, Clone)]
pub struct SceneIds {
    pub end_effector: usize,
    pub micro_handle: usize,
    pub light: usize,
    pub slide: usize,
    /// `knob1_site` … `knob4_site`.
    pub knobs: [usize; 4],
    pub hinge_sites: [usize; 2],
    pub kettle_body: usize,
    pub microwave_joint: usize,
    pub right_hinge_joint: usize,
}

fn id(model: &MjModel, kind: MjtObjBase, name: &str) -> Result<usize, EnvError> {
    model.name_to_id(kind, name).ok_or_else(|| {
        EnvError::Simulator(format!(
            "the kitchen model has no {kind:?} named `{name}`: the asset folder is not gymnasium-robotics 1.4.2's"
        ))
    })
}

impl SceneIds {
    pub fn resolve(model: &MjModel) -> Result<Self, EnvError> {
        let site = |n: &str| id(model, MjtObjBase::mjOBJ_SITE, n);
        Ok(Self {
            end_effector: site("end_effector")?,
            micro_handle: site("microhandle_site")?,
            light: site("light_site")?,
            slide: site("slide_site")?,
            knobs: [site("knob1_site")?, site("knob2_site")?, site("knob3_site")?, site("knob4_site")?],
            hinge_sites: [site("hinge_site1")?, site("hinge_site2")?],
            kettle_body: id(model, MjtObjBase::mjOBJ_BODY, "kettleroot")?,
            microwave_joint: id(model, MjtObjBase::mjOBJ_JOINT, "microwave")?,
            right_hinge_joint: id(model, MjtObjBase::mjOBJ_JOINT, "right_hinge_cabinet")?,
        })
    }
}

/// One step's snapshot.
#[derive(Debug, Clone)]
pub struct Scene {
    pub ee_pos: Vector3<f64>,
    pub ee_rot: Matrix3<f64>,
    /// True (noise-free) qpos.
    pub qpos: Vec<f64>,
    pub micro_handle: Vector3<f64>,
    pub light: Vector3<f64>,
    pub slide: Vector3<f64>,
    pub knobs: [Vector3<f64>; 4],
    pub hinge_sites: [Vector3<f64>; 2],
    pub kettle_pos: Vector3<f64>,
    pub kettle_rot: Matrix3<f64>,
    pub microwave_anchor: Vector3<f64>,
    pub microwave_axis: Vector3<f64>,
    pub right_hinge_anchor: Vector3<f64>,
    pub right_hinge_axis: Vector3<f64>,
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// MuJoCo stores 3×3 matrices row-major.
fn m3(a: &[f64; 9]) -> Matrix3<f64> {
    Matrix3::from_row_slice(a)
}

impl Scene {
    pub fn read(data: &MjData<Arc<MjModel>>, ids: &SceneIds) -> Self {
        let (sx, sm) = (data.site_xpos(), data.site_xmat());
        let (bx, bm) = (data.xpos(), data.xmat());
        let (ja, jx) = (data.xanchor(), data.xaxis());
        Self {
            ee_pos: v3(&sx[ids.end_effector]),
            ee_rot: m3(&sm[ids.end_effector]),
            qpos: data.qpos().to_vec(),
            micro_handle: v3(&sx[ids.micro_handle]),
            light: v3(&sx[ids.light]),
            slide: v3(&sx[ids.slide]),
            knobs: ids.knobs.map(|k| v3(&sx[k])),
            hinge_sites: ids.hinge_sites.map(|k| v3(&sx[k])),
            kettle_pos: v3(&bx[ids.kettle_body]),
            kettle_rot: m3(&bm[ids.kettle_body]),
            microwave_anchor: v3(&ja[ids.microwave_joint]),
            microwave_axis: v3(&jx[ids.microwave_joint]),
            right_hinge_anchor: v3(&ja[ids.right_hinge_joint]),
            right_hinge_axis: v3(&jx[ids.right_hinge_joint]),
        }
    }
}
