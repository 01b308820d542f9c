//! Tensor files: named tensors as safetensors, written atomically
//! ([`mosaud_base::atomic`]). The state of learned components on top of them is
//! [`crate::state`].

use mosaud_base::atomic::atomic_write_via;
use mosaud_base::error::CheckpointError;
use std::io;
use std::path::Path;
use tch::Tensor;

/// Saves named tensors as safetensors, atomically (CPU copies, contiguous).
pub fn save_tensors(path: &Path, tensors: &[(String, Tensor)]) -> Result<(), CheckpointError> {
    let named: Vec<(&str, Tensor)> =
        tensors.iter().map(|(n, t)| (n.as_str(), t.to_device(tch::Device::Cpu).contiguous())).collect();
    atomic_write_via(path, |tmp| {
        Tensor::write_safetensors(&named, tmp).map_err(|e| io::Error::other(format!("writing safetensors failed: {e}")))
    })
}

/// Loads every tensor of a safetensors file (on the CPU).
pub fn load_tensors(path: &Path) -> Result<Vec<(String, Tensor)>, CheckpointError> {
    if !path.exists() {
        return Err(CheckpointError::Read {
            path: path.to_path_buf(),
            reason: io::Error::new(io::ErrorKind::NotFound, "no such file"),
        });
    }
    Tensor::read_safetensors(path).map_err(|e| CheckpointError::Format {
        path: path.to_path_buf(),
        detail: format!("not a readable safetensors file ({e}); it may be truncated: delete it and re-run"),
    })
}

/// Takes tensor `name` out of a loaded list, or says which file lacks it.
pub fn take_tensor(path: &Path, tensors: &mut Vec<(String, Tensor)>, name: &str) -> Result<Tensor, CheckpointError> {
    let i = tensors
        .iter()
        .position(|(n, _)| n == name)
        .ok_or_else(|| CheckpointError::MissingTensor { path: path.to_path_buf(), name: name.to_string() })?;
    Ok(tensors.swap_remove(i).1)
}

/// Hex SHA-256 of a file's content (errors name the file).
pub fn sha256_file(path: &Path) -> Result<String, CheckpointError> {
    mosaud_base::hash::sha256_file(path)
        .map_err(|source| CheckpointError::Read { path: path.to_path_buf(), reason: source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;
    use tch::{Device, Kind};

    #[test]
    fn tensors_round_trip_and_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("w.safetensors");
        let t = Tensor::arange(6, (Kind::Float, Device::Cpu)).view([2, 3]);
        save_tensors(&p, &[("layer.weight".into(), t.shallow_clone())]).unwrap();
        let names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["w.safetensors"], "a temporary file was left behind");
        let mut loaded = load_tensors(&p).unwrap();
        let back = take_tensor(&p, &mut loaded, "layer.weight").unwrap();
        assert!(back.equal(&t));
        let e = take_tensor(&p, &mut loaded, "layer.bias").unwrap_err().to_string();
        assert!(e.contains("w.safetensors") && e.contains("layer.bias"), "{e}");

        let bytes = fs::read(&p).unwrap();
        fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        let e = load_tensors(&p).unwrap_err().to_string();
        assert!(e.contains("w.safetensors") && e.contains("truncated"), "{e}");
        let e = sha256_file(&dir.path().join("none")).unwrap_err().to_string();
        assert!(e.contains("none"), "{e}");
    }
}
