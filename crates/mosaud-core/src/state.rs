//! The state of learned components in and out of checkpoints.
//!
//! Every learned component (the skill VAE, Adam, and the online phase's SAC, reward, novelty
//! and dynamics models) implements [`Checkpointable`]: it lists its state as named tensors
//! and restores it through a [`StateReader`], which checks each tensor's presence and shape
//! and names the file and tensor at fault. [`write_state`] and [`read_state`] put several
//! components into one safetensors file under prefixes (`model.`, `adam.`, …) with a format
//! version, so a run's whole state is one atomic file.

use crate::checkpoint::{load_tensors, save_tensors};
use mosaud_base::error::CheckpointError;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use tch::{Kind, Tensor, nn};

/// Version of the layout written by [`write_state`]: the tensor [`FORMAT_TENSOR`] holds it.
/// Files without it predate the tag and read as version 1.
pub const FORMAT_VERSION: i64 = 1;
/// Name of the 0-d int64 tensor that carries [`FORMAT_VERSION`].
pub const FORMAT_TENSOR: &str = "__format_version__";

/// A component whose learned state can be saved and restored exactly.
///
/// Contract:
/// - [`Checkpointable::state_tensors`] lists every tensor needed to continue bit for bit
///   (weights, optimiser moments, step counters as int64 tensors), with stable names that
///   contain no prefix of the caller's. Tensors may be views of live state (they are copied
///   to the CPU when written).
/// - [`Checkpointable::load_state`] takes each of those names from the reader, which fails
///   with [`CheckpointError::MissingTensor`] or [`CheckpointError::TensorShape`]; it checks
///   everything before changing anything, so a failed load leaves the component as it was.
pub trait Checkpointable {
    fn state_tensors(&self) -> Vec<(String, Tensor)>;
    fn load_state(&mut self, reader: &mut StateReader) -> Result<(), CheckpointError>;
}

/// Tensors of one checkpoint file, read by name under a prefix.
pub struct StateReader {
    path: PathBuf,
    prefix: String,
    tensors: HashMap<String, Tensor>,
}

/// Checks the format-version tensor of the checkpoint file `path` (absent: version 1): one
/// integer, at most [`FORMAT_VERSION`]. Anything else in a file from elsewhere is an error
/// naming it, not a panic of libtorch's `item()`.
pub fn check_format_version(path: &Path, tensor: Option<&Tensor>) -> Result<i64, CheckpointError> {
    let Some(t) = tensor else { return Ok(1) };
    let integral = matches!(t.kind(), Kind::Int64 | Kind::Int | Kind::Int16 | Kind::Int8 | Kind::Uint8);
    if t.numel() != 1 || !integral {
        return Err(CheckpointError::Format {
            path: path.to_path_buf(),
            detail: format!(
                "tensor `{FORMAT_TENSOR}` must hold one integer, it is {:?} of shape {:?}",
                t.kind(),
                t.size()
            ),
        });
    }
    let found = t.to_kind(Kind::Int64).reshape([1]).int64_value(&[0]);
    if found > FORMAT_VERSION {
        return Err(CheckpointError::Version { path: path.to_path_buf(), found, supported: FORMAT_VERSION });
    }
    Ok(found)
}

impl StateReader {
    /// Tensors already in memory, attributed to `path` in error messages.
    pub fn new(path: &Path, tensors: Vec<(String, Tensor)>) -> Self {
        Self { path: path.to_path_buf(), prefix: String::new(), tensors: tensors.into_iter().collect() }
    }

    /// Reads a safetensors file, checking its format version.
    pub fn open(path: &Path) -> Result<Self, CheckpointError> {
        let tensors = load_tensors(path)?;
        check_format_version(path, tensors.iter().find(|(n, _)| n == FORMAT_TENSOR).map(|(_, t)| t))?;
        Ok(Self::new(path, tensors))
    }

    /// Every tensor, sorted by name (prefix ignored).
    pub fn into_tensors(self) -> Vec<(String, Tensor)> {
        let mut v: Vec<(String, Tensor)> = self.tensors.into_iter().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    /// The file the tensors came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Runs `f` with names resolved under `prefix` (appended to the current one).
    pub fn scoped<R>(&mut self, prefix: &str, f: impl FnOnce(&mut Self) -> R) -> R {
        let outer = self.prefix.clone();
        self.prefix.push_str(prefix);
        let r = f(self);
        self.prefix = outer;
        r
    }

    fn full(&self, name: &str) -> String {
        format!("{}{name}", self.prefix)
    }

    /// The tensor `name` (under the prefix), or a MissingTensor error naming the file.
    pub fn get(&self, name: &str) -> Result<&Tensor, CheckpointError> {
        let full = self.full(name);
        self.tensors.get(&full).ok_or(CheckpointError::MissingTensor { path: self.path.clone(), name: full })
    }

    /// The tensor `name`, checked to have `shape`.
    pub fn get_shaped(&self, name: &str, shape: &[i64]) -> Result<&Tensor, CheckpointError> {
        let t = self.get(name)?;
        if t.size() != shape {
            return Err(CheckpointError::TensorShape {
                path: self.path.clone(),
                name: self.full(name),
                got: t.size(),
                want: shape.to_vec(),
            });
        }
        Ok(t)
    }

    /// Checks that every tensor of `state` (names as a component's `state_tensors`, under the
    /// current prefix) is present with its shape, so that a load can then copy without
    /// failing half way.
    pub fn check_all(&self, state: &[(String, Tensor)]) -> Result<(), CheckpointError> {
        for (name, t) in state {
            self.get_shaped(name, &t.size())?;
        }
        Ok(())
    }

    /// Copies every variable of `vs` from the tensor of the same name under `prefix`
    /// (checked first: a failure changes nothing).
    pub fn copy_var_store(&self, vs: &nn::VarStore, prefix: &str) -> Result<(), CheckpointError> {
        let mut vars = var_store_tensors(vs, prefix);
        let mut pairs: Vec<(&str, &mut Tensor)> = vars.iter_mut().map(|(n, t)| (n.as_str(), t)).collect();
        self.copy_all(&mut pairs)
    }

    /// Copies tensor `name` into `dst` (same shape required; converted to `dst`'s dtype and
    /// device), without gradient tracking.
    pub fn copy_into(&self, name: &str, dst: &mut Tensor) -> Result<(), CheckpointError> {
        let src = self.get_shaped(name, &dst.size())?;
        tch::no_grad(|| dst.copy_(&src.to_kind(dst.kind()).to_device(dst.device())));
        Ok(())
    }

    /// Checks that every `(name, destination)` pair is present with the right shape, then
    /// copies them all: a failure changes nothing.
    pub fn copy_all(&self, pairs: &mut [(&str, &mut Tensor)]) -> Result<(), CheckpointError> {
        for (name, dst) in pairs.iter() {
            self.get_shaped(name, &dst.size())?;
        }
        for (name, dst) in pairs.iter_mut() {
            self.copy_into(name, dst)?;
        }
        Ok(())
    }

    /// A counter stored as a one-element int64 tensor.
    pub fn get_u64(&self, name: &str) -> Result<u64, CheckpointError> {
        let t = self.get(name)?;
        if t.numel() != 1 {
            return Err(CheckpointError::TensorShape {
                path: self.path.clone(),
                name: self.full(name),
                got: t.size(),
                want: vec![1],
            });
        }
        Ok(t.to_kind(Kind::Int64).reshape([1]).int64_value(&[0]) as u64)
    }
}

/// Every variable of a `VarStore` as `{prefix}{name}`, sorted by name (handles to the live
/// tensors): the usual `state_tensors` of a network.
pub fn var_store_tensors(vs: &nn::VarStore, prefix: &str) -> Vec<(String, Tensor)> {
    let mut v: Vec<(String, Tensor)> = vs.variables().into_iter().map(|(n, t)| (format!("{prefix}{n}"), t)).collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// A counter as the one-element int64 tensor [`StateReader::get_u64`] reads.
pub fn u64_tensor(value: u64) -> Tensor {
    Tensor::from_slice(&[value as i64])
}

/// The named tensors of several components, each under its prefix.
pub fn collect_state(components: &[(&str, &dyn Checkpointable)]) -> Vec<(String, Tensor)> {
    let mut out = Vec::new();
    for (prefix, c) in components {
        out.extend(c.state_tensors().into_iter().map(|(n, t)| (format!("{prefix}{n}"), t)));
    }
    out
}

/// Copies `from`'s state into `to` (two components of one kind, e.g. a weight average
/// started at the trained weights), with the same checks as a load.
pub fn copy_state(from: &dyn Checkpointable, to: &mut dyn Checkpointable) -> Result<(), CheckpointError> {
    let detached = from.state_tensors().into_iter().map(|(n, t)| (n, t.detach().copy())).collect();
    to.load_state(&mut StateReader::new(Path::new("<in-memory copy>"), detached))
}

/// Writes the components' state (each under its prefix, e.g. `"model."`) plus `extra`
/// tensors and the format version to one safetensors file, atomically.
pub fn write_state(
    path: &Path,
    components: &[(&str, &dyn Checkpointable)],
    extra: Vec<(String, Tensor)>,
) -> Result<(), CheckpointError> {
    let mut tensors = collect_state(components);
    tensors.extend(extra);
    tensors.push((FORMAT_TENSOR.to_string(), Tensor::from(FORMAT_VERSION)));
    save_tensors(path, &tensors)
}

/// Restores each component from its prefix of `reader`.
pub fn read_state(
    reader: &mut StateReader,
    components: &mut [(&str, &mut dyn Checkpointable)],
) -> Result<(), CheckpointError> {
    for (prefix, c) in components.iter_mut() {
        reader.scoped(prefix, |r| c.load_state(r))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    struct Toy {
        w: Tensor,
        step: u64,
    }

    impl Checkpointable for Toy {
        fn state_tensors(&self) -> Vec<(String, Tensor)> {
            vec![("w".into(), self.w.shallow_clone()), ("step".into(), u64_tensor(self.step))]
        }
        fn load_state(&mut self, r: &mut StateReader) -> Result<(), CheckpointError> {
            let step = r.get_u64("step")?;
            r.copy_all(&mut [("w", &mut self.w)])?;
            self.step = step;
            Ok(())
        }
    }

    fn toy(v: f32, step: u64) -> Toy {
        Toy { w: Tensor::full([2, 3], f64::from(v), (Kind::Float, Device::Cpu)), step }
    }

    #[test]
    fn components_round_trip_under_prefixes_with_a_version() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("state.safetensors");
        let (a, b) = (toy(1.0, 3), toy(2.0, 5));
        write_state(&p, &[("a.", &a), ("b.", &b)], vec![]).unwrap();
        let (mut a2, mut b2) = (toy(0.0, 0), toy(0.0, 0));
        let mut r = StateReader::open(&p).unwrap();
        read_state(&mut r, &mut [("a.", &mut a2), ("b.", &mut b2)]).unwrap();
        assert!(a2.w.equal(&a.w) && b2.w.equal(&b.w));
        assert_eq!((a2.step, b2.step), (3, 5));
    }

    #[test]
    fn missing_wrong_shape_and_newer_version_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.safetensors");
        write_state(&p, &[("a.", &toy(1.0, 1))], vec![]).unwrap();
        let mut r = StateReader::open(&p).unwrap();
        let mut other = toy(7.0, 9);
        let e = read_state(&mut r, &mut [("b.", &mut other)]).unwrap_err().to_string();
        assert!(e.contains("s.safetensors") && e.contains("b.step"), "{e}");

        let mut wide = Toy { w: Tensor::zeros([4], (Kind::Float, Device::Cpu)), step: 9 };
        let e = read_state(&mut r, &mut [("a.", &mut wide)]).unwrap_err().to_string();
        assert!(e.contains("a.w") && e.contains("[2, 3]") && e.contains("[4]"), "{e}");
        // Nothing changed on failure.
        assert_eq!(wide.step, 9);
        assert!(wide.w.equal(&Tensor::zeros([4], (Kind::Float, Device::Cpu))));

        let newer = vec![(FORMAT_TENSOR.to_string(), Tensor::from(FORMAT_VERSION + 1))];
        crate::checkpoint::save_tensors(&p, &newer).unwrap();
        let e = StateReader::open(&p).err().unwrap().to_string();
        assert!(e.contains("format version 2"), "{e}");
        // A version that is not one integer (a file from elsewhere) is named, not a panic.
        for bad in [Tensor::from_slice(&[1i64, 1, 1]), Tensor::from(1.5f32)] {
            crate::checkpoint::save_tensors(&p, &[(FORMAT_TENSOR.to_string(), bad)]).unwrap();
            let e = StateReader::open(&p).err().unwrap().to_string();
            assert!(e.contains("s.safetensors") && e.contains("must hold one integer"), "{e}");
        }
    }
}
