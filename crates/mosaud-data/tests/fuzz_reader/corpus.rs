//! The files that once found a bug (`tests/corpus/`), each replayed and refused with its error.

use crate::run_case;
use mosaud_fuzz::corpus_expectations;
use std::path::{Path, PathBuf};

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus")
}

/// Each line of `tests/corpus/expected.txt`: a file name, a tab, a text the error must hold.
#[test]
fn corpus_cases_are_refused_with_their_error() {
    let _serial = mosaud_fuzz::serial();
    let dir = tempfile::tempdir().unwrap();
    for (file, needle) in corpus_expectations(&corpus_dir()) {
        let bytes = std::fs::read(corpus_dir().join(&file)).unwrap();
        let out = run_case(dir.path(), &bytes, &file).unwrap_or_else(|e| panic!("{e}"));
        let e = out.result.err().unwrap_or_else(|| panic!("{file} must be refused"));
        assert!(e.contains(&needle), "{file}: `{needle}` not in {e}");
        println!("{file}: {e}");
    }
}
