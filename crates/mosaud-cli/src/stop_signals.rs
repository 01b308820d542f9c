//! SIGINT/SIGTERM for the long commands: the first one asks for a stop at the next
//! checkpoint (an episode end online, a checkpoint step in pretraining), a second one ends
//! the process at once (the last checkpoint stays as it is). The exit code says which
//! signal stopped it: 130 (SIGINT) or 143 (SIGTERM), as a shell reports a killed job.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The two flags, set by the handlers.
pub struct StopSignals {
    interrupt: Arc<AtomicBool>,
    terminate: Arc<AtomicBool>,
}

impl StopSignals {
    /// Installs the handlers (over any inherited disposition, SIG_IGN included).
    pub fn install() -> std::io::Result<Self> {
        let (interrupt, terminate) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false)));
        for (signal, flag, code) in
            [(signal_hook::consts::SIGINT, &interrupt, 130), (signal_hook::consts::SIGTERM, &terminate, 143)]
        {
            // The conditional shutdown first: it exits only when the flag is already set.
            signal_hook::flag::register_conditional_shutdown(signal, code, flag.clone())?;
            signal_hook::flag::register(signal, flag.clone())?;
        }
        Ok(Self { interrupt, terminate })
    }

    /// Whether a stop was asked for.
    pub fn requested(&self) -> bool {
        self.interrupt.load(Ordering::SeqCst) || self.terminate.load(Ordering::SeqCst)
    }

    /// The exit code of a stopped run: 143 after SIGTERM, else 130.
    pub fn exit_code(&self) -> i32 {
        if self.terminate.load(Ordering::SeqCst) { 143 } else { 130 }
    }
}
