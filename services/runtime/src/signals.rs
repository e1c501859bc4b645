//! [`StopFlag`]: SIGINT and SIGTERM set a flag that every loop checks.

use crate::error::{Context, Result};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set by SIGINT or SIGTERM.
#[derive(Clone)]
pub struct StopFlag(Arc<AtomicBool>);

/// Set by SIGINT or SIGTERM once a [`StopFlag`] is installed, and only by them (a flag's
/// [`StopFlag::set`] stops its own loop, not the process): what a blocked send checks when a
/// signal interrupts it.
static SIGNALLED: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();

/// Whether SIGINT or SIGTERM asked this process to stop.
pub fn stop_requested() -> bool {
    SIGNALLED.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

impl StopFlag {
    /// Registers the handlers.
    pub fn install() -> Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        let signalled = SIGNALLED.get_or_init(|| Arc::new(AtomicBool::new(false)));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&flag))
                .context("installing a signal handler")?;
            signal_hook::flag::register(sig, Arc::clone(signalled))
                .context("installing a signal handler")?;
            // Without SA_RESTART, so the signal interrupts a blocking wait (a futex the kernel
            // would otherwise restart) and the loop sees the flag.
            // SAFETY: sigaction reads and writes the action of `sig` through valid pointers;
            // the handler stays signal-hook's.
            unsafe {
                let mut act: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(sig, std::ptr::null(), &mut act) == 0 {
                    act.sa_flags &= !libc::SA_RESTART;
                    libc::sigaction(sig, &act, std::ptr::null_mut());
                }
            }
        }
        Ok(Self(flag))
    }

    /// Whether a stop was requested.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Requests a stop from inside the process.
    pub fn set(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}
