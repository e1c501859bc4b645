//! [`HealthReporter`]: the service's `health/<service>` topic: its state, counters and step
//! times.

use crate::Pub;
use crate::error::Result;
use ipc_types::Health;

/// Publishes `health/<service>`: on every change of state and every 100 ms of simulated time.
pub struct HealthReporter {
    pub(crate) publisher: Pub<Health>,
    pub(crate) health: Health,
    pub(crate) last_publish_sim_ns: Option<u64>,
    pub(crate) last_rejected: u64,
}

/// Simulated time between two periodic health messages (10 Hz).
const HEALTH_PERIOD_NS: u64 = 100_000_000;
/// Simulated time between two health messages that report new rejected inputs.
const REJECT_REPORT_NS: u64 = 10_000_000;

impl HealthReporter {
    /// The counters, to update in place.
    pub fn counters(&mut self) -> &mut Health {
        &mut self.health
    }

    /// Sets the state, publishing at once when it changed.
    pub fn set_state(&mut self, state: u32) -> Result<()> {
        if state != self.health.state || self.last_publish_sim_ns.is_none() {
            self.health.state = state;
            self.send()?;
        }
        Ok(())
    }

    /// Sets the state reached at simulated time `sim_ns`, publishing at once when it changed
    /// (stamped with that time, not the previous step's).
    pub fn set_state_at(&mut self, state: u32, sim_ns: u64) -> Result<()> {
        if state != self.health.state || self.last_publish_sim_ns.is_none() {
            self.health.header.sim_time_ns = self.health.header.sim_time_ns.max(sim_ns);
        }
        self.set_state(state)
    }

    /// Sets why the service is not doing its job (one of [`ipc_types::health_reason`]) as of
    /// simulated time `sim_ns`, publishing at once when it changed.
    pub fn set_reason_at(&mut self, reason: u32, sim_ns: u64) -> Result<()> {
        if reason != self.health.reason {
            self.health.reason = reason;
            self.health.header.sim_time_ns = self.health.header.sim_time_ns.max(sim_ns);
            self.send()?;
        }
        Ok(())
    }

    /// Records one step computed at simulated time `sim_ns`, that took `wall_ns` from input
    /// to output; publishes when the period has passed.
    pub fn step(&mut self, sim_ns: u64, wall_ns: u64) -> Result<()> {
        let h = &mut self.health;
        h.steps += 1;
        h.step_wall_ns_total += wall_ns;
        h.step_wall_ns_max = h.step_wall_ns_max.max(wall_ns);
        h.header.sim_time_ns = sim_ns;
        // Periodically, and soon (10 ms of simulated time at most) after an input was
        // rejected, so the supervisor sees a rejection when it happens.
        let due = self.last_publish_sim_ns.is_none_or(|t| {
            sim_ns >= t + HEALTH_PERIOD_NS
                || (h.rejected_inputs != self.last_rejected && sim_ns >= t + REJECT_REPORT_NS)
        });
        if due { self.send() } else { Ok(()) }
    }

    /// Publishes the counters now.
    pub fn send(&mut self) -> Result<()> {
        let h = self.health;
        self.last_rejected = h.rejected_inputs;
        self.last_publish_sim_ns = Some(h.header.sim_time_ns);
        self.publisher
            .publish(h.header.sim_time_ns, h.header.sim_time_ns, |m| *m = h)?;
        Ok(())
    }

    /// Publishes the final counters with state STOPPING.
    pub fn finish(&mut self) -> Result<()> {
        self.health.state = ipc_types::service_state::STOPPING;
        self.send()
    }
}
