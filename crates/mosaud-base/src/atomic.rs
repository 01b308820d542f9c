//! File writes that never leave a half-written file behind.
//!
//! Everything is written to `<name>.partial` in the destination folder, flushed to disk, then
//! renamed over the destination (atomic on POSIX file systems). An interrupted write leaves at
//! most a `.partial` file, which no reader opens.

use crate::error::CheckpointError;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The temporary name a write goes to before its rename: `<name>.partial`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    path.with_file_name(name)
}

/// Makes a rename in `path`'s folder durable; not every file system supports fsync on
/// directories, so failures are ignored.
pub fn sync_parent(path: &Path) {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && let Ok(d) = File::open(dir)
    {
        let _ = d.sync_all();
    }
}

/// Creates `path`'s parent folder if needed.
pub fn create_parent(path: &Path) -> Result<(), CheckpointError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::create_dir_all(dir).map_err(|source| CheckpointError::Write { path: path.to_path_buf(), source })?;
    }
    Ok(())
}

/// Writes `path` atomically: `write` fills the file at `tmp` (which it may create itself,
/// e.g. a library that only writes to a path), then it is synced and renamed over `path`.
/// On any error the temporary file is removed and the old `path` is untouched.
pub fn atomic_write_via(path: &Path, write: impl FnOnce(&Path) -> io::Result<()>) -> Result<(), CheckpointError> {
    create_parent(path)?;
    let tmp = partial_path(path);
    let result = write(&tmp).and_then(|_| File::open(&tmp)?.sync_all()).and_then(|_| fs::rename(&tmp, path));
    if let Err(source) = result {
        let _ = fs::remove_file(&tmp);
        return Err(CheckpointError::Write { path: path.to_path_buf(), source });
    }
    sync_parent(path);
    Ok(())
}

/// Writes `path` atomically with `write`, which receives the temporary file.
pub fn atomic_write_with(path: &Path, write: impl FnOnce(&mut File) -> io::Result<()>) -> Result<(), CheckpointError> {
    atomic_write_via(path, |tmp| {
        let mut f = File::create(tmp)?;
        write(&mut f)?;
        f.flush()
    })
}

/// Writes bytes atomically.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    atomic_write_with(path, |f| f.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
