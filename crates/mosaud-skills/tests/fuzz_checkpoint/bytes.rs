//! Byte edits of either file of the checkpoint: `checkpoint.json` cut, bit-flipped, bytes and
//! 8-byte words overwritten, runs deleted and inserted (**json bytes**); the same edits of the
//! safetensors weights, the SHA-256 in the JSON updated to match in nine cases of ten
//! (**weights bytes**).

use crate::{TALLY, check, check_values, run_case, runner, start, tally, with_sha};
use mosaud_fuzz::{cases, variant};
use proptest::prelude::*;
use std::time::Instant;

/// A byte edit of either file, its position drawn by [`at`].
type Edit = mosaud_fuzz::bytes::Edit<u32, Vec<u8>>;

fn edit() -> impl Strategy<Value = Edit> {
    let word = prop_oneof![Just(0u64), Just(u64::MAX), Just(1 << 40), Just(0x7fff_ffff), any::<u64>()];
    prop_oneof![
        any::<u32>().prop_map(Edit::Truncate),
        (any::<u32>(), 0u8..8).prop_map(|(a, b)| Edit::Flip(a, b)),
        (any::<u32>(), any::<u8>()).prop_map(|(a, b)| Edit::Byte(a, b)),
        (any::<u32>(), word).prop_map(|(a, w)| Edit::Word(a, w)),
        (any::<u32>(), 1u8..32).prop_map(|(a, n)| Edit::Delete(a, n.into())),
        (any::<u32>(), proptest::collection::vec(any::<u8>(), 1..12)).prop_map(|(a, b)| Edit::Insert(a, b)),
    ]
}

/// A position: the first 256 bytes (headers) half of the time, anywhere else otherwise.
fn at(f: u32, len: usize) -> usize {
    let len = len.max(1);
    if f & 1 == 0 {
        ((f as usize) >> 1) % len.min(256)
    } else {
        ((((f as u64) >> 1) * len as u64) >> 31) as usize % len
    }
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        if b.is_empty() {
            break;
        }
        e.apply(&mut b, |&f, len| at(f, len));
    }
    b
}

#[test]
fn json_byte_edits_end_in_ok_or_a_named_error() {
    let (_serial, seeds, _) = start();
    let n = cases(300);
    let started = Instant::now();
    runner(n, 11)
        .run(&(0..2usize, proptest::collection::vec(edit(), 1..4)), |(s, edits)| {
            let seed = &seeds[s];
            let json = apply(&seed.json, &edits);
            let what = format!("seed {s}, json edits {edits:?}");
            let (out, dir) = run_case(&json, &seed.weights_file, &seed.weights, &what)?;
            let _ = std::fs::remove_dir_all(dir);
            tally("json bytes", variant(&edits[0]), &out);
            check(&out, seed, &what).map(|_| ())
        })
        .unwrap();
    TALLY.print("json bytes");
    println!("json byte edits: {n} cases in {:.1} s", started.elapsed().as_secs_f64());
}

#[test]
fn weights_byte_edits_end_in_ok_or_a_named_error() {
    let (_serial, seeds, parsed) = start();
    let n = cases(300);
    let started = Instant::now();
    let ok = std::cell::Cell::new(0);
    runner(n, 13)
        .run(&(0..2usize, proptest::collection::vec(edit(), 1..4), proptest::bool::weighted(0.9)), |(s, edits, sha)| {
            let seed = &seeds[s];
            let weights = apply(&seed.weights, &edits);
            let json = if sha { with_sha(&parsed[s], &weights) } else { seed.json.clone() };
            let what = format!("seed {s}, weights edits {edits:?}, sha updated {sha}");
            let (out, dir) = run_case(&json, &seed.weights_file, &weights, &what)?;
            let _ = std::fs::remove_dir_all(dir);
            let sha_note = if sha { "SHA-256 updated" } else { "SHA-256 kept" };
            tally("weights bytes", format!("{} ({sha_note})", variant(&edits[0])), &out);
            if check_values(&out, seed, &what, true)? {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    TALLY.print("weights bytes");
    println!("weights byte edits: {n} cases, {} Ok, in {:.1} s", ok.get(), started.elapsed().as_secs_f64());
}
