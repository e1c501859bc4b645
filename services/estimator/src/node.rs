//! The estimator's iceoryx2 wiring and its one loop: wait for the trigger topic, drain the
//! others into the core ([`crate::core`]), call it, publish what it returns, report health.

use crate::core::{EstimatorCore, Trigger};
use anyhow::Result;
use ipc_types::{
    EstimatedState, HOPS_PER_MESSAGE, Hops, Imu, Mocap, Range, ServiceId, Topic, Truth,
    service_state,
};
use runtime::baseline::{BaselineReceiver, baseline_path};
use runtime::{Bus, Pub, ServiceArgs, StopFlag, Sub, clock};
use std::time::Duration;

/// The plant-to-estimator hop over iceoryx2 and over the baseline socket, in timing runs
/// (`launcher timing`); a no-op otherwise. Published on `estimator/hops`.
struct HopProbe {
    out: Pub<Hops>,
    baseline: Option<BaselineReceiver>,
    iceoryx2: Vec<u32>,
}

impl HopProbe {
    fn new(bus: &Bus) -> Result<Self> {
        let baseline = match baseline_path() {
            Some(p) => Some(BaselineReceiver::bind(&p)?),
            None => None,
        };
        Ok(Self {
            out: bus.publisher::<Hops>(Topic::EstimatorHops, runtime::Delivery::BestEffort)?,
            baseline,
            iceoryx2: Vec::with_capacity(HOPS_PER_MESSAGE),
        })
    }

    /// A message of the tick `t_ns` stamped `wall_publish_ns` by the plant, just received.
    fn received(&mut self, t_ns: u64, wall_publish_ns: u64) -> Result<()> {
        let Some(b) = &self.baseline else {
            return Ok(());
        };
        let lat = clock::monotonic_ns().saturating_sub(wall_publish_ns);
        self.iceoryx2.push(u32::try_from(lat).unwrap_or(u32::MAX));
        if self.iceoryx2.len() == HOPS_PER_MESSAGE {
            let uds = b.take(HOPS_PER_MESSAGE);
            let iox = std::mem::take(&mut self.iceoryx2);
            self.out.publish(t_ns, t_ns, |m| {
                m.iceoryx2_count = iox.len() as u32;
                m.iceoryx2_ns[..iox.len()].copy_from_slice(&iox);
                m.uds_count = uds.len() as u32;
                m.uds_ns[..uds.len()].copy_from_slice(&uds);
            })?;
        }
        Ok(())
    }
}

/// The subscription whose samples trigger an estimate.
enum Triggers {
    Imu(Sub<Imu>),
    Truth(Sub<Truth>),
}

/// A trigger sample.
// On the stack for one tick only: boxing the larger variant would allocate every tick.
#[allow(clippy::large_enum_variant)]
enum Sample {
    Imu(Imu),
    Truth(Truth),
}

impl Triggers {
    fn wait(&self, timeout: Duration) -> Result<bool> {
        match self {
            Self::Imu(s) => Ok(s.wait(timeout)?),
            Self::Truth(s) => Ok(s.wait(timeout)?),
        }
    }

    fn try_recv(&self) -> Result<Option<Sample>> {
        Ok(match self {
            Self::Imu(s) => s.try_recv()?.map(Sample::Imu),
            Self::Truth(s) => s.try_recv()?.map(Sample::Truth),
        })
    }
}

/// Runs the estimator until SIGINT or SIGTERM.
pub fn run(args: &ServiceArgs) -> Result<()> {
    let sc = args.load_scenario()?;
    let stop = StopFlag::install()?;
    let mut bus = Bus::new(
        &args.run_id,
        ServiceId::Estimator.name(),
        args.waits(sc.mode),
    )?;
    bus.arm_faults(&sc.faults);
    let mut health = bus.health(ServiceId::Estimator)?;
    let mut core = EstimatorCore::new(&sc);
    let trigger = match core.trigger() {
        Trigger::Imu => Triggers::Imu(bus.subscriber::<Imu>(Topic::PlantImu)?),
        Trigger::Truth => Triggers::Truth(bus.subscriber::<Truth>(Topic::PlantTruth)?),
    };
    let mocap = core
        .uses_mocap()
        .then(|| bus.subscriber_unwoken::<Mocap>(Topic::PlantMocap))
        .transpose()?;
    let range = core
        .uses_range()
        .then(|| bus.subscriber_unwoken::<Range>(Topic::PlantRange))
        .transpose()?;
    let mut state =
        bus.publisher::<EstimatedState>(Topic::EstimatorState, runtime::delivery_for(sc.mode))?;
    // Every mode has the timing probe's topic (a recorder waits for each of the run's topics).
    let mut hops = HopProbe::new(&bus)?;
    health.set_state(service_state::READY)?;
    while !stop.is_set() {
        if !trigger.wait(Duration::from_millis(100))? {
            continue;
        }
        while let Some(sample) = trigger.try_recv()? {
            let t_in = clock::monotonic_ns();
            let h = match &sample {
                Sample::Imu(m) => m.header,
                Sample::Truth(t) => t.header,
            };
            hops.received(h.sim_time_ns, h.wall_publish_ns)?;
            if let Some(sub) = &mocap {
                while let Some(m) = sub.try_recv()? {
                    core.mocap(m);
                }
            }
            if let Some(sub) = &range {
                while let Some(r) = sub.try_recv()? {
                    core.range(r);
                }
            }
            let out = match &sample {
                Sample::Imu(m) => core.imu(m),
                Sample::Truth(t) => core.truth(t),
            };
            health.counters().rejected_inputs = core.rejected_inputs();
            health.counters().extra = core.mocap_fused();
            let Some(out) = out else {
                continue;
            };
            state.publish(out.t_ns, out.source_t_ns, |m| *m = out.state)?;
            health.set_state(if out.degraded {
                service_state::DEGRADED
            } else {
                service_state::RUNNING
            })?;
            health.step(out.t_ns, clock::monotonic_ns() - t_in)?;
        }
    }
    health.finish()?;
    Ok(())
}
