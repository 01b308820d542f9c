//! `mosaud render` end to end on a generated kitchen-complete demo: a dataset episode and a
//! skill replay as GIFs (and an MP4 where ffmpeg is on PATH), the errors for a missing EGL
//! library, a missing ffmpeg and a wrong episode; then `online.video_every` in a smoke training run (GIFs in `videos/`, image events
//! in TensorBoard, the same `eval.csv` and `metrics.csv` as without videos) and
//! `mosaud render agent` on that run. A few minutes on 2 cores (software rendering).

use std::path::Path;
use std::process::Command;

const INSTALL: &str = "apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri";

fn mosaud(args: &[&str], env: &[(&str, &str)]) -> (bool, String, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_mosaud"));
    c.args(args).env("OMP_NUM_THREADS", "1").env("RUST_LOG", "warn");
    for (k, v) in env {
        c.env(k, v);
    }
    let out = c.output().expect("cannot run mosaud");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

fn ok(args: &[&str]) -> String {
    let (ok, out, err) = mosaud(args, &[]);
    assert!(ok, "mosaud {args:?} failed:\n{out}\n{err}");
    out
}

fn is_gif(path: &str) -> bool {
    std::fs::read(path).is_ok_and(|b| b.starts_with(b"GIF89a") && b.len() > 1000)
}

#[test]
fn dataset_and_replay_videos_and_their_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).display().to_string();
    let data = p("complete.hdf5");
    ok(&["data", "generate", "--dataset", "kitchen-complete", "--episodes", "1", "--seed", "5", "--out", &data]);
    let small = ["--width", "160", "--height", "120", "--every", "20"];

    let gif = p("demo.gif");
    let mut args = vec!["render", "dataset", &data, "--episode", "0", "--out", &gif];
    args.extend(small);
    let out = ok(&args);
    assert!(out.contains("wrote") && out.contains("frames") && is_gif(&gif), "{out}");

    // No EGL: the library and the install line, no panic.
    let (done, out, err) = mosaud(&args, &[("MOSAUD_EGL_LIBRARY", "libEGL-mosaud-missing.so.1")]);
    assert!(!done, "{out}");
    assert!(err.contains("libEGL-mosaud-missing.so.1") && err.contains(INSTALL) && !err.contains("panicked"), "{err}");

    // MP4 without ffmpeg on PATH (an empty folder as PATH), and an episode that is not there.
    let mp4 = p("demo.mp4");
    let mut mp4_args = vec!["render", "dataset", &data, "--out", &mp4];
    mp4_args.extend(small);
    let (done, _, err) = mosaud(&mp4_args, &[("PATH", &p("empty"))]);
    assert!(!done && err.contains("ffmpeg") && !err.contains("panicked"), "{err}");
    if Command::new("ffmpeg").arg("-version").output().is_ok_and(|o| o.status.success()) {
        // With ffmpeg on PATH: an H.264 MP4 (its first box is `ftyp`).
        let out = ok(&mp4_args);
        let bytes = std::fs::read(&mp4).unwrap();
        assert!(out.contains("wrote") && bytes.len() > 1000 && &bytes[4..8] == b"ftyp", "{out}");
    }
    let (done, _, err) = mosaud(&["render", "dataset", &data, "--episode", "3", "--out", &gif], &[]);
    assert!(!done && err.contains("has 1 episodes"), "{err}");

    // A skill replay beside its demo: two panels side by side.
    let config = p("run.toml");
    std::fs::write(
        &config,
        format!("[pretrain]\ndataset = {data:?}\nout_dir = {:?}\nval_fraction = 0.5\nthreads = 1\n", p("out")),
    )
    .unwrap();
    let out = ok(&["pretrain", "--config", &config, "--preset", "smoke"]);
    let checkpoint = out.lines().last().unwrap().trim().to_string();
    let replay = p("replay.gif");
    let mut args = vec!["render", "replay", "--checkpoint", &checkpoint, "--dataset", &data, "--out", &replay];
    args.extend(small);
    let out = ok(&args);
    assert!(out.contains("the demos' own noise seeds") && is_gif(&replay), "{out}");
    let width = |path: &str| {
        let b = std::fs::read(path).unwrap();
        u16::from_le_bytes([b[6], b[7]])
    };
    assert_eq!((width(&gif), width(&replay)), (160, 320));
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
        // Short evaluation episodes: 41 frames per video.
        "env.max_episode_steps=40".into(),
    ] {
        a.push("--set".into());
        a.push(set);
    }
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

#[test]
fn training_videos_change_nothing_and_the_agent_renders() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let train = |run: &str, extra: &[&str]| {
        let args = train_args(root, run, extra);
        ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    };
    train("plain", &[]);
    train("video", &["--set", "online.video_every=2"]);
    let read = |run: &str, file: &str| std::fs::read_to_string(root.join(run).join(file)).unwrap();
    for file in ["eval.csv", "metrics.csv"] {
        assert_eq!(read("plain", file), read("video", file), "{file} differs with videos on");
    }
    let state = |run: &str| {
        let meta: serde_json::Value = serde_json::from_str(&read(run, "checkpoint/checkpoint.json")).unwrap();
        meta["state_sha256"].as_str().unwrap().to_string()
    };
    assert_eq!(state("plain"), state("video"), "the final state differs with videos on");
    // Evaluations at env steps 0, 600 and 1200: videos of the 1st and the 3rd.
    let videos = root.join("video/videos");
    let mut names: Vec<String> =
        std::fs::read_dir(&videos).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, ["eval-000000000.gif", "eval-000001200.gif"]);
    assert!(is_gif(&videos.join(&names[1]).display().to_string()));
    assert!(!root.join("plain/videos").exists());
    let events: Vec<u8> = std::fs::read_dir(root.join("video/tensorboard"))
        .unwrap()
        .flat_map(|e| std::fs::read(e.unwrap().path()).unwrap())
        .collect();
    let has = |needle: &[u8]| events.windows(needle.len()).any(|w| w == needle);
    assert!(has(b"evaluation/video") && has(b"GIF89a") && has(b"evaluation/return"));

    // The trained agent's evaluation episodes, and a checkpoint step that is not there.
    let run = root.join("plain").display().to_string();
    let gif = root.join("agent.gif").display().to_string();
    let out = ok(&[
        "render",
        "agent",
        "--run",
        &run,
        "--episodes",
        "2",
        "--every",
        "10",
        "--width",
        "160",
        "--height",
        "120",
        "--out",
        &gif,
    ]);
    assert_eq!(out.lines().filter(|l| l.starts_with("seed ")).count(), 2, "{out}");
    assert!(is_gif(&gif), "{out}");
    let (done, _, err) = mosaud(&["render", "agent", "--run", &run, "--step", "7", "--out", &gif], &[]);
    assert!(!done && err.contains("--step 7") && err.contains("latest checkpoint"), "{err}");
}
