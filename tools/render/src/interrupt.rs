//! SIGINT and SIGTERM as a stop request: the first asks the render to stop after the pass in
//! flight (the tool then writes what it has); a second exits at once, writing nothing.

use anyhow::{Context, Result};
use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::iterator::Signals;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The stop request the signals set.
pub struct Interrupt {
    requested: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
}

impl Interrupt {
    /// Installs the handlers (once, right before rendering: during loading, a signal still
    /// ends the process at once, as there is nothing to keep yet). With `announce`, the first
    /// signal is acknowledged on stderr at once (the render may take a second to stop).
    pub fn install(announce: bool) -> Result<Interrupt> {
        let requested = Arc::new(AtomicBool::new(false));
        let signal = Arc::new(AtomicUsize::new(0));
        for sig in [SIGINT, SIGTERM] {
            // Registered first, so it sees the flag as it was before this signal: set means
            // this is the second signal, and the process exits at once (128 + signal, the
            // shell's convention) from the handler itself.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, requested.clone())
                .context("cannot install the signal handlers")?;
            signal_hook::flag::register_usize(sig, signal.clone(), sig as usize)
                .context("cannot install the signal handlers")?;
            signal_hook::flag::register(sig, requested.clone())
                .context("cannot install the signal handlers")?;
        }
        if announce {
            let mut signals =
                Signals::new([SIGINT, SIGTERM]).context("cannot install the signal handlers")?;
            std::thread::spawn(move || {
                if signals.forever().next().is_some() {
                    eprintln!(
                        "render: stopping after the pass in flight (signal again to quit without writing)"
                    );
                }
            });
        }
        Ok(Interrupt { requested, signal })
    }

    /// Whether a signal asked to stop.
    pub fn requested(&self) -> bool {
        self.requested.load(Ordering::Relaxed)
    }

    /// The exit status for a render a signal stopped: 128 + the signal (130 for SIGINT).
    pub fn exit_status(&self) -> u8 {
        let sig = self.signal.load(Ordering::Relaxed);
        u8::try_from(128 + sig).unwrap_or(130)
    }
}
