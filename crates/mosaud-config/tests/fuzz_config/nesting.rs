//! Arrays and inline tables nested 100 … 100,000 deep (**nesting**): the TOML parser's
//! recursion limit must refuse them, naming the file, without overflowing the stack.

use crate::{Outcome, run_case, shipped, write_pair};

#[test]
fn deep_nesting_is_refused_without_overflowing_the_stack() {
    let base = shipped("base.toml");
    let mut n = 0;
    for depth in [100usize, 1_000, 10_000, 100_000] {
        for (open, close) in [("[", "]"), ("{ a = ", " }")] {
            let dir = tempfile::tempdir().unwrap();
            let text = format!("extends = \"base.toml\"\n[env]\nx = {}1{}\n", open.repeat(depth), close.repeat(depth));
            write_pair(dir.path(), &base, text.as_bytes());
            let what = format!("depth {depth} of {open}");
            match run_case(dir.path(), &what).unwrap_or_else(|e| panic!("{e}")) {
                Outcome::Err(e) => assert!(e.contains("kitchen-complete.toml"), "{what}: {e}"),
                Outcome::Ok => panic!("{what}: loaded"),
            }
            n += 1;
        }
    }
    println!("nesting: {n} cases");
}
