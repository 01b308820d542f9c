//! Checkpoint I/O that never leaves a half-written file behind.
//!
//! Everything is written to `<name>.partial` in the destination folder, flushed to disk, then
//! renamed over the destination (atomic on POSIX file systems). An interrupted write leaves at
//! most a `.partial` file, which no reader opens.

use crate::error::CheckpointError;
use sha2::{Digest, Sha256};
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use tch::Tensor;

fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    path.with_file_name(name)
}

fn sync_parent(path: &Path) {
    // Makes the rename durable; not every file system supports fsync on directories.
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
}

/// Writes `path` atomically with `write`, which receives the temporary file.
pub fn atomic_write_with(
    path: &Path,
    write: impl FnOnce(&mut File) -> io::Result<()>,
) -> Result<(), CheckpointError> {
    let err = |source| CheckpointError::Write { path: path.to_path_buf(), source };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::create_dir_all(dir).map_err(err)?;
    }
    let tmp = partial_path(path);
    let result = (|| {
        let mut f = File::create(&tmp)?;
        write(&mut f)?;
        f.flush()?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(err(e));
    }
    sync_parent(path);
    Ok(())
}

/// Writes bytes atomically.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    atomic_write_with(path, |f| f.write_all(bytes))
}

/// Saves named tensors as safetensors, atomically.
pub fn save_tensors(path: &Path, tensors: &[(String, Tensor)]) -> Result<(), CheckpointError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::create_dir_all(dir).map_err(|source| CheckpointError::Write { path: path.to_path_buf(), source })?;
    }
    let tmp = partial_path(path);
    let named: Vec<(&str, Tensor)> =
        tensors.iter().map(|(n, t)| (n.as_str(), t.to_device(tch::Device::Cpu).contiguous())).collect();
    Tensor::write_safetensors(&named, &tmp).map_err(|e| CheckpointError::Format {
        path: path.to_path_buf(),
        detail: format!("writing safetensors failed: {e}"),
    })?;
    let sync = File::open(&tmp).and_then(|f| f.sync_all());
    let done = sync.and_then(|_| fs::rename(&tmp, path));
    if let Err(source) = done {
        let _ = fs::remove_file(&tmp);
        return Err(CheckpointError::Write { path: path.to_path_buf(), source });
    }
    sync_parent(path);
    Ok(())
}

/// Loads every tensor of a safetensors file (on the CPU).
pub fn load_tensors(path: &Path) -> Result<Vec<(String, Tensor)>, CheckpointError> {
    if !path.exists() {
        return Err(CheckpointError::Read {
            path: path.to_path_buf(),
            source: io::Error::new(io::ErrorKind::NotFound, "no such file"),
        });
    }
    Tensor::read_safetensors(path).map_err(|e| CheckpointError::Format {
        path: path.to_path_buf(),
        detail: format!("not a readable safetensors file ({e}); it may be truncated: delete it and re-run"),
    })
}

/// Takes tensor `name` out of a loaded list, or says which file lacks it.
pub fn take_tensor(
    path: &Path,
    tensors: &mut Vec<(String, Tensor)>,
    name: &str,
) -> Result<Tensor, CheckpointError> {
    let i = tensors
        .iter()
        .position(|(n, _)| n == name)
        .ok_or_else(|| CheckpointError::MissingTensor { path: path.to_path_buf(), name: name.to_string() })?;
    Ok(tensors.swap_remove(i).1)
}

/// Hex SHA-256 of bytes: fingerprints of datasets, configs and asset folders.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Hex SHA-256 of a file's content, streamed.
pub fn sha256_file(path: &Path) -> Result<String, CheckpointError> {
    let mut f = File::open(path).map_err(|source| CheckpointError::Read { path: path.to_path_buf(), source })?;
    let mut h = Sha256::new();
    io::copy(&mut f, &mut h).map_err(|source| CheckpointError::Read { path: path.to_path_buf(), source })?;
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn atomic_write_replaces_and_leaves_no_partial() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/a.json");
        atomic_write(&p, b"one").unwrap();
        atomic_write(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert!(!partial_path(&p).exists());
    }

    #[test]
    fn failed_write_keeps_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        atomic_write(&p, b"good").unwrap();
        let r = atomic_write_with(&p, |f| {
            f.write_all(b"half")?;
            Err(io::Error::other("interrupted"))
        });
        assert!(r.unwrap_err().to_string().contains("a.bin"));
        assert_eq!(fs::read(&p).unwrap(), b"good");
        assert!(!partial_path(&p).exists());
    }

    #[test]
    fn tensors_round_trip_and_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("w.safetensors");
        let t = Tensor::arange(6, (Kind::Float, Device::Cpu)).view([2, 3]);
        save_tensors(&p, &[("layer.weight".into(), t.shallow_clone())]).unwrap();
        let mut loaded = load_tensors(&p).unwrap();
        let back = take_tensor(&p, &mut loaded, "layer.weight").unwrap();
        assert!(back.equal(&t));
        let e = take_tensor(&p, &mut loaded, "layer.bias").unwrap_err().to_string();
        assert!(e.contains("w.safetensors") && e.contains("layer.bias"), "{e}");

        let bytes = fs::read(&p).unwrap();
        fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        let e = load_tensors(&p).unwrap_err().to_string();
        assert!(e.contains("w.safetensors") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn sha256_known_value() {
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    }
}
