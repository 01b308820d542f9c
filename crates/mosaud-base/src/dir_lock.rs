//! One writer per output folder: a run, a pretraining or a grid started twice on the same
//! folder would interleave two copies of the same checkpoints and logs.
//!
//! [`DirLock::acquire`] takes an exclusive advisory lock (`flock`) on `<dir>/.mosaud.lock`
//! and holds it until the [`DirLock`] is dropped. The kernel releases it when the process
//! ends in any way (SIGKILL included), so there is no stale lock to clean up; the file itself
//! stays, holding the pid and command of the last holder for the message a second writer gets.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The lock file inside a locked folder.
pub const LOCK_FILE: &str = ".mosaud.lock";
/// How long a held lock is retried before the folder counts as busy.
pub const RELEASE_GRACE: Duration = Duration::from_millis(500);

#[derive(Debug, thiserror::Error)]
pub enum DirLockError {
    #[error(
        "{dir} is in use by another mosaud process ({holder}): two writers would corrupt it. Wait for that one to finish or stop it (it resumes), or choose another folder"
    )]
    Busy { dir: PathBuf, holder: String },
    #[error("cannot lock {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// The held lock of one folder; dropping it releases the folder.
#[derive(Debug)]
pub struct DirLock {
    _file: File,
    dir: PathBuf,
}

impl DirLock {
    /// Locks `dir` (created if missing) for this process, recording `what` (e.g. the command)
    /// for the message another writer gets. Fails when it is still held after
    /// [`RELEASE_GRACE`].
    pub fn acquire(dir: &Path, what: &str) -> Result<Self, DirLockError> {
        let path = dir.join(LOCK_FILE);
        let io = |source| DirLockError::Io { path: path.clone(), source };
        std::fs::create_dir_all(dir).map_err(io)?;
        OpenOptions::new().append(true).create(true).open(&path).map_err(io)?;
        // The lock is held through a read-only descriptor (flock needs no write access), so a
        // held lock never keeps the file system busy for writing (a remount read-only, say).
        let mut file = File::open(&path).map_err(io)?;
        let since = Instant::now();
        loop {
            match file.try_lock() {
                Ok(()) => break,
                // A lock just released can live on for a moment in a child that another
                // thread of the releasing process forked before the release: the child holds a
                // copy of the descriptor until its exec closes it. A real holder keeps it longer.
                Err(TryLockError::WouldBlock) if since.elapsed() < RELEASE_GRACE => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                Err(TryLockError::WouldBlock) => {
                    let mut holder = String::new();
                    let _ = file.read_to_string(&mut holder);
                    let holder = match holder.trim() {
                        "" => "its pid is not recorded".to_string(),
                        h => h.to_string(),
                    };
                    return Err(DirLockError::Busy { dir: dir.to_path_buf(), holder });
                }
                Err(TryLockError::Error(e)) => return Err(io(e)),
            }
        }
        // The holder's note, through a short-lived descriptor (a flock belongs to the
        // descriptor that took it; closing another one keeps it).
        std::fs::write(&path, format!("pid {}: {what}\n", std::process::id())).map_err(io)?;
        Ok(Self { _file: file, dir: dir.to_path_buf() })
    }

    /// The locked folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_writer_is_refused_with_the_holder_and_admitted_after_release() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run");
        let first = DirLock::acquire(&run, "mosaud train (first)").unwrap();
        assert_eq!(first.dir(), run);
        let e = DirLock::acquire(&run, "mosaud train (second)").unwrap_err().to_string();
        let pid = std::process::id().to_string();
        assert!(e.contains("run") && e.contains(&pid) && e.contains("(first)") && e.contains("in use"), "{e}");
        drop(first);
        let again = DirLock::acquire(&run, "mosaud train (second)").unwrap();
        let text = std::fs::read_to_string(run.join(LOCK_FILE)).unwrap();
        assert_eq!(text, format!("pid {pid}: mosaud train (second)\n"));
        drop(again);
    }

    #[test]
    fn a_lock_released_within_the_grace_is_taken() {
        let dir = tempfile::tempdir().unwrap();
        let first = DirLock::acquire(dir.path(), "first").unwrap();
        let release = std::thread::spawn(move || {
            std::thread::sleep(RELEASE_GRACE / 5);
            drop(first);
        });
        let second = DirLock::acquire(dir.path(), "second");
        release.join().unwrap();
        assert!(second.is_ok(), "{second:?}");
    }
}
