//! HDF5 dataset files: round trips, interoperability with h5py (the project venv's), the
//! D4RL and Minari layouts written by h5py, and every kind of bad input.

use mosaud_data::{
    ACTION_DIM, DataFileError, Dataset, FULL_OBS_DIM, FileLayout, FileMeta, LoadedFile, ReadOptions, WriteOptions,
    write_d4rl,
};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The synthetic rows here are not kitchen states (arbitrary values in every column), so they
/// are read with implausible rows accepted; `fuzz_reader.rs` and `plausibility.rs` test the
/// refusal.
fn read_dataset(path: &Path) -> Result<LoadedFile, DataFileError> {
    mosaud_data::read_dataset_with(path, &ReadOptions::allow_implausible())
}

fn python() -> PathBuf {
    let venv =
        std::env::var_os("MOSAUD_VENV").map(PathBuf::from).or_else(|| option_env!("MOSAUD_VENV").map(PathBuf::from));
    let py = venv.expect("MOSAUD_VENV is set by .cargo/config.toml").join("bin/python");
    assert!(py.is_file(), "{} is missing: run `cargo xtask setup`", py.display());
    py
}

/// Runs `script` with h5py; `sys.argv[1]` is `path`. Returns stdout.
fn h5py(script: &str, path: &Path) -> String {
    let out = Command::new(python()).arg("-c").arg(script).arg(path).output().expect("python runs");
    assert!(out.status.success(), "python failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// Three episodes (4, 2, 3 rows) with distinct values everywhere.
fn sample() -> Dataset {
    let n = 9;
    let obs = (0..n * FULL_OBS_DIM).map(|i| i as f32 * 0.01 - 1.0).collect();
    let act = (0..n * ACTION_DIM).map(|i| (i as f32 * 0.37).sin() * 0.9).collect();
    let rew = (0..n).map(|i| (i % 5) as f32).collect();
    let ends = vec![4, 6, 9];
    let term = (0..n).map(|i| ends.contains(&(i + 1))).collect();
    let tout = (0..n).map(|i| i == 5).collect();
    Dataset::new("sample", obs, act, rew, term, tout, ends).unwrap()
}

fn meta() -> FileMeta {
    FileMeta {
        dataset_name: "kitchen-test".into(),
        generator: "tests 1.0".into(),
        seed: Some(u64::MAX - 3),
        episode_plans: vec!["microwave,kettle".into(), "light switch".into(), "microwave,kettle".into()],
        // Past i64::MAX and at the extremes: a seed must come back exactly.
        episode_noise_seeds: vec![0, u64::MAX, (1 << 63) | 0x1234_5678_9abc_def1],
    }
}

fn same_rows(a: &Dataset, b: &Dataset) {
    assert_eq!(a.observations, b.observations);
    assert_eq!(a.actions, b.actions);
    assert_eq!(a.rewards, b.rewards);
    assert_eq!(a.terminals, b.terminals);
    assert_eq!(a.episode_ends, b.episode_ends);
}

#[test]
fn round_trip_keeps_rows_boundaries_and_provenance() {
    let dir = tempfile::tempdir().unwrap();
    let d = sample();
    for (opts, timeouts_kept) in
        [(WriteOptions::default(), false), (WriteOptions { write_timeouts: true, gzip_level: None }, true)]
    {
        let path = dir.path().join("sub/out.hdf5");
        write_d4rl(&path, &d, &meta(), &opts).unwrap();
        let back = read_dataset(&path).unwrap();
        assert_eq!(back.layout, FileLayout::Mosaud);
        assert_eq!(back.meta, meta());
        same_rows(&d, &back.dataset);
        let want_timeouts = if timeouts_kept { d.timeouts.clone() } else { vec![false; d.len()] };
        assert_eq!(back.dataset.timeouts, want_timeouts);
        let left: Vec<_> = std::fs::read_dir(dir.path().join("sub")).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, ["out.hdf5"], "a temporary file was left behind");
    }
}

#[test]
fn h5py_reads_the_written_file_as_d4rl_layout() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ours.hdf5");
    write_d4rl(&path, &sample(), &meta(), &WriteOptions::default()).unwrap();
    let out = h5py(
        r#"
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1], 'r')
print(sorted(f.keys()))
print(f['observations'].shape, f['observations'].dtype, f['actions'].shape, f['actions'].dtype, f['observations'].compression)
print(f['terminals'][:].tolist(), f['infos'][:].tolist(), f['episode_ends'][:].tolist())
print([p.decode() if isinstance(p, bytes) else p for p in f['episode_plans'][:]])
s = lambda v: v.decode() if isinstance(v, bytes) else v
print(s(f.attrs['dataset_name']), f.attrs['seed'], s(f.attrs['format']), round(float(f['observations'][1, 2]), 4))
print(f['episode_noise_seeds'].dtype, [int(x) for x in f['episode_noise_seeds'][:]])
"#,
        &path,
    );
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines[0],
        "['actions', 'episode_ends', 'episode_noise_seeds', 'episode_plans', 'infos', 'observations', 'rewards', 'terminals']"
    );
    assert_eq!(lines[1], "(9, 60) float32 (9, 9) float32 gzip");
    assert_eq!(lines[2], "[0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0] [0, 0, 0, 0, 0, 0, 1, 1, 1] [4, 6, 9]");
    assert_eq!(lines[3], "['microwave,kettle', 'light switch', 'microwave,kettle']");
    assert_eq!(
        lines[4],
        format!("kitchen-test {} mosaud-d4rl {}", u64::MAX - 3, ((62.0f32 * 0.01 - 1.0) * 1e4).round() / 1e4)
    );
    assert_eq!(lines[5], format!("uint64 {:?}", meta().episode_noise_seeds));
}

/// Rewrites `episode_noise_seeds` of `path` with h5py: `sys.argv[2]` is the numpy dtype,
/// `sys.argv[3]` the comma-separated values.
const SEED_REWRITER: &str = r#"
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1], 'r+')
if 'episode_noise_seeds' in f:
    del f['episode_noise_seeds']
f.create_dataset('episode_noise_seeds', data=np.array([int(v) for v in sys.argv[3].split(',')], dtype=sys.argv[2]))
"#;

#[test]
fn episode_noise_seeds_round_trip_exactly_and_may_be_absent() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("seeds.hdf5");
    write_d4rl(&path, &sample(), &meta(), &WriteOptions::default()).unwrap();
    assert_eq!(read_dataset(&path).unwrap().meta.episode_noise_seeds, meta().episode_noise_seeds);

    // Absent: nothing is written, and the reader gives an empty list (as for files written
    // before the field existed, and for D4RL's and Minari's).
    let none = FileMeta { episode_noise_seeds: vec![], ..meta() };
    write_d4rl(&path, &sample(), &none, &WriteOptions::default()).unwrap();
    let back = read_dataset(&path).unwrap();
    assert!(back.meta.episode_noise_seeds.is_empty());
    assert_eq!(back.meta, none);
    let keys = h5py("import sys, h5py\nprint(sorted(h5py.File(sys.argv[1], 'r').keys()))", &path);
    assert!(!keys.contains("episode_noise_seeds"), "{keys}");
    assert!(read_dataset(&d4rl_file(dir.path(), "plain")).unwrap().meta.episode_noise_seeds.is_empty());

    // Written by h5py: unsigned or non-negative signed integers of any width read exactly;
    // negatives, floats and a wrong count are refused, naming the field.
    let rewrite = |dtype: &str, values: &str| {
        write_d4rl(&path, &sample(), &meta(), &WriteOptions::default()).unwrap();
        let out =
            Command::new(python()).arg("-c").arg(SEED_REWRITER).arg(&path).arg(dtype).arg(values).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        read_dataset(&path)
    };
    assert_eq!(rewrite("uint64", "18446744073709551615,1,2").unwrap().meta.episode_noise_seeds, vec![u64::MAX, 1, 2]);
    assert_eq!(
        rewrite("int64", "9223372036854775807,0,5").unwrap().meta.episode_noise_seeds,
        vec![i64::MAX as u64, 0, 5]
    );
    assert_eq!(rewrite("uint32", "7,8,9").unwrap().meta.episode_noise_seeds, vec![7, 8, 9]);
    for (dtype, values, needle) in [
        ("int64", "1,-2,3", "`episode_noise_seeds` holds -2"),
        ("float64", "1,2,3", "`episode_noise_seeds` is stored as f64"),
        ("uint64", "1,2", "`episode_noise_seeds` has 2 entries for 3 episodes"),
    ] {
        let e = rewrite(dtype, values).unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains("seeds.hdf5"), "{dtype} {values}: {e}");
    }

    let mut bad = meta();
    bad.episode_noise_seeds.push(4);
    let e =
        write_d4rl(&dir.path().join("bad.hdf5"), &sample(), &bad, &WriteOptions::default()).unwrap_err().to_string();
    assert!(e.contains("4 episode noise seeds given for 3 episodes"), "{e}");
}

#[test]
fn h5py_reads_files_longer_than_one_chunk() {
    // 70 000 rows: past 2^16, where a chunk as long as the field once made libhdf5 refuse it.
    let n = 70_000;
    let ends = vec![n / 2, n];
    let term = (0..n).map(|i| ends.contains(&(i + 1))).collect();
    let d = Dataset::new(
        "long",
        vec![0.25; n * FULL_OBS_DIM],
        vec![0.5; n * ACTION_DIM],
        (0..n).map(|i| (i % 5) as f32).collect(),
        term,
        vec![false; n],
        ends,
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.hdf5");
    write_d4rl(&path, &d, &FileMeta::default(), &WriteOptions::default()).unwrap();
    let out = h5py(
        r#"
import sys, h5py
f = h5py.File(sys.argv[1], 'r')
print(*[int(f[k][:].sum()) for k in ['observations', 'actions', 'rewards', 'terminals', 'infos', 'episode_ends']])
"#,
        &path,
    );
    assert_eq!(out.trim(), format!("{} {} 140000 2 35000 105000", n * FULL_OBS_DIM / 4, n * ACTION_DIM / 2));
    same_rows(&d, &read_dataset(&path).unwrap().dataset);
}

const D4RL_WRITER: &str = r#"
import sys, h5py, numpy as np
mode = sys.argv[2]
n = 7
f = h5py.File(sys.argv[1], 'w')
obs = np.arange(n * 60, dtype=np.float64).reshape(n, 60) / 100.0
if mode == 'nan':
    obs[5, 33] = np.nan
f.create_dataset('observations', data=obs.astype(np.float32), compression='gzip')
if mode != 'missing':
    f.create_dataset('actions', data=np.full((n, 9), 0.5, np.float32), compression='gzip')
f.create_dataset('rewards', data=np.arange(n if mode != 'short' else n - 2, dtype=np.float32))
term = np.zeros(n, np.float32); term[2] = 1; term[6] = 1
f.create_dataset('terminals', data=term if mode != 'bool' else term.astype(bool))
if mode == 'bool':
    t = np.zeros(n, bool); t[4] = True
    f.create_dataset('timeouts', data=t)
f.create_dataset('infos', data=np.zeros(n, np.int64))
"#;

fn d4rl_file(dir: &Path, mode: &str) -> PathBuf {
    let path = dir.join(format!("d4rl_{mode}.hdf5"));
    let out = Command::new(python()).arg("-c").arg(D4RL_WRITER).arg(&path).arg(mode).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    path
}

#[test]
fn d4rl_files_from_h5py_take_boundaries_from_the_flags() {
    let dir = tempfile::tempdir().unwrap();
    let f = read_dataset(&d4rl_file(dir.path(), "plain")).unwrap();
    assert_eq!(f.layout, FileLayout::D4rl);
    assert_eq!(f.meta, FileMeta::default());
    assert_eq!(f.dataset.episode_ends, vec![3, 7]);
    assert_eq!(f.dataset.observation(3)[1], 1.81);
    assert_eq!(f.dataset.action(6), &[0.5; 9]);
    assert!(f.dataset.timeouts.iter().all(|&t| !t));

    // numpy bools (h5py's enum type) for terminals and timeouts; a timeout also ends an episode.
    let f = read_dataset(&d4rl_file(dir.path(), "bool")).unwrap();
    assert_eq!(f.dataset.episode_ends, vec![3, 5, 7]);
    assert_eq!(f.dataset.timeouts, vec![false, false, false, false, true, false, false]);
}

#[test]
fn bad_d4rl_files_name_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    for (mode, needles) in [
        ("missing", vec!["`actions` is missing"]),
        ("short", vec!["`rewards` has 5 rows", "`observations` has 7"]),
        ("nan", vec!["`observations` row 5", "non-finite"]),
    ] {
        let path = d4rl_file(dir.path(), mode);
        let e = read_dataset(&path).unwrap_err().to_string();
        assert!(e.contains(&path.display().to_string()), "{mode}: {e}");
        for n in needles {
            assert!(e.contains(n), "{mode}: `{n}` not in: {e}");
        }
    }
}

const MINARI_WRITER: &str = r#"
import sys, h5py, numpy as np
mode = sys.argv[2]
f = h5py.File(sys.argv[1], 'w')
f.attrs['total_episodes'] = 12
for e in range(12):
    t = 2 + e % 3
    g = f.create_group(f'episode_{e}')
    g.attrs['id'] = e
    obs_rows = t + 1 if not (mode == 'short' and e == 10) else t
    if mode == 'dict' and e == 0:
        o = g.create_group('observations'); o.create_dataset('observation', data=np.zeros((t + 1, 59)))
    else:
        g.create_dataset('observations', data=np.full((obs_rows, 60), e, np.float64))
    g.create_dataset('actions', data=np.full((t, 9), e / 100, np.float32))
    g.create_dataset('rewards', data=np.arange(t, dtype=np.float64))
    term = np.zeros(t, bool); term[-1] = e % 2 == 0
    g.create_dataset('terminations', data=term)
    g.create_dataset('truncations', data=~term if e % 2 else np.zeros(t, bool))
"#;

fn minari_file(dir: &Path, mode: &str) -> PathBuf {
    let path = dir.join(format!("minari_{mode}.hdf5"));
    let out = Command::new(python()).arg("-c").arg(MINARI_WRITER).arg(&path).arg(mode).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    path
}

#[test]
fn minari_files_drop_the_trailing_observation_and_keep_episode_order() {
    let dir = tempfile::tempdir().unwrap();
    let f = read_dataset(&minari_file(dir.path(), "ok")).unwrap();
    assert_eq!(f.layout, FileLayout::Minari);
    let d = &f.dataset;
    let lens: Vec<usize> = d.episodes().iter().map(|r| r.len()).collect();
    assert_eq!(lens, (0..12).map(|e| 2 + e % 3).collect::<Vec<_>>(), "episode_10 must follow episode_9");
    for (e, r) in d.episodes().into_iter().enumerate() {
        assert!(r.clone().all(|i| d.observation(i)[0] == e as f32 && d.action(i)[0] == e as f32 / 100.0));
        let last = r.end - 1;
        assert_eq!(d.terminals[last], e % 2 == 0);
        assert_eq!(d.timeouts[last], e % 2 == 1);
    }
    assert_eq!(d.len(), lens.iter().sum::<usize>());

    let path = minari_file(dir.path(), "short");
    let e = read_dataset(&path).unwrap_err().to_string();
    assert!(
        e.contains("`episode_10/observations` has 3 rows, expected 4") && e.contains(&path.display().to_string()),
        "{e}"
    );
    // Dict observations (Minari's D4RL/kitchen v2) without their `desired_goal` group.
    let e = read_dataset(&minari_file(dir.path(), "dict")).unwrap_err().to_string();
    assert!(e.contains("`episode_0/observations/desired_goal` is missing"), "{e}");
}

#[test]
fn truncated_corrupt_and_interrupted_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("good.hdf5");
    write_d4rl(&path, &sample(), &meta(), &WriteOptions::default()).unwrap();
    let bytes = std::fs::read(&path).unwrap();

    let cut = dir.path().join("truncated.hdf5");
    for keep in [bytes.len() / 2, bytes.len() - 200, 40] {
        std::fs::write(&cut, &bytes[..keep]).unwrap();
        let e = read_dataset(&cut).unwrap_err().to_string();
        assert!(e.contains("truncated.hdf5") && e.contains("regenerate"), "keep {keep}: {e}");
    }
    let junk = dir.path().join("junk.hdf5");
    std::fs::write(&junk, b"not an hdf5 file at all, just text").unwrap();
    let e = read_dataset(&junk).unwrap_err().to_string();
    assert!(e.contains("junk.hdf5") && e.contains("cannot be opened as HDF5"), "{e}");
    let e = read_dataset(&dir.path().join("absent.hdf5")).unwrap_err().to_string();
    assert!(e.contains("absent.hdf5") && e.contains("no such file"), "{e}");

    // A write that cannot finish (its final rename fails: a folder holds the name) leaves
    // that folder as it was and no temporary file.
    let blocked = dir.path().join("interrupted.hdf5");
    std::fs::create_dir(&blocked).unwrap();
    std::fs::write(blocked.join("keep"), b"x").unwrap();
    let e = write_d4rl(&blocked, &sample(), &meta(), &WriteOptions::default()).unwrap_err().to_string();
    assert!(e.contains("interrupted.hdf5"), "{e}");
    assert!(blocked.join("keep").is_file());
    let partials = std::fs::read_dir(dir.path())
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().contains(".partial"));
    assert_eq!(partials.count(), 0, "a temporary file was left behind");
    let dest = dir.path().join("refused.hdf5");

    // Inconsistent input is refused before anything is written.
    let mut bad = meta();
    bad.episode_plans.pop();
    let e = write_d4rl(&dest, &sample(), &bad, &WriteOptions::default()).unwrap_err().to_string();
    assert!(e.contains("2 episode plans given for 3 episodes"), "{e}");
    assert!(!dest.exists());
}
