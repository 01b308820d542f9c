//! The configs that once found a bug (`tests/corpus/`), each loaded over the shipped base and
//! refused with its error.

use crate::{Outcome, run_case, shipped, write_pair};
use mosaud_fuzz::corpus_expectations;
use std::path::{Path, PathBuf};

fn corpus() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus")
}

/// Each line of `tests/corpus/expected.txt`: a config file (extending the shipped base), a tab,
/// a text the error must hold.
#[test]
fn corpus_cases_are_refused_with_their_error() {
    let base = shipped("base.toml");
    for (file, needle) in corpus_expectations(&corpus()) {
        let dir = tempfile::tempdir().unwrap();
        write_pair(dir.path(), &base, &std::fs::read(corpus().join(&file)).unwrap());
        match run_case(dir.path(), &file).unwrap_or_else(|e| panic!("{e}")) {
            Outcome::Err(e) => {
                assert!(e.contains(&needle), "{file}: `{needle}` not in {e}");
                println!("{file}: {e}");
            }
            Outcome::Ok => panic!("{file}: loaded"),
        }
    }
}
