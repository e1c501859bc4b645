//! The recorder's iceoryx2 wiring and loop.
//!
//! It subscribes to every topic of the run (without wakeups: it drains all of them every
//! [`DRAIN_PERIOD`], so it adds no wakeup to any publisher's path), connects to each
//! publisher as it appears, and writes every message into the sink. Its `health/recorder` reports how many
//! topics are connected, so the launcher starts simulated time only once all are.

use crate::live::{Live, LiveBuilder, LiveReport};
use crate::sink::{Schema, Sink};
use anyhow::Result;
use iceoryx2::prelude::ZeroCopySend;
use ipc_types::{Payload, Plan, Reference, ServiceId, Topic, TopicVisitor, Truth, service_state};
use runtime::{Bus, Message, StopFlag, Sub, WaitMode};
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

/// A derived channel: another message computed from each recorded one, written as JSON into
/// the buffer (false: none for this one).
type Derive<T> = Box<dyn Fn(&T, &mut Vec<u8>) -> bool>;

/// `derive` as a [`Derive`]: its message, typed, serialized straight into the buffer.
fn json_view<T, V: Serialize>(derive: impl Fn(&T) -> Option<V> + 'static) -> Derive<T> {
    Box::new(move |m, buf| {
        derive(m).is_some_and(|v| {
            buf.clear();
            serde_json::to_writer(&mut *buf, &v).is_ok()
        })
    })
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

/// Where a recorded topic's messages come from: the run's shared memory, or Zenoh (a run on
/// another host, through its bridge).
pub(crate) trait Feed<T> {
    /// Calls `f` on the next message, if there is one; returns whether there was.
    fn next(&mut self, f: &mut dyn FnMut(&T) -> Result<()>) -> Result<bool>;
    /// Publishers the topic has now (Zenoh: 1 while samples come).
    fn publishers(&self) -> usize;
}

impl<T: Message> Feed<T> for Sub<T> {
    fn next(&mut self, f: &mut dyn FnMut(&T) -> Result<()>) -> Result<bool> {
        // Each message written from where it lies in shared memory.
        match self.with_next(|m: &T| f(m))? {
            Some(r) => r.map(|()| true),
            None => Ok(false),
        }
    }

    fn publishers(&self) -> usize {
        Sub::publishers(self)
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

/// Foxglove's `Time`.
#[derive(Serialize)]
struct Time {
    sec: u64,
    nsec: u64,
}

impl Time {
    fn of(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: ns % 1_000_000_000,
        }
    }
}

#[derive(Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

/// Foxglove's `FrameTransform`.
#[derive(Serialize)]
struct FrameTransform {
    timestamp: Time,
    parent_frame_id: &'static str,
    child_frame_id: &'static str,
    translation: Vector3,
    rotation: Quaternion,
}

/// `foxglove.FrameTransform` of the body in the world frame, at 100 Hz of simulated time.
fn frame_transform(t: &Truth) -> Option<FrameTransform> {
    let ns = t.header.sim_time_ns;
    if !ns.is_multiple_of(10_000_000) {
        return None;
    }
    let (p, q) = (t.pos_g_m, t.quat_gb);
    Some(FrameTransform {
        timestamp: Time::of(ns),
        parent_frame_id: "world",
        child_frame_id: "base_link",
        translation: Vector3 {
            x: p[0],
            y: p[1],
            z: p[2],
        },
        rotation: Quaternion {
            x: q[1],
            y: q[2],
            z: q[3],
            w: q[0],
        },
    })
}

/// The rotors' spin rates and thrusts with their bounds, for a plot (JSON, 100 Hz).
#[derive(Serialize)]
struct RotorSpin {
    timestamp: Time,
    spin_radps: [f64; 4],
    spin_min_radps: f64,
    spin_max_radps: f64,
    thrust_n: [f64; 4],
    thrust_min_n: f64,
    thrust_max_n: f64,
}

fn rotor_spin(v: &scenario::VehicleConfig, t: &Truth) -> Option<RotorSpin> {
    let ns = t.header.sim_time_ns;
    if !ns.is_multiple_of(10_000_000) {
        return None;
    }
    let l = v.rotor_limits();
    Some(RotorSpin {
        timestamp: Time::of(ns),
        spin_radps: t.spin_radps,
        spin_min_radps: l.spin_radps.0,
        spin_max_radps: l.spin_radps.1,
        thrust_n: t.rotor_thrust_n,
        thrust_min_n: l.thrust_n.0,
        thrust_max_n: l.thrust_n.1,
    })
}

/// A derived channel: topic, schema name, schema, function.
type Derived<T> = (&'static str, &'static str, serde_json::Value, Derive<T>);

/// The 3D views derived from `plant/truth`: the body pose (`/tf`), and when the vehicle is
/// known, the rotor thrust vectors (`/rotors`).
fn truth_views(vehicle: Option<scenario::VehicleConfig>) -> Vec<Derived<Truth>> {
    let mut v: Vec<Derived<Truth>> = vec![(
        "/tf",
        "foxglove.FrameTransform",
        crate::schema::frame_transform_schema(),
        json_view(frame_transform),
    )];
    if let Some(p) = vehicle {
        v.push((
            "/rotors/spin",
            "flightstack.RotorSpin",
            crate::schema::rotor_spin_schema(),
            json_view(move |t: &Truth| rotor_spin(&p, t)),
        ));
        v.push((
            "/rotors",
            "foxglove.SceneUpdate",
            crate::schema::scene_update_schema(),
            json_view(move |t: &Truth| rotor_arrows(&p, t)),
        ));
    }
    v
}

#[derive(Serialize)]
struct Pose {
    position: Vector3,
    orientation: Quaternion,
}

#[derive(Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

/// Foxglove's `ArrowPrimitive`.
#[derive(Serialize)]
struct Arrow {
    pose: Pose,
    shaft_length: f64,
    shaft_diameter: f64,
    head_length: f64,
    head_diameter: f64,
    color: Color,
}

/// Foxglove's `SceneEntity`, with arrows only (the other primitive lists empty).
#[derive(Serialize)]
struct SceneEntity {
    timestamp: Time,
    frame_id: &'static str,
    id: &'static str,
    lifetime: Time,
    frame_locked: bool,
    metadata: [(); 0],
    arrows: Vec<Arrow>,
    cubes: [(); 0],
    spheres: [(); 0],
    cylinders: [(); 0],
    lines: Vec<Line>,
    triangles: [(); 0],
    texts: [(); 0],
    models: [(); 0],
}

/// Foxglove's `Point3`.
#[derive(Serialize)]
struct Point3 {
    x: f64,
    y: f64,
    z: f64,
}

/// Foxglove's `LinePrimitive`, a line strip (type 0) with one colour.
#[derive(Serialize)]
struct Line {
    r#type: u32,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Point3>,
    color: Color,
    colors: [(); 0],
    indices: [(); 0],
}

/// Foxglove's `SceneUpdate`.
#[derive(Serialize)]
struct SceneUpdate {
    deletions: [(); 0],
    entities: [SceneEntity; 1],
}

/// `foxglove.SceneUpdate` with one arrow per rotor in the body frame, at 100 Hz: from the arm
/// tip along the thrust, 0.3 m long at hover thrust.
fn rotor_arrows(v: &scenario::VehicleConfig, t: &Truth) -> Option<SceneUpdate> {
    let ns = t.header.sim_time_ns;
    if !ns.is_multiple_of(10_000_000) {
        return None;
    }
    let hover = v.hover_thrust_per_rotor_n();
    let arrows = v
        .rotor_thrusts(t)
        .into_iter()
        .map(|r| {
            let f = vehicle::Vector3::from(r.force_n);
            let at = r.at_m;
            let q = nalgebra::UnitQuaternion::rotation_between(&vehicle::Vector3::x(), &f)
                .unwrap_or_else(|| {
                    nalgebra::UnitQuaternion::from_axis_angle(
                        &vehicle::Vector3::z_axis(),
                        std::f64::consts::PI,
                    )
                });
            Arrow {
                pose: Pose {
                    position: Vector3 {
                        x: at[0],
                        y: at[1],
                        z: at[2],
                    },
                    orientation: Quaternion {
                        x: q.i,
                        y: q.j,
                        z: q.k,
                        w: q.w,
                    },
                },
                shaft_length: 0.3 * f.norm() / hover,
                shaft_diameter: 0.015,
                head_length: 0.04,
                head_diameter: 0.035,
                color: Color {
                    r: 1.0,
                    g: 0.4,
                    b: 0.0,
                    a: 1.0,
                },
            }
        })
        .collect();
    Some(SceneUpdate {
        deletions: [],
        entities: [SceneEntity {
            timestamp: Time::of(ns),
            frame_id: "base_link",
            id: "rotor-thrust",
            lifetime: Time { sec: 0, nsec: 0 },
            frame_locked: true,
            metadata: [],
            arrows,
            cubes: [],
            spheres: [],
            cylinders: [],
            lines: Vec::new(),
            triangles: [],
            texts: [],
            models: [],
        }],
    })
}

/// One entity of a `foxglove.SceneUpdate` in the world frame: a line strip through
/// `points`, in `color`.
fn world_path(ns: u64, id: &'static str, points: Vec<Point3>, color: Color) -> SceneUpdate {
    let identity = Pose {
        position: Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
    };
    SceneUpdate {
        deletions: [],
        entities: [SceneEntity {
            timestamp: Time::of(ns),
            frame_id: "world",
            id,
            lifetime: Time { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: [],
            arrows: Vec::new(),
            cubes: [],
            spheres: [],
            cylinders: [],
            lines: vec![Line {
                r#type: 0,
                pose: identity,
                thickness: 0.02,
                scale_invariant: false,
                points,
                color,
                colors: [],
                indices: [],
            }],
            triangles: [],
            texts: [],
            models: [],
        }],
    }
}

/// The plan's predicted positions r_j (x_pred rows 0-2) as a path, at each plan.
fn plan_path(p: &Plan) -> Option<SceneUpdate> {
    let n = (p.horizon as usize).min(p.x_pred.len());
    if n == 0 {
        return None;
    }
    let points = p.x_pred[..n]
        .iter()
        .map(|x| Point3 {
            x: x[0],
            y: x[1],
            z: x[2],
        })
        .collect();
    let green = Color {
        r: 0.1,
        g: 0.8,
        b: 0.2,
        a: 1.0,
    };
    Some(world_path(p.header.sim_time_ns, "plan", points, green))
}

/// The reference position (seed 002's trajectories) as a short path: from where it is to
/// where its velocity takes it in 0.2 s, at 100 Hz.
fn reference_path(r: &Reference) -> Option<SceneUpdate> {
    let ns = r.header.sim_time_ns;
    if !ns.is_multiple_of(10_000_000) {
        return None;
    }
    let (p, v) = (r.pos_g_m, r.vel_g_mps);
    let points = [0.0, 0.2]
        .into_iter()
        .map(|dt| Point3 {
            x: p[0] + v[0] * dt,
            y: p[1] + v[1] * dt,
            z: p[2] + v[2] * dt,
        })
        .collect();
    let blue = Color {
        r: 0.2,
        g: 0.4,
        b: 1.0,
        a: 1.0,
    };
    Some(world_path(ns, "reference", points, blue))
}

/// The views derived from the other topics: the plan's path, the reference's.
struct OtherViews {
    plan: Option<Vec<Derived<Plan>>>,
    reference: Option<Vec<Derived<Reference>>>,
}

impl OtherViews {
    fn new() -> Self {
        let scene = || crate::schema::scene_update_schema();
        Self {
            plan: Some(vec![(
                "/plan/path",
                "foxglove.SceneUpdate",
                scene(),
                json_view(plan_path),
            )]),
            reference: Some(vec![(
                "/reference/path",
                "foxglove.SceneUpdate",
                scene(),
                json_view(reference_path),
            )]),
        }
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
    /// How the recording ends.
    pub until: Until,
    /// The run has a bridge (`health/bridge`).
    pub bridge: bool,
    /// How the wire types are encoded.
    pub encoding: Encoding,
    /// Live clients (subscribed to something) to wait for before the health says every
    /// input is connected: the launcher starts simulated time only then.
    pub live_clients: u32,
    /// Record from Zenoh (the run's bridge on another host) instead of shared memory: the
    /// endpoints to connect to (empty: shared memory).
    pub zenoh: Vec<String>,
}

/// Records run `run_id` into `out` (the file, the live view); returns what the live view
/// served.
pub fn record(run_id: &str, mut out: Outputs, o: Options) -> Result<Option<LiveReport>> {
    let Options {
        guidance,
        bridge,
        vehicle,
        until,
        encoding,
        live_clients,
        zenoh,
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
                || (!guidance
                    && matches!(t, Topic::GuidancePlan | Topic::Health(ServiceId::Guidance)))
                || vehicle.is_some_and(|v| !v.has_topic(t))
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
    let live = out.finish()?;
    if let Some(h) = &mut health {
        h.counters().extra = gaps;
        h.finish()?;
    }
    Ok(live)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At hover every arrow starts at its arm tip, points straight up, 0.3 m long.
    #[test]
    fn rotor_arrows_at_hover_point_up() {
        let p = vehicle::tilt_quad::VehicleParams::paper();
        let v = scenario::VehicleConfig::TiltQuad(scenario::TiltQuadConfig {
            params: p,
            actuator_limits: true,
        });
        let w = p.hover_spin_radps();
        let t = Truth {
            spin_radps: [w; 4],
            ..Truth::default()
        };
        let scene =
            serde_json::to_value(rotor_arrows(&v, &t).expect("at a 10 ms instant")).expect("JSON");
        let arrows = scene["entities"][0]["arrows"].as_array().expect("arrows");
        assert_eq!(arrows.len(), 4);
        for (k, a) in arrows.iter().enumerate() {
            let o = &a["pose"]["orientation"];
            let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                o["w"].as_f64().unwrap_or(0.0),
                o["x"].as_f64().unwrap_or(0.0),
                o["y"].as_f64().unwrap_or(0.0),
                o["z"].as_f64().unwrap_or(0.0),
            ));
            assert!(
                (q * vehicle::Vector3::x() - vehicle::Vector3::z()).norm() < 1e-9,
                "arrow {k}"
            );
            assert!((a["shaft_length"].as_f64().unwrap_or(0.0) - 0.3).abs() < 1e-9);
            let tip = vehicle::tilt_quad::rotor::arm_vector(&p, k + 1);
            assert!((a["pose"]["position"]["x"].as_f64().unwrap_or(9.0) - tip[0]).abs() < 1e-12);
        }
        let off = Truth {
            header: ipc_types::Header {
                sim_time_ns: 1_000_000,
                ..Default::default()
            },
            ..t
        };
        assert!(rotor_arrows(&v, &off).is_none(), "100 Hz only");
    }
}
