//! [`Observer`]: what another command (`timing`) adds to a run: its own subscriptions, drained
//! with the launcher's, and its figures in the summary.

use crate::summary::Summary;
use anyhow::Result;
use runtime::Bus;
use scenario::Scenario;

/// Something that watches a run beside the launcher's supervision (the timing
/// measurement). It sees every message of the topics the launcher drains itself (no second
/// subscriber on a 1 kHz topic), may subscribe to others once the topics exist, drains those
/// whenever the launcher drains, and adds its figures to the summary.
pub trait Observer {
    /// Environment variables for the plant and the estimator.
    fn env(&self) -> Vec<(&'static str, std::ffi::OsString)> {
        Vec::new()
    }
    /// Subscribes to what it watches beyond the launcher's topics; the run's topics exist.
    fn attach(&mut self, bus: &Bus, sc: &Scenario) -> Result<()>;
    /// A `plant/truth` message the launcher drained, in order.
    fn truth(&mut self, _t: &ipc_types::Truth) {}
    /// The header of a message the launcher drained on `topic` (`estimator/state`,
    /// `controller/wrench`, `mixer/actuators`), in order per topic.
    fn drained(&mut self, _topic: ipc_types::Topic, _header: &ipc_types::Header) {}
    /// Drains its own ports (after the truths, before the other topics).
    fn drain(&mut self) -> Result<()>;
    /// The run is over: its figures into the summary (`guidance_solve`: the solve times).
    fn finish(&mut self, summary: &mut Summary, guidance_solve: &crate::dist::Dist);
}

/// The observer of a plain run: nothing beside the launcher's own supervision.
pub struct NoObserver;

impl Observer for NoObserver {
    fn attach(&mut self, _: &Bus, _: &Scenario) -> Result<()> {
        Ok(())
    }
    fn drain(&mut self) -> Result<()> {
        Ok(())
    }
    fn finish(&mut self, _: &mut Summary, _: &crate::dist::Dist) {}
}
