//! What the kill tests (`killable.rs`) and the write-failure tests (`write_failures.rs`)
//! share: the `mosaud` binary, one small dataset per test process, a child whose stderr lines
//! are collected while it runs, and the check that a checkpoint on disk is whole.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The binary under test, one torch thread (bit-reproducible), warnings only.
pub fn mosaud() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mosaud"));
    c.env("OMP_NUM_THREADS", "1").env("RUST_LOG", "warn");
    // SIGINT and SIGTERM at their defaults, as a terminal or a scheduler starts a command: a
    // test run from a background job inherits SIGINT ignored, and a command without a
    // handler of its own would then run on through the test's Ctrl-C.
    // SAFETY: the closure runs between fork and exec and only calls `signal`, which is
    // async-signal-safe; it allocates nothing.
    unsafe {
        use std::os::unix::process::CommandExt;
        c.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::signal(libc::SIGTERM, libc::SIG_DFL);
            Ok(())
        });
    }
    c
}

pub fn config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/kitchen-complete.toml")
}

/// Runs `cmd` to its end and insists on success; returns stdout and stderr.
pub fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("cannot run mosaud");
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{cmd:?} failed:\n{text}");
    text
}

/// A 4-episode kitchen-complete (seed 0), generated once per test process (atomically, so
/// test binaries running at once may share the path: each rename leaves the same whole file).
pub fn dataset() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let p = Path::new(env!("CARGO_TARGET_TMPDIR")).join("complete-4-episodes.hdf5");
        run_ok(
            mosaud().args(["data", "generate", "--dataset", "kitchen-complete", "--episodes", "4", "--out"]).arg(&p),
        );
        p
    })
}

/// `pretrain.dataset`, `pretrain.out_dir` and one thread each, as `--set`s.
pub fn sets(dataset: &Path, pretrain_dir: &Path) -> Vec<String> {
    let mut a = Vec::new();
    for s in [
        format!("pretrain.dataset={}", dataset.display()),
        format!("pretrain.out_dir={}", pretrain_dir.display()),
        "pretrain.threads=1".into(),
        "online.threads=1".into(),
    ] {
        a.push("--set".into());
        a.push(s);
    }
    a
}

/// A running `mosaud` whose stderr lines are collected by a thread.
pub struct Watched {
    pub child: Child,
    lines: Arc<Mutex<Vec<String>>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Watched {
    pub fn spawn(cmd: &mut Command) -> Self {
        let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("cannot start mosaud");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let (pipe, sink) = (child.stderr.take().unwrap(), lines.clone());
        let reader = std::thread::spawn(move || {
            for l in BufReader::new(pipe).lines().map_while(Result::ok) {
                sink.lock().unwrap().push(l);
            }
        });
        Self { child, lines, reader: Some(reader) }
    }

    pub fn stderr(&self) -> Vec<String> {
        self.lines.lock().unwrap().clone()
    }

    /// Polls (files or stderr) until `ready` holds; fails if the child ended first, since the
    /// kill point `point` was then never reached while it ran. The deadline only stops a hang.
    pub fn wait_until(&mut self, point: &str, mut ready: impl FnMut(&Self) -> bool) {
        let deadline = Instant::now() + Duration::from_secs(900);
        while !ready(self) {
            if let Some(status) = self.child.try_wait().unwrap() {
                panic!("mosaud ended ({status}) before the kill point `{point}`:\n{}", self.stderr().join("\n"));
            }
            assert!(Instant::now() < deadline, "`{point}` not reached in 15 minutes");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Sends `signal` (the child must still run) and waits for it; returns the exit status and
    /// the stderr lines.
    pub fn signal(mut self, signal: libc::c_int) -> (ExitStatus, Vec<String>) {
        assert!(self.child.try_wait().unwrap().is_none(), "mosaud ended before its signal {signal}");
        // SAFETY: `kill` only sends a signal to the child's pid, which is ours until waited for.
        assert_eq!(unsafe { libc::kill(self.child.id() as libc::pid_t, signal) }, 0);
        let status = self.child.wait().unwrap();
        self.reader.take().unwrap().join().unwrap();
        (status, self.stderr())
    }

    /// Waits for the end; returns the exit status and the stderr lines.
    pub fn finish(mut self) -> (ExitStatus, Vec<String>) {
        let status = self.child.wait().unwrap();
        self.reader.take().unwrap().join().unwrap();
        (status, self.stderr())
    }
}

impl Drop for Watched {
    fn drop(&mut self) {
        // A failed assertion must not leave the child running.
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

pub fn read_json(path: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read(path).ok()?;
    Some(serde_json::from_slice(&text).unwrap_or_else(|e| panic!("{} is not whole JSON: {e}", path.display())))
}

/// The metadata `dir/meta` when the checkpoint is there, after checking that it is whole:
/// it parses, and the file it names under `file_key` has the SHA-256 under `sha_key`. `None`
/// when there is no metadata (a checkpoint not yet written). Temporary `.partial.*` files
/// beside it are allowed: no reader opens them.
pub fn whole_checkpoint(dir: &Path, meta: &str, file_key: &str, sha_key: &str) -> Option<serde_json::Value> {
    let m = read_json(&dir.join(meta))?;
    let file = dir.join(m[file_key].as_str().unwrap_or_else(|| panic!("{meta} lacks `{file_key}`")));
    let sha = mosaud_base::hash::sha256_file(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    assert_eq!(Some(sha.as_str()), m[sha_key].as_str(), "{} does not match {meta}", file.display());
    Some(m)
}

/// The skill checkpoint in `<pretrain dir>/checkpoint`, whole, or `None`.
pub fn skill_checkpoint(pretrain_dir: &Path) -> Option<serde_json::Value> {
    whole_checkpoint(&pretrain_dir.join("checkpoint"), "checkpoint.json", "weights_file", "weights_sha256")
}

/// Names in `dir` (recursively) that are not temporary `.partial.*` files, relative to `dir`.
pub fn files(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if !p.to_string_lossy().contains(".partial.") {
                out.push(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}
