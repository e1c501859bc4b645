//! The bridge: chosen topics of a run carried between iceoryx2 and Zenoh, both ways.
//!
//! On Zenoh a topic is the key `flightstack/<run-id>/<topic>` (`plant/truth`). Each sample's
//! payload is the message's bytes as they lie in shared memory, unchanged; its attachment
//! ([`Attachment`]) names the wire type (the iceoryx2 type name, version included), its size
//! and carries the message header, so a receiver checks what it got before it looks at the
//! bytes. A sample whose type name or size the receiving side does not know for that topic
//! is refused and counted ([`Refusal`]), never published.
//!
//! Exported topics are sent reliably with congestion control `Block`: a slow link holds the
//! bridge, whose iceoryx2 queue then holds the publisher (lockstep delivery is reliable), so
//! nothing is lost on the way; in realtime the flight's publishers do not wait for the
//! bridge (they drop to a full queue), and the losses show as sequence gaps downstream.

use anyhow::{Context, Result};
use ipc_types::{
    Actuators, Battery, Check, Esc, EstimatedState, Event, Health, Hops, Imu, Mocap, Range,
    Reference, RunControl, Setpoint, Truth, Wrench,
};
use ipc_types::{Header, Payload, Topic, TopicVisitor};
use runtime::corrupt::Corruptible;
use runtime::{Bus, Delivery, Message, Pub, StopFlag, Sub, WaitMode};
use std::time::Duration;
use zenoh::Wait;

/// The key of `topic` of run `run_id` on Zenoh.
pub fn key(run_id: &str, topic: Topic) -> String {
    format!("flightstack/{run_id}/{}", topic.path())
}

/// The key expression of every topic of run `run_id`.
pub fn run_keys(run_id: &str) -> String {
    format!("flightstack/{run_id}/**")
}

/// The topic of a key of run `run_id`.
pub fn topic_of_key(run_id: &str, key: &str) -> Option<Topic> {
    key.strip_prefix(&format!("flightstack/{run_id}/"))
        .and_then(Topic::from_path)
}

/// What travels beside each payload: the wire type and the message header.
#[derive(Debug, Clone, PartialEq)]
pub struct Attachment {
    /// The iceoryx2 type name (`fs.plant.Truth.v2`).
    pub type_name: String,
    /// The payload's size in bytes.
    pub size: u32,
    /// The message's header (sequence number, times).
    pub header: Header,
}

/// The first bytes of an attachment: its format.
const MAGIC: &[u8; 4] = b"FSZ1";

impl Attachment {
    /// The attachment of message `m`.
    pub fn of<T: Payload>(m: &T) -> Self {
        Self {
            type_name: T::wire_name().to_string(),
            size: size_of::<T>() as u32,
            header: *m.header(),
        }
    }

    /// `FSZ1`, the size (u32), the header (32 bytes), the type name's length (u16) and the
    /// name, little-endian.
    pub fn encode(&self) -> Vec<u8> {
        let name = self.type_name.as_bytes();
        let mut b = Vec::with_capacity(4 + 4 + 32 + 2 + name.len());
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&self.size.to_le_bytes());
        b.extend_from_slice(bytemuck::bytes_of(&self.header));
        b.extend_from_slice(&(name.len() as u16).to_le_bytes());
        b.extend_from_slice(name);
        b
    }

    /// The attachment in `b`.
    pub fn decode(b: &[u8]) -> Result<Self, Refusal> {
        let bad = || Refusal::BadAttachment(b.len());
        if b.len() < 42 || &b[..4] != MAGIC {
            return Err(bad());
        }
        let size = u32::from_le_bytes(b[4..8].try_into().map_err(|_| bad())?);
        let header: Header = bytemuck::pod_read_unaligned(&b[8..40]);
        let n = u16::from_le_bytes(b[40..42].try_into().map_err(|_| bad())?) as usize;
        let name = b.get(42..42 + n).ok_or_else(bad)?;
        let type_name = std::str::from_utf8(name).map_err(|_| bad())?.to_string();
        Ok(Self {
            type_name,
            size,
            header,
        })
    }
}

/// Why a sample from Zenoh was not published.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// No attachment.
    #[error("no attachment (not a flightstack sample)")]
    NoAttachment,
    /// An attachment that is not ours, or cut.
    #[error("an attachment of {0} bytes that is not a flightstack one")]
    BadAttachment(usize),
    /// The key names no topic of the run.
    #[error("key {0} names no topic of the stack")]
    UnknownTopic(String),
    /// Another type than the topic's.
    #[error("{topic} carries {expected}, not {got}")]
    WrongType {
        /// The topic.
        topic: String,
        /// Its type here.
        expected: &'static str,
        /// What came.
        got: String,
    },
    /// The size differs from the type's, or the payload's from the attachment's.
    #[error("{topic}: {got} bytes, not the {expected} of {type_name}")]
    WrongSize {
        /// The topic.
        topic: String,
        /// The type.
        type_name: &'static str,
        /// Its size here.
        expected: usize,
        /// What came.
        got: usize,
    },
}

/// Checks a sample of `topic` against `T`, and gives its message.
pub fn accept<T: Payload>(
    topic: Topic,
    payload: &[u8],
    attachment: Option<&[u8]>,
) -> Result<(T, Attachment), Refusal> {
    let a = Attachment::decode(attachment.ok_or(Refusal::NoAttachment)?)?;
    if a.type_name != T::wire_name() {
        return Err(Refusal::WrongType {
            topic: topic.path(),
            expected: T::wire_name(),
            got: a.type_name,
        });
    }
    for got in [a.size as usize, payload.len()] {
        if got != size_of::<T>() {
            return Err(Refusal::WrongSize {
                topic: topic.path(),
                type_name: T::wire_name(),
                expected: size_of::<T>(),
                got,
            });
        }
    }
    Ok((bytemuck::pod_read_unaligned(payload), a))
}

/// The Zenoh side of a bridge: where it listens and what it connects to.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Link {
    /// Endpoints to listen on (`tcp/127.0.0.1:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
}

impl Link {
    /// A Zenoh session in peer mode on these endpoints only (no multicast scouting: the
    /// stack's links are the ones configured).
    pub fn open(&self) -> Result<zenoh::Session> {
        let mut c = zenoh::Config::default();
        let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        let set = |c: &mut zenoh::Config, k: &str, v: &str| {
            c.insert_json5(k, v)
                .map_err(|e| anyhow::anyhow!("zenoh config {k} = {v}: {e}"))
        };
        set(&mut c, "mode", "\"peer\"")?;
        set(&mut c, "listen/endpoints", &json(&self.listen))?;
        set(&mut c, "connect/endpoints", &json(&self.connect))?;
        set(&mut c, "scouting/multicast/enabled", "false")?;
        zenoh::open(c)
            .wait()
            .map_err(|e| anyhow::anyhow!("opening the zenoh session ({self:?}): {e}"))
    }
}

/// What a bridge carried, per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct TopicCount {
    /// The topic.
    pub topic: String,
    /// `export` or `import`.
    pub direction: String,
    /// Messages carried.
    pub carried: u64,
    /// Samples refused (import only).
    pub refused: u64,
    /// The first refusal, said.
    pub first_refusal: Option<String>,
}

/// One topic the bridge carries.
trait Carry {
    /// Moves what is queued; returns the messages moved.
    fn pump(&mut self) -> Result<u64>;
    /// Waits for the topic's event (export), at most `timeout`.
    fn wait(&self, timeout: Duration) -> Result<bool>;
    fn count(&self) -> TopicCount;
}

struct Export<T: Message + Payload> {
    sub: Sub<T>,
    publisher: zenoh::pubsub::Publisher<'static>,
    count: TopicCount,
}

impl<T: Message + Payload> Carry for Export<T> {
    fn pump(&mut self) -> Result<u64> {
        let mut n = 0;
        while let Some(r) = self.sub.with_next(|m: &T| {
            self.publisher
                .put(m.wire_bytes().to_vec())
                .attachment(Attachment::of(m).encode())
                .wait()
                .map_err(|e| anyhow::anyhow!("zenoh put: {e}"))
        })? {
            r?;
            n += 1;
        }
        self.count.carried += n;
        Ok(n)
    }

    fn wait(&self, timeout: Duration) -> Result<bool> {
        Ok(self.sub.wait(timeout)?)
    }

    fn count(&self) -> TopicCount {
        self.count.clone()
    }
}

struct Import<T: Message + Payload + Corruptible> {
    topic: Topic,
    sub: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    publisher: Pub<T>,
    count: TopicCount,
}

impl<T: Message + Payload + Corruptible> Carry for Import<T> {
    fn pump(&mut self) -> Result<u64> {
        let mut n = 0;
        while let Ok(Some(sample)) = self.sub.try_recv() {
            let payload = sample.payload().to_bytes();
            let attachment = sample.attachment().map(|a| a.to_bytes());
            match accept::<T>(self.topic, &payload, attachment.as_deref()) {
                Ok((m, _)) => {
                    self.publisher.republish(&m)?;
                    n += 1;
                }
                Err(r) => {
                    if self.count.refused == 0 {
                        tracing::warn!("bridge: refused on {}: {r}", self.topic.path());
                    }
                    self.count.refused += 1;
                    self.count
                        .first_refusal
                        .get_or_insert_with(|| r.to_string());
                }
            }
        }
        self.count.carried += n;
        Ok(n)
    }

    fn wait(&self, timeout: Duration) -> Result<bool> {
        std::thread::sleep(timeout);
        Ok(false)
    }

    fn count(&self) -> TopicCount {
        self.count.clone()
    }
}

/// What a bridge carries.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Routes {
    /// Topics from iceoryx2 to Zenoh.
    pub export: Vec<Topic>,
    /// Topics from Zenoh to iceoryx2.
    pub import: Vec<Topic>,
    /// The Zenoh side.
    pub link: Link,
}

impl Routes {
    /// Refuses a topic both exported and imported.
    pub fn check(&self) -> Result<()> {
        if let Some(t) = self.export.iter().find(|t| self.import.contains(t)) {
            anyhow::bail!("{} is both exported and imported", t.path());
        }
        Ok(())
    }
}

/// Parses a list of topic paths (`plant/truth,estimator/state`).
pub fn parse_topics(list: &str) -> Result<Vec<Topic>> {
    list.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            Topic::from_path(s).with_context(|| {
                format!(
                    "'{s}' is no topic of the stack (topics: {})",
                    Topic::ALL
                        .iter()
                        .map(|t| t.path())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
        })
        .collect()
}

struct Build<'a> {
    bus: &'a Bus,
    session: &'a zenoh::Session,
    plan: &'a Routes,
    carries: Vec<Box<dyn Carry>>,
}

impl TopicVisitor for Build<'_> {
    type Error = anyhow::Error;

    fn visit<T: Payload>(&mut self, topic: Topic) -> Result<()> {
        let run = self.bus.run_id().to_string();
        if self.plan.export.contains(&topic) {
            let publisher = self
                .session
                .declare_publisher(key(&run, topic))
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring {}: {e}", key(&run, topic)))?;
            self.carries.push(Box::new(Export::<T> {
                sub: self.bus.subscriber::<T>(topic)?,
                publisher,
                count: TopicCount {
                    topic: topic.path(),
                    direction: "export".into(),
                    ..TopicCount::default()
                },
            }));
        }
        if self.plan.import.contains(&topic) {
            self.carries.push(import(self.bus, self.session, topic)?);
        }
        Ok(())
    }
}

/// The importer of `topic`: its publisher needs the wire type's fault injection
/// (`Corruptible`), which the topic table's visitor does not carry, hence the match.
fn import(bus: &Bus, session: &zenoh::Session, topic: Topic) -> Result<Box<dyn Carry>> {
    fn make<T: Message + Payload + Corruptible>(
        bus: &Bus,
        session: &zenoh::Session,
        topic: Topic,
    ) -> Result<Box<dyn Carry>> {
        let k = key(bus.run_id(), topic);
        let sub = session
            .declare_subscriber(k.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to {k}: {e}"))?;
        Ok(Box::new(Import::<T> {
            topic,
            sub,
            publisher: bus.publisher::<T>(topic, Delivery::Reliable)?,
            count: TopicCount {
                topic: topic.path(),
                direction: "import".into(),
                ..TopicCount::default()
            },
        }))
    }
    match topic {
        Topic::PlantTruth => make::<Truth>(bus, session, topic),
        Topic::PlantImu => make::<Imu>(bus, session, topic),
        Topic::PlantMocap => make::<Mocap>(bus, session, topic),
        Topic::PlantRange => make::<Range>(bus, session, topic),
        Topic::PlantEsc => make::<Esc>(bus, session, topic),
        Topic::PlantBattery => make::<Battery>(bus, session, topic),
        Topic::EstimatorHops => make::<Hops>(bus, session, topic),
        Topic::EstimatorState => make::<EstimatedState>(bus, session, topic),
        Topic::CommanderSetpoint => make::<Setpoint>(bus, session, topic),
        Topic::CommanderReference => make::<Reference>(bus, session, topic),
        Topic::CommanderCheck => make::<Check>(bus, session, topic),
        Topic::ControllerWrench => make::<Wrench>(bus, session, topic),
        Topic::MixerActuators => make::<Actuators>(bus, session, topic),
        Topic::LauncherControl => make::<RunControl>(bus, session, topic),
        Topic::GuidancePlan => make::<ipc_types::Plan>(bus, session, topic),
        Topic::LauncherEvents => make::<Event>(bus, session, topic),
        Topic::Health(_) => make::<Health>(bus, session, topic),
    }
}

/// Runs a bridge for run `run_id` until SIGINT or SIGTERM, or (`until_run_ends`) until the
/// run's plant has been gone for half a second; returns what it carried.
pub fn run(run_id: &str, plan: &Routes, until_run_ends: bool) -> Result<Vec<TopicCount>> {
    plan.check()?;
    let stop = StopFlag::install()?;
    let session = plan.link.open()?;
    // Blocking waits whose timeouts the process's waker keeps (iceoryx2's own timed wait
    // spins: 61% of a core for two 1 kHz topics, measured).
    let bus = Bus::new(run_id, "bridge", WaitMode::BlockTimed)?;
    let mut b = Build {
        bus: &bus,
        session: &session,
        plan,
        carries: Vec::new(),
    };
    ipc_types::visit_topics(&mut b)?;
    let mut carries = b.carries;
    anyhow::ensure!(!carries.is_empty(), "the bridge has no topic to carry");
    let truth = bus.subscriber_unwoken::<ipc_types::Truth>(Topic::PlantTruth)?;
    let mut end = runtime::RunEnd::default();
    tracing::info!(
        "bridge: run {run_id}, export {:?}, import {:?}",
        plan.export.iter().map(|t| t.path()).collect::<Vec<_>>(),
        plan.import.iter().map(|t| t.path()).collect::<Vec<_>>()
    );
    while !stop.is_set() {
        // The first topic's event wakes the loop (the 1 kHz topic, listed first), or the
        // waker within 5 ms; every topic is then drained.
        carries[0].wait(Duration::from_millis(1))?;
        for c in &mut carries {
            c.pump()?;
        }
        if until_run_ends && end.ended(truth.publishers() > 0) {
            break;
        }
    }
    for c in &mut carries {
        c.pump()?;
    }
    let counts = carries.iter().map(|c| c.count()).collect();
    drop(carries);
    session
        .close()
        .wait()
        .map_err(|e| anyhow::anyhow!("closing the zenoh session: {e}"))?;
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_attachment_round_trips_and_a_cut_one_is_refused() {
        let m = ipc_types::Truth {
            header: Header {
                seq: 7,
                sim_time_ns: 8_000_000,
                source_sim_time_ns: 8_000_000,
                wall_publish_ns: 99,
            },
            ..Default::default()
        };
        let a = Attachment::of(&m);
        let b = a.encode();
        assert_eq!(Attachment::decode(&b), Ok(a.clone()));
        assert!(matches!(
            Attachment::decode(&b[..20]),
            Err(Refusal::BadAttachment(20))
        ));
        let (got, _) = accept::<ipc_types::Truth>(Topic::PlantTruth, m.wire_bytes(), Some(&b))
            .expect("accepted");
        assert_eq!(got, m);
    }

    #[test]
    fn another_type_or_size_is_refused() {
        let m = ipc_types::Imu::default();
        let b = Attachment::of(&m).encode();
        let r = accept::<ipc_types::Truth>(Topic::PlantTruth, m.wire_bytes(), Some(&b));
        assert!(matches!(r, Err(Refusal::WrongType { .. })), "{r:?}");
        let t = ipc_types::Truth::default();
        let b = Attachment::of(&t).encode();
        let r = accept::<ipc_types::Truth>(Topic::PlantTruth, &t.wire_bytes()[..100], Some(&b));
        assert!(
            matches!(r, Err(Refusal::WrongSize { got: 100, .. })),
            "{r:?}"
        );
        let r = accept::<ipc_types::Truth>(Topic::PlantTruth, t.wire_bytes(), None);
        assert_eq!(r.err(), Some(Refusal::NoAttachment));
    }

    #[test]
    fn keys_name_the_run_and_the_topic() {
        assert_eq!(key("r1", Topic::PlantTruth), "flightstack/r1/plant/truth");
        assert_eq!(
            topic_of_key("r1", "flightstack/r1/estimator/state"),
            Some(Topic::EstimatorState)
        );
        assert_eq!(topic_of_key("r1", "flightstack/r2/plant/truth"), None);
        assert!(parse_topics("plant/truth, nope").is_err());
    }
}
