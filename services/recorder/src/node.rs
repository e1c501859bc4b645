//! The recorder's iceoryx2 wiring and loop.
//!
//! It subscribes to every topic of the run (without wakeups: it drains all of them every
//! millisecond, so it adds no wakeup to any publisher's path), connects to each publisher as
//! it appears, and writes every message into the sink. Its `health/recorder` reports how many
//! topics are connected, so the launcher starts simulated time only once all are.

use crate::sink::Sink;
use anyhow::Result;
use iceoryx2::prelude::ZeroCopySend;
use ipc_types::{
    Actuators, EstimatedState, Health, Plan, RunControl, ServiceId, Setpoint, Topic, Truth, Wrench,
    service_state,
};
use runtime::{Bus, Message, StopFlag, Sub};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// One recorded topic.
trait Source {
    /// Writes what is queued; returns the messages written.
    fn drain(&mut self, sink: &mut Sink) -> Result<u64>;
    /// Whether the subscriber is connected to a publisher.
    fn connected(&self) -> bool;
    /// Publishers the topic has now.
    fn publishers(&self) -> usize;
}

/// A derived channel: another message computed from each recorded one (or `None`).
type Derive<T> = Box<dyn Fn(&T) -> Option<serde_json::Value>>;

struct Typed<T: Message> {
    sub: Sub<T>,
    channel: usize,
    connected: bool,
    /// For `plant/truth`: the `/tf` channel and its transform.
    derived: Option<(usize, Derive<T>)>,
}

impl<T: Message + Serialize> Source for Typed<T> {
    fn drain(&mut self, sink: &mut Sink) -> Result<u64> {
        let publishers = self.sub.publishers() > 0;
        let mut n = 0;
        while let Some(m) = self.sub.try_recv()? {
            let h = *m.header();
            sink.write(self.channel, h.seq, h.sim_time_ns, &m)?;
            n += 1;
            if let Some((ch, derive)) = &self.derived
                && let Some(v) = derive(&m)
            {
                let seq = sink.channels[*ch].next_seq.unwrap_or(0);
                sink.write(*ch, seq, h.sim_time_ns, &v)?;
            }
        }
        // Connected from the first receive after a publisher existed.
        self.connected |= publishers;
        Ok(n)
    }

    fn connected(&self) -> bool {
        self.connected
    }

    fn publishers(&self) -> usize {
        self.sub.publishers()
    }
}

/// `foxglove.FrameTransform` of the body in the world frame, at 100 Hz of simulated time.
fn frame_transform(t: &Truth) -> Option<serde_json::Value> {
    let ns = t.header.sim_time_ns;
    if !ns.is_multiple_of(10_000_000) {
        return None;
    }
    let q = t.quat_gb;
    Some(serde_json::json!({
        "timestamp": {"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000},
        "parent_frame_id": "world",
        "child_frame_id": "base_link",
        "translation": {"x": t.pos_g_m[0], "y": t.pos_g_m[1], "z": t.pos_g_m[2]},
        "rotation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]}
    }))
}

fn add<T: Message + Serialize + ZeroCopySend>(
    bus: &Bus,
    sink: &mut Sink,
    topic: Topic,
    frame: Option<Derive<T>>,
) -> Result<Box<dyn Source>> {
    // SAFETY: type_name only returns the static name of the derive.
    let type_name = unsafe { <T as ZeroCopySend>::type_name() };
    let mut meta = BTreeMap::new();
    meta.insert("iceoryx2.type_name".into(), type_name.to_string());
    meta.insert("iceoryx2.payload_size".into(), size_of::<T>().to_string());
    meta.insert("iceoryx2.service".into(), topic.service_name(bus.run_id()));
    let channel = sink.add_channel(
        &format!("/{}", topic.path()),
        type_name,
        &crate::schema::schema_of::<T>(type_name),
        meta,
    )?;
    let derived = match frame {
        Some(f) => Some((
            sink.add_channel(
                "/tf",
                "foxglove.FrameTransform",
                &crate::schema::frame_transform_schema(),
                BTreeMap::new(),
            )?,
            f,
        )),
        None => None,
    };
    Ok(Box::new(Typed {
        sub: bus.subscriber_unwoken::<T>(topic)?,
        channel,
        connected: false,
        derived,
    }))
}

/// How a recording ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Until {
    /// SIGINT or SIGTERM (the launcher stops it after every other process).
    Stopped,
    /// SIGINT or SIGTERM, or the run's plant gone for half a second (an attached recorder).
    RunEnds,
}

/// Records run `run_id` into `sink`.
pub fn record(run_id: &str, mut sink: Sink, guidance: bool, until: Until) -> Result<()> {
    let stop = StopFlag::install()?;
    let bus = Bus::new(run_id, ServiceId::Recorder.name())?;
    let mut sources: Vec<Box<dyn Source>> = vec![
        add::<Truth>(
            &bus,
            &mut sink,
            Topic::PlantTruth,
            Some(Box::new(frame_transform)),
        )?,
        add::<EstimatedState>(&bus, &mut sink, Topic::EstimatorState, None)?,
        add::<Setpoint>(&bus, &mut sink, Topic::CommanderSetpoint, None)?,
        add::<Wrench>(&bus, &mut sink, Topic::ControllerWrench, None)?,
        add::<Actuators>(&bus, &mut sink, Topic::MixerActuators, None)?,
        add::<RunControl>(&bus, &mut sink, Topic::LauncherControl, None)?,
    ];
    if guidance {
        sources.push(add::<Plan>(&bus, &mut sink, Topic::GuidancePlan, None)?);
    }
    for s in ServiceId::ALL {
        if s != ServiceId::Recorder && (s != ServiceId::Guidance || guidance) {
            sources.push(add::<Health>(&bus, &mut sink, Topic::Health(s), None)?);
        }
    }
    // An attached recorder is an observer: it reports no health (the run's recorder does).
    let mut health = match until {
        Until::Stopped => Some(bus.health(ServiceId::Recorder)?),
        Until::RunEnds => None,
    };
    if let Some(h) = &mut health {
        h.counters().inputs_expected = sources.len() as u32;
        h.set_state(service_state::READY)?;
    }
    let mut last_report = Instant::now();
    let mut last_connected = 0;
    let mut plant_seen = false;
    let mut plant_gone_since: Option<Instant> = None;
    while !stop.is_set() {
        if until == Until::RunEnds {
            // sources[0] is plant/truth.
            let alive = sources[0].publishers() > 0;
            plant_seen |= alive;
            if plant_seen && !alive {
                if plant_gone_since.get_or_insert_with(Instant::now).elapsed()
                    > Duration::from_millis(500)
                {
                    break;
                }
            } else {
                plant_gone_since = None;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
        let t0 = runtime::clock::monotonic_ns();
        let mut n = 0;
        for s in &mut sources {
            n += s.drain(&mut sink)?;
        }
        let connected = sources.iter().filter(|s| s.connected()).count() as u32;
        let Some(h) = &mut health else { continue };
        let c = h.counters();
        c.inputs_connected = connected;
        c.extra = sink.gaps();
        if n > 0 {
            c.steps += n;
            let dt = runtime::clock::monotonic_ns() - t0;
            c.step_wall_ns_total += dt;
            c.step_wall_ns_max = c.step_wall_ns_max.max(dt);
        }
        if connected != last_connected || last_report.elapsed() >= Duration::from_millis(100) {
            h.set_state(service_state::RUNNING)?;
            h.send()?;
            last_connected = connected;
            last_report = Instant::now();
        }
    }
    for s in &mut sources {
        s.drain(&mut sink)?;
    }
    let gaps = sink.gaps();
    sink.finish()?;
    if let Some(h) = &mut health {
        h.counters().extra = gaps;
        h.finish()?;
    }
    Ok(())
}
