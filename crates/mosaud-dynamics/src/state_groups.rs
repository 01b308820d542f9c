//! The kitchen observation's state groups, for error reports of D per object.
//!
//! Index sets of the 30-d agent observation (qpos order) from `kitchen-env.md` §3 (qpos
//! layout) and §7 (the indices each task's goal test reads). The robot comes first, then
//! the seven task objects; the knob/burner pairs 1 and 3 (indices 9, 10, 13, 14), which no
//! task reads, form a last group so that the groups cover all 30 dims exactly once.

use tch::{Kind, Tensor};

/// One named set of observation indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateGroup {
    pub name: &'static str,
    pub indices: &'static [usize],
}

/// The groups, in report order.
pub const KITCHEN_GROUPS: [StateGroup; 9] = [
    // §3: arm joints 1–7 (0–6) and the two fingers (7, 8).
    StateGroup { name: "robot", indices: &[0, 1, 2, 3, 4, 5, 6, 7, 8] },
    // §7: microwave door hinge.
    StateGroup { name: "microwave", indices: &[22] },
    // §7: kettle free joint, position x, y, z then quaternion w, x, y, z.
    StateGroup { name: "kettle", indices: &[23, 24, 25, 26, 27, 28, 29] },
    // §7: knob 2 / burner 2 slide.
    StateGroup { name: "bottom_burner", indices: &[11, 12] },
    // §7: knob 4 / burner 4 slide.
    StateGroup { name: "top_burner", indices: &[15, 16] },
    // §7: light-switch hinge and light slide.
    StateGroup { name: "light_switch", indices: &[17, 18] },
    // §7: slide-cabinet door.
    StateGroup { name: "slide_cabinet", indices: &[19] },
    // §7: left and right hinge doors (the task's goal is on both).
    StateGroup { name: "hinge_cabinet", indices: &[20, 21] },
    // §3: knob 1 / burner 1 and knob 3 / burner 3, read by no task.
    StateGroup { name: "other_knobs", indices: &[9, 10, 13, 14] },
];

/// Mean squared error per group: for each of [`KITCHEN_GROUPS`], the mean over the B rows
/// and the group's dims of (pred − target)², as `(name, mse)` in that order.
///
/// `pred` and `target` are `[B, 30]` (kitchen agent observations); panics on any other shape
/// (a programming error: the groups only exist for the kitchen layout). With B = 0 every
/// value is NaN.
pub fn group_errors(pred: &Tensor, target: &Tensor) -> Vec<(&'static str, f64)> {
    let dim = mosaud_core::kitchen_dims::AGENT_OBS_DIM as i64;
    assert!(
        pred.size() == target.size() && pred.dim() == 2 && pred.size()[1] == dim,
        "group_errors: pred {:?} and target {:?} must both be [B, {dim}]",
        pred.size(),
        target.size()
    );
    let per_dim = tch::no_grad(|| {
        (pred - target).square().to_kind(Kind::Double).mean_dim([0i64].as_slice(), false, Kind::Double)
    });
    group_means(&Vec::<f64>::try_from(per_dim.to_device(tch::Device::Cpu)).expect("f64 vector"))
}

/// The per-group means of per-dim values (e.g. the per-dim MSEs of
/// [`crate::ResidualDynamics::squared_error_per_dim`]): each group's value is the mean over
/// its dims, so it equals the group's MSE over rows and dims. Panics unless 30 values.
pub fn group_means(per_dim: &[f64]) -> Vec<(&'static str, f64)> {
    assert_eq!(per_dim.len(), mosaud_core::kitchen_dims::AGENT_OBS_DIM, "group_means: one value per kitchen dim");
    KITCHEN_GROUPS
        .iter()
        .map(|g| (g.name, g.indices.iter().map(|&i| per_dim[i]).sum::<f64>() / g.indices.len() as f64))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn groups_cover_every_dim_once() {
        let mut seen = [0usize; 30];
        for g in KITCHEN_GROUPS {
            for &i in g.indices {
                seen[i] += 1;
            }
        }
        assert_eq!(seen, [1; 30]);
        let names: Vec<_> = KITCHEN_GROUPS.iter().map(|g| g.name).collect();
        assert_eq!(names[0], "robot");
        assert_eq!(
            &names[1..8],
            ["microwave", "kettle", "bottom_burner", "top_burner", "light_switch", "slide_cabinet", "hinge_cabinet"]
        );
    }

    #[test]
    fn errors_per_group_on_hand_made_tensors() {
        // Row 0 errs by 1 on every robot dim and by 2 on the microwave; row 1 errs by 3 on
        // kettle x only and by 1 on both hinge doors.
        let target = Tensor::zeros([2, 30], (Kind::Float, Device::Cpu));
        let mut pred = vec![0.0f32; 60];
        pred[..9].fill(1.0);
        pred[22] = 2.0;
        pred[30 + 23] = 3.0;
        pred[30 + 20] = -1.0;
        pred[30 + 21] = 1.0;
        let pred = Tensor::from_slice(&pred).view([2, 30]);
        let e: std::collections::HashMap<_, _> = group_errors(&pred, &target).into_iter().collect();
        assert_eq!(e["robot"], 0.5); // (9 · 1) / (2 · 9)
        assert_eq!(e["microwave"], 2.0); // 4 / 2
        assert!((e["kettle"] - 9.0 / 14.0).abs() < 1e-12); // 9 / (2 · 7)
        assert_eq!(e["hinge_cabinet"], 0.5); // 2 / (2 · 2)
        for g in ["bottom_burner", "top_burner", "light_switch", "slide_cabinet", "other_knobs"] {
            assert_eq!(e[g], 0.0, "{g}");
        }
        let order: Vec<_> = group_errors(&pred, &target).into_iter().map(|(n, _)| n).collect();
        assert_eq!(order, KITCHEN_GROUPS.map(|g| g.name));
    }

    #[test]
    #[should_panic(expected = "must both be [B, 30]")]
    fn other_widths_are_refused() {
        let t = Tensor::zeros([2, 8], (Kind::Float, Device::Cpu));
        group_errors(&t, &t);
    }
}
