//! One step as a child process: its generated inputs written, its output appended to its
//! log, and its exit turned into a [`State`] (a success is checked against its files).

use crate::local::LocalOptions;
use crate::manifest::{State, now_unix_s};
use crate::plan::Step;
use crate::status::{Status, status};
use std::fs::OpenOptions;
use std::io::Write;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};

/// Writes the step's inputs and starts it, its output appended to `log`.
pub(crate) fn launch(step: &Step, log: &Path, opts: &LocalOptions) -> Result<Child, String> {
    for f in &step.inputs {
        let path = opts.workdir.join(&f.path);
        if std::fs::read_to_string(&path).ok().as_deref() != Some(f.contents.as_str()) {
            mosaud_base::atomic::atomic_write(&path, f.contents.as_bytes()).map_err(|e| e.to_string())?;
        }
    }
    let log_path = opts.workdir.join(log);
    if let Some(dir) = log_path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let mut file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| format!("{}: {e}", log_path.display()))?;
    let env: Vec<String> = step.env.iter().map(|(k, v)| format!("{k}={v}")).collect();
    let _ = writeln!(
        file,
        "==== {} start: {} {} {}",
        now_unix_s(),
        env.join(" "),
        opts.mosaud.display(),
        step.argv.join(" ")
    );
    let err = file.try_clone().map_err(|e| format!("{}: {e}", log_path.display()))?;
    let mut cmd = Command::new(&opts.mosaud);
    cmd.args(&step.argv)
        .envs(step.env.iter().map(|(k, v)| (k, v)))
        .current_dir(&opts.workdir)
        .stdin(Stdio::null())
        .stdout(file)
        .stderr(err)
        .process_group(0);
    die_with_the_scheduler(&mut cmd);
    cmd.spawn().map_err(|e| format!("cannot start {}: {e}", opts.mosaud.display()))
}

/// A scheduler killed outright (SIGKILL, OOM killer) cannot forward anything, and its
/// children, in their own process groups, would run on unseen while the next invocation starts
/// the same steps again: two writers of one run folder. So each child gets SIGKILL when the
/// scheduler's thread that started it ends (every command resumes from SIGKILL).
#[cfg(target_os = "linux")]
fn die_with_the_scheduler(cmd: &mut Command) {
    let scheduler = std::process::id();
    // SAFETY: the closure runs in the forked child before exec and only makes two
    // async-signal-safe system calls (prctl, getppid); it allocates nothing.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The scheduler died between fork and prctl: do not start an orphan (ESRCH, as
            // an error that needs no allocation after fork).
            if libc::getppid() as u32 != scheduler {
                return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
            }
            Ok(())
        });
    }
}

#[cfg(not(target_os = "linux"))]
fn die_with_the_scheduler(_: &mut Command) {}

/// The state of a step that exited with `exit`; a success is checked against its files.
pub(crate) fn finished_state(step: &Step, exit: ExitStatus, workdir: &Path, progress: &mut Status) -> State {
    let looked = status(&step.done_when, workdir);
    if let Ok(s) = &looked {
        *progress = *s;
    }
    match (exit.code(), looked) {
        (Some(0), Ok(Status::Done)) => State::Done,
        (Some(0), Ok(s)) => State::Failed {
            exit_code: Some(0),
            detail: format!("exited 0, but its files say {} (see `done_when` in the plan)", s),
        },
        (Some(0), Err(e)) => State::Failed { exit_code: Some(0), detail: e.to_string() },
        (Some(c @ (130 | 143)), _) => State::Interrupted { exit_code: c },
        // The commands without a handler of their own (labels, data, dynamics) end on the
        // signal itself; they resume from their last checkpoint too.
        (None, _) if matches!(exit.signal(), Some(libc::SIGINT | libc::SIGTERM)) => {
            State::Interrupted { exit_code: 128 + exit.signal().unwrap_or(0) }
        }
        (Some(c), _) => State::Failed { exit_code: Some(c), detail: format!("exited {c}") },
        (None, _) => State::Failed {
            exit_code: None,
            detail: format!("killed by signal {}", exit.signal().map_or("?".into(), |s| s.to_string())),
        },
    }
}

/// Appends `text` to the log file at `path` (best effort).
pub(crate) fn append_log(path: &Path, text: &str) {
    if let Ok(mut f) = OpenOptions::new().append(true).open(path) {
        let _ = f.write_all(text.as_bytes());
    }
}
