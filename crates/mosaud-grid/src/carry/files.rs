//! The file operations of [`super`]: copying a checkpoint (its JSON and the file the JSON
//! names, checked against the JSON's SHA-256), a run folder's own files, and swapping a new
//! carry folder in for the old one.

use mosaud_base::atomic::atomic_write;
use mosaud_base::dir_lock::LOCK_FILE;
use mosaud_base::hash::sha256_hex;
use std::path::{Path, PathBuf};

/// A carry that cannot be saved or restored; names the file.
#[derive(Debug, thiserror::Error)]
#[error("{}: {detail}", path.display())]
pub struct CarryError {
    pub path: PathBuf,
    pub detail: String,
}

impl CarryError {
    pub(crate) fn new(path: &Path, detail: String) -> Self {
        Self { path: path.to_path_buf(), detail }
    }
}

pub(crate) fn io_err(path: &Path, e: std::io::Error) -> CarryError {
    CarryError::new(path, e.to_string())
}

/// The JSON `<folder>/<json>` as read (once, first), the name of the file its `file_key`
/// names and that file's bytes, read once and checked against the JSON's `sha_key` (so the
/// bytes returned are the ones that matched); `mismatch` is what the error says of a file that
/// does not match.
pub(crate) fn checked_checkpoint(
    folder: &Path,
    json: &str,
    file_key: &str,
    sha_key: &str,
    mismatch: &str,
) -> Result<(Vec<u8>, String, Vec<u8>), CarryError> {
    let json_path = folder.join(json);
    let meta_bytes = std::fs::read(&json_path).map_err(|e| io_err(&json_path, e))?;
    let meta: serde_json::Value =
        serde_json::from_slice(&meta_bytes).map_err(|e| CarryError::new(&json_path, format!("not JSON: {e}")))?;
    let (Some(file), Some(want)) = (meta[file_key].as_str(), meta[sha_key].as_str()) else {
        return Err(CarryError::new(&json_path, format!("no `{file_key}`/`{sha_key}` strings")));
    };
    if file.is_empty() || file.contains(['/', '\\']) || file == "." || file == ".." {
        return Err(CarryError::new(&json_path, format!("`{file_key}` = {file:?} is not a file name in the folder")));
    }
    let path = folder.join(file);
    let bytes = std::fs::read(&path).map_err(|e| io_err(&path, e))?;
    if sha256_hex(&bytes) != want {
        return Err(CarryError::new(&path, mismatch.to_string()));
    }
    Ok((meta_bytes, file.to_string(), bytes))
}

/// Copies `<from>/<json>` and the file its `file_key` names into `to`, after checking that
/// file against the JSON's `sha_key` ([`checked_checkpoint`]): a checkpoint written meanwhile
/// fails the check rather than pair two checkpoints. Returns the names copied (the named file
/// first) and their bytes.
pub(crate) fn copy_checkpoint(
    from: &Path,
    to: &Path,
    json: &str,
    file_key: &str,
    sha_key: &str,
) -> Result<(Vec<PathBuf>, u64), CarryError> {
    let changed =
        format!("does not match `{sha_key}` of {json}: it changed while copying; stop the grid and save again");
    let (meta_bytes, file, bytes) = checked_checkpoint(from, json, file_key, sha_key, &changed)?;
    write(&to.join(&file), &bytes)?;
    write(&to.join(json), &meta_bytes)?;
    Ok((vec![PathBuf::from(file), PathBuf::from(json)], (bytes.len() + meta_bytes.len()) as u64))
}

/// Copies the regular files directly in `from` (not its folders, its lock or unfinished
/// atomic writes) into `to`, sorted by name.
pub(crate) fn copy_plain_files(from: &Path, to: &Path) -> Result<(Vec<PathBuf>, u64), CarryError> {
    let mut names: Vec<String> = std::fs::read_dir(from)
        .map_err(|e| io_err(from, e))?
        .flatten()
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != LOCK_FILE && !n.contains(".partial."))
        .collect();
    names.sort();
    let mut total = 0;
    for name in &names {
        let src = from.join(name);
        let bytes = std::fs::read(&src).map_err(|e| io_err(&src, e))?;
        write(&to.join(name), &bytes)?;
        total += bytes.len() as u64;
    }
    Ok((names.into_iter().map(PathBuf::from).collect(), total))
}

/// Copies the files of a step of the old carry into the new one unchanged.
pub(crate) fn keep_carried(step: &super::CarriedStep, carry: &Path, staging: &Path) -> Result<(), CarryError> {
    for f in &step.files {
        let (from, to) = (carry.join(&step.folder).join(f), staging.join(&step.folder).join(f));
        write(&to, &std::fs::read(&from).map_err(|e| io_err(&from, e))?)?;
    }
    Ok(())
}

pub(crate) fn write(path: &Path, bytes: &[u8]) -> Result<(), CarryError> {
    atomic_write(path, bytes).map_err(|e| CarryError::new(path, e.to_string()))
}

/// Puts `staging` where `carry` is: the old folder is renamed aside first and removed last, so
/// at every moment one complete carry is on disk (at `carry`, or at `old` for an instant).
pub(crate) fn replace_dir(staging: &Path, carry: &Path, old: &Path) -> Result<(), CarryError> {
    if old.exists() {
        std::fs::remove_dir_all(old).map_err(|e| io_err(old, e))?;
    }
    if carry.exists() {
        std::fs::rename(carry, old).map_err(|e| io_err(carry, e))?;
    }
    std::fs::rename(staging, carry).map_err(|e| io_err(staging, e))?;
    if old.exists() {
        std::fs::remove_dir_all(old).map_err(|e| io_err(old, e))?;
    }
    Ok(())
}
