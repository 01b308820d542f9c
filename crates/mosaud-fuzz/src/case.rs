//! One case on its own thread, under `catch_unwind`, with a time bound.
//!
//! A reader that panics on a corrupt input must fail the case, not the test binary, and one
//! that never returns must not block the test: [`isolated`] runs the case's closure on a fresh
//! thread and waits for its answer at most the bound. A case that does not answer in time is
//! a [`Failure::Hung`]; its thread is left running (it cannot be stopped) and ends with the
//! test process.

use proptest::test_runner::TestCaseError;
use std::any::Any;
use std::fmt;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The time one case of the readers' fuzz tests may take (each takes milliseconds; the bound
/// is for a hang, and generous for a loaded machine).
pub const CASE_TIME: Duration = Duration::from_secs(30);

/// How a case failed to answer.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    /// The case panicked, after `after`, with this message (the panic payload when it is a
    /// string, else empty).
    Panicked { message: String, after: Duration },
    /// No answer within `bound`.
    Hung { bound: Duration },
}

impl fmt::Display for Failure {
    /// `panicked after 1.2ms: <message>` or `gave no answer after 30s (a hang)`, to follow the
    /// name of what ran ("the reader").
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Panicked { message, after } => write!(f, "panicked after {after:?}: {message}"),
            Failure::Hung { bound } => write!(f, "gave no answer after {bound:?} (a hang)"),
        }
    }
}

impl Failure {
    /// The case's failure for `proptest`: `<what>: <who> <failure>`, with `what` the case (its
    /// generated value) and `who` what ran in it ("the reader").
    pub fn fail(&self, what: &str, who: &str) -> TestCaseError {
        TestCaseError::fail(format!("{what}: {who} {self}"))
    }
}

/// Runs `case` on a new thread (of the platform's default stack size) under `catch_unwind`
/// and waits at most `bound` for it: its value, or how it failed.
pub fn isolated<T: Send + 'static>(bound: Duration, case: impl FnOnce() -> T + Send + 'static) -> Result<T, Failure> {
    run(std::thread::Builder::new(), bound, case)
}

/// [`isolated`] on a thread with a stack of `stack_size` bytes (for a recursive parser fed
/// deeply nested input).
pub fn isolated_with_stack<T: Send + 'static>(
    bound: Duration,
    stack_size: usize,
    case: impl FnOnce() -> T + Send + 'static,
) -> Result<T, Failure> {
    run(std::thread::Builder::new().stack_size(stack_size), bound, case)
}

fn run<T: Send + 'static>(
    builder: std::thread::Builder,
    bound: Duration,
    case: impl FnOnce() -> T + Send + 'static,
) -> Result<T, Failure> {
    let (tx, rx) = mpsc::channel();
    let started = Instant::now();
    builder
        .spawn(move || {
            let _ = tx.send(catch_unwind(AssertUnwindSafe(case)));
        })
        .expect("cannot start a thread for the case");
    match rx.recv_timeout(bound) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(payload)) => Err(Failure::Panicked { message: panic_message(&*payload), after: started.elapsed() }),
        Err(_) => Err(Failure::Hung { bound }),
    }
}

/// The message of a panic's payload (`panic!` gives a `String` or a `&str`), else empty.
pub fn panic_message(payload: &(dyn Any + Send)) -> String {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_case_that_returns_gives_its_value() {
        assert_eq!(isolated(CASE_TIME, || 6 * 7), Ok(42));
        assert_eq!(isolated_with_stack(CASE_TIME, 8 << 20, || "deep".len()), Ok(4));
    }

    #[test]
    fn a_case_that_panics_is_reported_as_a_panic() {
        let r = isolated(CASE_TIME, || -> u32 { panic!("index {} out of bounds", 7) });
        let Err(Failure::Panicked { message, after }) = r else { panic!("not a panic: {r:?}") };
        assert_eq!(message, "index 7 out of bounds");
        assert!(after < CASE_TIME);
        let r = isolated(CASE_TIME, || std::panic::panic_any(5u8));
        assert!(matches!(r, Err(Failure::Panicked { ref message, .. }) if message.is_empty()), "{r:?}");
    }

    #[test]
    fn a_case_that_hangs_past_the_bound_is_reported_as_a_hang() {
        let bound = Duration::from_millis(50);
        // The case waits until the test lets it go (after the bound has passed).
        let (release, wait) = mpsc::channel::<()>();
        let started = Instant::now();
        let r = isolated(bound, move || wait.recv().is_err());
        assert_eq!(r, Err(Failure::Hung { bound }));
        assert!(started.elapsed() >= bound);
        drop(release);
    }

    #[test]
    fn a_failure_names_the_case_and_what_ran() {
        let hang = Failure::Hung { bound: Duration::from_secs(30) };
        assert_eq!(hang.to_string(), "gave no answer after 30s (a hang)");
        let panic = Failure::Panicked { message: "boom".into(), after: Duration::from_millis(2) };
        let e = panic.fail("seed 3, edits [Flip]", "the reader");
        assert_eq!(
            e.to_string(),
            TestCaseError::fail("seed 3, edits [Flip]: the reader panicked after 2ms: boom").to_string()
        );
    }
}
