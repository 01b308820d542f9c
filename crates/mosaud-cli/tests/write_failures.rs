//! Writes that fail mid-run — a full disk, an output folder that turns read-only — end
//! `mosaud pretrain`, `train` and `data generate` with an error naming the file and the OS's
//! reason, without a panic, and leave the previous checkpoint (or dataset file) whole; with the
//! space back the run resumes from it. As root the outputs go to a small tmpfs (full: a filler
//! file; read-only: remounted); otherwise a per-file size limit (RLIMIT_FSIZE) stands in for
//! the full disk and chmod 0555 for the read-only folder.

mod support;

use std::ffi::CString;
use std::io::Write;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use support::{Watched, config, dataset, mosaud, run_ok, sets, skill_checkpoint, whole_checkpoint};

/// A folder for outputs: a tmpfs of its own when one can be mounted (root), else a plain one.
struct Disk {
    path: PathBuf,
    tmpfs: bool,
    _dir: tempfile::TempDir,
}

impl Disk {
    fn new(mib: u64) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("disk");
        std::fs::create_dir(&path).unwrap();
        // SAFETY: geteuid has no preconditions.
        let tmpfs = unsafe { libc::geteuid() } == 0 && mount(&path, 0, mib);
        if !tmpfs {
            eprintln!("no tmpfs (not root, or mount refused): RLIMIT_FSIZE and chmod stand in");
        }
        Self { path, tmpfs, _dir: dir }
    }

    /// Makes a write of more than `headroom` bytes fail from now on for `cmd`: a filler file
    /// leaves that much space on the tmpfs, or the file size limit is set to it.
    fn full(&self, cmd: &mut Command, headroom: u64) -> &'static str {
        if !self.tmpfs {
            limit_file_size(cmd, headroom);
            return "File too large";
        }
        let filler = self.path.join("filler");
        let mut f = std::fs::File::create(&filler).unwrap();
        let chunk = vec![1u8; 1 << 20];
        loop {
            match f.write(&chunk) {
                Ok(0) => break,
                Ok(_) => {}
                Err(e) if e.raw_os_error() == Some(libc::ENOSPC) => break,
                Err(e) => panic!("{}: {e}", filler.display()),
            }
        }
        f.set_len(f.metadata().unwrap().len().saturating_sub(headroom)).unwrap();
        "No space left on device"
    }

    fn space_back(&self) {
        let _ = std::fs::remove_file(self.path.join("filler"));
    }

    /// Turns the tmpfs read-only (or back), or chmods `dirs` when not root; `None` where
    /// neither works (root without a tmpfs ignores chmod). Retries while a file is open for
    /// writing (EBUSY).
    fn read_only(&self, on: bool, dirs: &[&Path]) -> Option<&'static str> {
        if self.tmpfs {
            let flags = libc::MS_REMOUNT | if on { libc::MS_RDONLY } else { 0 };
            let t0 = Instant::now();
            while !mount(&self.path, flags, 0) {
                assert!(t0.elapsed() < Duration::from_secs(60), "remount: {}", std::io::Error::last_os_error());
                std::thread::sleep(Duration::from_millis(1));
            }
            return Some("Read-only file system");
        }
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } == 0 {
            return None;
        }
        use std::os::unix::fs::PermissionsExt;
        for d in dirs {
            std::fs::set_permissions(d, std::fs::Permissions::from_mode(if on { 0o555 } else { 0o755 })).unwrap();
        }
        Some("Permission denied")
    }
}

impl Drop for Disk {
    fn drop(&mut self) {
        if self.tmpfs {
            let target = CString::new(self.path.as_os_str().as_bytes()).unwrap();
            // SAFETY: a NUL-terminated path; a lazy unmount, so a late reader cannot block it.
            unsafe { libc::umount2(target.as_ptr(), libc::MNT_DETACH) };
        }
    }
}

/// mount(2) of a tmpfs of `mib` MiB at `path`, or a remount with `flags`; whether it worked.
fn mount(path: &Path, flags: libc::c_ulong, mib: u64) -> bool {
    let (fs, target) = (CString::new("tmpfs").unwrap(), CString::new(path.as_os_str().as_bytes()).unwrap());
    let data = CString::new(if mib > 0 { format!("size={mib}m") } else { String::new() }).unwrap();
    // SAFETY: NUL-terminated strings that outlive the call.
    unsafe { libc::mount(fs.as_ptr(), target.as_ptr(), fs.as_ptr(), flags, data.as_ptr().cast()) == 0 }
}

/// Writes past `bytes` in one file fail for `cmd` with EFBIG (SIGXFSZ ignored, else it kills).
fn limit_file_size(cmd: &mut Command, bytes: u64) {
    // SAFETY: runs in the child before exec and makes only async-signal-safe calls.
    unsafe {
        cmd.pre_exec(move || {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let limit = libc::rlimit { rlim_cur: bytes, rlim_max: bytes };
            match libc::setrlimit(libc::RLIMIT_FSIZE, &limit) {
                0 => Ok(()),
                _ => Err(std::io::Error::last_os_error()),
            }
        });
    }
}

/// Runs `cmd`, which must fail cleanly: no panic, the error names a file under `under`
/// and `reason`. Returns stderr.
fn fails_naming(cmd: &mut Command, under: &Path, reason: &str) -> String {
    let out = cmd.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "an error exit, not a signal or success:\n{err}");
    assert!(!err.contains("panicked at"), "{err}");
    let line = err.lines().find(|l| l.starts_with("error:")).unwrap_or_else(|| panic!("no error line:\n{err}"));
    assert!(line.contains(&under.display().to_string()) && line.contains(reason), "{line}");
    err
}

fn no_partial_files(dir: &Path) {
    let left: Vec<_> = std::fs::read_dir(dir).unwrap().flatten().map(|e| e.file_name()).collect();
    assert!(
        left.iter().all(|n| !n.to_string_lossy().contains(".partial.")),
        "left behind in {}: {left:?}",
        dir.display()
    );
}

fn pretrain(out: &Path, steps: u64) -> Command {
    let mut c = mosaud();
    c.args(["pretrain", "--config"]).arg(config()).args(["--preset", "smoke", "--steps", &steps.to_string()]);
    c.arg("--dataset").arg(dataset()).arg("--out-dir").arg(out);
    c
}

#[test]
fn pretrain_on_a_full_disk_keeps_its_checkpoint_and_resumes_exactly() {
    let reference = tempfile::tempdir().unwrap();
    run_ok(&mut pretrain(reference.path(), 30));
    let disk = Disk::new(96);
    let out = disk.path.join("pretrain");
    run_ok(&mut pretrain(&out, 15));
    // 1 MiB: the log rows fit, the step-30 checkpoint (27 MB of weights and moments) does not.
    let mut cmd = pretrain(&out, 30);
    let reason = disk.full(&mut cmd, 1 << 20);
    let err = fails_naming(&mut cmd, &out.join("checkpoint/weights-0000000030.safetensors"), reason);
    assert_eq!(skill_checkpoint(&out).unwrap()["step"], 15, "{err}");
    no_partial_files(&out.join("checkpoint"));
    disk.space_back();
    let resumed = skill_checkpoint(reference.path()).unwrap()["weights_sha256"].clone();
    run_ok(&mut pretrain(&out, 30));
    assert_eq!(skill_checkpoint(&out).unwrap()["weights_sha256"], resumed, "resumed from step 15, exactly");
}

#[test]
fn pretrain_in_a_folder_turning_read_only_keeps_its_checkpoint() {
    let disk = Disk::new(96);
    let out = disk.path.join("pretrain");
    run_ok(&mut pretrain(&out, 15));
    let mut cmd = pretrain(&out, 90);
    let mut w = Watched::spawn(cmd.env("RUST_LOG", "warn,mosaud=info"));
    // Read-only once the resumed run has logged a step of its own.
    w.wait_until("step 20", |w| {
        let rows = std::fs::read_to_string(out.join("metrics.csv")).unwrap_or_default();
        w.stderr().iter().any(|l| l.contains("start_step")) && rows.lines().any(|l| l.starts_with("20,"))
    });
    let Some(reason) = disk.read_only(true, &[&out, &out.join("checkpoint")]) else {
        eprintln!("skipped: root without a tmpfs cannot make a folder read-only");
        return;
    };
    let (status, err) = w.finish();
    let err = err.join("\n");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked at"), "{err}");
    let line = err.lines().find(|l| l.starts_with("error:")).unwrap();
    assert!(line.contains(&out.display().to_string()) && line.contains(reason), "{line}");
    let saved = skill_checkpoint(&out).unwrap()["step"].as_u64().unwrap();
    assert!(saved.is_multiple_of(15) && saved < 90, "the last checkpoint before: {saved}");
    disk.read_only(false, &[&out, &out.join("checkpoint")]);
    assert!(run_ok(pretrain(&out, 90).env("RUST_LOG", "info")).contains("resumed pretraining"));
    assert_eq!(skill_checkpoint(&out).unwrap()["step"], 90);
}

#[test]
fn data_generate_that_cannot_write_keeps_the_old_file() {
    let disk = Disk::new(8);
    let out = disk.path.join("kitchen-complete.hdf5");
    std::fs::copy(dataset(), &out).unwrap();
    let old = std::fs::read(&out).unwrap();
    let generate = || {
        let mut c = mosaud();
        c.args(["data", "generate", "--dataset", "kitchen-complete", "--episodes", "1", "--out"]).arg(&out);
        c
    };
    let unchanged = || {
        assert!(std::fs::read(&out).unwrap() == old, "the old file changed");
        no_partial_files(&disk.path);
    };
    // The size limit always (so that the fallback is tried here too), then the full disk.
    let mut cmd = generate();
    limit_file_size(&mut cmd, 4096);
    fails_naming(&mut cmd, &out, "File too large");
    unchanged();
    let mut cmd = generate();
    let reason = disk.full(&mut cmd, 0);
    fails_naming(&mut cmd, &out, reason);
    unchanged();
    disk.space_back();
    if let Some(reason) = disk.read_only(true, &[&disk.path]) {
        fails_naming(&mut generate(), &out, reason);
        disk.read_only(false, &[&disk.path]);
        unchanged();
    }
}

#[test]
fn train_on_a_full_or_read_only_disk_keeps_its_checkpoint_and_resumes() {
    let shared = tempfile::tempdir().unwrap();
    let disk = Disk::new(160);
    let run = disk.path.join("run");
    let train = |max_env_steps: u64| {
        let mut c = mosaud();
        c.args(["train", "--config"]).arg(config()).args(["--preset", "smoke"]);
        c.args(sets(dataset(), &shared.path().join("pretrain")));
        c.args(["--set", &format!("online.out_dir={}", run.display())]);
        c.args(["--set", &format!("online.max_env_steps={max_env_steps}")]);
        c
    };
    let ckpt = run.join("checkpoint");
    let whole = || whole_checkpoint(&ckpt, "checkpoint.json", "state_file", "state_sha256").unwrap();
    run_ok(&mut train(300));
    let before = whole();
    // 2 MiB: the logs of the next episode fit, its checkpoint (31 MB with the replay) does not.
    let mut cmd = train(600);
    let reason = disk.full(&mut cmd, 2 << 20);
    fails_naming(&mut cmd, &ckpt, reason);
    assert_eq!(whole(), before, "the checkpoint of env step 300 is as it was");
    no_partial_files(&ckpt);
    disk.space_back();
    if let Some(reason) = disk.read_only(true, &[&run, &ckpt]) {
        fails_naming(&mut train(600), &run, reason);
        disk.read_only(false, &[&run, &ckpt]);
        assert_eq!(whole(), before);
    }
    let out = run_ok(&mut train(600));
    assert!(out.contains(&format!("resuming {} at env step {}", run.display(), before["env_step"])), "{out}");
    assert!(whole()["env_step"].as_u64().unwrap() >= 600);
}
