//! Minari's HDF5 episode layout: one group per episode, `episode_0`, `episode_1`, …, each with
//! `observations` (T + 1 rows: the observation after the last action is stored too),
//! `actions` [T, 9], `rewards` [T], `terminations` [T] and `truncations` [T].
//!
//! Rows become D4RL-style: the trailing observation of each episode is dropped, so row i is
//! still "observation before action i"; `terminations` → `terminals`, `truncations` →
//! `timeouts`; the episode groups give the boundaries, in numeric order of N.
//!
//! `observations` is either
//! - a dataset [T + 1, 60] in D4RL's layout, read as is; or
//! - a group of gymnasium-robotics FrankaKitchen-v1 *dict* observations, as in Minari's
//!   D4RL/kitchen/{complete,partial,mixed}-v2: `observation` [T + 1, 59] = robot qpos (9),
//!   robot qvel (9), object qpos (21), object qvel (20); `desired_goal/<task>` and
//!   `achieved_goal/<task>` [T + 1, k] per task of the env. These are mapped to the 60-d layout
//!   (`kitchen-env.md` §4): robot qpos, object qpos, and a goal block of zeros with each
//!   task's `desired_goal` at that task's qpos indices (§7); velocities and `achieved_goal`
//!   (the true qpos of the task elements) are dropped. Such a file follows gymnasium-robotics
//!   semantics ([`Semantics::GymnasiumRobotics`]): its rewards were computed on the true qpos,
//!   and its observation noise is smaller than D4RL's.

use crate::dataset::{ACTION_DIM, AGENT_OBS_DIM, Dataset, FULL_OBS_DIM};
use crate::file_error::DataFileError;
use crate::file_meta::Semantics;
use crate::h5_fields::H5File;
use mosaud_base::kitchen_dims::{N_OBJECT, N_ROBOT};
use std::path::Path;

const HINT: &str = "a Minari episode needs observations, actions, rewards, terminations and truncations";
const DICT_HINT: &str = "a Minari kitchen episode with dict observations needs `observations/observation` [T + 1, 59] and `observations/desired_goal/<task>`";

/// Width of gymnasium-robotics' `observation`: robot qpos + qvel, object qpos + qvel.
pub const GYM_OBS_DIM: usize = 2 * N_ROBOT + N_OBJECT + 20;

/// The kitchen tasks as gymnasium-robotics names them (`OBS_ELEMENT_INDICES`), with the qpos
/// indices of their elements: a `desired_goal/<task>` row goes to goal-block columns
/// `30 + index`.
pub const GYM_TASKS: [(&str, &[usize]); 7] = [
    ("bottom burner", &[11, 12]),
    ("top burner", &[15, 16]),
    ("light switch", &[17, 18]),
    ("slide cabinet", &[19]),
    ("hinge cabinet", &[20, 21]),
    ("microwave", &[22]),
    ("kettle", &[23, 24, 25, 26, 27, 28, 29]),
];

/// Episode groups of the file, sorted by their number; empty when the file has none.
pub(crate) fn episode_groups(h5: &H5File) -> Result<Vec<(u64, String)>, DataFileError> {
    let mut eps: Vec<(u64, String)> = h5
        .group_names("")?
        .into_iter()
        .filter_map(|g| g.strip_prefix("episode_").and_then(|n| n.parse().ok()).map(|n| (n, g.clone())))
        .collect();
    eps.sort();
    Ok(eps)
}

pub(crate) fn read_minari(h5: &H5File) -> Result<(Dataset, Semantics), DataFileError> {
    let path = &h5.path;
    let layout = |detail: String| DataFileError::Layout { path: path.clone(), detail };
    let groups = episode_groups(h5)?;
    if groups.is_empty() {
        return Err(layout("no `episode_N` groups found".into()));
    }
    let (mut obs, mut act, mut rew, mut term, mut trunc, mut ends) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut semantics = None;
    for (_, g) in &groups {
        let field = |f: &str| format!("{g}/{f}");
        let dict = h5.has_group(g, "observations")?;
        let this = if dict { Semantics::GymnasiumRobotics } else { Semantics::D4rl };
        if semantics.is_some_and(|s| s != this) {
            return Err(layout(format!(
                "episode `{g}` stores {} observations, earlier episodes the other kind",
                if dict { "dict" } else { "flat" }
            )));
        }
        semantics = Some(this);
        let (a, t) = h5.matrix_f32(&field("actions"), ACTION_DIM, HINT)?;
        if t == 0 {
            return Err(layout(format!("episode `{g}` has no steps")));
        }
        let (o, o_rows) =
            if dict { dict_observations(h5, g)? } else { h5.matrix_f32(&field("observations"), FULL_OBS_DIM, HINT)? };
        if o_rows != t + 1 {
            let f = if dict { field("observations/observation") } else { field("observations") };
            return Err(layout(format!("field `{f}` has {o_rows} rows, expected {} (one more than `actions`)", t + 1)));
        }
        let r = h5.vector_f32(&field("rewards"), HINT)?;
        let te = h5.vector_flags(&field("terminations"), HINT)?;
        let tr = h5.vector_flags(&field("truncations"), HINT)?;
        for (f, got) in [("rewards", r.len()), ("terminations", te.len()), ("truncations", tr.len())] {
            if got != t {
                return Err(layout(format!("field `{}` has {got} rows, expected {t} (as `actions`)", field(f))));
            }
        }
        obs.extend_from_slice(&o[..t * FULL_OBS_DIM]);
        act.extend(a);
        rew.extend(r);
        term.extend(te);
        trunc.extend(tr);
        ends.push(rew.len());
    }
    let data = Dataset::new(path_name(path), obs, act, rew, term, trunc, ends)
        .map_err(|problem| DataFileError::Invalid { path: path.clone(), problem })?;
    Ok((data, semantics.unwrap_or_default()))
}

/// The episode's dict observations as 60-d rows: robot qpos, object qpos, goal block.
fn dict_observations(h5: &H5File, g: &str) -> Result<(Vec<f32>, usize), DataFileError> {
    let path = &h5.path;
    let layout = |detail: String| DataFileError::Layout { path: path.clone(), detail };
    let base = format!("{g}/observations");
    if !h5.has_dataset(&base, "observation")? {
        return Err(DataFileError::Missing {
            path: path.clone(),
            field: format!("{base}/observation"),
            hint: DICT_HINT,
        });
    }
    let (gym, rows) = h5.matrix_f32(&format!("{base}/observation"), GYM_OBS_DIM, DICT_HINT).map_err(|e| match e {
        DataFileError::Shape { path, field, shape, .. } => DataFileError::Shape {
            path,
            field,
            shape,
            expected: format!(
                "[T + 1, {GYM_OBS_DIM}] (gymnasium-robotics FrankaKitchen-v1: robot qpos 9, robot qvel 9, object qpos 21, object qvel 20)"
            ),
        },
        e => e,
    })?;
    let mut out = vec![0.0f32; rows * FULL_OBS_DIM];
    for (row, src) in out.chunks_exact_mut(FULL_OBS_DIM).zip(gym.chunks_exact(GYM_OBS_DIM)) {
        row[..N_ROBOT].copy_from_slice(&src[..N_ROBOT]);
        row[N_ROBOT..AGENT_OBS_DIM].copy_from_slice(&src[2 * N_ROBOT..2 * N_ROBOT + N_OBJECT]);
    }
    let goals = format!("{base}/desired_goal");
    if !h5.has_group(&base, "desired_goal")? {
        return Err(DataFileError::Missing { path: path.clone(), field: goals, hint: DICT_HINT });
    }
    let subgroups = h5.group_names(&goals)?;
    if let Some(sub) = subgroups.first() {
        return Err(layout(format!("`{goals}/{sub}` is a group, expected one dataset per task")));
    }
    for task in h5.dataset_names(&goals)? {
        let Some(&(_, idx)) = GYM_TASKS.iter().find(|(name, _)| *name == task) else {
            return Err(layout(format!(
                "`{goals}/{task}` is not a kitchen task (gymnasium-robotics names: {})",
                GYM_TASKS.iter().map(|(n, _)| format!("`{n}`")).collect::<Vec<_>>().join(", ")
            )));
        };
        let field = format!("{goals}/{task}");
        let (goal, goal_rows) = h5.matrix_f32(&field, idx.len(), DICT_HINT)?;
        if goal_rows != rows {
            return Err(layout(format!("field `{field}` has {goal_rows} rows, expected {rows} (as `observation`)")));
        }
        for (row, g) in out.chunks_exact_mut(FULL_OBS_DIM).zip(goal.chunks_exact(idx.len())) {
            for (&i, &v) in idx.iter().zip(g) {
                row[AGENT_OBS_DIM + i] = v;
            }
        }
    }
    Ok((out, rows))
}

fn path_name(path: &Path) -> String {
    path.display().to_string()
}
