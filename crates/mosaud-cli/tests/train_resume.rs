//! `mosaud train --preset smoke` end to end: every phase (prior skills, SAC + RM, RND), three
//! evaluations, and exact resume: a run stopped with SIGINT, SIGTERM and SIGKILL at random
//! points and restarted each time ends with the same checkpoint (weights, optimiser states, replay) and the same
//! `metrics.csv` and `eval.csv`, byte for byte, as an uninterrupted run. Bad inputs get
//! errors naming the key or file. About a minute on 2 cores.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn mosaud() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mosaud"));
    c.env("OMP_NUM_THREADS", "1").env("RUST_LOG", "warn");
    c
}

/// The smoke run's arguments with everything under `root` (data and skills shared by runs).
fn train_args(root: &Path, run: &str, extra: &[&str]) -> Vec<String> {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/kitchen-complete.toml");
    let mut a: Vec<String> =
        vec!["train".into(), "--config".into(), config.display().to_string(), "--preset".into(), "smoke".into()];
    for set in [
        format!("pretrain.dataset={}", root.join("complete.hdf5").display()),
        format!("pretrain.out_dir={}", root.join("pretrain").display()),
        format!("online.out_dir={}", root.join(run).display()),
        "pretrain.threads=1".into(),
        "online.threads=1".into(),
    ] {
        a.push("--set".into());
        a.push(set);
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn run_to_end(args: &[String]) -> String {
    let out = mosaud().args(args).output().expect("cannot run mosaud");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "mosaud {args:?} failed:\n{stdout}\n{stderr}");
    format!("{stdout}{stderr}")
}

fn read(p: PathBuf) -> String {
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The checkpoint's fingerprint of its whole state, and its counters.
fn final_state(run: &Path) -> (String, u64) {
    let meta: serde_json::Value = serde_json::from_str(&read(run.join("checkpoint/checkpoint.json"))).unwrap();
    (meta["state_sha256"].as_str().unwrap().to_string(), meta["env_step"].as_u64().unwrap())
}

#[test]
fn a_killed_and_resumed_smoke_run_equals_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    // The uninterrupted run also generates the data and pretrains the skills (shared below).
    let t0 = Instant::now();
    let out = run_to_end(&train_args(root, "a", &[]));
    let full = t0.elapsed();
    assert!(
        out.contains("generating the scripted kitchen-complete dataset")
            && out.contains("pretraining the skills first"),
        "{out}"
    );
    let a = root.join("a");
    let eval = read(a.join("eval.csv"));
    assert_eq!(eval.lines().count(), 1 + 3, "evaluations at env steps 0, 600 and 1200:\n{eval}");
    let metrics = read(a.join("metrics.csv"));
    for name in [
        "training/critic_loss",
        "training/reward_loss",
        "training/rnd_loss",
        "training/offline_reward",
        "training/q_offline",
        "training/q_online",
        "training/actor_label_distance",
        "episode/return",
        "evaluation/return",
    ] {
        assert!(metrics.contains(&format!(",{name},")), "`{name}` missing from metrics.csv");
    }
    let perf = read(a.join("perf.csv"));
    for name in ["perf/act_and_env_s", "perf/sac_s", "perf/rm_s", "perf/rnd_s", "perf/eval_s", "perf/sps"] {
        assert!(perf.contains(&format!(",{name},")), "`{name}` missing from perf.csv");
    }
    let events: Vec<_> = std::fs::read_dir(a.join("tensorboard")).unwrap().flatten().collect();
    assert!(
        events
            .iter()
            .any(|e| e.file_name().to_string_lossy().contains("tfevents") && e.metadata().unwrap().len() > 1000),
        "TensorBoard event file with scalars in {}",
        a.join("tensorboard").display()
    );
    // RND updates start at env step 400 (rnd_start), SAC at 200 (start_training).
    let first = |name: &str| {
        metrics
            .lines()
            .find(|l| l.contains(&format!(",{name},")))
            .and_then(|l| l.split(',').next()?.parse::<u64>().ok())
            .unwrap()
    };
    assert!(first("training/critic_loss") >= 200 && first("training/rnd_loss") >= 400);

    // One writer per run folder: a second `mosaud train` on a running run's folder stops
    // before reading anything of it, naming the holder.
    let c_args = train_args(root, "c", &[]);
    let mut c = mosaud().args(&c_args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let deadline = Instant::now() + full * 3;
    while !root.join("c/metrics.csv").exists() && c.try_wait().unwrap().is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let second = mosaud().args(&c_args).output().unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(c.try_wait().unwrap().is_none(), "the first run ended before the second was refused");
    assert!(!second.status.success() && err.contains("in use by another mosaud process"), "{err}");
    assert!(err.contains(&format!("pid {}", c.id())), "{err}");
    c.kill().unwrap();
    c.wait().unwrap();

    // The same run, killed with SIGKILL at five random points of its progress (measured by
    // the rows of its metrics.csv against the uninterrupted run's) and restarted each time.
    let total = metrics.lines().count();
    let mut rng = 0x5EED_u64;
    let mut fractions: Vec<f64> = (0..5)
        .map(|_| {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            0.1 + 0.85 * ((rng >> 33) as f64 / (1u64 << 31) as f64)
        })
        .collect();
    fractions.sort_by(f64::total_cmp);
    let args = train_args(root, "b", &[]);
    let b = root.join("b");
    for (k, f) in fractions.into_iter().enumerate() {
        let target = (f * total as f64) as usize;
        let mut child = mosaud().args(&args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
        let deadline = Instant::now() + full * 3;
        loop {
            let rows = std::fs::read_to_string(b.join("metrics.csv")).map_or(0, |t| t.lines().count());
            if rows >= target || child.try_wait().unwrap().is_some() || Instant::now() > deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its kill at {f:.2} of its rows");
        // The first two stops are polite (a checkpoint at the next episode end, exit 130 for
        // SIGINT and 143 for SIGTERM), the other three SIGKILL.
        let (signal, code) = match k {
            0 => (libc::SIGINT, Some(130)),
            1 => (libc::SIGTERM, Some(143)),
            _ => (libc::SIGKILL, None),
        };
        // SAFETY: `kill` only sends a signal to the child's pid, which is still ours to wait for.
        assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, signal) }, 0);
        let status = child.wait().unwrap();
        if let Some(code) = code {
            assert_eq!(status.code(), Some(code), "exit code after signal {signal}");
            let meta: serde_json::Value = serde_json::from_str(&read(b.join("checkpoint/checkpoint.json"))).unwrap();
            assert_eq!(meta["mid_episode"], false, "a stop checkpoint is taken at an episode end");
        }
    }
    let out = run_to_end(&args);
    assert!(out.contains("resuming"), "the last restart continued from a checkpoint:\n{out}");
    assert_eq!(final_state(&a), final_state(&b), "final weights, optimiser states and replay");
    assert_eq!(read(a.join("metrics.csv")), read(b.join("metrics.csv")));
    assert_eq!(read(a.join("eval.csv")), read(b.join("eval.csv")));

    // Finished: a rerun resumes and has nothing left to do.
    let out = run_to_end(&args);
    assert!(out.contains("resuming") && out.contains("finished"), "{out}");

    // A SUPE run has no planner to evaluate: refused, saying what to do instead.
    let out = mosaud().args(["eval", "--run", a.to_str().unwrap(), "--policy", "planner"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("no planner") && err.contains("actor"), "{err}");

    // The no-learning baseline: prior skills throughout, evaluated, with no update at all.
    run_to_end(&train_args(root, "prior", &["--set", "online.policy=prior"]));
    let prior = root.join("prior");
    assert_eq!(read(prior.join("eval.csv")).lines().count(), 1 + 3);
    let prior_metrics = read(prior.join("metrics.csv"));
    assert!(prior_metrics.contains(",evaluation/return,") && prior_metrics.contains(",episode/return,"));
    assert!(!prior_metrics.contains(",training/"), "the prior baseline must not learn:\n{prior_metrics}");

    // A run folder of other settings is refused, naming the key, and left as it was.
    let out = mosaud().args(train_args(root, "b", &["--set", "sac.tau=0.01"])).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("sac.tau") && err.contains("b/checkpoint"), "{err}");
    assert_eq!(final_state(&a), final_state(&b));

    // Skills pretrained on other states are refused for this data, naming both and the keys.
    let other = root.join("mixed.hdf5");
    let generated = mosaud()
        .args(["data", "generate", "--dataset", "kitchen-mixed", "--episodes", "2", "--seed", "5", "--out"])
        .arg(&other)
        .output()
        .unwrap();
    assert!(generated.status.success(), "{}", String::from_utf8_lossy(&generated.stderr));
    let set = format!("pretrain.dataset={}", other.display());
    let out = mosaud().args(train_args(root, "c", &["--set", &set])).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    for part in ["mixed.hdf5", "`pretrain.out_dir`", "were trained on", "other observations, actions"] {
        assert!(!out.status.success() && err.contains(part), "{part:?} not in {err}");
    }
    assert!(!root.join("c/checkpoint").exists());
}

#[test]
fn bad_input_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let cases: [(&[&str], &[&str]); 5] = [
        (&["--set", "sac.tauu=1"], &["sac.tauu", "--set"]),
        (&["--set", "online.start_training=5"], &["online.start_training", "multiple"]),
        (&["--set", "online.planner=mpc"], &["online.planner", "cem", "mppi"]),
        (
            &["--set", "pretrain.dataset=/nonexistent/x.hdf5", "--set", "env.tasks=[\"kettle\"]"],
            &["/nonexistent/x.hdf5", "does not exist"],
        ),
        // A diverging learning rate: stopped with the step and the loss named.
        (
            &["--set", "sac.critic_adam.lr=1e30"],
            &["diverged", "skill step", "training/", "No checkpoint was written yet"],
        ),
    ];
    for (extra, words) in cases {
        let out = mosaud().args(train_args(root, "r", extra)).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{extra:?} was accepted");
        assert!(words.iter().all(|w| err.contains(w)), "{extra:?}: {err}");
        assert!(!err.contains("panicked"), "{extra:?}: {err}");
    }
    assert!(!root.join("r/checkpoint").exists(), "no checkpoint was written for refused or diverged input");
}

/// MoSAUD on the smoke preset: the dynamics model is pretrained offline first, the CEM
/// planner takes over at env step 600 (its metrics appear from there), D learns online, and a
/// run killed with SIGKILL after the switch-on and restarted ends where the uninterrupted run
/// ends (the planner and the dynamics model are part of the checkpoint).
#[test]
fn a_killed_and_resumed_planner_run_equals_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let cem = ["--set", "online.planner=cem"];
    let out = run_to_end(&train_args(root, "a", &cem));
    assert!(out.contains("pretraining D first"), "{out}");
    let a = root.join("a");
    let metrics = read(a.join("metrics.csv"));
    let first = |name: &str| {
        metrics
            .lines()
            .find(|l| l.contains(&format!(",{name},")))
            .and_then(|l| l.split(',').next()?.parse::<u64>().ok())
    };
    assert!(first("planner/elite_value_mean").is_some_and(|i| i >= 600), "the planner acts from env step 600");
    assert!(first("training/dynamics_loss").is_some_and(|i| i >= 200), "D learns online from start_training");

    // Killed once after the switch-on, at an episode boundary or not, then resumed.
    let args = train_args(root, "b", &cem);
    let b = root.join("b");
    let mut child = mosaud().args(&args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let deadline = Instant::now() + Duration::from_secs(600);
    loop {
        let text = std::fs::read_to_string(b.join("metrics.csv")).unwrap_or_default();
        let planned = text.lines().filter(|l| l.contains(",planner/elite_value_mean,")).count();
        if planned >= 6 || child.try_wait().unwrap().is_some() || Instant::now() > deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(child.try_wait().unwrap().is_none(), "the run ended before its kill");
    // SAFETY: `kill` only sends a signal to the child's pid, which is still ours to wait for.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGKILL) }, 0);
    child.wait().unwrap();
    let out = run_to_end(&args);
    assert!(out.contains("resuming"), "{out}");
    assert_eq!(final_state(&a), final_state(&b), "final weights (D and the planner included) and replay");
    assert_eq!(read(a.join("metrics.csv")), read(b.join("metrics.csv")));

    // Other planner settings on the same folder are refused by key.
    let out = mosaud()
        .args(train_args(root, "b", &["--set", "online.planner=cem", "--set", "planner.cem.horizon=3"]))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("planner.cem.horizon"), "{err}");
    // The message lists what may change, the planning settings' own keys included.
    assert!(err.contains("sac.precision") && err.contains("dynamics.precision"), "{err}");

    // Another precision is not another run (fp32 weights and Adam state either way): the
    // finished fp32 run continues in bf16 for 280 more env steps, saying what changed.
    let more = ["--set", "online.planner=cem", "--set", "precision=bf16", "--set", "online.max_env_steps=1480"];
    let out = mosaud()
        .env("RUST_LOG", "info")
        .env("MOSAUD_PROGRESS_EVERY_S", "0")
        .args(train_args(root, "b", &more))
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{text}");
    // stderr is no terminal here: plain progress lines stand in for the bar.
    assert!(text.contains("/1480 env steps (") && text.contains("env steps/s, ETA "), "{text}");
    let note = "resuming in another precision (sac.precision fp32 → bf16, explore.precision fp32 → bf16, dynamics.precision fp32 → bf16)";
    assert!(text.contains(note), "{text}");
    let meta: serde_json::Value = serde_json::from_str(&read(b.join("checkpoint/checkpoint.json"))).unwrap();
    assert!(meta["env_step"].as_u64().is_some_and(|k| k >= 1480), "{meta}");
    assert_eq!(meta["sac"]["precision"].as_str(), Some("bf16"));
}
