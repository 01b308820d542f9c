//! Which H-step windows of a dataset are chunks, and gathering them into tensors.

use crate::config::ChunkConfig;
use mosaud_data::Dataset;
use std::ops::Range;
use tch::{Device, Kind, Tensor};

/// Row spans a chunk may not leave.
///
/// Default: the dataset's episodes. With `cross_episode_boundaries` (reference behaviour):
/// spans end only after rows flagged `timeouts` (and at the dataset's end).
pub fn segments(ds: &Dataset, config: &ChunkConfig) -> Vec<Range<usize>> {
    if !config.cross_episode_boundaries {
        return ds.episodes();
    }
    let n = ds.len();
    let mut out = Vec::new();
    let mut start = 0;
    for i in 0..n {
        if ds.timeouts[i] || i + 1 == n {
            out.push(start..i + 1);
            start = i + 1;
        }
    }
    out
}

/// Start rows of the valid chunks within `segments`.
///
/// A start `i` in span `[s, e)` is valid when the chunk's H rows lie in the span
/// (`i + H ≤ e`); with `need_next` (labelling, which stores s_{t+H}) also row `i + H`
/// (`i + H < e`).
pub fn chunk_starts(segments: &[Range<usize>], horizon: usize, need_next: bool) -> Vec<usize> {
    let extra = usize::from(need_next);
    segments.iter().flat_map(|r| r.start..(r.end + 1).saturating_sub(horizon + extra).max(r.start)).collect()
}

/// The dataset's agent observations and actions as tensors, for fast batch gathering.
#[derive(Debug)]
pub struct ChunkData {
    /// `[N, S]` agent observations (goal block dropped).
    pub obs: Tensor,
    /// `[N, A]`.
    pub actions: Tensor,
    pub horizon: usize,
}

impl ChunkData {
    /// Copies `obs[.., ..obs_dim]` and the actions of every row onto `device`.
    pub fn new(ds: &Dataset, obs_dim: usize, horizon: usize, device: Device) -> Self {
        let n = ds.len() as i64;
        let full = Tensor::from_slice(&ds.observations).view([n, mosaud_data::FULL_OBS_DIM as i64]);
        let obs = full.narrow(1, 0, obs_dim as i64).contiguous().to_device(device);
        let actions = Tensor::from_slice(&ds.actions).view([n, mosaud_data::ACTION_DIM as i64]).to_device(device);
        Self { obs, actions, horizon }
    }

    /// Row indices `[B, H]` of the chunks starting at `starts`.
    fn rows(&self, starts: &[usize]) -> Tensor {
        let s: Vec<i64> = starts.iter().map(|&i| i as i64).collect();
        let s = Tensor::from_slice(&s).to_device(self.obs.device());
        s.unsqueeze(1) + Tensor::arange(self.horizon as i64, (Kind::Int64, self.obs.device())).unsqueeze(0)
    }

    /// `(obs [B,H,S], actions [B,H,A])` of the chunks starting at `starts`.
    pub fn gather(&self, starts: &[usize]) -> (Tensor, Tensor) {
        let rows = self.rows(starts);
        let (b, h) = (starts.len() as i64, self.horizon as i64);
        let flat = rows.view([-1]);
        let (s, a) = (self.obs.size()[1], self.actions.size()[1]);
        (self.obs.index_select(0, &flat).view([b, h, s]), self.actions.index_select(0, &flat).view([b, h, a]))
    }

    /// `obs[start + H]` of each chunk: `[B, S]`.
    pub fn next_obs(&self, starts: &[usize]) -> Tensor {
        let s: Vec<i64> = starts.iter().map(|&i| (i + self.horizon) as i64).collect();
        self.obs.index_select(0, &Tensor::from_slice(&s).to_device(self.obs.device()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_respect_spans() {
        let segs = vec![0..6, 6..8, 8..13];
        assert_eq!(chunk_starts(&segs, 4, false), vec![0, 1, 2, 8, 9]);
        assert_eq!(chunk_starts(&segs, 4, true), vec![0, 1, 8]);
        assert!(chunk_starts(std::slice::from_ref(&(0..3)), 4, false).is_empty());
    }
}
