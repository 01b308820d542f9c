//! Minari's HDF5 episode layout: one group per episode, `episode_0`, `episode_1`, …, each with
//! `observations` [T + 1, 60] (the observation after the last action is stored too),
//! `actions` [T, 9], `rewards` [T], `terminations` [T] and `truncations` [T].
//!
//! Rows become D4RL-style: the trailing observation of each episode is dropped, so row i is
//! still "observation before action i"; `terminations` → `terminals`, `truncations` →
//! `timeouts`; the episode groups give the boundaries, in numeric order of N.
//!
//! Minari's own D4RL/kitchen v2 files store gymnasium-robotics *dict* observations (59-d robot
//! and object state with velocities, plus goal dicts), which have no 60-d D4RL counterpart;
//! such a file is refused with that explanation rather than reshaped.

use crate::dataset::{ACTION_DIM, Dataset, FULL_OBS_DIM};
use crate::file_error::DataFileError;
use crate::h5_fields::H5File;
use std::path::Path;

const HINT: &str = "a Minari episode needs observations, actions, rewards, terminations and truncations";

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

pub(crate) fn read_minari(h5: &H5File) -> Result<Dataset, DataFileError> {
    let path = &h5.path;
    let layout = |detail: String| DataFileError::Layout { path: path.clone(), detail };
    let groups = episode_groups(h5)?;
    if groups.is_empty() {
        return Err(layout("no `episode_N` groups found".into()));
    }
    let (mut obs, mut act, mut rew, mut term, mut trunc, mut ends) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    for (_, g) in &groups {
        let field = |f: &str| format!("{g}/{f}");
        if h5.group_names(g)?.iter().any(|n| n == "observations") {
            return Err(layout(format!(
                "field `{}` is a group (dict observations, as in Minari's D4RL/kitchen v2): only flat [T + 1, {FULL_OBS_DIM}] D4RL-style observations can be loaded",
                field("observations")
            )));
        }
        let (o, o_rows) = h5.matrix_f32(&field("observations"), FULL_OBS_DIM, HINT)?;
        let (a, t) = h5.matrix_f32(&field("actions"), ACTION_DIM, HINT)?;
        if o_rows != t + 1 {
            return Err(layout(format!(
                "field `{}` has {o_rows} rows, expected {} (one more than `actions`)",
                field("observations"),
                t + 1
            )));
        }
        if t == 0 {
            return Err(layout(format!("episode `{g}` has no steps")));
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
    Dataset::new(path_name(path), obs, act, rew, term, trunc, ends)
        .map_err(|source| DataFileError::Invalid { path: path.clone(), source })
}

fn path_name(path: &Path) -> String {
    path.display().to_string()
}
