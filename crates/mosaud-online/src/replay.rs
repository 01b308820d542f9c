//! The online replay buffer: a ring of skill transitions `(s, ã, R, mask, s′)` held as
//! tensors, so a batch is one `index_select` per field.

use mosaud_core::state::{Checkpointable, StateReader, u64_tensor};
use mosaud_core::{CheckpointError, SkillBatch, SkillTransition};
use tch::{Device, Kind, Tensor};

/// Up to `capacity` transitions; the oldest is overwritten when full.
#[derive(Debug)]
pub struct ReplayBuffer {
    obs: Tensor,
    skills: Tensor,
    rewards: Tensor,
    masks: Tensor,
    next_obs: Tensor,
    len: usize,
    next: usize,
}

impl ReplayBuffer {
    /// An empty buffer for `obs [S]` and skills `[Z]` on `device`.
    pub fn new(capacity: usize, obs_dim: usize, skill_dim: usize, device: Device) -> Self {
        let (c, s, z) = (capacity as i64, obs_dim as i64, skill_dim as i64);
        let o = (Kind::Float, device);
        Self {
            obs: Tensor::zeros([c, s], o),
            skills: Tensor::zeros([c, z], o),
            rewards: Tensor::zeros([c], o),
            masks: Tensor::zeros([c], o),
            next_obs: Tensor::zeros([c, s], o),
            len: 0,
            next: 0,
        }
    }

    pub fn capacity(&self) -> usize {
        self.obs.size()[0] as usize
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Stores one transition (widths must match the buffer's; a programming error otherwise).
    pub fn push(&mut self, t: &SkillTransition) {
        let i = self.next as i64;
        let row = |v: &[f32]| Tensor::from_slice(v).to_device(self.obs.device());
        tch::no_grad(|| {
            self.obs.get(i).copy_(&row(&t.observation));
            self.skills.get(i).copy_(&row(&t.skill));
            let _ = self.rewards.get(i).fill_(f64::from(t.reward));
            let _ = self.masks.get(i).fill_(f64::from(t.mask));
            self.next_obs.get(i).copy_(&row(&t.next_observation));
        });
        self.next = (self.next + 1) % self.capacity();
        self.len = (self.len + 1).min(self.capacity());
    }

    /// The rows `idx` (each `< len`) as a batch.
    pub fn gather(&self, idx: &[i64]) -> SkillBatch {
        self.as_batch().select_rows(&Tensor::from_slice(idx).to_device(self.obs.device()))
    }

    /// The whole storage as a batch (handles; rows past `len` are zeros).
    fn as_batch(&self) -> SkillBatch {
        SkillBatch {
            obs: self.obs.shallow_clone(),
            skills: self.skills.shallow_clone(),
            rewards: self.rewards.shallow_clone(),
            masks: self.masks.shallow_clone(),
            next_obs: self.next_obs.shallow_clone(),
        }
    }

    /// The most recently stored transition as a batch of one.
    pub fn newest(&self) -> SkillBatch {
        assert!(!self.is_empty(), "ReplayBuffer::newest on an empty buffer");
        let i = (self.next + self.capacity() - 1) % self.capacity();
        self.gather(&[i as i64])
    }
}

/// The stored rows only (`obs`, `skills`, `rewards`, `masks`, `next_obs`, each `[len, …]`) and
/// the counters `len`, `next`; the capacity comes from the config.
impl Checkpointable for ReplayBuffer {
    fn state_tensors(&self) -> Vec<(String, Tensor)> {
        let n = self.len as i64;
        let rows = |t: &Tensor| t.narrow(0, 0, n);
        vec![
            ("obs".into(), rows(&self.obs)),
            ("skills".into(), rows(&self.skills)),
            ("rewards".into(), rows(&self.rewards)),
            ("masks".into(), rows(&self.masks)),
            ("next_obs".into(), rows(&self.next_obs)),
            ("len".into(), u64_tensor(self.len as u64)),
            ("next".into(), u64_tensor(self.next as u64)),
        ]
    }

    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError> {
        let (len, next) = (reader.get_u64("len")? as usize, reader.get_u64("next")? as usize);
        let cap = self.capacity();
        if len > cap || next >= cap.max(1) || (len < cap && next != len) {
            return Err(CheckpointError::Format {
                path: reader.path().to_path_buf(),
                detail: format!(
                    "replay holds {len} rows (next {next}), more than the capacity {cap} of `online.replay_capacity` or inconsistent"
                ),
            });
        }
        let n = len as i64;
        let (s, z) = (self.obs.size()[1], self.skills.size()[1]);
        let shapes: [(&str, Vec<i64>); 5] = [
            ("obs", vec![n, s]),
            ("skills", vec![n, z]),
            ("rewards", vec![n]),
            ("masks", vec![n]),
            ("next_obs", vec![n, s]),
        ];
        for (name, shape) in &shapes {
            reader.get_shaped(name, shape)?;
        }
        for (name, dst) in [
            ("obs", &self.obs),
            ("skills", &self.skills),
            ("rewards", &self.rewards),
            ("masks", &self.masks),
            ("next_obs", &self.next_obs),
        ] {
            let mut rows = dst.narrow(0, 0, n);
            reader.copy_into(name, &mut rows)?;
        }
        self.len = len;
        self.next = next;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(i: f32) -> SkillTransition {
        SkillTransition {
            observation: vec![i; 3],
            skill: vec![-i; 2],
            reward: i,
            mask: 1.0,
            done: false,
            next_observation: vec![i + 0.5; 3],
        }
    }

    #[test]
    fn ring_overwrites_the_oldest_and_round_trips() {
        let mut r = ReplayBuffer::new(4, 3, 2, Device::Cpu);
        for i in 0..6 {
            r.push(&t(i as f32));
        }
        assert_eq!(r.len(), 4);
        let b = r.gather(&[0, 1, 2, 3]);
        let rewards: Vec<f32> = Vec::try_from(&b.rewards).unwrap();
        assert_eq!(rewards, [4.0, 5.0, 2.0, 3.0]);
        assert_eq!(r.newest().rewards.double_value(&[0]), 5.0);

        let mut small = ReplayBuffer::new(4, 3, 2, Device::Cpu);
        small.push(&t(7.0));
        let path = std::path::Path::new("replay.safetensors");
        let mut back = ReplayBuffer::new(4, 3, 2, Device::Cpu);
        back.load_state(&mut StateReader::new(path, small.state_tensors())).unwrap();
        assert_eq!(back.len(), 1);
        assert!(back.gather(&[0]).next_obs.equal(&small.gather(&[0]).next_obs));
        let mut tiny = ReplayBuffer::new(2, 3, 2, Device::Cpu);
        let e = tiny.load_state(&mut StateReader::new(path, r.state_tensors())).unwrap_err().to_string();
        assert!(e.contains("capacity") && e.contains("replay.safetensors"), "{e}");
    }
}
