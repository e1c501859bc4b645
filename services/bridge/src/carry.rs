//! The carrying: keys, attachments, the checks on arrival, and the bridge's loop.

use anyhow::{Context, Result};
use ipc_types::{Header, Payload, Topic, TopicVisitor};
use runtime::{Bus, Delivery, Message, Pub, StopFlag, Sub, WaitMode};
use std::time::Duration;
use zenoh::Wait;

pub use crate::report::TopicCount;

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

/// The key of the end notice of run `run_id`: the run's own bridge asks it as it stops, so a
/// service serving the run on another host (which answers) ends too.
pub fn end_key(run_id: &str) -> String {
    format!("flightstack-control/{run_id}/end")
}

/// The key a host serving `service` for runs of other hosts answers offers on.
pub fn offer_key(service: &str) -> String {
    format!("flightstack-control/offer/{service}")
}

/// A run offered to a service on another host: what it needs to serve it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Offer {
    /// The run's id: its keys on Zenoh.
    pub run_id: String,
    /// `lockstep` or `realtime`.
    pub mode: String,
    /// The scenario as the run flies it (its `extends` chain resolved).
    pub scenario: String,
}

/// The simulated time of the run as the bridge sees it, the link's state, and the plan
/// delays: what the topics share.
#[derive(Default)]
struct Shared {
    /// The newest simulated time carried (ns).
    clock_ns: u64,
    /// The link's extra delay (a `link-delay` fault).
    delay: Duration,
    /// Wall publish time of each exported estimate, by its source time: a plan imported for
    /// it tells how long the estimate took to come back as a plan.
    estimate_wall_ns: std::collections::BTreeMap<u64, u64>,
    /// Per imported plan: (estimate published to plan back here, the solve's own share),
    /// wall ns.
    plan_delays: Vec<(u64, u64)>,
    /// Samples imported since the link last opened.
    imported_since_open: u64,
}

/// One topic the bridge carries.
trait Carry {
    /// Declares its Zenoh side on `session`.
    fn attach(&mut self, session: &zenoh::Session, zenoh_run: &str) -> Result<()>;
    /// Drops its Zenoh side (the link is cut).
    fn detach(&mut self);
    /// Moves what is queued (and what a delay has held long enough); returns the messages
    /// moved.
    fn pump(&mut self, shared: &mut Shared) -> Result<u64>;
    /// Waits for the topic's event (export), at most `timeout`.
    fn wait(&self, timeout: Duration) -> Result<bool>;
    /// Whether a subscriber on Zenoh matches (export).
    fn matched(&self) -> bool;
    fn count(&self) -> TopicCount;
}

/// A sample held by a link delay: when it goes, its payload, its attachment.
type Held = std::collections::VecDeque<(u64, Vec<u8>, Vec<u8>)>;

struct Export<T: Message + Payload> {
    topic: Topic,
    sub: Sub<T>,
    /// Sent once per this period of simulated time (ns), from `next_ns` on.
    every: Option<u64>,
    next_ns: u64,
    /// Held until a subscriber on Zenoh matches (a run that waits for its subscribers: what
    /// its services publish before simulated time starts, READY, reaches them too).
    hold: bool,
    publisher: Option<zenoh::pubsub::Publisher<'static>>,
    held: Held,
    count: TopicCount,
}

impl<T: Message + Payload> Export<T> {
    fn put(&self, payload: Vec<u8>, attachment: Vec<u8>) -> Result<()> {
        if let Some(p) = &self.publisher {
            p.put(payload)
                .attachment(attachment)
                .wait()
                .map_err(|e| anyhow::anyhow!("zenoh put on {}: {e}", self.topic.path()))?;
        }
        Ok(())
    }
}

impl<T: Message + Payload> Carry for Export<T> {
    fn attach(&mut self, session: &zenoh::Session, zenoh_run: &str) -> Result<()> {
        let k = key(zenoh_run, self.topic);
        self.publisher = Some(
            session
                .declare_publisher(k.clone())
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .wait()
                .map_err(|e| anyhow::anyhow!("declaring {k}: {e}"))?,
        );
        Ok(())
    }

    fn detach(&mut self) {
        self.count.lost_while_cut += self.held.len() as u64;
        self.held.clear();
        self.publisher = None;
    }

    fn pump(&mut self, shared: &mut Shared) -> Result<u64> {
        let mut n = 0;
        let now = runtime::clock::monotonic_ns();
        while let Some(m) = self.sub.try_recv()? {
            let h = *m.header();
            shared.clock_ns = shared.clock_ns.max(h.sim_time_ns);
            if let Some(p) = self.every {
                if h.sim_time_ns < self.next_ns {
                    continue;
                }
                self.next_ns = (h.sim_time_ns / p + 1) * p;
            }
            if self.publisher.is_none() {
                self.count.lost_while_cut += 1;
                continue;
            }
            if self.topic == Topic::EstimatorState {
                shared
                    .estimate_wall_ns
                    .insert(h.source_sim_time_ns, h.wall_publish_ns);
                // Two seconds of estimates are plenty to meet their plans.
                while shared.estimate_wall_ns.len() > 2000 {
                    shared.estimate_wall_ns.pop_first();
                }
            }
            let (payload, attachment) = (m.wire_bytes().to_vec(), Attachment::of(&m).encode());
            if self.hold {
                self.held.push_back((0, payload, attachment));
            } else if shared.delay.is_zero() && self.held.is_empty() {
                self.put(payload, attachment)?;
                n += 1;
            } else {
                self.held
                    .push_back((now + shared.delay.as_nanos() as u64, payload, attachment));
            }
        }
        if self.hold && self.matched() {
            self.hold = false;
        }
        while !self.hold && self.held.front().is_some_and(|(t, _, _)| *t <= now) {
            if let Some((_, payload, attachment)) = self.held.pop_front() {
                self.put(payload, attachment)?;
                n += 1;
            }
        }
        self.count.carried += n;
        Ok(n)
    }

    fn wait(&self, timeout: Duration) -> Result<bool> {
        Ok(self.sub.wait(timeout)?)
    }

    fn matched(&self) -> bool {
        self.publisher
            .as_ref()
            .and_then(|p| p.matching_status().wait().ok())
            .is_some_and(|m| m.matching())
    }

    fn count(&self) -> TopicCount {
        self.count.clone()
    }
}

type ZenohSub =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

struct Import<T: Payload> {
    topic: Topic,
    sub: Option<ZenohSub>,
    /// A sample [`Carry::wait`] took off the channel.
    waited: std::cell::Cell<Option<zenoh::sample::Sample>>,
    publisher: Pub<T>,
    held: std::collections::VecDeque<(u64, T)>,
    count: TopicCount,
}

impl<T: Payload> Import<T> {
    fn publish(&mut self, m: &T, shared: &mut Shared) -> Result<()> {
        let h = m.header();
        shared.clock_ns = shared.clock_ns.max(h.sim_time_ns);
        shared.imported_since_open += 1;
        if self.topic == Topic::GuidancePlan
            && let Some(w) = shared.estimate_wall_ns.get(&h.source_sim_time_ns)
            && m.wire_bytes().len() == size_of::<ipc_types::Plan>()
        {
            let plan: ipc_types::Plan = bytemuck::pod_read_unaligned(m.wire_bytes());
            shared.plan_delays.push((
                runtime::clock::monotonic_ns().saturating_sub(*w),
                plan.solve_ns,
            ));
        }
        self.publisher.republish(m)?;
        self.count.carried += 1;
        Ok(())
    }
}

impl<T: Payload> Carry for Import<T> {
    fn attach(&mut self, session: &zenoh::Session, zenoh_run: &str) -> Result<()> {
        let k = key(zenoh_run, self.topic);
        self.sub = Some(
            session
                .declare_subscriber(k.clone())
                .wait()
                .map_err(|e| anyhow::anyhow!("subscribing to {k}: {e}"))?,
        );
        Ok(())
    }

    fn detach(&mut self) {
        self.sub = None;
        self.waited.set(None);
        self.held.clear();
    }

    fn pump(&mut self, shared: &mut Shared) -> Result<u64> {
        let before = self.count.carried;
        let now = runtime::clock::monotonic_ns();
        while let Some(sample) = self
            .waited
            .take()
            .or_else(|| self.sub.as_ref().and_then(|s| s.try_recv().ok().flatten()))
        {
            let payload = sample.payload().to_bytes();
            let attachment = sample.attachment().map(|a| a.to_bytes());
            match accept::<T>(self.topic, &payload, attachment.as_deref()) {
                Ok((m, _)) if shared.delay.is_zero() && self.held.is_empty() => {
                    self.publish(&m, shared)?;
                }
                Ok((m, _)) => self
                    .held
                    .push_back((now + shared.delay.as_nanos() as u64, m)),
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
        while self.held.front().is_some_and(|(t, _)| *t <= now) {
            if let Some((_, m)) = self.held.pop_front() {
                self.publish(&m, shared)?;
            }
        }
        Ok(self.count.carried - before)
    }

    fn wait(&self, timeout: Duration) -> Result<bool> {
        let Some(sub) = &self.sub else {
            std::thread::sleep(timeout);
            return Ok(false);
        };
        let got = sub
            .recv_timeout(timeout)
            .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?;
        let woken = got.is_some();
        self.waited.set(got);
        Ok(woken)
    }

    fn matched(&self) -> bool {
        true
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
    /// Exported topics sent only once per period (ns) of simulated time: the first message
    /// at or after each multiple of it (`estimator/state` to an offboard guidance, which
    /// takes one state per sampling instant: a hundredth of the 1 kHz stream).
    pub every: Vec<(Topic, u64)>,
    /// Exported messages wait for a subscriber on Zenoh (`wait-for-subscribers`).
    pub hold_until_matched: bool,
}

impl Routes {
    /// Refuses a topic both exported and imported, and a bridge with nothing to carry.
    pub fn check(&self) -> Result<()> {
        anyhow::ensure!(self.carries_any(), "the bridge has no topic to carry");
        self.check_ways()
    }

    /// Whether a topic is exported or imported.
    pub fn carries_any(&self) -> bool {
        !self.export.is_empty() || !self.import.is_empty()
    }

    /// Refuses a topic both exported and imported.
    pub fn check_ways(&self) -> Result<()> {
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
                    Topic::paths_list()
                )
            })
        })
        .collect()
}

struct Build<'a> {
    bus: &'a Bus,
    plan: &'a Routes,
    delivery: Delivery,
    carries: Vec<Box<dyn Carry>>,
}

impl TopicVisitor for Build<'_> {
    type Error = anyhow::Error;

    fn visit<T: Payload>(&mut self, topic: Topic) -> Result<()> {
        if self.plan.export.contains(&topic) {
            self.carries.push(Box::new(Export::<T> {
                topic,
                sub: self.bus.subscriber::<T>(topic)?,
                every: self
                    .plan
                    .every
                    .iter()
                    .find(|e| e.0 == topic)
                    .map(|e| e.1.max(1)),
                next_ns: 0,
                hold: self.plan.hold_until_matched,
                publisher: None,
                held: Held::new(),
                count: TopicCount {
                    topic: topic.path(),
                    direction: "export".into(),
                    ..TopicCount::default()
                },
            }));
        }
        if self.plan.import.contains(&topic) {
            self.carries.push(import(self.bus, topic, self.delivery)?);
        }
        Ok(())
    }
}

/// The importer of `topic`, of its payload type from the topic table.
fn import(bus: &Bus, topic: Topic, delivery: Delivery) -> Result<Box<dyn Carry>> {
    struct Make<'a> {
        bus: &'a Bus,
        topic: Topic,
        delivery: Delivery,
        made: Option<Box<dyn Carry>>,
    }
    impl ipc_types::TopicVisitor for Make<'_> {
        type Error = anyhow::Error;
        fn visit<T: Payload>(&mut self, topic: Topic) -> Result<()> {
            if topic == self.topic {
                self.made = Some(Box::new(Import::<T> {
                    topic,
                    sub: None,
                    waited: std::cell::Cell::new(None),
                    publisher: self.bus.publisher::<T>(topic, self.delivery)?,
                    held: std::collections::VecDeque::new(),
                    count: TopicCount {
                        topic: topic.path(),
                        direction: "import".into(),
                        ..TopicCount::default()
                    },
                }));
            }
            Ok(())
        }
    }
    let mut m = Make {
        bus,
        topic,
        delivery,
        made: None,
    };
    ipc_types::visit_topics(&mut m)?;
    m.made
        .with_context(|| format!("{} is not a topic of the table", topic.path()))
}

/// A bridge: the topics of `routes` between the run on `bus` and Zenoh, where the run's keys
/// are `flightstack/<zenoh_run>/...` (the same id as the bus's, except for a host serving
/// another's run, whose shared memory has a name of its own).
pub struct Bridge {
    zenoh_run: String,
    link: Link,
    carries: Vec<Box<dyn Carry>>,
    session: Option<zenoh::Session>,
    /// The session is the bridge's own (opened on its link), closed with it.
    owned: bool,
    shared: Shared,
}

impl Bridge {
    /// Subscribes and creates the publishers on `bus`; the Zenoh side opens with
    /// [`Bridge::open`] (or [`Bridge::attach`], on a session of the caller's).
    /// No topic to carry is a bridge that carries none (a run's bridge that is on ROS 2
    /// alone); [`Routes::check`] refuses it where that is an error.
    pub fn new(bus: &Bus, zenoh_run: &str, routes: &Routes, delivery: Delivery) -> Result<Self> {
        routes.check_ways()?;
        let mut b = Build {
            bus,
            plan: routes,
            delivery,
            carries: Vec::new(),
        };
        ipc_types::visit_topics(&mut b)?;
        Ok(Self {
            zenoh_run: zenoh_run.into(),
            link: routes.link.clone(),
            carries: b.carries,
            session: None,
            owned: false,
            shared: Shared::default(),
        })
    }

    /// Opens a session on the routes' link and declares every topic's Zenoh side.
    pub fn open(&mut self) -> Result<()> {
        let session = self.link.open()?;
        self.attach(session)?;
        self.owned = true;
        Ok(())
    }

    /// Declares every topic's Zenoh side on `session`, a session of the caller's (left open
    /// when the bridge closes).
    pub fn attach(&mut self, session: zenoh::Session) -> Result<()> {
        self.owned = false;
        for c in &mut self.carries {
            c.attach(&session, &self.zenoh_run)?;
        }
        self.session = Some(session);
        self.shared.imported_since_open = 0;
        Ok(())
    }

    /// The session, while the link is open.
    pub fn session(&self) -> Option<&zenoh::Session> {
        self.session.as_ref()
    }

    /// Cuts the link: every topic's Zenoh side dropped, the session closed (when it is the
    /// bridge's own).
    pub fn cut(&mut self) -> Result<()> {
        for c in &mut self.carries {
            c.detach();
        }
        if let Some(s) = self.session.take()
            && self.owned
        {
            s.close()
                .wait()
                .map_err(|e| anyhow::anyhow!("closing the zenoh session: {e}"))?;
        }
        Ok(())
    }

    /// Sets the link's extra delay, each way.
    pub fn set_delay(&mut self, d: Duration) {
        self.shared.delay = d;
    }

    /// Waits for the first topic's message at most `timeout` (its iceoryx2 event, or its
    /// Zenoh sample), then moves what every topic has queued; returns the messages moved.
    pub fn step(&mut self, timeout: Duration) -> Result<u64> {
        if let Some(c) = self.carries.first() {
            c.wait(timeout)?;
        }
        self.pump()
    }

    /// Whether the bridge carries a topic.
    pub fn carries_any(&self) -> bool {
        !self.carries.is_empty()
    }

    /// Moves what every topic has queued.
    pub fn pump(&mut self) -> Result<u64> {
        let mut n = 0;
        for c in &mut self.carries {
            n += c.pump(&mut self.shared)?;
        }
        Ok(n)
    }

    /// The newest simulated time the bridge has carried (ns).
    pub fn clock_ns(&self) -> u64 {
        self.shared.clock_ns
    }

    /// Samples imported since the link last opened.
    pub fn imported_since_open(&self) -> u64 {
        self.shared.imported_since_open
    }

    /// Exported topics with a subscriber on Zenoh, and exported topics.
    pub fn matched(&self) -> (u32, u32) {
        let mut n = (0, 0);
        for c in &self.carries {
            if c.count().direction == "export" {
                n.1 += 1;
                n.0 += u32::from(c.matched());
            }
        }
        n
    }

    /// What each topic carried so far.
    pub fn counts(&self) -> Vec<TopicCount> {
        self.carries.iter().map(|c| c.count()).collect()
    }

    /// Per imported plan: (its estimate's publication to the plan back here, the solve's
    /// share), wall ns.
    pub fn plan_delays(&self) -> &[(u64, u64)] {
        &self.shared.plan_delays
    }

    /// Moves what is left, tells the services serving the run on other hosts that it is
    /// over (`end`: a query they answer, so the notice is known to have arrived before the
    /// session closes), and closes the session.
    pub fn close(mut self, end: bool) -> Result<Vec<TopicCount>> {
        self.pump()?;
        if let (true, Some(s)) = (end, &self.session) {
            match s
                .get(end_key(&self.zenoh_run))
                .timeout(Duration::from_secs(2))
                .wait()
            {
                Ok(replies) => {
                    let answered = std::iter::from_fn(|| replies.recv().ok()).count();
                    if answered == 0 {
                        tracing::warn!("bridge: no remote service answered the run's end");
                    }
                }
                Err(e) => tracing::warn!("bridge: telling the run's end: {e}"),
            }
        }
        let counts = self.counts();
        self.cut()?;
        Ok(counts)
    }
}

/// Runs a bridge for run `run_id` until SIGINT or SIGTERM, or (`until_run_ends`) until the
/// run's plant has been gone for half a second; returns what it carried.
pub fn run(run_id: &str, plan: &Routes, until_run_ends: bool) -> Result<Vec<TopicCount>> {
    plan.check()?;
    let stop = StopFlag::install()?;
    // Blocking waits whose timeouts the process's waker keeps (iceoryx2's own timed wait
    // spins: 61% of a core for two 1 kHz topics, measured).
    let bus = Bus::new(run_id, "bridge", WaitMode::BlockTimed)?;
    let mut bridge = Bridge::new(&bus, run_id, plan, Delivery::Reliable)?;
    bridge.open()?;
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
        bridge.step(Duration::from_millis(1))?;
        if until_run_ends && end.ended(truth.publishers() > 0) {
            break;
        }
    }
    bridge.close(false)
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
