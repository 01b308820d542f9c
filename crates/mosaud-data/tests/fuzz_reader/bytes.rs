//! Byte mutations of valid files: seven seed files (ours, D4RL's, Minari's, written by
//! hdf5-pure, h5py and `minari`) cut, bit-flipped, overwritten, with runs deleted and
//! inserted; half the edits aimed at HDF5 metadata.

use crate::flat::{EndsSpec, FlatSpec};
use crate::minari::{EpisodeSpec, MinariSpec};
use crate::{COMPLETE_GOAL, TALLY, act_rows, check_ok, data_file, obs_rows, run_case, tally};
use mosaud_data::{Dataset, FileMeta, WriteOptions, read_dataset, write_d4rl};
use mosaud_fuzz::{cases, runner, variant};
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn sample_dataset() -> (Dataset, FileMeta) {
    let n = 11;
    let ends = vec![4, 6, 11];
    let d = Dataset::new(
        "fuzz",
        obs_rows(n, &COMPLETE_GOAL),
        act_rows(n),
        (0..n).map(|i| (i % 5) as f32).collect(),
        (0..n).map(|i| ends.contains(&(i + 1))).collect(),
        (0..n).map(|i| i == 5).collect(),
        ends,
    )
    .unwrap();
    let meta = FileMeta {
        dataset_name: "kitchen-fuzz".into(),
        generator: "fuzz".into(),
        seed: Some(3),
        episode_plans: vec!["microwave".into(), "kettle,light switch".into(), "microwave".into()],
        episode_noise_seeds: vec![1, u64::MAX, 7],
    };
    (d, meta)
}

fn minari_dict_file() -> PathBuf {
    data_file("minari_kitchen_tiny.hdf5")
}

/// The valid files the byte mutations start from.
fn seed_files(dir: &Path) -> Vec<(&'static str, Vec<u8>)> {
    let (d, meta) = sample_dataset();
    let ours = |opts: WriteOptions, name: &str| {
        let p = dir.join(name);
        write_d4rl(&p, &d, &meta, &opts).unwrap();
        std::fs::read(p).unwrap()
    };
    let mut flat = FlatSpec::valid(9);
    flat.ends = EndsSpec::Absent;
    flat.gzip = true;
    let minari =
        MinariSpec { episodes: vec![EpisodeSpec::valid(3, false), EpisodeSpec::valid(2, false)], ids: vec![0, 1] };
    let seeds = vec![
        ("ours-gzip", ours(WriteOptions::default(), "seed-gzip.hdf5")),
        ("ours-raw-timeouts", ours(WriteOptions { write_timeouts: true, gzip_level: None }, "seed-raw.hdf5")),
        ("d4rl-flat", flat.build().0),
        ("minari-flat", minari.build().0),
        ("minari-dict (minari library)", std::fs::read(minari_dict_file()).unwrap()),
        ("d4rl-h5py-gzip", std::fs::read(data_file("d4rl_h5py_gzip.hdf5")).unwrap()),
        ("d4rl-h5py-raw", std::fs::read(data_file("d4rl_h5py_raw.hdf5")).unwrap()),
    ];
    for (name, bytes) in &seeds {
        let p = dir.join("seed-check.hdf5");
        std::fs::write(&p, bytes).unwrap();
        if let Err(e) = read_dataset(&p) {
            panic!("seed {name} must be valid: {e}");
        }
    }
    seeds
}

/// A byte edit of a seed file, at a [`Pos`].
type Edit = mosaud_fuzz::bytes::Edit<Pos, Vec<u8>>;

/// A position: anywhere (a fraction of the file), or near one of the metadata signatures.
#[derive(Debug, Clone, Copy)]
enum Pos {
    Anywhere(u32),
    Metadata { which: u16, offset: u8 },
}

fn pos() -> impl Strategy<Value = Pos> {
    prop_oneof![
        any::<u32>().prop_map(Pos::Anywhere),
        (any::<u16>(), 0u8..96).prop_map(|(which, offset)| Pos::Metadata { which, offset }),
    ]
}

fn edit() -> impl Strategy<Value = Edit> {
    let word = prop_oneof![
        Just(0u64),
        Just(1),
        Just(0xff),
        Just(1 << 31),
        Just(1 << 32),
        Just(1 << 40),
        Just(u64::MAX),
        Just(u64::MAX >> 1),
        any::<u64>(),
    ];
    prop_oneof![
        any::<u32>().prop_map(Edit::Truncate),
        (pos(), 0u8..8).prop_map(|(at, bit)| Edit::Flip(at, bit)),
        (pos(), any::<u8>()).prop_map(|(at, value)| Edit::Byte(at, value)),
        (pos(), word).prop_map(|(at, value)| Edit::Word(at, value)),
        (pos(), 1u16..64).prop_map(|(at, len)| Edit::Delete(at, len)),
        (pos(), proptest::collection::vec(any::<u8>(), 1..16)).prop_map(|(at, bytes)| Edit::Insert(at, bytes)),
    ]
}

/// Offsets of HDF5 metadata in `bytes`: the superblock and every structure signature.
fn metadata_offsets(bytes: &[u8]) -> Vec<usize> {
    let mut out = vec![0];
    for sig in [
        &b"OHDR"[..],
        b"OCHK",
        b"TREE",
        b"HEAP",
        b"SNOD",
        b"BTHD",
        b"BTIN",
        b"BTLF",
        b"FRHP",
        b"FHDB",
        b"FSHD",
        b"GCOL",
        b"FAHD",
        b"FADB",
        b"EAHD",
    ] {
        out.extend(bytes.windows(4).enumerate().filter(|(_, w)| *w == sig).map(|(i, _)| i));
    }
    out
}

fn resolve(p: Pos, len: usize, meta: &[usize]) -> usize {
    let len = len.max(1);
    match p {
        Pos::Anywhere(f) => ((f as u64 * len as u64) >> 32) as usize,
        Pos::Metadata { which, offset } => (meta[which as usize % meta.len()] + offset as usize).min(len - 1),
    }
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        let meta = metadata_offsets(&b);
        if b.is_empty() {
            break;
        }
        e.apply(&mut b, |&p, len| resolve(p, len, &meta));
    }
    b
}

#[test]
fn byte_mutations_of_valid_files_end_in_ok_or_a_named_error() {
    let _serial = mosaud_fuzz::serial();
    let dir = tempfile::tempdir().unwrap();
    let seeds = seed_files(dir.path());
    let n = cases(1200);
    let strategy = (0..seeds.len(), proptest::collection::vec(edit(), 1..5));
    let (ok, err) = (std::cell::Cell::new(0usize), std::cell::Cell::new(0usize));
    let started = Instant::now();
    runner(n, 1)
        .run(&strategy, |(s, edits)| {
            let (name, seed) = &seeds[s];
            let bytes = apply(seed, &edits);
            let what = format!("seed {name}, edits {edits:?}");
            let out = run_case(dir.path(), &bytes, &what)?;
            tally("bytes", format!("{name}: {}", variant(&edits[0])), &out.result);
            match &out.result {
                Ok(d) => {
                    ok.set(ok.get() + 1);
                    check_ok(d, &what)?;
                }
                Err(_) => err.set(err.get() + 1),
            }
            Ok(())
        })
        .unwrap();
    TALLY.print("bytes");
    println!(
        "byte mutations: {n} cases ({} Ok, {} Err) in {:.1} s",
        ok.get(),
        err.get(),
        started.elapsed().as_secs_f64()
    );
}
