//! A consumer's link to its periodic input (the controller's estimates, the mixer's
//! wrenches), judged against the vehicle's clock (`plant/imu`): which tick is still
//! unserved, and when to serve it from the fallback instead of waiting for the input.
//!
//! - Realtime: nobody waits; a tick is served from the fallback once the input is older than
//!   the timeout (the plant holds the last command meanwhile).
//! - Lockstep, in step: each tick waits for its input up to the grace (wall time), then the
//!   link is out of step. A tick whose input came but was rejected is served at once, and so
//!   is one whose input nobody publishes any more (its process died and was cleaned up).
//! - Lockstep, out of step: ticks are served on the clock at once when nobody publishes the
//!   input any more; while a publisher exists (restarted, or back from a fault) each tick
//!   waits [`RESYNC_WAIT`] for it, so the run does not race ahead of it. An input of the
//!   current tick puts the link back in step.

use crate::error::Result;
use crate::{Message, Sub};
use scenario::TimeMode;
use std::time::{Duration, Instant};

/// Lockstep, out of step: how long each tick waits for an input whose publisher exists.
pub const RESYNC_WAIT: Duration = Duration::from_millis(20);

/// Realtime: how often the watchdog wakes a consumer blocked on its input.
pub const WATCHDOG_PERIOD: Duration = Duration::from_millis(5);

/// Realtime only: the watchdog ([`crate::spawn_watchdog`]) that wakes `service`, blocked
/// on `topic`, every [`WATCHDOG_PERIOD`], so [`InputLink::due`] is asked even when the input
/// has gone silent. Lockstep consumers poll and need none.
pub fn watchdog(
    run_id: &str,
    service: &str,
    topic: ipc_types::Topic,
    mode: TimeMode,
) -> Result<Option<crate::Watchdog>> {
    match mode {
        TimeMode::Realtime => {
            crate::spawn_watchdog(run_id, service, topic, WATCHDOG_PERIOD).map(Some)
        }
        TimeMode::Lockstep => Ok(None),
    }
}

/// The link state.
#[derive(Debug)]
pub struct InputLink {
    mode: TimeMode,
    grace: Duration,
    /// Newest tick of the clock.
    pub clock_ns: Option<u64>,
    /// Newest tick an output was published for.
    pub served_ns: Option<u64>,
    synced: bool,
    waiting_since: Option<Instant>,
    rejected_tick: Option<u64>,
}

impl InputLink {
    /// A link in step, with the lockstep grace `grace`.
    pub fn new(mode: TimeMode, grace: Duration) -> Self {
        Self {
            mode,
            grace,
            clock_ns: None,
            served_ns: None,
            synced: true,
            waiting_since: None,
            rejected_tick: None,
        }
    }

    /// A tick of the clock.
    pub fn clock(&mut self, t_ns: u64) {
        self.clock_ns = Some(self.clock_ns.map_or(t_ns, |c| c.max(t_ns)));
    }

    /// Whether a tick of the clock has no output yet.
    pub fn pending(&self) -> bool {
        self.clock_ns
            .is_some_and(|c| self.served_ns.is_none_or(|s| s < c))
    }

    /// Waits for what may come next: the input in step, or while a tick waits for it (then
    /// briefly); the clock otherwise.
    pub fn wait<I: Message, C: Message>(&self, input: &Sub<I>, clock: &Sub<C>) -> Result<bool> {
        if self.synced {
            input.wait(Duration::from_millis(100))
        } else if self.pending() {
            input.wait(Duration::from_millis(2))
        } else {
            clock.wait(Duration::from_millis(100))
        }
    }

    /// The input of tick `t_ns` came but was rejected.
    pub fn rejected(&mut self, t_ns: u64) {
        self.rejected_tick = Some(t_ns);
    }

    /// A valid input of tick `t_ns` came. Returns whether its tick still needs its output
    /// (false when the fallback served it already).
    pub fn input(&mut self, t_ns: u64) -> bool {
        if self.clock_ns.is_none_or(|c| t_ns >= c) {
            self.synced = true;
        }
        if self.served_ns.is_some_and(|s| s >= t_ns) {
            return false;
        }
        self.waiting_since = None;
        true
    }

    /// An output was published for tick `t_ns`.
    pub fn served(&mut self, t_ns: u64) {
        self.served_ns = Some(t_ns);
        self.waiting_since = None;
    }

    /// The unserved tick to serve from the fallback now, if any, with the input's age there
    /// (`contact_ns`: the newest valid input's tick, `None` counting as the clock's).
    /// `publishers`: how many publishers the input has now.
    pub fn due(
        &mut self,
        contact_ns: Option<u64>,
        timeout_ns: u64,
        publishers: usize,
    ) -> Option<(u64, u64)> {
        let clock = self.clock_ns?;
        if self.served_ns.is_some_and(|s| s >= clock) {
            return None;
        }
        let age = clock.saturating_sub(contact_ns.unwrap_or(clock));
        let serve = match self.mode {
            TimeMode::Realtime => age > timeout_ns,
            TimeMode::Lockstep if self.rejected_tick == Some(clock) => true,
            TimeMode::Lockstep if !self.synced => publishers == 0 || self.waited() > RESYNC_WAIT,
            TimeMode::Lockstep => {
                if publishers == 0 || self.waited() > self.grace {
                    self.synced = false;
                    true
                } else {
                    false
                }
            }
        };
        serve.then_some((clock, age))
    }

    fn waited(&mut self) -> Duration {
        self.waiting_since
            .get_or_insert_with(Instant::now)
            .elapsed()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Realtime: served only past the timeout. Lockstep: a rejected tick at once; a missing
    /// input after the grace, then out of step (at once without a publisher); an input of
    /// the current tick brings the link back in step; in step, a tick whose input has no
    /// publisher left at once.
    #[test]
    fn the_ladder_of_serving_decisions() {
        let mut rt = InputLink::new(TimeMode::Realtime, Duration::ZERO);
        rt.clock(10_000_000);
        assert_eq!(rt.due(Some(0), 30_000_000, 1), None);
        rt.clock(40_000_000);
        assert_eq!(
            rt.due(Some(0), 30_000_000, 1),
            Some((40_000_000, 40_000_000))
        );

        let mut ls = InputLink::new(TimeMode::Lockstep, Duration::ZERO);
        ls.clock(1_000_000);
        ls.rejected(1_000_000);
        assert_eq!(ls.due(Some(0), 30_000_000, 1), Some((1_000_000, 1_000_000)));
        ls.served(1_000_000);
        assert!(!ls.pending());
        ls.clock(2_000_000);
        assert!(ls.pending());
        // Grace zero: the first check serves it and leaves the link out of step.
        std::thread::sleep(Duration::from_millis(1));
        assert!(ls.due(Some(0), 30_000_000, 1).is_some());
        ls.served(2_000_000);
        ls.clock(3_000_000);
        assert_eq!(ls.due(Some(0), 30_000_000, 0), Some((3_000_000, 3_000_000)));
        ls.served(3_000_000);
        // The input of the current tick: in step again, its tick not yet served.
        ls.clock(4_000_000);
        assert!(ls.input(4_000_000));
        assert!(!ls.input(3_000_000));
        ls.served(4_000_000);

        // In step with a grace of an hour: a missing input waits while it has a publisher,
        // and is served at once when it has none.
        let mut ls = InputLink::new(TimeMode::Lockstep, Duration::from_secs(3600));
        ls.clock(1_000_000);
        assert_eq!(ls.due(Some(0), 30_000_000, 1), None);
        assert_eq!(ls.due(Some(0), 30_000_000, 0), Some((1_000_000, 1_000_000)));
    }
}
