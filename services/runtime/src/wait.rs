//! How a process waits for its inputs ([`WaitMode`]), and the delivery each time mode uses.

use crate::Delivery;
use std::fmt::Debug;
use std::time::Duration;

/// How a [`crate::Sub::wait`] waits for its topic's event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitMode {
    /// iceoryx2's timed wait, which polls (an adaptive spin, yield and sleep loop on
    /// sem_trywait): the fastest wakeup, which lockstep wants, at a third of a core per
    /// waiting process.
    Poll,
    /// Blocks in sem_wait until the notification or a signal: realtime, where a poller
    /// under SCHED_FIFO would starve its core. The timeout is not kept (a consumer that must
    /// wake without its input has a [`crate::spawn_watchdog`]).
    Block,
    /// Blocks as [`WaitMode::Block`], and the timeout is kept to within [`WAKE_PERIOD`]: the
    /// bus's `Waker` thread wakes every topic the process waits on each period, with the
    /// event id [`WAKE_EVENT`], which no message carries. Lockstep on the default layout (the
    /// chain on one core under SCHED_FIFO, each hop one switch), where the waits for a late
    /// input, a restarted process or the launcher's command still time out.
    BlockTimed,
}

/// How often a `Waker` wakes the waits of its process ([`WaitMode::BlockTimed`]).
pub const WAKE_PERIOD: Duration = Duration::from_millis(5);

/// The event id of a `Waker`'s notifications; a message's is 0.
pub const WAKE_EVENT: usize = 1;

impl From<scenario::TimeMode> for WaitMode {
    /// Blocking in realtime, polling in lockstep.
    fn from(m: scenario::TimeMode) -> Self {
        match m {
            scenario::TimeMode::Lockstep => Self::Poll,
            scenario::TimeMode::Realtime => Self::Block,
        }
    }
}

/// The delivery of 1 kHz topics in a time mode: reliable in lockstep (nothing is lost,
/// a slow consumer paces the run), best effort in realtime (nobody waits).
pub fn delivery_for(mode: scenario::TimeMode) -> Delivery {
    match mode {
        scenario::TimeMode::Lockstep => Delivery::Reliable,
        scenario::TimeMode::Realtime => Delivery::BestEffort,
    }
}
