//! Files in D4RL's flat layout: `observations` f32 [N, 60], `actions` f32 [N, 9], `rewards`,
//! `terminals` (and optionally `timeouts`) f32 [N], `infos` i64 [N].
//!
//! Files written here add what D4RL leaves implicit: `episode_ends` i64 [E] (exclusive end
//! rows), `episode_plans` strings [E], `episode_noise_seeds` u64 [E] (each episode's
//! `KitchenEnv::reset` seed, for an exact replay), and root attributes `format`, `format_version`,
//! `dataset_name`, `generator`, `seed`. A D4RL reader ignores the extras; this reader uses them.
//!
//! **Boundaries of real D4RL files.** They carry no explicit boundaries, so episodes end where
//! `terminals` or `timeouts` is set, and the last row always closes one. The §3.1 caveat of
//! `reference-algorithm.md` applies: D4RL's own `qlearning_dataset` does *not* split at a plain
//! terminal (it drops `timeouts` rows, or every 280th row without that field), so SUPE's chunks
//! can span two demos where this reader sees two episodes. The kitchen files mark each demo's
//! last step `terminals = 1`, which makes the boundaries here the demo boundaries.

use crate::dataset::{ACTION_DIM, Dataset, FULL_OBS_DIM};
use crate::file_error::DataFileError;
use crate::file_meta::{FileLayout, FileMeta, WriteOptions};
use crate::h5_fields::H5File;
use hdf5_pure::{AttrValue, FileBuilder};
use std::collections::HashMap;
use std::path::Path;

/// Value of the root attribute `format` in files written here.
pub const FORMAT_TAG: &str = "mosaud-d4rl";
/// Version of that layout; bumped on any incompatible change.
pub const FORMAT_VERSION: i64 = 1;

/// Elements per chunk of the row fields.
const CHUNK_ELEMENTS: u64 = 1 << 14;

const ROW_HINT: &str = "a D4RL-layout file needs observations, actions, rewards and terminals";

/// Writes `data` atomically (a temporary `.partial.*` file, then rename): an interrupted write
/// leaves no file under `path`.
pub fn write_d4rl(path: &Path, data: &Dataset, meta: &FileMeta, options: &WriteOptions) -> Result<(), DataFileError> {
    let werr = |detail: String| DataFileError::Write { path: path.into(), detail };
    data.validate().map_err(|e| werr(e.to_string()))?;
    let episodes = data.episodes();
    if !meta.episode_plans.is_empty() && meta.episode_plans.len() != episodes.len() {
        return Err(werr(format!("{} episode plans given for {} episodes", meta.episode_plans.len(), episodes.len())));
    }
    if !meta.episode_noise_seeds.is_empty() && meta.episode_noise_seeds.len() != episodes.len() {
        return Err(werr(format!(
            "{} episode noise seeds given for {} episodes",
            meta.episode_noise_seeds.len(),
            episodes.len()
        )));
    }
    let n = data.len() as u64;
    let mut b = FileBuilder::new();
    let compress = |ds: &mut hdf5_pure::DatasetBuilder, width: u64| {
        if let (Some(level), true) = (options.gzip_level, n > 0) {
            // ≤ 2^14 elements per chunk: hdf5-pure 0.47 encodes a chunk dimension of 2^16 or
            // more in a way libhdf5 (h5py) refuses ("stored chunk dimension encoding length").
            let rows = n.min(CHUNK_ELEMENTS / width.max(1)).max(1);
            if width == 1 { ds.with_chunks(&[rows]) } else { ds.with_chunks(&[rows, width]) }.with_deflate(level);
        }
    };
    let flag = |v: &[bool]| v.iter().map(|&b| if b { 1.0 } else { 0.0 }).collect::<Vec<f32>>();
    compress(
        b.create_dataset("observations").with_f32_data(&data.observations).with_shape(&[n, FULL_OBS_DIM as u64]),
        FULL_OBS_DIM as u64,
    );
    compress(
        b.create_dataset("actions").with_f32_data(&data.actions).with_shape(&[n, ACTION_DIM as u64]),
        ACTION_DIM as u64,
    );
    compress(b.create_dataset("rewards").with_f32_data(&data.rewards).with_shape(&[n]), 1);
    compress(b.create_dataset("terminals").with_f32_data(&flag(&data.terminals)).with_shape(&[n]), 1);
    if options.write_timeouts {
        compress(b.create_dataset("timeouts").with_f32_data(&flag(&data.timeouts)).with_shape(&[n]), 1);
    }
    compress(b.create_dataset("infos").with_i64_data(&infos(data, &meta.episode_plans)).with_shape(&[n]), 1);
    let ends: Vec<i64> = data.episode_ends.iter().map(|&e| e as i64).collect();
    b.create_dataset("episode_ends").with_i64_data(&ends).with_shape(&[ends.len() as u64]);
    if !meta.episode_plans.is_empty() {
        let plans: Vec<&str> = meta.episode_plans.iter().map(String::as_str).collect();
        b.create_dataset("episode_plans").with_vlen_strings(&plans);
    }
    if !meta.episode_noise_seeds.is_empty() {
        // Native unsigned 64-bit integers (h5py reads them as uint64): every seed exactly.
        b.create_dataset("episode_noise_seeds")
            .with_u64_data(&meta.episode_noise_seeds)
            .with_shape(&[meta.episode_noise_seeds.len() as u64]);
    }
    b.set_attr("format", AttrValue::String(FORMAT_TAG.into()));
    b.set_attr("format_version", AttrValue::I64(FORMAT_VERSION));
    b.set_attr("dataset_name", AttrValue::String(meta.dataset_name.clone()));
    b.set_attr("generator", AttrValue::String(meta.generator.clone()));
    if let Some(seed) = meta.seed {
        b.set_attr("seed", AttrValue::U64(seed));
    }
    let bytes = b.finish().map_err(|e| werr(format!("encoding HDF5: {e}")))?;
    mosaud_base::atomic::atomic_write(path, &bytes).map_err(|e| werr(e.to_string()))
}

/// `infos[i]` = index of row i's episode among the episodes of the same plan (D4RL stores the
/// demo index within its folder); without plans, the episode index.
fn infos(data: &Dataset, plans: &[String]) -> Vec<i64> {
    let mut seen: HashMap<&str, i64> = HashMap::new();
    let mut out = Vec::with_capacity(data.len());
    for (e, range) in data.episodes().into_iter().enumerate() {
        let idx = match plans.get(e) {
            Some(p) => {
                let c = seen.entry(p.as_str()).or_insert(0);
                *c += 1;
                *c - 1
            }
            None => e as i64,
        };
        out.extend(std::iter::repeat_n(idx, range.len()));
    }
    out
}

/// Reads a flat-layout file (written here or by D4RL).
pub(crate) fn read_flat(h5: &H5File) -> Result<(Dataset, FileLayout, FileMeta), DataFileError> {
    let path = &h5.path;
    let (observations, rows) = h5.matrix_f32("observations", FULL_OBS_DIM, ROW_HINT)?;
    let (actions, action_rows) = h5.matrix_f32("actions", ACTION_DIM, ROW_HINT)?;
    let rewards = h5.vector_f32("rewards", ROW_HINT)?;
    let terminals = h5.vector_flags("terminals", ROW_HINT)?;
    let timeouts =
        if h5.has_dataset("", "timeouts")? { h5.vector_flags("timeouts", ROW_HINT)? } else { vec![false; rows] };
    for (field, got) in [
        ("actions", action_rows),
        ("rewards", rewards.len()),
        ("terminals", terminals.len()),
        ("timeouts", timeouts.len()),
    ] {
        if got != rows {
            return Err(DataFileError::Layout {
                path: path.clone(),
                detail: format!("field `{field}` has {got} rows but `observations` has {rows}"),
            });
        }
    }
    let attrs = h5.root_attrs()?;
    let text = |k: &str| match attrs.get(k) {
        Some(AttrValue::String(s)) | Some(AttrValue::AsciiString(s)) => s.clone(),
        _ => String::new(),
    };
    let explicit = h5.has_dataset("", "episode_ends")?;
    let (layout, episode_ends) = if explicit {
        let ends = h5.vector_i64("episode_ends", "")?;
        if let Some(&bad) = ends.iter().find(|&&e| e < 0) {
            return Err(DataFileError::Layout {
                path: path.clone(),
                detail: format!("field `episode_ends` holds {bad}"),
            });
        }
        (FileLayout::Mosaud, ends.into_iter().map(|e| e as usize).collect())
    } else {
        (FileLayout::D4rl, Dataset::ends_from_flags(&terminals, &timeouts))
    };
    let episode_plans =
        if h5.has_dataset("", "episode_plans")? { h5.vector_string("episode_plans", "")? } else { Vec::new() };
    if !episode_plans.is_empty() && episode_plans.len() != episode_ends.len() {
        return Err(DataFileError::Layout {
            path: path.clone(),
            detail: format!(
                "field `episode_plans` has {} entries for {} episodes",
                episode_plans.len(),
                episode_ends.len()
            ),
        });
    }
    let episode_noise_seeds =
        if h5.has_dataset("", "episode_noise_seeds")? { h5.vector_u64("episode_noise_seeds", "")? } else { Vec::new() };
    if !episode_noise_seeds.is_empty() && episode_noise_seeds.len() != episode_ends.len() {
        return Err(DataFileError::Layout {
            path: path.clone(),
            detail: format!(
                "field `episode_noise_seeds` has {} entries for {} episodes",
                episode_noise_seeds.len(),
                episode_ends.len()
            ),
        });
    }
    let seed = match attrs.get("seed") {
        Some(AttrValue::U64(s)) => Some(*s),
        Some(AttrValue::I64(s)) => Some(*s as u64),
        _ => None,
    };
    let meta = FileMeta {
        dataset_name: text("dataset_name"),
        generator: text("generator"),
        seed,
        episode_plans,
        episode_noise_seeds,
    };
    let name = path.display().to_string();
    let data = Dataset::new(name, observations, actions, rewards, terminals, timeouts, episode_ends)
        .map_err(|problem| DataFileError::Invalid { path: path.clone(), problem })?;
    Ok((data, layout, meta))
}
