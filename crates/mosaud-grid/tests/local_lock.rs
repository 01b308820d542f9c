//! A second scheduler on a grid folder in use is refused. In a binary of its own: a child
//! that another test forks holds the lock's descriptor until its exec, which would make a
//! free folder look busy for a moment.

mod common;

use common::{fake_mosaud, smoke_grid};
use mosaud_grid::{Dataset, LocalOptions, expand, run_local};
use std::time::Duration;

#[test]
fn a_second_scheduler_on_a_folder_in_use_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mosaud = fake_mosaud(dir.path(), "no-such-command:*", false);
    let spec = smoke_grid(dir.path(), &[Dataset::Complete], "supe", &[1]);
    let mut o = LocalOptions::new(&mosaud, 2);
    (o.cores, o.progress, o.poll) = (2, false, Duration::from_millis(10));
    let held = mosaud_base::dir_lock::DirLock::acquire(&o.workdir.join(&spec.out), "another scheduler").unwrap();
    let e = run_local(&expand(&spec).unwrap(), &o).unwrap_err().to_string();
    assert!(e.contains("in use by another mosaud process") && e.contains("another scheduler"), "{e}");
    drop(held);
    run_local(&expand(&spec).unwrap(), &o).unwrap();
}
