//! The recorder's iceoryx2 wiring and loop.
//!
//! It subscribes to every topic of the run (without wakeups: it drains all of them every
//! [`DRAIN_PERIOD`], so it adds no wakeup to any publisher's path), connects to each
//! publisher as it appears, and writes every message into the sink. Its `health/recorder` reports how many
//! topics are connected, so the launcher starts simulated time only once all are.

use crate::feed::Feed;
use crate::live::{Live, LiveBuilder, LiveReport};
use crate::sink::{Schema, Sink};
use crate::views::{Derive, Derived, OtherViews, truth_views};
use anyhow::Result;
use iceoryx2::prelude::ZeroCopySend;
use ipc_types::{Payload, ServiceId, Topic, TopicVisitor, Truth, service_state};
use runtime::{Bus, Message, StopFlag, WaitMode};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// One recorded topic.
trait Source {
    /// Writes what is queued; returns the messages written.
    fn drain(&mut self, out: &mut Outputs) -> Result<u64>;
    /// Whether the subscriber is connected to a publisher.
    fn connected(&self) -> bool;
    /// Publishers the topic has now.
    fn publishers(&self) -> usize;
}

/// How the recorder encodes the wire types' messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Encoding {
    /// Each message's bytes as they lie in shared memory, after the CDR encapsulation
    /// header: little-endian CDR, described by ROS 2 message definitions (`ros2msg`).
    #[default]
    Cdr,
    /// JSON text, described by JSON Schemas (readers without CDR).
    Json,
}

impl Encoding {
    /// The MCAP message encoding.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cdr => "cdr",
            Self::Json => "json",
        }
    }
}

/// Where the recorded messages go: the MCAP file, the live view, or both; every channel has
/// the same index in each.
pub struct Outputs {
    file: Option<Sink>,
    /// The live view while its channels are added.
    building: Option<LiveBuilder>,
    live: Option<Live>,
    /// Messages written, per channel.
    written: Vec<u64>,
    /// The latest simulated time written.
    time_ns: u64,
    /// One JSON message's bytes, reused.
    buf: Vec<u8>,
}

impl Outputs {
    /// Into the file, the live view, or both (at least one).
    pub fn new(file: Option<Sink>, live: Option<LiveBuilder>) -> Result<Self> {
        anyhow::ensure!(
            file.is_some() || live.is_some(),
            "the recorder needs a file to write or a live view to serve"
        );
        Ok(Self {
            file,
            building: live,
            live: None,
            written: Vec::new(),
            time_ns: 0,
            buf: Vec::with_capacity(8192),
        })
    }

    /// The MCAP file, when there is one.
    pub fn file(&mut self) -> Option<&mut Sink> {
        self.file.as_mut()
    }

    fn add_channel(
        &mut self,
        topic: &str,
        schema: Schema,
        metadata: BTreeMap<String, String>,
    ) -> Result<usize> {
        if let Some(b) = &mut self.building {
            let (encoding, name, schema_encoding, data) = schema.parts()?;
            b.add_channel(
                topic,
                encoding,
                (name, schema_encoding, &data),
                metadata.clone(),
            )?;
        }
        if let Some(f) = &mut self.file {
            f.add_channel(topic, schema, metadata)?;
        }
        self.written.push(0);
        Ok(self.written.len() - 1)
    }

    /// The live view, serving.
    fn live(&self) -> Option<&Live> {
        self.live.as_ref()
    }

    /// Live clients subscribed to something (0 without the live view).
    fn live_subscribed(&self) -> usize {
        self.live.as_ref().map_or(0, Live::subscribed)
    }

    /// Starts the live view, once every channel is added.
    fn serve(&mut self, run_id: &str) -> Result<()> {
        if let Some(b) = self.building.take() {
            self.live = Some(b.serve(run_id)?);
        }
        Ok(())
    }

    fn write_cdr(&mut self, ch: usize, seq: u64, time_ns: u64, payload: &[u8]) -> Result<()> {
        if let Some(f) = &mut self.file {
            f.write_cdr(ch, seq, time_ns, payload)?;
        }
        if let Some(l) = &self.live {
            l.log(ch, time_ns, &ipc_types::CDR_LE_HEADER, payload);
        }
        self.written[ch] += 1;
        self.time_ns = self.time_ns.max(time_ns);
        Ok(())
    }

    fn write_json<T: Serialize>(&mut self, ch: usize, seq: u64, time_ns: u64, m: &T) -> Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        serde_json::to_writer(&mut buf, m)?;
        let r = self.write_bytes(ch, seq, time_ns, &buf);
        self.buf = buf;
        r
    }

    fn write_bytes(&mut self, ch: usize, seq: u64, time_ns: u64, data: &[u8]) -> Result<()> {
        if let Some(f) = &mut self.file {
            f.write_bytes(ch, seq, time_ns, data)?;
        }
        if let Some(l) = &self.live {
            l.log(ch, time_ns, &[], data);
        }
        self.written[ch] += 1;
        self.time_ns = self.time_ns.max(time_ns);
        Ok(())
    }

    /// Tells the live view's clients the simulated time.
    fn broadcast_time(&mut self) {
        let t = self.time_ns;
        if let Some(l) = &mut self.live {
            l.time(t);
        }
    }

    fn gaps(&self) -> u64 {
        self.file.as_ref().map_or(0, Sink::gaps)
    }

    /// Finishes the file and closes the live view.
    fn finish(self) -> Result<Option<LiveReport>> {
        // The file first: it is complete whatever the clients do.
        let file = self.file.map(Sink::finish).transpose();
        let report = self.live.map(Live::finish);
        file?;
        Ok(report)
    }
}

struct Typed<T: Message> {
    feed: Box<dyn Feed<T>>,
    channel: usize,
    encoding: Encoding,
    connected: bool,
    /// For `plant/truth`: `/tf` and `/rotors`, with the functions that derive them.
    derived: Vec<(usize, Derive<T>)>,
    /// A derived message's JSON, reused.
    view: Vec<u8>,
}

impl<T: Message + Payload> Source for Typed<T> {
    fn drain(&mut self, out: &mut Outputs) -> Result<u64> {
        let publishers = self.feed.publishers() > 0;
        let mut n = 0;
        let (channel, encoding, derived) = (self.channel, self.encoding, &self.derived);
        let view = &mut self.view;
        while self.feed.next(&mut |m: &T| -> Result<()> {
            let h = *m.header();
            match encoding {
                Encoding::Cdr => out.write_cdr(channel, h.seq, h.sim_time_ns, m.wire_bytes())?,
                Encoding::Json => out.write_json(channel, h.seq, h.sim_time_ns, m)?,
            }
            for (ch, derive) in derived {
                if derive(m, view) {
                    let seq = out.written[*ch];
                    out.write_bytes(*ch, seq, h.sim_time_ns, view)?;
                }
            }
            Ok(())
        })? {
            n += 1;
        }
        // Connected from the first receive after a publisher existed.
        self.connected |= publishers;
        Ok(n)
    }

    fn connected(&self) -> bool {
        self.connected
    }

    fn publishers(&self) -> usize {
        self.feed.publishers()
    }
}

/// Adds a source for every topic of the table it does not skip.
/// Where the recorder takes the run's topics from.
enum Input<'a> {
    /// The run's shared memory.
    Shm(&'a Bus),
    /// Zenoh, from the bridge of run `.1`.
    #[cfg(feature = "zenoh")]
    Zenoh(&'a zenoh::Session, &'a str),
}

struct Topics<'a, S: Fn(Topic) -> bool> {
    input: Input<'a>,
    out: &'a mut Outputs,
    /// The views derived from `plant/truth`, taken by its source.
    truth_views: Option<Vec<Derived<Truth>>>,
    /// The views of the plan and the reference, taken by theirs.
    other_views: OtherViews,
    sources: Vec<Box<dyn Source>>,
    skip: S,
    encoding: Encoding,
}

impl<S: Fn(Topic) -> bool> TopicVisitor for Topics<'_, S> {
    type Error = anyhow::Error;

    fn visit<T: Payload>(&mut self, topic: Topic) -> Result<()> {
        if (self.skip)(topic) {
            return Ok(());
        }
        // The truth's views, when T is the truth.
        let views = [
            &mut self.truth_views as &mut dyn std::any::Any,
            &mut self.other_views.plan,
            &mut self.other_views.reference,
        ]
        .into_iter()
        .find_map(|v| v.downcast_mut::<Option<Vec<Derived<T>>>>())
        .and_then(Option::take)
        .unwrap_or_default();
        self.sources.push(add::<T>(
            &self.input,
            self.out,
            topic,
            views,
            self.encoding,
        )?);
        Ok(())
    }
}

fn add<T: Message + Payload>(
    input: &Input,
    sink: &mut Outputs,
    topic: Topic,
    derived: Vec<Derived<T>>,
    encoding: Encoding,
) -> Result<Box<dyn Source>> {
    // SAFETY: type_name only returns the static name of the derive.
    let type_name = unsafe { <T as ZeroCopySend>::type_name() };
    let mut meta = BTreeMap::new();
    meta.insert("iceoryx2.type_name".into(), type_name.to_string());
    meta.insert("iceoryx2.payload_size".into(), size_of::<T>().to_string());
    let run_id = match input {
        Input::Shm(bus) => bus.run_id(),
        #[cfg(feature = "zenoh")]
        Input::Zenoh(_, run) => run,
    };
    meta.insert("iceoryx2.service".into(), topic.service_name(run_id));
    let topic_name = format!("/{}", topic.path());
    let channel = match encoding {
        Encoding::Cdr => {
            let msg = crate::schema::ros2msg_of::<T>().map_err(anyhow::Error::msg)?;
            sink.add_channel(&topic_name, Schema::Cdr(&msg), meta)?
        }
        Encoding::Json => sink.add_channel(
            &topic_name,
            Schema::Json {
                name: type_name,
                schema: &crate::schema::schema_of::<T>(type_name),
            },
            meta,
        )?,
    };
    let derived = derived
        .into_iter()
        .map(|(topic, schema_name, schema, f)| {
            Ok((
                sink.add_channel(
                    topic,
                    Schema::Json {
                        name: schema_name,
                        schema: &schema,
                    },
                    BTreeMap::new(),
                )?,
                f,
            ))
        })
        .collect::<Result<Vec<_>>>()?;

    let feed: Box<dyn Feed<T>> = match input {
        Input::Shm(bus) => Box::new(bus.subscriber_unwoken::<T>(topic)?),
        #[cfg(feature = "zenoh")]
        Input::Zenoh(session, run) => crate::zenoh_feed::subscribe::<T>(session, run, topic)?,
    };
    Ok(Box::new(Typed {
        feed,
        channel,
        encoding,
        connected: false,
        derived,
        view: Vec::with_capacity(2048),
    }))
}

/// Wall time between two drains. Each drain asks every topic's queue once more than it has
/// messages, so batches of 5 ms cost a fifth of the empty receives of 1 ms ones (the
/// recorder's share of a core in a realtime run of paper-a-sensors: 4.8-5.2% at 1 ms). The
/// queues hold 1024 messages of a 1 kHz topic: 5 ms is 250 ticks at 50x real time.
const DRAIN_PERIOD: Duration = Duration::from_millis(5);

/// How a recording ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Until {
    /// SIGINT or SIGTERM (the launcher stops it after every other process).
    Stopped,
    /// SIGINT or SIGTERM, or the run's plant gone for half a second (an attached recorder).
    RunEnds,
}

/// What to record and how.
#[derive(Debug, Clone)]
pub struct Options {
    /// The run has a guidance (its topics are waited for).
    pub guidance: bool,
    /// The run's vehicle, when known (its topics are waited for, its rotors drawn).
    pub vehicle: Option<scenario::VehicleConfig>,
    /// The run is a load-cell experiment (`plant/load-cell` is waited for); with a known
    /// vehicle only.
    pub load_cell: bool,
    /// How the recording ends.
    pub until: Until,
    /// The run has a bridge (`health/bridge`).
    pub bridge: bool,
    /// The run has a MAVLink endpoint (`mavlink/frames`, `health/mavlink`, and the
    /// requests it sends on `commander/request`).
    pub mavlink: bool,
    /// The run's commander takes requests or replays targets (`commander/decision`,
    /// `commander/target`, `commander/param`).
    pub commander: bool,
    /// How the wire types are encoded.
    pub encoding: Encoding,
    /// Live clients (subscribed to something) to wait for before the health says every
    /// input is connected: the launcher starts simulated time only then.
    pub live_clients: u32,
    /// Record from Zenoh (the run's bridge on another host) instead of shared memory: the
    /// endpoints to connect to (empty: shared memory).
    pub zenoh: Vec<String>,
    /// The live view's clients may publish goals (the commander accepts `foxglove`).
    pub goals: bool,
    /// Sources other than the MAVLink endpoint send `commander/request` (ROS 2, the live
    /// view): it is recorded (and waited for) too.
    pub requests: bool,
}

/// Records run `run_id` into `out` (the file, the live view); returns what the live view
/// served.
pub fn record(run_id: &str, mut out: Outputs, o: Options) -> Result<Option<LiveReport>> {
    let Options {
        guidance,
        bridge,
        mavlink,
        commander,
        vehicle,
        load_cell,
        until,
        encoding,
        live_clients,
        zenoh,
        goals,
        requests,
    } = o;
    let stop = StopFlag::install()?;
    if !zenoh.is_empty() {
        anyhow::ensure!(
            until == Until::RunEnds,
            "a recorder over zenoh is an attached one"
        );
    }
    #[cfg(feature = "zenoh")]
    let session = if zenoh.is_empty() {
        None
    } else {
        Some(crate::zenoh_feed::open(&zenoh)?)
    };
    #[cfg(not(feature = "zenoh"))]
    anyhow::ensure!(zenoh.is_empty(), "{}", crate::NO_ZENOH);
    let bus = if zenoh.is_empty() {
        Some(Bus::new(
            run_id,
            ServiceId::Recorder.name(),
            WaitMode::Poll,
        )?)
    } else {
        None
    };
    let input = match &bus {
        Some(b) => Input::Shm(b),
        #[cfg(feature = "zenoh")]
        None => Input::Zenoh(session.as_ref().expect("opened above"), run_id),
        #[cfg(not(feature = "zenoh"))]
        None => unreachable!("refused above"),
    };
    // Every topic of the table (plant/truth first), but the guidance's without guidance
    // and the recorder's own health.
    let mut topics = Topics {
        input,
        out: &mut out,
        truth_views: Some(truth_views(vehicle)),
        other_views: OtherViews::new(),
        sources: Vec::new(),
        encoding,
        // A run's recorder knows its vehicle: the topics its kind does not have (a battery,
        // a reference) are not waited for; an attached one records whatever it finds.
        skip: |t: Topic| {
            t == Topic::Health(ServiceId::Recorder)
                || (!bridge && t == Topic::Health(ServiceId::Bridge))
                || (!mavlink
                    && matches!(t, Topic::MavlinkFrames | Topic::Health(ServiceId::Mavlink)))
                || (!mavlink && !requests && t == Topic::CommanderRequest)
                || (!commander
                    && matches!(
                        t,
                        Topic::CommanderDecision | Topic::CommanderTarget | Topic::CommanderParam
                    ))
                || (!guidance
                    && matches!(t, Topic::GuidancePlan | Topic::Health(ServiceId::Guidance)))
                || (vehicle.is_some_and(|v| !v.has_topic(t))
                    && !(load_cell && t == Topic::PlantLoadCell))
        },
    };
    ipc_types::visit_topics(&mut topics)?;
    let mut sources = topics.sources;
    out.serve(run_id)?;
    // An attached recorder is an observer: it reports no health (the run's recorder does).
    let mut health = match (until, &bus) {
        (Until::Stopped, Some(bus)) => Some(bus.health(ServiceId::Recorder)?),
        _ => None,
    };
    if let Some(h) = &mut health {
        h.counters().inputs_expected = sources.len() as u32 + live_clients;
        h.set_state(service_state::READY)?;
    }
    let mut goals = match (goals, &bus, out.live().is_some()) {
        (true, Some(bus), true) => Some(crate::goals::Goals::new(bus)?),
        _ => None,
    };
    let mut last_report = Instant::now();
    let mut last_connected = 0;
    let mut end = runtime::RunEnd::default();
    while !stop.is_set() {
        // sources[0] is plant/truth.
        if until == Until::RunEnds && end.ended(sources[0].publishers() > 0) {
            break;
        }
        std::thread::sleep(DRAIN_PERIOD);
        let t0 = runtime::clock::monotonic_ns();
        let mut n = 0;
        for s in &mut sources {
            n += s.drain(&mut out)?;
        }
        out.broadcast_time();
        if let (Some(g), Some(live)) = (&mut goals, out.live()) {
            g.step(live, out.time_ns)?;
        }
        let connected = sources.iter().filter(|s| s.connected()).count() as u32
            + (out.live_subscribed() as u32).min(live_clients);
        let Some(h) = &mut health else { continue };
        let c = h.counters();
        c.inputs_connected = connected;
        c.extra = out.gaps();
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
        s.drain(&mut out)?;
    }
    out.broadcast_time();
    let gaps = out.gaps();
    let mut live = out.finish()?;
    if let (Some(l), Some(g)) = (&mut live, goals) {
        l.goals = Some(g.report);
    }
    if let Some(h) = &mut health {
        h.counters().extra = gaps;
        h.finish()?;
    }
    Ok(live)
}
