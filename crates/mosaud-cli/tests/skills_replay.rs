//! `mosaud skills replay` end to end on a tiny generated kitchen-complete file (2 episodes)
//! with a `--preset smoke` checkpoint: the per-task table, the demos' own noise seeds by
//! default (so `--demo-actions` reproduces every completion), `--fresh-noise`, and the error
//! for seeds that do not fit the file. About 10 s on 2 cores.

use std::path::Path;
use std::process::Command;

fn mosaud(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mosaud"))
        .args(args)
        .env("OMP_NUM_THREADS", "1")
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("cannot run mosaud");
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

/// `(demos, reproduced, fraction)` of a table row (`task` = a task name or `all`).
fn row(stdout: &str, task: &str) -> (usize, usize, f64) {
    let line = stdout
        .lines()
        .find(|l| {
            l.starts_with(task)
                && l[task.len()..].starts_with(' ')
                && l[task.len()..].trim_start().starts_with(|c: char| c.is_ascii_digit())
        })
        .unwrap_or_else(|| panic!("no `{task}` row in:\n{stdout}"));
    let v: Vec<&str> = line[task.len()..].split_whitespace().collect();
    (v[0].parse().unwrap(), v[1].parse().unwrap(), v[2].parse().unwrap())
}

const COMPLETE_TASKS: [&str; 4] = ["microwave", "kettle", "light switch", "slide cabinet"];

#[test]
fn replay_reproduces_the_demos_with_their_noise_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).display().to_string();
    let data = p("complete.hdf5");
    let (ok, out, err) = mosaud(&[
        "data",
        "generate",
        "--dataset",
        "kitchen-complete",
        "--episodes",
        "2",
        "--seed",
        "5",
        "--out",
        &data,
    ]);
    assert!(ok, "generate failed:\n{out}\n{err}");
    let config = p("run.toml");
    std::fs::write(
        &config,
        format!("[pretrain]\ndataset = {data:?}\nout_dir = {:?}\nval_fraction = 0.5\nthreads = 1\n", p("out")),
    )
    .unwrap();
    let (ok, out, err) = mosaud(&["pretrain", "--config", &config, "--preset", "smoke"]);
    assert!(ok, "pretrain failed:\n{out}\n{err}");
    let checkpoint = out.lines().last().unwrap().trim().to_string();
    assert!(Path::new(&checkpoint).join("checkpoint.json").is_file(), "{out}");
    let replay = |extra: &[&str]| {
        let mut args = vec!["skills", "replay", "--checkpoint", &checkpoint, "--dataset", &data];
        args.extend_from_slice(extra);
        mosaud(&args)
    };

    // Skills (mean actions), from the demos' own seeds: the table lists the four tasks of
    // both demos; a 30-step model reproduces little, so only the shape is checked.
    let (ok, out, err) = replay(&[]);
    assert!(ok, "replay failed:\n{out}\n{err}");
    assert!(out.contains("skill replay: 2 episodes") && out.contains("mean decoder actions"), "{out}");
    assert!(out.contains("start: the demos' own noise seeds"), "{out}");
    assert!(out.contains("task") && out.contains("reproduced") && out.contains("fraction"), "{out}");
    for task in COMPLETE_TASKS {
        let (demos, hit, _) = row(&out, task);
        assert!(demos == 2 && hit <= 2, "{task}: {out}");
    }
    assert_eq!(row(&out, "all").0, 8, "{out}");
    assert!(out.contains("skills = raw posterior means"), "{out}");

    // The online agent's view of the same skills (tanh space), named in the output.
    let (ok, out, err) = replay(&["--tanh-space", "--episodes", "1"]);
    assert!(ok, "replay --tanh-space failed:\n{out}\n{err}");
    assert!(out.contains("skills through tanh space") && row(&out, "all").0 == 4, "{out}");

    // The recorded actions from the demos' seeds: every observation and every completion.
    let (ok, out, err) = replay(&["--demo-actions"]);
    assert!(ok, "replay --demo-actions failed:\n{out}\n{err}");
    assert!(
        out.contains("the demos' own actions, open loop") && out.contains("start: the demos' own noise seeds"),
        "{out}"
    );
    let equal = out.lines().find(|l| l.starts_with("observations equal")).unwrap_or_else(|| panic!("{out}"));
    let (same, of) = equal.rsplit(": ").next().unwrap().trim_end_matches(" steps").split_once('/').unwrap();
    assert!(of.parse::<usize>().unwrap() > 400 && same == of, "{equal}");
    for task in COMPLETE_TASKS {
        assert_eq!(row(&out, task), (2, 2, 1.0), "{task}: {out}");
    }
    assert_eq!(row(&out, "all"), (8, 8, 1.0), "{out}");

    // The old start: fresh noise and set_state, named in the output.
    let (ok, out, err) = replay(&["--demo-actions", "--fresh-noise", "--episodes", "1"]);
    assert!(ok, "replay --fresh-noise failed:\n{out}\n{err}");
    assert!(out.contains("start: fresh noise (--fresh-noise)") && out.contains("set_state"), "{out}");
    assert!(out.contains("bit for bit: 0/"), "fresh noise cannot give the recorded observations: {out}");

    // Seeds that do not belong to the episodes: a clear error naming the episode.
    let mut file = mosaud_data::read_dataset(Path::new(&data)).unwrap();
    file.meta.episode_noise_seeds.swap(0, 1);
    let swapped = p("swapped.hdf5");
    mosaud_data::write_d4rl(Path::new(&swapped), &file.dataset, &file.meta, &Default::default()).unwrap();
    let (ok, out, err) =
        mosaud(&["skills", "replay", "--checkpoint", &checkpoint, "--dataset", &swapped, "--demo-actions"]);
    assert!(!ok, "replay with swapped seeds succeeded:\n{out}");
    assert!(err.contains("episode 0") && err.contains("swapped.hdf5") && err.contains("--fresh-noise"), "{err}");

    // No episodes asked for: the flag is named.
    let (ok, out, err) = replay(&["--episodes", "0"]);
    assert!(!ok && err.contains("--episodes must be at least 1"), "{out}\n{err}");
}
