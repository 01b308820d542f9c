//! Batches of skill transitions as tensors.

pub use mosaud_base::types::{SkillTransition, Transition};
use tch::{Device, Kind, Tensor};

/// A batch of skill transitions as tensors: `obs [B,S]`, `skills [B,Z]`, `rewards [B]`,
/// `masks [B]`, `next_obs [B,S]`.
#[derive(Debug)]
pub struct SkillBatch {
    pub obs: Tensor,
    pub skills: Tensor,
    pub rewards: Tensor,
    pub masks: Tensor,
    pub next_obs: Tensor,
}

impl SkillBatch {
    /// Stacks transitions into tensors on `device`. Panics on an empty slice or ragged rows,
    /// which are programming errors, not user input.
    pub fn from_transitions(rows: &[SkillTransition], device: Device) -> Self {
        assert!(!rows.is_empty(), "SkillBatch::from_transitions: empty batch");
        let s = rows[0].observation.len();
        let z = rows[0].skill.len();
        let flat = |f: &dyn Fn(&SkillTransition) -> &[f32], width: usize| {
            let mut v = Vec::with_capacity(rows.len() * width);
            for r in rows {
                let x = f(r);
                assert_eq!(x.len(), width, "SkillBatch::from_transitions: ragged rows");
                v.extend_from_slice(x);
            }
            Tensor::from_slice(&v).view([rows.len() as i64, width as i64]).to_device(device)
        };
        let scalars = |f: &dyn Fn(&SkillTransition) -> f32| {
            let v: Vec<f32> = rows.iter().map(f).collect();
            Tensor::from_slice(&v).to_device(device)
        };
        Self {
            obs: flat(&|r| &r.observation, s),
            skills: flat(&|r| &r.skill, z),
            rewards: scalars(&|r| r.reward),
            masks: scalars(&|r| r.mask),
            next_obs: flat(&|r| &r.next_observation, s),
        }
    }

    /// A batch of random rows from torch's RNG, for tests and benchmarks: observations
    /// standard normal, skills uniform in (−0.99, 0.99) (inside tanh space), rewards uniform in
    /// [0, 4) (the kitchen's skill rewards are non-negative), masks 1.
    pub fn random(rows: usize, obs_dim: usize, skill_dim: usize, device: Device) -> Self {
        let (b, s, z) = (rows as i64, obs_dim as i64, skill_dim as i64);
        let o = (Kind::Float, device);
        Self {
            obs: Tensor::randn([b, s], o),
            skills: Tensor::rand([b, z], o) * 1.98 - 0.99,
            rewards: Tensor::rand([b], o) * 4.0,
            masks: Tensor::ones([b], o),
            next_obs: Tensor::randn([b, s], o),
        }
    }

    /// Number of rows `B`.
    pub fn len(&self) -> usize {
        self.obs.size()[0] as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Rows `[start, start + len)` as a new batch (views, no copy).
    pub fn slice(&self, start: usize, len: usize) -> Self {
        let n = |t: &Tensor| t.narrow(0, start as i64, len as i64);
        Self {
            obs: n(&self.obs),
            skills: n(&self.skills),
            rewards: n(&self.rewards),
            masks: n(&self.masks),
            next_obs: n(&self.next_obs),
        }
    }

    /// The rows `idx` (an int64 tensor of row indices, any order, repeats allowed).
    pub fn select_rows(&self, idx: &Tensor) -> Self {
        let g = |t: &Tensor| t.index_select(0, idx);
        Self {
            obs: g(&self.obs),
            skills: g(&self.skills),
            rewards: g(&self.rewards),
            masks: g(&self.masks),
            next_obs: g(&self.next_obs),
        }
    }

    /// Concatenates batches row-wise.
    pub fn cat(parts: &[&SkillBatch]) -> Self {
        let c = |f: &dyn Fn(&SkillBatch) -> &Tensor| Tensor::cat(&parts.iter().map(|p| f(p)).collect::<Vec<_>>(), 0);
        Self {
            obs: c(&|b| &b.obs),
            skills: c(&|b| &b.skills),
            rewards: c(&|b| &b.rewards),
            masks: c(&|b| &b.masks),
            next_obs: c(&|b| &b.next_obs),
        }
    }

    /// Checks shapes and dtype; used by implementations on user-supplied data.
    pub fn check(&self, obs_dim: usize, skill_dim: usize) -> Result<(), String> {
        let b = self.len() as i64;
        let want = [
            ("obs", &self.obs, vec![b, obs_dim as i64]),
            ("skills", &self.skills, vec![b, skill_dim as i64]),
            ("rewards", &self.rewards, vec![b]),
            ("masks", &self.masks, vec![b]),
            ("next_obs", &self.next_obs, vec![b, obs_dim as i64]),
        ];
        for (name, t, shape) in want {
            if t.size() != shape {
                return Err(format!("batch field `{name}` has shape {:?}, expected {shape:?}", t.size()));
            }
            if t.kind() != Kind::Float {
                return Err(format!("batch field `{name}` has dtype {:?}, expected Float", t.kind()));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(i: f32) -> SkillTransition {
        SkillTransition {
            observation: vec![i; 3],
            skill: vec![0.5; 2],
            reward: i,
            mask: 1.0,
            done: false,
            next_observation: vec![i + 1.0; 3],
        }
    }

    #[test]
    fn batch_shapes_slice_and_cat() {
        let rows: Vec<_> = (0..5).map(|i| row(i as f32)).collect();
        let b = SkillBatch::from_transitions(&rows, Device::Cpu);
        assert_eq!(b.len(), 5);
        b.check(3, 2).unwrap();
        assert!(b.check(4, 2).unwrap_err().contains("`obs`"));
        let s = b.slice(1, 2);
        assert_eq!(s.rewards.size(), vec![2]);
        assert_eq!(s.rewards.double_value(&[0]), 1.0);
        let picked = b.select_rows(&Tensor::from_slice(&[4i64, 0, 4]));
        assert_eq!(Vec::<f32>::try_from(&picked.rewards).unwrap(), [4.0, 0.0, 4.0]);
        assert_eq!(picked.next_obs.double_value(&[1, 0]), 1.0);
        let c = SkillBatch::cat(&[&s, &b]);
        assert_eq!(c.len(), 7);
        assert_eq!(c.next_obs.double_value(&[2, 0]), 1.0);
    }
}
