//! The service runtime shared by every process of the stack.
//!
//! - [`Bus`]: one iceoryx2 node in the run's namespace (its own config prefix, so the run's
//!   shared memory is found and removed by prefix), creating each topic as a
//!   publish-subscribe service paired with an event service of the same name, with one
//!   QoS for every process.
//! - [`Pub`] stamps the header (sequence number, wall clock) and notifies after sending;
//!   [`Sub`] waits on the event and drains it, so a consumer never busy-polls.
//! - [`clock`]: `CLOCK_MONOTONIC` and absolute-deadline sleeps for the 1 kHz realtime loop.
//! - [`StopFlag`]: SIGINT and SIGTERM set a flag that every loop checks.
//! - [`HealthReporter`]: the service's `health/<service>` topic.

pub mod baseline;
pub mod clock;
pub mod corrupt;
pub mod digest;
pub mod error;
pub mod link;
pub mod transport;

/// The iceoryx2 service type every process of the stack uses.
pub type Ipc = transport::Ipc;

/// The command line every service takes from the launcher.
#[derive(Debug, Clone, clap::Parser)]
pub struct ServiceArgs {
    /// The run's id: its namespace on the bus.
    #[arg(long)]
    pub run_id: String,
    /// The scenario file; the service reads its own table of it.
    #[arg(long)]
    pub scenario: std::path::PathBuf,
    /// The run's time mode, overriding the scenario's (`lockstep` or `realtime`): the
    /// launcher always passes the mode it runs in.
    #[arg(long, value_parser = ["lockstep", "realtime"])]
    pub mode: Option<String>,
    /// A restart: the flight is under way (the launcher passes it to a successor).
    #[arg(long)]
    pub successor: bool,
    /// The plant's deadline spin (us) where the scenario sets none: the launcher's default
    /// realtime layout passes it.
    #[arg(long)]
    pub deadline_spin_us: Option<u64>,
    /// Lockstep waits that block (each timeout kept by the process's [`Waker`]) instead of
    /// polling: the launcher passes it with the lockstep layout, where the chain shares one
    /// core under SCHED_FIFO and a poller would starve the process it waits for.
    #[arg(long)]
    pub lockstep_blocks: bool,
}

impl ServiceArgs {
    /// Parses the process's command line (exits with usage on error).
    pub fn from_env() -> Self {
        <Self as clap::Parser>::parse()
    }

    /// Loads and validates the scenario, with the mode of the command line.
    pub fn load_scenario(&self) -> Result<scenario::Scenario> {
        let mut s = scenario::Scenario::load(&self.scenario)?;
        match self.mode.as_deref() {
            Some("realtime") => s.mode = scenario::TimeMode::Realtime,
            Some("lockstep") => s.mode = scenario::TimeMode::Lockstep,
            _ => {}
        }
        if let Some(us) = self.deadline_spin_us
            && s.plant.deadline_spin_us == 0
        {
            if us >= 1000 {
                return Err(Error::Invalid(format!(
                    "--deadline-spin-us must be below the 1000 us tick, got {us}"
                )));
            }
            s.plant.deadline_spin_us = us;
        }
        Ok(s)
    }

    /// How this process waits in the run's time mode `mode`: [`WaitMode::Block`] in
    /// realtime; in lockstep [`WaitMode::BlockTimed`] when the launcher says so
    /// (`--lockstep-blocks`), else [`WaitMode::Poll`].
    pub fn waits(&self, mode: scenario::TimeMode) -> WaitMode {
        match (mode, self.lockstep_blocks) {
            (scenario::TimeMode::Lockstep, true) => WaitMode::BlockTimed,
            (m, _) => m.into(),
        }
    }
}

/// How a [`Sub::wait`] waits for its topic's event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitMode {
    /// iceoryx2's timed wait, which polls (an adaptive spin, yield and sleep loop on
    /// sem_trywait): the fastest wakeup, which lockstep wants, at a third of a core per
    /// waiting process.
    Poll,
    /// Blocks in sem_wait until the notification or a signal: realtime, where a poller
    /// under SCHED_FIFO would starve its core. The timeout is not kept (a consumer that must
    /// wake without its input has a [`spawn_watchdog`]).
    Block,
    /// Blocks as [`WaitMode::Block`], and the timeout is kept to within [`WAKE_PERIOD`]: the
    /// bus's [`Waker`] thread wakes every topic the process waits on each period, with the
    /// event id [`WAKE_EVENT`], which no message carries. Lockstep on the default layout (the
    /// chain on one core under SCHED_FIFO, each hop one switch), where the waits for a late
    /// input, a restarted process or the launcher's command still time out.
    BlockTimed,
}

/// How often a [`Waker`] wakes the waits of its process ([`WaitMode::BlockTimed`]).
pub const WAKE_PERIOD: Duration = Duration::from_millis(5);

/// The event id of a [`Waker`]'s notifications; a message's is 0.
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

/// Logs to stderr through `tracing`, filtered by `RUST_LOG` (default `info`), and keeps
/// iceoryx2's own log at warnings.
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Warn);
}

/// Runs a service's `run`, printing the error chain and exiting non-zero on failure.
pub fn main_with<E: std::fmt::Display>(
    name: &str,
    run: impl FnOnce() -> std::result::Result<(), E>,
) -> std::process::ExitCode {
    init_logging();
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{name}: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

use corrupt::Corruptible;
use error::Context;
pub use error::{Error, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use ipc_types::{Header, Health, ServiceId, Stamped, Topic};
use scenario::faults::{Fault, FaultKind};
use std::fmt::Debug;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// A payload that can travel on the bus.
pub trait Message: Debug + Copy + Default + ZeroCopySend + Stamped + 'static {}
impl<T: Debug + Copy + Default + ZeroCopySend + Stamped + 'static> Message for T {}

/// What a publisher does when a subscriber's queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Wait until there is room: nothing is lost (lockstep).
    Reliable,
    /// Drop the message for that subscriber: a slow consumer never delays the publisher
    /// (realtime).
    BestEffort,
}

/// One iceoryx2 node in a run's namespace.
pub struct Bus {
    run_id: String,
    node: Node<Ipc>,
    faults: Vec<Fault>,
    waits: WaitMode,
    /// The timeouts of a [`WaitMode::BlockTimed`] bus's waits.
    waker: Option<Waker>,
}

impl Bus {
    /// Creates the node `name` of run `run_id`, whose subscribers wait as `waits` says.
    pub fn new(run_id: &str, name: &str, waits: WaitMode) -> Result<Self> {
        ipc_types::validate_run_id(run_id).map_err(Error::Invalid)?;
        let config = run_config(run_id)?;
        let node = NodeBuilder::new()
            .name(&NodeName::new(name).with_context(|| format!("node name '{name}'"))?)
            .config(&config)
            // Signals are ours: a StopFlag that every loop polls between timed waits.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .with_context(|| format!("creating iceoryx2 node '{name}' of run '{run_id}'"))?;
        let waker = match waits {
            WaitMode::BlockTimed => Some(Waker::spawn(run_id, name, *node.id())?),
            WaitMode::Poll | WaitMode::Block => None,
        };
        Ok(Self {
            run_id: run_id.into(),
            node,
            faults: Vec::new(),
            waits,
            waker,
        })
    }

    /// Arms the scenario's topic faults (`topic-drop`, `topic-delay`, `topic-corrupt`) on
    /// the publishers this bus creates from now on: the fault acts in the publishing
    /// process, on the real message, as a faulty link would.
    pub fn arm_faults(&mut self, faults: &[Fault]) {
        self.faults = faults
            .iter()
            .filter(|f| f.topic().is_some())
            .cloned()
            .collect();
    }

    /// Removes the resources of dead nodes of the run (a process that crashed and was
    /// reaped): their ports go, so no publisher keeps waiting on a dead subscriber's full
    /// queue. Returns how many nodes were cleaned.
    pub fn cleanup_dead_nodes(&self) -> usize {
        let state = self.node.try_cleanup_dead_nodes();
        state.cleanups as usize
    }

    /// The run id.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    fn service_name(&self, topic: Topic) -> Result<ServiceName> {
        let name = topic.service_name(&self.run_id);
        ServiceName::new(&name).with_context(|| format!("service name '{name}'"))
    }

    fn pubsub<T: Debug + ZeroCopySend + 'static>(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>> {
        let name = self.service_name(topic)?;
        // SAFETY: `type_name` only returns the type's `#[type_name]` string.
        let wire = unsafe { <T as ZeroCopySend>::type_name() };
        if wire != topic.payload_name() {
            return Err(Error::Invalid(format!(
                "{} carries {}, not {wire} (ipc_types::visit_topics)",
                topic.path(),
                topic.payload_name()
            )));
        }
        self.node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(2)
            .max_subscribers(ipc_types::MAX_SUBSCRIBERS)
            .max_nodes(16)
            .subscriber_max_buffer_size(1024)
            .history_size(topic.history())
            // A full queue is never overwritten: the publisher's Delivery decides.
            .enable_safe_overflow(false)
            .open_or_create()
            .with_context(|| format!("opening publish-subscribe service '{name}'"))
    }

    fn event(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>> {
        let name = self.service_name(topic)?;
        self.node
            .service_builder(&name)
            .event()
            .max_listeners(ipc_types::MAX_LISTENERS)
            // A topic's publishers, a realtime watchdog and the waker of each process that
            // waits on it.
            .max_notifiers(16)
            .max_nodes(16)
            // Two event ids, a message's (0) and a waker's (WAKE_EVENT): a listener's drain
            // swaps one counter per possible id, and iceoryx2's default of 256 ids cost a
            // microsecond or more on every wakeup, a fifth of a lockstep tick.
            .event_id_max_value(WAKE_EVENT)
            .open_or_create()
            .with_context(|| format!("opening event service '{name}'"))
    }

    /// Creates (or opens) both services of a topic without ports: the launcher does this for
    /// every topic before it starts the processes.
    pub fn ensure_topic<T: Debug + ZeroCopySend + 'static>(&self, topic: Topic) -> Result<()> {
        self.pubsub::<T>(topic)?;
        self.event(topic)?;
        Ok(())
    }

    /// Creates (or opens) every topic of the table ([`ipc_types::visit_topics`]).
    pub fn create_all_topics(&self) -> Result<()> {
        struct Create<'a>(&'a Bus);
        impl ipc_types::TopicVisitor for Create<'_> {
            type Error = Error;
            fn visit<T: ipc_types::Payload>(&mut self, topic: Topic) -> Result<()> {
                self.0.ensure_topic::<T>(topic)
            }
        }
        ipc_types::visit_topics(&mut Create(self))
    }

    /// A publisher of `topic`.
    pub fn publisher<T: Message + Corruptible>(
        &self,
        topic: Topic,
        delivery: Delivery,
    ) -> Result<Pub<T>> {
        let strategy = match delivery {
            Delivery::Reliable => BackpressureStrategy::RetryUntilDelivered,
            Delivery::BestEffort => BackpressureStrategy::DiscardData,
        };
        let publisher = self
            .pubsub::<T>(topic)?
            .publisher_builder()
            .backpressure_strategy(strategy)
            .max_loaned_samples(2)
            .create()
            .with_context(|| format!("creating publisher of {}", topic.path()))?;
        let notifier = self
            .event(topic)?
            .notifier_builder()
            .create()
            .with_context(|| format!("creating notifier of {}", topic.path()))?;
        Ok(Pub {
            publisher,
            notifier,
            seq: 0,
            topic,
            faults: self
                .faults
                .iter()
                .filter(|f| f.topic() == Some(topic))
                .cloned()
                .collect(),
            delayed: std::collections::VecDeque::new(),
        })
    }

    /// A subscriber of `topic`, with the topic's queue depth, woken by the topic's event.
    pub fn subscriber<T: Message>(&self, topic: Topic) -> Result<Sub<T>> {
        self.subscriber_with(topic, true)
    }

    /// A subscriber of `topic` that is never woken: a supervisor that drains it on its own
    /// cadence costs the publisher no wakeup per message.
    pub fn subscriber_unwoken<T: Message>(&self, topic: Topic) -> Result<Sub<T>> {
        self.subscriber_with(topic, false)
    }

    fn subscriber_with<T: Message>(&self, topic: Topic, woken: bool) -> Result<Sub<T>> {
        let service = self.pubsub::<T>(topic)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(topic.subscriber_buffer())
            .history_request(topic.history())
            .create()
            .with_context(|| format!("creating subscriber of {}", topic.path()))?;
        let listener = if woken {
            let listener = self
                .event(topic)?
                .listener_builder()
                .create()
                .with_context(|| format!("creating listener of {}", topic.path()))?;
            if let Some(w) = &self.waker {
                w.watch(topic);
            }
            Some(listener)
        } else {
            None
        };
        Ok(Sub {
            subscriber,
            listener,
            topic,
            service,
            waits: self.waits,
        })
    }

    /// A health reporter for `service`.
    pub fn health(&self, service: ServiceId) -> Result<HealthReporter> {
        let publisher = self.publisher::<Health>(Topic::Health(service), Delivery::BestEffort)?;
        let health = Health {
            service: service.name_bytes(),
            pid: std::process::id(),
            ..Health::default()
        };
        Ok(HealthReporter {
            publisher,
            health,
            last_publish_sim_ns: None,
            last_rejected: 0,
        })
    }
}

/// The iceoryx2 config of a run: the default one with the run's file prefix.
pub fn run_config(run_id: &str) -> Result<Config> {
    let mut config = Config::default();
    let prefix = ipc_types::config_prefix(run_id);
    config.global.prefix =
        FileName::new(prefix.as_bytes()).with_context(|| format!("config prefix '{prefix}'"))?;
    Ok(config)
}

/// Removes every shared-memory and iceoryx2 file of a run (`/dev/shm/<prefix>*` and the
/// run's files under iceoryx2's root path). Returns how many were removed. Call it only when
/// no process of the run is alive.
pub fn remove_run_resources(run_id: &str) -> usize {
    let prefix = ipc_types::config_prefix(run_id);
    let mut removed = 0;
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        removed += remove_prefixed(std::path::Path::new(dir), &prefix);
    }
    removed
}

fn remove_prefixed(dir: &std::path::Path, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut n = 0;
    for e in entries.flatten() {
        let path = e.path();
        let name = e.file_name();
        let is_dir = e.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if name.to_string_lossy().starts_with(prefix) {
            let ok = if is_dir {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            if ok.is_ok() {
                n += 1;
            }
        } else if is_dir {
            n += remove_prefixed(&path, prefix);
        }
    }
    n
}

/// Whether run `run_id` is dead: every node it has is dead (its process is gone without
/// cleaning up), or it has no node left and its files are all older than 5 s (what a killed
/// launcher leaves once its children have stopped). A run with a live, inaccessible or
/// half-made node is not, nor a fresh one without nodes (it may be starting).
pub fn run_is_dead(run_id: &str) -> bool {
    let Ok(config) = run_config(run_id) else {
        return false;
    };
    let (mut dead, mut other) = (0, 0);
    let _ = Node::<Ipc>::list(&config, |state| {
        match state {
            NodeState::Dead(_) => dead += 1,
            _ => other += 1,
        }
        CallbackProgression::Continue
    });
    if other > 0 {
        return false;
    }
    if dead > 0 {
        return true;
    }
    let files = run_resources(run_id);
    !files.is_empty()
        && files.iter().all(|f| {
            std::fs::metadata(f)
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age > Duration::from_secs(5))
        })
}

/// Removes what dead runs left behind (their launcher was killed): every run found in shared
/// memory other than `except` whose nodes are all dead. Returns (run id, files removed).
pub fn clean_dead_runs(except: &str) -> Vec<(String, usize)> {
    runs_present()
        .into_iter()
        .filter(|id| id != except && run_is_dead(id))
        .map(|id| {
            let n = remove_run_resources(&id);
            (id, n)
        })
        .collect()
}

/// Nodes of run `run_id` whose process is alive (another launcher's or an attached
/// recorder's, once this process's own are dropped).
pub fn nodes_alive(run_id: &str) -> usize {
    let Ok(config) = run_config(run_id) else {
        return 0;
    };
    let mut n = 0;
    let _ = Node::<Ipc>::list(&config, |state| {
        if matches!(state, NodeState::Alive(_)) {
            n += 1;
        }
        CallbackProgression::Continue
    });
    n
}

/// The runs that have iceoryx2 resources on this machine, by id, sorted.
pub fn runs_present() -> Vec<String> {
    let mut ids = std::collections::BTreeSet::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2/services"] {
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                if let Some(id) = ipc_types::run_id_of_file(&e.file_name().to_string_lossy()) {
                    ids.insert(id.to_string());
                }
            }
        }
    }
    ids.into_iter().collect()
}

/// Takes group and world access away from the run's shared-memory files. iceoryx2 makes
/// one file of a domain world-writable on purpose (the node counter, so any user may add
/// nodes to a shared domain); a run's domain is its own and belongs to its user alone.
/// Returns how many files were changed.
pub fn restrict_run_files(run_id: &str) -> usize {
    use std::os::unix::fs::PermissionsExt;
    let mut n = 0;
    for f in run_resources(run_id) {
        if let Ok(m) = std::fs::metadata(&f)
            && m.is_file()
            && m.permissions().mode() & 0o077 != 0
        {
            let mode = m.permissions().mode() & 0o700;
            if std::fs::set_permissions(&f, std::fs::Permissions::from_mode(mode)).is_ok() {
                n += 1;
            }
        }
    }
    n
}

/// Lists the run's leftover files (for tests and stale-run checks).
pub fn run_resources(run_id: &str) -> Vec<std::path::PathBuf> {
    let prefix = ipc_types::config_prefix(run_id);
    let mut out = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        list_prefixed(std::path::Path::new(dir), &prefix, &mut out);
    }
    out
}

fn list_prefixed(dir: &std::path::Path, prefix: &str, out: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().starts_with(prefix) {
            out.push(e.path());
        } else if e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
            list_prefixed(&e.path(), prefix, out);
        }
    }
}

/// A publisher of one topic with its notifier.
pub struct Pub<T: Message + Corruptible> {
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    seq: u64,
    topic: Topic,
    /// Topic faults of the scenario on this topic.
    faults: Vec<Fault>,
    /// Messages a `topic-delay` holds: (due sim time, payload, sim time, source sim time).
    delayed: std::collections::VecDeque<(u64, T, u64, u64)>,
}

impl<T: Message + Corruptible> Pub<T> {
    /// Loans a sample, lets `fill` write the payload in place, stamps the header and sends it,
    /// then wakes the listeners. Returns the header sent.
    ///
    /// An armed topic fault acts here: a drop consumes the sequence number and sends nothing
    /// (the consumers see the gap), a delay holds the message until `delay` of simulated
    /// time has passed (sent in order before the first later message), a corruption spoils
    /// the payload, a pause sleeps after the send.
    pub fn publish(
        &mut self,
        sim_time_ns: u64,
        source_sim_time_ns: u64,
        fill: impl FnOnce(&mut T),
    ) -> Result<Header> {
        if self.faults.is_empty() {
            return self.send(sim_time_ns, source_sim_time_ns, fill);
        }
        let mut drop = false;
        let mut delay_ns = 0;
        let mut corrupt = None;
        let mut pause = None;
        for f in self.faults.iter().filter(|f| f.active(sim_time_ns)) {
            match f.kind {
                FaultKind::TopicDrop { .. } => drop = true,
                FaultKind::TopicDelay { delay_ns: d, .. } => delay_ns = d,
                FaultKind::TopicPause { pause: p, .. } => pause = Some(p),
                FaultKind::TopicCorrupt { nan, .. } => corrupt = Some(nan),
                _ => {}
            }
        }
        let mut payload = T::default();
        fill(&mut payload);
        if let Some(nan) = corrupt {
            payload.corrupt(nan);
        }
        if drop {
            self.seq += 1;
            return Ok(Header {
                seq: self.seq - 1,
                sim_time_ns,
                source_sim_time_ns,
                wall_publish_ns: clock::monotonic_ns(),
            });
        }
        self.delayed.push_back((
            sim_time_ns + delay_ns,
            payload,
            sim_time_ns,
            source_sim_time_ns,
        ));
        let mut last = None;
        while let Some(&(due, p, t, src)) = self.delayed.front() {
            if due > sim_time_ns {
                break;
            }
            self.delayed.pop_front();
            last = Some(self.send(t, src, |m| *m = p)?);
        }
        if let Some(p) = pause {
            std::thread::sleep(p);
        }
        Ok(last.unwrap_or(Header {
            seq: self.seq,
            sim_time_ns,
            source_sim_time_ns,
            wall_publish_ns: 0,
        }))
    }

    fn send(
        &mut self,
        sim_time_ns: u64,
        source_sim_time_ns: u64,
        fill: impl FnOnce(&mut T),
    ) -> Result<Header> {
        let mut sample = self
            .publisher
            .loan()
            .with_context(|| format!("loaning a sample of {}", self.topic.path()))?;
        let payload = sample.payload_mut();
        fill(payload);
        let header = Header {
            seq: self.seq,
            sim_time_ns,
            source_sim_time_ns,
            wall_publish_ns: clock::monotonic_ns(),
        };
        *payload.header_mut() = header;
        match sample.send() {
            // A reliable send blocked on a full queue (a subscriber behind) and the stop
            // signal interrupted it (iceoryx2 reports the interrupted wait as an internal
            // error): the process is stopping, and the message goes no further.
            Err(iceoryx2::port::SendError::InternalError) if stop_requested() => {
                return Ok(header);
            }
            sent => {
                sent.with_context(|| format!("sending on {}", self.topic.path()))?;
            }
        }
        self.seq += 1;
        self.notifier
            .notify()
            .with_context(|| format!("notifying {}", self.topic.path()))?;
        Ok(header)
    }

    /// Sends `m` as it is, its header included, and wakes the listeners: a replay
    /// re-publishes a recording's messages byte for byte. The next [`Pub::publish`] goes on
    /// from its sequence number.
    pub fn republish(&mut self, m: &T) -> Result<()> {
        let mut sample = self
            .publisher
            .loan()
            .with_context(|| format!("loaning a sample of {}", self.topic.path()))?;
        *sample.payload_mut() = *m;
        sample
            .send()
            .with_context(|| format!("sending on {}", self.topic.path()))?;
        self.seq = m.header().seq + 1;
        self.notifier
            .notify()
            .with_context(|| format!("notifying {}", self.topic.path()))?;
        Ok(())
    }

    /// Messages sent so far (with those a drop fault swallowed: they use up sequence
    /// numbers).
    pub fn sent(&self) -> u64 {
        self.seq
    }

    /// Connects subscribers that appeared since the last send and hands them the topic's
    /// history: a publisher that waits (the plant in lockstep) calls it so that a consumer
    /// started meanwhile learns the last message.
    pub fn update_connections(&self) -> Result<()> {
        self.publisher
            .update_connections()
            .with_context(|| format!("updating the connections of {}", self.topic.path()))
    }
}

/// A subscriber of one topic with its listener.
pub struct Sub<T: Message> {
    subscriber: Subscriber<Ipc, T, ()>,
    listener: Option<Listener<Ipc>>,
    waits: WaitMode,
    topic: Topic,
    service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
}

impl<T: Message> Sub<T> {
    /// Blocks until the topic's event fires or `timeout` passes, then drains the listener.
    /// Returns whether an event came. Interrupted waits (a signal) return `false`. An unwoken
    /// subscriber sleeps for `timeout` and returns `true`.
    pub fn wait(&self, timeout: Duration) -> Result<bool> {
        let Some(listener) = &self.listener else {
            std::thread::sleep(timeout);
            return Ok(true);
        };
        // iceoryx2's timed wait on a semaphore event polls (an adaptive spin, yield and sleep
        // loop on sem_trywait): the fastest wakeup, which lockstep wants, but it burns a
        // third of a core per waiting process, and under SCHED_FIFO that spinning starves
        // the core until the kernel throttles it (50 ms stalls every second). In realtime
        // mode the wait blocks in sem_wait instead: woken by the notification or by a signal
        // (SIGTERM interrupts it; the launcher repeats SIGTERM until the process exits, so
        // one that arrives just before the wait is not lost); `timeout` is not used.
        // BlockTimed blocks too, and returns on a message's event or on the first wake of
        // the process's Waker after the timeout.
        let since = std::time::Instant::now();
        loop {
            let mut message = false;
            let mut seen = |e: iceoryx2::port::EventActivation| {
                message |= e.id.as_value() != WAKE_EVENT;
            };
            let result = match self.waits {
                WaitMode::Block | WaitMode::BlockTimed => listener.blocking_wait(&mut seen),
                WaitMode::Poll => listener.timed_wait(&mut seen, timeout),
            };
            match result {
                Ok(_) if message || self.waits != WaitMode::BlockTimed => return Ok(message),
                Ok(_) if since.elapsed() >= timeout => return Ok(false),
                Ok(_) => {}
                Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                    return Ok(false);
                }
                Err(e) => {
                    return Err(e).with_context(|| format!("waiting on {}", self.topic.path()));
                }
            }
        }
    }

    /// The next message in the queue, copied out.
    pub fn try_recv(&self) -> Result<Option<T>> {
        match self
            .subscriber
            .receive()
            .with_context(|| format!("receiving on {}", self.topic.path()))?
        {
            Some(sample) => Ok(Some(*sample)),
            None => Ok(None),
        }
    }

    /// Calls `f` on the next message in the queue where it lies in shared memory (no copy),
    /// and returns what `f` returns; `None` when the queue is empty.
    pub fn with_next<R>(&self, f: impl FnOnce(&T) -> R) -> Result<Option<R>> {
        let sample = self
            .subscriber
            .receive()
            .with_context(|| format!("receiving on {}", self.topic.path()))?;
        Ok(sample.map(|s| f(&s)))
    }

    /// The next message that is not older (in simulated time) than `newest`, the newest
    /// accepted so far, which it advances; older ones (out of order, replayed) are dropped
    /// and counted in `rejected`.
    pub fn try_recv_in_order(
        &self,
        newest: &mut Option<u64>,
        rejected: &mut u64,
    ) -> Result<Option<T>> {
        while let Some(m) = self.try_recv()? {
            let t = m.header().sim_time_ns;
            if newest.is_some_and(|n| t < n) {
                *rejected += 1;
                continue;
            }
            *newest = Some(t);
            return Ok(Some(m));
        }
        Ok(None)
    }

    /// The topic.
    pub fn topic(&self) -> Topic {
        self.topic
    }

    /// Publishers the topic has now. A subscriber is connected to a publisher from its first
    /// `try_recv` after the publisher appeared.
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }
}

/// A thread that notifies a topic's event every `period` of wall time, so a consumer that
/// blocks on that topic (realtime mode) wakes even when its publisher has gone silent and
/// can judge the input's age. It has its own node (iceoryx2 ports stay in their thread);
/// dropping the returned handle stops the thread and removes its node.
pub fn spawn_watchdog(
    run_id: &str,
    service: &str,
    topic: Topic,
    period: Duration,
) -> Result<Watchdog> {
    let run_id = run_id.to_string();
    let name = format!("{service}-watchdog");
    let (tx, rx) = std::sync::mpsc::channel::<Result<()>>();
    let stop = Arc::new(AtomicBool::new(false));
    let stop_thread = Arc::clone(&stop);
    let handle = std::thread::Builder::new()
        .name(name.clone())
        .spawn(move || {
            let made = (|| -> Result<_> {
                let bus = Bus::new(&run_id, &name, WaitMode::Poll)?;
                let notifier =
                    bus.event(topic)?
                        .notifier_builder()
                        .create()
                        .with_context(|| {
                            format!("creating the watchdog notifier of {}", topic.path())
                        })?;
                Ok((bus, notifier))
            })();
            let (_bus, notifier) = match made {
                Ok(m) => {
                    let _ = tx.send(Ok(()));
                    m
                }
                Err(e) => {
                    let _ = tx.send(Err(e));
                    return;
                }
            };
            while !stop_thread.load(Ordering::Relaxed) {
                std::thread::sleep(period);
                if notifier.notify().is_err() {
                    return;
                }
            }
        })
        .context("spawning the watchdog thread")?;
    rx.recv()
        .context("the watchdog thread ended before it started")??;
    Ok(Watchdog {
        stop,
        handle: Some(handle),
    })
}

/// The thread of a [`WaitMode::BlockTimed`] process that keeps its waits' timeouts: every
/// [`WAKE_PERIOD`] it notifies each topic the process waits on with [`WAKE_EVENT`], to this
/// process's listeners only (iceoryx2's per-listener notification), so no other process
/// wakes for it. It has its own node (iceoryx2 ports stay in their thread); dropping it
/// stops the thread and removes its node.
struct Waker {
    topics: Arc<std::sync::Mutex<Vec<Topic>>>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Waker {
    /// Starts the waker of the process whose node is `owner` (named `{service}-waker`).
    fn spawn(
        run_id: &str,
        service: &str,
        owner: iceoryx2::identifiers::UniqueNodeId,
    ) -> Result<Self> {
        let run_id = run_id.to_string();
        let name = format!("{service}-waker");
        let topics = Arc::new(std::sync::Mutex::new(Vec::<Topic>::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel::<Result<()>>();
        let (topics_thread, stop_thread) = (Arc::clone(&topics), Arc::clone(&stop));
        let handle = std::thread::Builder::new()
            .name(name.clone())
            .spawn(move || {
                let bus = match Bus::new(&run_id, &name, WaitMode::Poll) {
                    Ok(b) => {
                        let _ = tx.send(Ok(()));
                        b
                    }
                    Err(e) => {
                        let _ = tx.send(Err(e));
                        return;
                    }
                };
                let wake = iceoryx2::port::EventId::new(WAKE_EVENT);
                let mut notifiers = Vec::new();
                while !stop_thread.load(Ordering::Relaxed) {
                    std::thread::sleep(WAKE_PERIOD);
                    let watched = topics_thread.lock().map(|t| t.clone()).unwrap_or_default();
                    for &topic in &watched[notifiers.len()..] {
                        let made = bus.event(topic).and_then(|e| {
                            e.notifier_builder().create().with_context(|| {
                                format!("creating the waker's notifier of {}", topic.path())
                            })
                        });
                        match made {
                            Ok(n) => notifiers.push(n),
                            // Its waits then keep no timeout: the process still runs, on its
                            // messages and signals.
                            Err(e) => {
                                tracing::warn!("{e}");
                                return;
                            }
                        }
                    }
                    for n in &notifiers {
                        n.for_each_listener(|listener, details| {
                            if details.node_id == owner {
                                let _ = listener.notify_with_custom_event_id(wake);
                            }
                            CallbackProgression::Continue
                        });
                    }
                }
            })
            .context("spawning the waker thread")?;
        rx.recv()
            .context("the waker thread ended before it started")??;
        Ok(Self {
            topics,
            stop,
            handle: Some(handle),
        })
    }

    /// Wakes the waits on `topic` from the next period on.
    fn watch(&self, topic: Topic) {
        if let Ok(mut t) = self.topics.lock()
            && !t.contains(&topic)
        {
            t.push(topic);
        }
    }
}

impl Drop for Waker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The handle of [`spawn_watchdog`]'s thread.
pub struct Watchdog {
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Watchdog {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Set by SIGINT or SIGTERM.
#[derive(Clone)]
pub struct StopFlag(Arc<AtomicBool>);

/// Set by SIGINT or SIGTERM once a [`StopFlag`] is installed, and only by them (a flag's
/// [`StopFlag::set`] stops its own loop, not the process): what a blocked send checks when a
/// signal interrupts it.
static SIGNALLED: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();

/// Whether SIGINT or SIGTERM asked this process to stop.
pub fn stop_requested() -> bool {
    SIGNALLED.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

impl StopFlag {
    /// Registers the handlers.
    pub fn install() -> Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        let signalled = SIGNALLED.get_or_init(|| Arc::new(AtomicBool::new(false)));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&flag))
                .context("installing a signal handler")?;
            signal_hook::flag::register(sig, Arc::clone(signalled))
                .context("installing a signal handler")?;
            // Without SA_RESTART, so the signal interrupts a blocking wait (a futex the kernel
            // would otherwise restart) and the loop sees the flag.
            // SAFETY: sigaction reads and writes the action of `sig` through valid pointers;
            // the handler stays signal-hook's.
            unsafe {
                let mut act: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(sig, std::ptr::null(), &mut act) == 0 {
                    act.sa_flags &= !libc::SA_RESTART;
                    libc::sigaction(sig, &act, std::ptr::null_mut());
                }
            }
        }
        Ok(Self(flag))
    }

    /// Whether a stop was requested.
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Requests a stop from inside the process.
    pub fn set(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Publishes `health/<service>`: on every change of state and every 100 ms of simulated time.
pub struct HealthReporter {
    publisher: Pub<Health>,
    health: Health,
    last_publish_sim_ns: Option<u64>,
    last_rejected: u64,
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

/// The end of a run seen from outside it: its plant's `plant/truth` publisher was seen, then
/// has been gone for half a second (an attached recorder, a bridge).
#[derive(Debug, Default)]
pub struct RunEnd {
    seen: bool,
    gone_since: Option<std::time::Instant>,
}

impl RunEnd {
    /// Whether the run has ended, given whether its plant publishes now.
    pub fn ended(&mut self, plant_alive: bool) -> bool {
        self.seen |= plant_alive;
        if self.seen && !plant_alive {
            self.gone_since
                .get_or_insert_with(std::time::Instant::now)
                .elapsed()
                > Duration::from_millis(500)
        } else {
            self.gone_since = None;
            false
        }
    }
}
