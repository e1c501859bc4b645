//! Setting a run up: its topics, its processes downstream first, readiness, the mission,
//! the plant, the realtime settings.

use super::args::StartArgs;
use super::observer::Observer;
use super::watch::{EstimationWatch, GuidanceWatch, LastHealth, Ports, Watch, drain};
use crate::procs::{Proc, bin_dir};
use crate::summary::Summary;
use crate::supervise::Supervision;
use anyhow::{Context, Result, bail};
use ipc_types::{Check, Event, Health, RunControl, ServiceId, Setpoint, Topic, service_state};
use runtime::digest::Fnv;
use runtime::{Bus, Delivery, Pub, StopFlag};
use scenario::{Scenario, TimeMode};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How a service's process is started (at the start, and again for a restart).
pub struct Spawner {
    bins: PathBuf,
    run_id: String,
    scenario: PathBuf,
    mode: TimeMode,
    env: Vec<(&'static str, std::ffi::OsString)>,
    /// The plant's own arguments (the layout's deadline spin), at every start of it.
    plant_args: Vec<std::ffi::OsString>,
    /// The flight services' lockstep waits block (the lockstep layout).
    lockstep_blocks: bool,
    /// Services played by other programs (`[external.<service>]`).
    external: std::collections::BTreeMap<ServiceId, Vec<String>>,
}

impl Spawner {
    /// Starts the process of `id`, with `extra` arguments.
    pub fn spawn(&self, id: ServiceId, extra: &[&std::ffi::OsStr]) -> Result<Proc> {
        // The observer's environment (the timing baseline) is for the ends of the hop it
        // times.
        let env: Vec<(&str, &std::ffi::OsStr)> = match id {
            ServiceId::Plant | ServiceId::Estimator => {
                self.env.iter().map(|(k, v)| (*k, v.as_os_str())).collect()
            }
            _ => Vec::new(),
        };
        let mut args: Vec<&std::ffi::OsStr> = extra.to_vec();
        if id == ServiceId::Plant {
            args.extend(self.plant_args.iter().map(|a| a.as_os_str()));
        }
        if self.lockstep_blocks && id != ServiceId::Recorder {
            args.push("--lockstep-blocks".as_ref());
        }
        match self.external.get(&id) {
            Some(command) => Proc::spawn_external(
                command,
                id,
                &self.run_id,
                &self.scenario,
                self.mode.name(),
                &args,
                &env,
            ),
            None => Proc::spawn(
                &self.bins,
                id,
                &self.run_id,
                &self.scenario,
                self.mode.name(),
                &args,
                &env,
            ),
        }
    }
}

/// A run in flight: its ports, its processes, what the launcher has seen of it.
pub struct Run {
    pub bus: Bus,
    pub stop: StopFlag,
    pub spawner: Spawner,
    pub ports: Ports,
    pub watch: Watch,
    pub last_health: LastHealth,
    pub procs: Vec<Proc>,
    pub setpoint: Pub<Setpoint>,
    /// The commander's connection checks (seed 003), every [`ipc_types::CHECK_PERIOD_NS`].
    pub check: Pub<Check>,
    /// The commander, its sources' requests, its decisions and run-time targets.
    pub commander: super::commander::Commander,
    pub requests: runtime::Sub<ipc_types::Request>,
    pub decisions: Pub<ipc_types::Decision>,
    pub targets: Pub<ipc_types::Target>,
    pub gains: Pub<ipc_types::Param>,
    /// A re-flight's recorded targets and gains, sent before the start.
    pub replayed: crate::recorded::Commanded,
    /// Every target sent, in order: a restarted controller or guidance gets the one in
    /// force and those after it again (the topic keeps no history).
    pub sent_targets: Vec<ipc_types::Target>,
    /// Every gain sent, in order: a restarted controller gets them all again.
    pub sent_gains: Vec<ipc_types::Param>,
    pub control: Pub<RunControl>,
    /// The recording's path, unless `--no-record`.
    pub recording: Option<PathBuf>,
    /// The live view's address and the file of its report (`--live`).
    pub live: Option<(String, PathBuf)>,
    /// Live clients to wait for before simulated time starts.
    live_clients: u32,
    /// The recording's encoding.
    pub encoding: recorder::node::Encoding,
    /// Where and how the processes run (realtime).
    pub layout: crate::layout::Layout,
    /// What the realtime settings gave, per service.
    pub realtime_settings: Vec<String>,
    /// Held open while the run lasts (PM QoS).
    pub _dma_latency: Option<std::fs::File>,
    /// The launcher off the chain's core while the run lasts.
    pub _pinned: Option<crate::layout::PinnedSelf>,
    /// Services on other hosts, with the endpoint the bridge reaches them at.
    pub remote: Vec<(ServiceId, String)>,
    /// The run's bridge, when it has one.
    pub bridge: Option<BridgePlan>,
    /// The report of the run's MAVLink endpoint, `<output-dir>/<run-id>.mavlink.json`, when
    /// it has one.
    pub mavlink: Option<PathBuf>,
}

/// What the run's bridge carries, and where it reports.
pub struct BridgePlan {
    /// Its arguments (routes, offer).
    pub args: Vec<std::ffi::OsString>,
    /// Simulated time waits until every exported topic has a subscriber on Zenoh.
    pub waits: bool,
    /// Its report, `<output-dir>/<run-id>.bridge.json`.
    pub report: PathBuf,
}

impl BridgePlan {
    /// The scenario's `[bridge]` and what the remote services add (the guidance: the
    /// estimates there, its plans and health back, the run offered to it); `None` without
    /// either.
    pub fn of(sc: &Scenario, remote: &[(ServiceId, String)], report: PathBuf) -> Option<Self> {
        let mut b = sc.bridge.clone().unwrap_or_default();
        if sc.bridge.is_none() && remote.is_empty() {
            return None;
        }
        let mut offer = None;
        let mut every = None;
        for (id, endpoint) in remote {
            if *id == ServiceId::Guidance {
                if !b.export.contains(&Topic::EstimatorState) {
                    b.export.push(Topic::EstimatorState);
                }
                b.import.retain(|t| *t != Topic::EstimatorState);
                b.export.retain(|t| {
                    !matches!(t, Topic::GuidancePlan | Topic::Health(ServiceId::Guidance))
                });
                for t in [Topic::GuidancePlan, Topic::Health(ServiceId::Guidance)] {
                    if !b.import.contains(&t) {
                        b.import.push(t);
                    }
                }
                offer = Some("guidance");
                // One state per sampling instant is what the guidance takes (unless the
                // scenario exports every state, to a recorder).
                let exported = sc
                    .bridge
                    .as_ref()
                    .is_some_and(|b| b.export.contains(&Topic::EstimatorState));
                if !exported {
                    every = sc.guidance.as_ref().map(|g| g.sample_time_ns);
                }
            }
            if !b.connect.contains(endpoint) {
                b.connect.push(endpoint.clone());
            }
        }
        let list = |v: &[Topic]| v.iter().map(|t| t.path()).collect::<Vec<_>>().join(",");
        let mut args: Vec<std::ffi::OsString> = vec![
            "--export".into(),
            list(&b.export).into(),
            "--import".into(),
            list(&b.import).into(),
            "--report".into(),
            report.clone().into(),
        ];
        for l in &b.listen {
            args.extend(["--listen".into(), l.into()]);
        }
        for c in &b.connect {
            args.extend(["--connect".into(), c.into()]);
        }
        if let Some(o) = offer {
            args.extend(["--offer".into(), o.into()]);
        }
        if let Some(ns) = every {
            args.extend(["--every".into(), format!("estimator/state={ns}").into()]);
        }
        if b.wait_for_subscribers {
            args.push("--wait-for-subscribers".into());
        }
        let ros2_waits = b.ros2.as_ref().is_some_and(|r| r.wait_for_subscribers);
        Some(Self {
            args,
            waits: b.wait_for_subscribers || ros2_waits,
            report,
        })
    }
}

/// How long the services have to come up.
const READY_LIMIT: Duration = Duration::from_secs(20);

/// How long `--live-clients` waits for its viewers.
const LIVE_CLIENTS_LIMIT: Duration = Duration::from_secs(300);

impl Run {
    /// Sets the run up to the moment simulated time can start.
    pub fn start(
        args: &StartArgs,
        sc: &Scenario,
        run_id: &str,
        remote: &[(ServiceId, String)],
        replayed: crate::recorded::Commanded,
        observer: &mut dyn Observer,
    ) -> Result<Self> {
        let stop = StopFlag::install()?;
        let bus = Bus::new(run_id, "launcher", runtime::WaitMode::Poll)?;
        // The run's shared memory is its user's alone (iceoryx2 leaves its node counter
        // open to everyone).
        runtime::restrict_run_files(run_id);
        // Every topic exists before any process starts.
        bus.create_all_topics()?;
        observer.attach(&bus, sc)?;
        let ports = Ports::new(&bus, sc)?;
        let setpoint = bus.publisher::<Setpoint>(Topic::CommanderSetpoint, Delivery::Reliable)?;
        let check = bus.publisher::<Check>(Topic::CommanderCheck, Delivery::Reliable)?;
        let control = bus.publisher::<RunControl>(Topic::LauncherControl, Delivery::Reliable)?;
        let requests = bus.subscriber_unwoken::<ipc_types::Request>(Topic::CommanderRequest)?;
        let decisions =
            bus.publisher::<ipc_types::Decision>(Topic::CommanderDecision, Delivery::Reliable)?;
        let targets =
            bus.publisher::<ipc_types::Target>(Topic::CommanderTarget, Delivery::Reliable)?;
        let gains = bus.publisher::<ipc_types::Param>(Topic::CommanderParam, Delivery::Reliable)?;
        let events = bus.publisher::<Event>(Topic::LauncherEvents, Delivery::Reliable)?;
        let layout = {
            use crate::layout::{allowed_cpus, choose, fifo_permitted, one_core};
            let fifo = match (sc.mode, sc.realtime.is_empty()) {
                (TimeMode::Realtime, false) => Ok(()),
                _ => fifo_permitted(),
            };
            match args.one_core {
                Some(core) => one_core(sc, core, allowed_cpus(), fifo),
                None => choose(sc, allowed_cpus(), fifo),
            }
        };
        let spawner = Spawner {
            plant_args: layout
                .plant_deadline_spin_us
                .map(|us| vec!["--deadline-spin-us".into(), us.to_string().into()])
                .unwrap_or_default(),
            lockstep_blocks: layout.lockstep_blocks,
            bins: bin_dir(args.bin_dir.as_deref())?,
            run_id: run_id.into(),
            scenario: std::fs::canonicalize(&sc.file)
                .with_context(|| format!("resolving {}", sc.file.display()))?,
            mode: sc.mode,
            env: observer.env(),
            external: sc.external.clone(),
        };
        let watch = Watch {
            estimation: EstimationWatch::default(),
            end: sc.end_condition(),
            wayset: sc.wayset,
            last_t_ns: 0,
            ended_at_ns: None,
            last_estimate: None,
            next_seq: 0,
            digest: Fnv::default(),
            guidance: GuidanceWatch::default(),
            max_tilt_rad: 0.0,
            max_tilt_demand_rad: 0.0,
            guidance_config: sc.guidance.clone(),
            sup: Supervision::new(events, &sc.faults, sc.expect.fallback),
            step: match sc.vehicle {
                scenario::VehicleConfig::QuadPlus(q) => {
                    super::step::StepWatch::of(&sc.mission, &q.control)
                }
                _ => None,
            },
            tracking: match (&sc.vehicle, &sc.trajectory) {
                (scenario::VehicleConfig::QuadX(q), Some(t)) => {
                    Some(super::tracking::TrackingWatch::new(t.clone(), q.params))
                }
                _ => None,
            },
            s: Summary {
                run_id: run_id.into(),
                scenario: sc.name.clone(),
                scenario_file: sc.file.display().to_string(),
                mode: sc.mode.name().into(),
                model_keys: sc.model_keys.clone(),
                ..Summary::default()
            },
        };
        let mut run = Self {
            bus,
            stop,
            spawner,
            ports,
            watch,
            last_health: LastHealth::new(),
            procs: Vec::new(),
            setpoint,
            check,
            commander: super::commander::Commander::new(sc),
            requests,
            decisions,
            targets,
            gains,
            replayed,
            sent_targets: Vec::new(),
            sent_gains: Vec::new(),
            control,
            recording: (!args.no_record).then(|| args.output_dir.join(format!("{run_id}.mcap"))),
            live: args
                .live
                .clone()
                .map(|addr| (addr, args.output_dir.join(format!("{run_id}.live.json")))),
            live_clients: args.live_clients,
            encoding: args.encoding,
            layout,
            realtime_settings: Vec::new(),
            _dma_latency: None,
            _pinned: None,
            remote: remote.to_vec(),
            bridge: BridgePlan::of(
                sc,
                remote,
                args.output_dir.join(format!("{run_id}.bridge.json")),
            ),
            mavlink: sc
                .mavlink
                .as_ref()
                .map(|_| args.output_dir.join(format!("{run_id}.mavlink.json"))),
        };
        if let Some(report) = &run.mavlink {
            std::fs::create_dir_all(&args.output_dir)
                .with_context(|| format!("creating {}", args.output_dir.display()))?;
            let _ = std::fs::remove_file(report);
        }
        if let Some(b) = &run.bridge {
            std::fs::create_dir_all(&args.output_dir)
                .with_context(|| format!("creating {}", args.output_dir.display()))?;
            let _ = std::fs::remove_file(&b.report);
        }
        run.spawn_all(sc, observer)?;
        Ok(run)
    }

    /// Whether the run has a recorder: it records, serves the live view, or both.
    pub fn has_recorder(&self) -> bool {
        self.recording.is_some() || self.live.is_some()
    }

    /// The processes, downstream first so each is listening before anything flows; the
    /// plant last, once the mission is out.
    fn spawn_all(&mut self, sc: &Scenario, observer: &mut dyn Observer) -> Result<()> {
        if self.has_recorder() {
            let mut args: Vec<&std::ffi::OsStr> =
                vec!["--encoding".as_ref(), self.encoding.name().as_ref()];
            if self.bridge.is_some() {
                args.push("--bridge".as_ref());
            }
            if self.mavlink.is_some() {
                args.push("--mavlink".as_ref());
            }
            if self.commander.open() || !self.replayed.is_empty() {
                args.push("--commander".as_ref());
            }
            if let Some(path) = &self.recording {
                args.extend(["--output".as_ref(), path.as_os_str()]);
            }
            if let Some((addr, report)) = &self.live {
                if let Some(dir) = report.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("creating {}", dir.display()))?;
                }
                args.extend([
                    "--live".as_ref(),
                    addr.as_ref(),
                    "--live-report".as_ref(),
                    report.as_os_str(),
                ]);
            }
            let clients = self.live_clients.to_string();
            if self.live_clients > 0 {
                args.extend::<[&std::ffi::OsStr; 2]>(["--live-clients".as_ref(), clients.as_ref()]);
            }
            let p = self.spawner.spawn(ServiceId::Recorder, &args)?;
            self.procs.push(p);
        }
        // The bridge first: a remote service's health reaches this host through it.
        if let Some(b) = &self.bridge {
            let args: Vec<&std::ffi::OsStr> = b.args.iter().map(|a| a.as_os_str()).collect();
            let p = self.spawner.spawn(ServiceId::Bridge, &args)?;
            self.procs.push(p);
        }
        // The ground link: it sends what it records from the first instant on.
        if let (Some(report), Some(m)) = (&self.mavlink, &sc.mavlink) {
            let mut args: Vec<std::ffi::OsString> = vec!["--report".into(), report.into()];
            for g in &m.gcs {
                args.extend(["--gcs".into(), g.to_string().into()]);
            }
            let args: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_os_str()).collect();
            let p = self.spawner.spawn(ServiceId::Mavlink, &args)?;
            self.procs.push(p);
        }
        let remote: Vec<ServiceId> = self.remote.iter().map(|r| r.0).collect();
        let downstream: Vec<ServiceId> = ServiceId::ALL
            .into_iter()
            .filter(|&id| {
                !matches!(
                    id,
                    ServiceId::Plant | ServiceId::Recorder | ServiceId::Bridge | ServiceId::Mavlink
                ) && (id != ServiceId::Guidance || sc.guidance.is_some())
                    && !remote.contains(&id)
            })
            .collect();
        for &id in &downstream {
            let p = self.spawner.spawn(id, &[])?;
            self.procs.push(p);
        }
        // The recorder too: its subscribers must exist before the mission goes out, since
        // setpoints keep no history (a recorder that came up late missed the first setpoint).
        // The remote services and the bridge as well: READY over the link.
        let mut listening = downstream;
        listening.extend(remote);
        if self.bridge.is_some() {
            listening.push(ServiceId::Bridge);
        }
        if self.mavlink.is_some() {
            listening.push(ServiceId::Mavlink);
        }
        if self.has_recorder() {
            listening.push(ServiceId::Recorder);
        }
        self.await_health(&listening, &mut *observer, ready, READY_LIMIT)?;
        crate::supervise::publish_mission(&mut self.setpoint, sc)?;
        if self.commander.open() {
            // Its state, for a source that connects (the topic keeps it as history).
            let d = self.commander.state(0);
            self.decisions.publish(0, 0, |m| *m = d)?;
        }
        // A re-flight's targets, each applied by the controller at its recorded tick as the
        // mission's setpoints are.
        for t in &self.replayed.targets {
            let at = t.header.sim_time_ns;
            self.targets.publish(at, at, |m| *m = *t)?;
        }
        for g in &self.replayed.gains {
            let at = g.header.sim_time_ns;
            self.gains.publish(at, at, |m| *m = *g)?;
        }
        self.sent_targets.extend_from_slice(&self.replayed.targets);
        self.sent_gains.extend_from_slice(&self.replayed.gains);
        let plant = self.spawner.spawn(ServiceId::Plant, &[])?;
        self.procs.push(plant);
        self.await_health(&[ServiceId::Plant], &mut *observer, ready, READY_LIMIT)?;
        self.apply_realtime();
        // Every publisher of the run exists now; the drains of await_health have connected
        // the launcher's subscribers to them. The recorder connects on its own: wait until
        // it says every topic is, so it misses nothing.
        if self.has_recorder() {
            let limit = match (&self.live, self.live_clients) {
                (Some((addr, _)), n) if n > 0 => {
                    eprintln!(
                        "launcher: waiting for {n} Foxglove client(s) on ws://{addr} before simulated time starts"
                    );
                    LIVE_CLIENTS_LIMIT
                }
                _ => READY_LIMIT,
            };
            self.await_health(&[ServiceId::Recorder], observer, connected, limit)?;
        }
        if self.bridge.as_ref().is_some_and(|b| b.waits) {
            eprintln!(
                "launcher: waiting for a subscriber on Zenoh of every exported topic (and on ROS 2 of /clock) before simulated time starts"
            );
            self.await_health(
                &[ServiceId::Bridge],
                observer,
                connected,
                LIVE_CLIENTS_LIMIT,
            )?;
        }
        Ok(())
    }

    /// Cores and priorities of the layout, applied to every thread of each process now that
    /// all are READY.
    fn apply_realtime(&mut self) {
        self.realtime_settings
            .extend(self.layout.notes.iter().cloned());
        // A run with a layout also keeps the cores out of deep idle states for its
        // duration (PM QoS: 0 us wakeup latency while the file stays open): on a virtual
        // machine's halt-polling idle driver, an idle core otherwise exits to the host and
        // wakes tens of microseconds late.
        if !self.layout.settings.is_empty() {
            match hold_cpu_dma_latency() {
                Ok(f) => {
                    self.realtime_settings
                        .push("cpu_dma_latency: held at 0 us (no deep idle)".into());
                    self._dma_latency = Some(f);
                }
                Err(e) => {
                    let msg = format!("cpu_dma_latency: refused: {e}");
                    eprintln!("launcher: {msg}");
                    self.realtime_settings.push(msg);
                }
            }
        }
        if let Some(us) = self.layout.plant_deadline_spin_us {
            self.realtime_settings
                .push(format!("plant: deadline spin {us} us"));
        }
        for id in self
            .layout
            .settings
            .iter()
            .map(|rt| rt.service)
            .collect::<Vec<_>>()
        {
            self.apply_setting(id, "");
        }
        if !self.layout.launcher_cpus.is_empty() {
            let (pinned, outcome) = crate::layout::PinnedSelf::pin(&self.layout.launcher_cpus);
            self._pinned = Some(pinned);
            self.realtime_settings.push(outcome);
        }
    }

    /// The layout's core and priority for the process of `id` (a successor's too, once it is
    /// READY: `what` says so in the summary).
    pub fn apply_setting(&mut self, id: ServiceId, what: &str) {
        let Some(rt) = self.layout.settings.iter().find(|rt| rt.service == id) else {
            return;
        };
        if let Some(p) = self.procs.iter().find(|p| p.id == id) {
            let outcome = format!(
                "{what}{}",
                p.apply_realtime(rt.cpu, rt.priority, &self.layout.cpus)
            );
            if outcome.contains("refused") {
                eprintln!("launcher: {outcome}");
            }
            self.realtime_settings.push(outcome);
        }
    }

    /// Waits until every service of `ids` passes `test` on its health, draining the
    /// launcher's queues (which connects its subscribers to the new publishers) and watching
    /// the children. Drains once more after the last one, so the connections to the
    /// publishers created just before it exist too.
    fn await_health(
        &mut self,
        ids: &[ServiceId],
        observer: &mut dyn Observer,
        test: fn(&LastHealth, ServiceId) -> bool,
        limit: Duration,
    ) -> Result<()> {
        let t0 = Instant::now();
        let mut done = false;
        loop {
            drain(
                &self.ports,
                &mut self.watch,
                &mut done,
                &mut self.last_health,
                &mut *observer,
            )?;
            if ids.iter().all(|&id| test(&self.last_health, id)) {
                return drain(
                    &self.ports,
                    &mut self.watch,
                    &mut done,
                    &mut self.last_health,
                    observer,
                );
            }
            check_alive(&mut self.procs)?;
            // The recorder dying mid-flight leaves the flight going; before it is up, there is
            // no run to make (a live address taken, a file that cannot be written).
            if ids.contains(&ServiceId::Recorder)
                && let Some(st) = self
                    .procs
                    .iter_mut()
                    .find(|p| p.id == ServiceId::Recorder)
                    .and_then(Proc::poll)
            {
                bail!("the recorder exited while starting, with {st} (its error is above)");
            }
            if t0.elapsed() > limit {
                bail!(
                    "services not ready after {} s: {:?}",
                    limit.as_secs(),
                    ids.iter()
                        .filter(|&&id| !test(&self.last_health, id))
                        .map(|id| id.name())
                        .collect::<Vec<_>>()
                );
            }
            if self.stop.is_set() {
                bail!("interrupted while starting");
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// READY or beyond.
fn ready(lh: &LastHealth, id: ServiceId) -> bool {
    lh.get(&id).is_some_and(|h| h.state >= service_state::READY)
}

/// Every input connected (the recorder's health counts its topics).
fn connected(lh: &LastHealth, id: ServiceId) -> bool {
    lh.get(&id)
        .is_some_and(|h: &Health| h.inputs_expected > 0 && h.inputs_connected >= h.inputs_expected)
}

/// Opens `/dev/cpu_dma_latency` and asks for 0 us; the request holds while the file is open.
fn hold_cpu_dma_latency() -> std::io::Result<std::fs::File> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")?;
    f.write_all(&0i32.to_ne_bytes())?;
    Ok(f)
}

/// Fails when a flight process has exited. The recorder is not one: if it dies the flight
/// goes on, and the summary says the recording is incomplete.
fn check_alive(procs: &mut [Proc]) -> Result<()> {
    for p in procs.iter_mut().filter(|p| p.id != ServiceId::Recorder) {
        if let Some(st) = p.poll() {
            bail!(
                "process {} (pid {}) exited during the run with {st}",
                p.id.name(),
                p.pid()
            );
        }
    }
    Ok(())
}
