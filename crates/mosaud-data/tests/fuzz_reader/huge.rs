//! Huge declared sizes: the `observations` dimensions of an h5py file (which, as D4RL's, has no
//! header checksums) patched to declare terabytes or hundreds of megabytes must be refused
//! before they are allocated.

use crate::{data_file, run_case};

/// Replaces every `[rows, width]` pair of little-endian u64s (a dataspace's dimensions and
/// maximum dimensions) with `[new_rows, width]`; returns how many.
fn patch_dims(bytes: &mut [u8], rows: u64, width: u64, new_rows: u64) -> usize {
    let mut pat = rows.to_le_bytes().to_vec();
    pat.extend_from_slice(&width.to_le_bytes());
    let at: Vec<usize> = bytes.windows(16).enumerate().filter(|(_, w)| *w == pat.as_slice()).map(|(i, _)| i).collect();
    for &i in &at {
        bytes[i..i + 8].copy_from_slice(&new_rows.to_le_bytes());
    }
    at.len()
}

/// h5py's files (as D4RL's) carry no header checksums, so a size field can be patched.
#[test]
fn a_huge_declared_size_is_refused_without_allocating_it() {
    let _serial = mosaud_fuzz::serial();
    let dir = tempfile::tempdir().unwrap();
    for seed in ["d4rl_h5py_raw.hdf5", "d4rl_h5py_gzip.hdf5"] {
        let good = std::fs::read(data_file(seed)).unwrap();
        for (rows, needle) in [
            (1u64 << 40, "more than the reader's limit"),
            (1_000_000, "declares shape [1000000, 60]"),
            (u64::MAX / 60, "more than the reader's limit"),
            (u64::MAX, "overflows"),
        ] {
            let mut bytes = good.clone();
            assert!(patch_dims(&mut bytes, 20, 60, rows) > 0, "{seed}: dims not found");
            let what = format!("{seed} with observations declared as [{rows}, 60]");
            let out = run_case(dir.path(), &bytes, &what).unwrap_or_else(|e| panic!("{e}"));
            let e = out.result.err().unwrap_or_else(|| panic!("{what}: read"));
            assert!(e.contains("`observations`") && e.contains(needle), "{what}: {e}");
            assert!(out.peak < 16 << 20, "{what}: {} bytes allocated", out.peak);
        }
    }
}
