//! File writes that never leave a half-written file behind.
//!
//! Everything is written to `<name>.partial.<pid>.<n>` in the destination folder, flushed to
//! disk, then renamed over the destination (atomic on POSIX file systems). The temporary name
//! is unique per process and write, so two writers of one path (e.g. two runs that share a
//! pretraining and both cache its skill labels) never write into the same temporary file:
//! the last rename wins with a whole file. An interrupted write leaves at most a `.partial.*`
//! file, which no reader opens and the next write into the folder removes once its process
//! is gone.

use crate::error::CheckpointError;
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A fresh temporary name for a write of `path` before its rename:
/// `<name>.partial.<pid>.<n>`, `n` counting this process's writes.
pub fn partial_path(path: &Path) -> PathBuf {
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let n = WRITES.fetch_add(1, Ordering::Relaxed);
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".partial.{}.{n}", std::process::id()));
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
        fs::create_dir_all(dir)
            .map_err(|source| CheckpointError::Write { path: path.to_path_buf(), reason: source })?;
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
        return Err(CheckpointError::Write { path: path.to_path_buf(), reason: source });
    }
    sync_parent(path);
    remove_dead_partials(path.parent().unwrap_or(Path::new(".")));
    Ok(())
}

/// Removes the `.partial.<pid>.<n>` files in `dir` that a process no longer running left
/// there (a write cut short by SIGKILL or a crash): each may be as large as a checkpoint.
/// Files of live processes, this one included, are kept: they may be writes in progress.
/// Where `/proc` is missing nothing is removed.
pub fn remove_dead_partials(dir: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(partial_writer) else { continue };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// The pid in a name `<name>.partial.<pid>.<n>`, if it is one.
fn partial_writer(name: &str) -> Option<u32> {
    let (_, tail) = name.rsplit_once(".partial.")?;
    let (pid, n) = tail.split_once('.')?;
    n.parse::<u64>().ok()?;
    pid.parse().ok()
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

/// Rewrites the CSV file `path` as `header` and those of its rows (after its first line)
/// that `keep` accepts, atomically; returns the kept rows. A missing or unreadable file
/// counts as empty. Used on resume, to drop the rows logged after the checkpoint.
pub fn rewrite_rows(path: &Path, header: &str, keep: impl Fn(&str) -> bool) -> Result<Vec<String>, CheckpointError> {
    let kept: Vec<String> = match fs::read_to_string(path) {
        Ok(text) => text.lines().skip(1).filter(|l| keep(l)).map(str::to_string).collect(),
        Err(_) => Vec::new(),
    };
    let mut text = format!("{header}\n");
    for l in &kept {
        text.push_str(l);
        text.push('\n');
    }
    atomic_write(path, text.as_bytes())?;
    Ok(kept)
}

/// Removes the files of `dir` named `{prefix}…{suffix}` except `keep`: the superseded state
/// files of a checkpoint folder, once its metadata names the new one. Failures are ignored
/// (a leftover file is only disk space).
pub fn remove_superseded(dir: &Path, prefix: &str, suffix: &str, keep: &str) {
    for e in fs::read_dir(dir).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with(prefix) && name.ends_with(suffix) && name != keep {
            let _ = fs::remove_file(e.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut n: Vec<String> =
            fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        n.sort();
        n
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_partial() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/a.json");
        atomic_write(&p, b"one").unwrap();
        atomic_write(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert_eq!(names(&dir.path().join("sub")), ["a.json"]);
        assert_ne!(partial_path(&p), partial_path(&p), "each write gets its own temporary name");
    }

    #[test]
    fn concurrent_writers_of_one_path_leave_one_whole_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("labels.bin");
        // Large enough that interleaved writes into one shared temporary file would mix.
        let contents: Vec<Vec<u8>> = (0..4u8).map(|k| vec![k; 1 << 20]).collect();
        std::thread::scope(|s| {
            for c in &contents {
                let p = &p;
                s.spawn(move || {
                    for _ in 0..5 {
                        atomic_write(p, c).unwrap();
                    }
                });
            }
        });
        let got = fs::read(&p).unwrap();
        assert!(contents.contains(&got), "the file mixes the writers' contents");
        assert_eq!(names(dir.path()), ["labels.bin"]);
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
        assert_eq!(names(dir.path()), ["a.bin"]);
    }

    #[test]
    fn rewrite_rows_keeps_the_header_and_the_accepted_rows() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.csv");
        assert!(rewrite_rows(&p, "a,b", |_| true).unwrap().is_empty());
        fs::write(&p, "a,b\n1,x\n2,y\n3,z\n").unwrap();
        assert_eq!(rewrite_rows(&p, "a,b", |l| !l.starts_with('2')).unwrap(), ["1,x", "3,z"]);
        assert_eq!(fs::read_to_string(&p).unwrap(), "a,b\n1,x\n3,z\n");
    }

    #[test]
    fn remove_superseded_keeps_the_named_file_and_others() {
        let dir = tempfile::tempdir().unwrap();
        for n in ["state-1.st", "state-2.st", "state-3.st", "other.st", "checkpoint.json"] {
            fs::write(dir.path().join(n), b"x").unwrap();
        }
        remove_superseded(dir.path(), "state-", ".st", "state-2.st");
        let mut left: Vec<String> =
            fs::read_dir(dir.path()).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        left.sort();
        assert_eq!(left, ["checkpoint.json", "other.st", "state-2.st"]);
    }

    #[test]
    fn a_write_removes_the_partials_of_dead_writers_only() {
        let dir = tempfile::tempdir().unwrap();
        let own = std::process::id();
        // No pid reaches 999999999 (the kernel's maximum is 2^22); pid 1 always runs.
        let names = ["state-1.safetensors.partial.999999999.0", "m.csv.partial.1.3", "x.partial.p.0", "notes.txt"];
        let mine = format!("eval.csv.partial.{own}.7");
        for n in names.iter().copied().chain([mine.as_str()]) {
            fs::write(dir.path().join(n), b"left over").unwrap();
        }
        atomic_write(&dir.path().join("a.json"), b"{}").unwrap();
        let mut left: Vec<String> =
            fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
        left.sort();
        let mut want =
            vec!["a.json".to_string(), mine, "m.csv.partial.1.3".into(), "notes.txt".into(), "x.partial.p.0".into()];
        want.sort();
        assert_eq!(left, want);
    }
}
