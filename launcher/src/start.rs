//! `launcher start`: one run of a scenario, end to end.
//!
//! 1. Validate the scenario: a bad file is refused before anything starts.
//! 2. Create every topic of the run in its own namespace and the launcher's own ports.
//! 3. Start the estimator, the controller and the mixer; wait until each is READY.
//! 4. Publish the whole mission on `commander/setpoint` (timed items), then start the plant.
//! 5. Watch `plant/truth` (the end condition: inside the wayset for the hold time, or the
//!    time limit), `mixer/actuators` (the demand) and the children (a dead one ends the run).
//! 6. Stop the processes upstream first, collect their final health, remove the run's shared
//!    memory, print the summary; exit 0 only when the expectations hold.

use crate::exit;
use crate::procs::{Proc, bin_dir};
use crate::summary::{ServiceFigures, Summary};
use crate::supervise::{FaultPlayer, Supervision};
use anyhow::{Context, Result, bail};
use ipc_types::{
    Actuators, EstimatedState, Event, Health, Hops, Imu, Mocap, Plan, Range, RunControl, ServiceId,
    Setpoint, Topic, Truth, Wrench, event_kind, run_command, saturation, service_state,
};
use runtime::digest::Fnv;
use runtime::{Bus, Delivery, StopFlag, Sub, clock};
use scenario::Scenario;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How often the launcher drains its queues and checks its children while a run flies.
const SUPERVISOR_PERIOD: Duration = Duration::from_millis(2);

/// Arguments of `launcher start`.
#[derive(clap::Args)]
pub struct StartArgs {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Print the summary as one JSON object on the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Run id (the run's namespace); default: `<scenario>-<pid>-<time>`.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Directory of the service binaries; default: the launcher's own.
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Do not record the run.
    #[arg(long)]
    pub no_record: bool,
    /// Directory of the recording, `<dir>/<run-id>.mcap`.
    #[arg(long, default_value = "logs")]
    pub output_dir: PathBuf,
    /// Override the scenario's time mode: `lockstep` or `realtime`.
    #[arg(long, value_parser = ["lockstep", "realtime"])]
    pub mode: Option<String>,
    /// Wall seconds without any progress of the plant after which the run is declared stalled.
    #[arg(long, default_value_t = 10.0)]
    pub stall_timeout_s: f64,
}

/// What `launcher timing` adds to a run: the baseline socket and the measurement.
pub struct TimingOptions {
    /// The Unix socket of the baseline hop.
    pub baseline_socket: PathBuf,
    /// Competing busy processes running meanwhile.
    pub load: usize,
    /// Where the latency histograms go (SVG).
    pub histogram: PathBuf,
}

/// Runs the scenario; returns the exit code.
pub fn start(args: &StartArgs) -> u8 {
    match execute(args, None) {
        Ok(summary) => {
            // A person reads the summary; with --json a script reads the last line.
            summary.print_human();
            if args.json {
                match serde_json::to_string(&summary) {
                    Ok(j) => println!("{j}"),
                    Err(e) => eprintln!("launcher: cannot write the JSON summary: {e}"),
                }
            }
            exit_code(&summary)
        }
        Err(code) => code,
    }
}

/// The exit code of a finished run.
pub fn exit_code(summary: &Summary) -> u8 {
    if summary.failures.iter().any(|f| f.starts_with("process")) {
        exit::RUN_FAILED
    } else if summary.expectations_met {
        exit::OK
    } else {
        exit::EXPECTATION_FAILED
    }
}

/// Loads the scenario, runs it and cleans up: the summary, or the exit code of a run that
/// could not be made (the reason already printed).
pub fn execute(args: &StartArgs, timing: Option<&TimingOptions>) -> Result<Summary, u8> {
    let scenario = match Scenario::load(&args.scenario) {
        Ok(mut s) => {
            match args.mode.as_deref() {
                Some("realtime") => s.mode = scenario::TimeMode::Realtime,
                Some("lockstep") => s.mode = scenario::TimeMode::Lockstep,
                _ => {}
            }
            s
        }
        Err(e) => {
            eprintln!("launcher: invalid scenario: {e}");
            return Err(exit::BAD_INPUT);
        }
    };
    let run_id = match &args.run_id {
        Some(id) => id.clone(),
        None => {
            let t = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_millis() % 100_000_000)
                .unwrap_or(0);
            format!("{}-{}-{t}", scenario.name, std::process::id())
        }
    };
    if let Err(e) = ipc_types::validate_run_id(&run_id) {
        eprintln!("launcher: --run-id: {e}");
        return Err(exit::BAD_INPUT);
    }
    // A run whose launcher was killed leaves its shared memory behind: remove it now.
    for (id, n) in runtime::clean_dead_runs(&run_id) {
        eprintln!("launcher: removed {n} stale files of dead run {id}");
    }
    let result = run(args, &scenario, &run_id, timing);
    // Every port and process of the run is gone by now, except observers that joined it (an
    // attached recorder closes its file once the plant is gone): let them leave first, then
    // remove what the run left in shared memory.
    let t0 = std::time::Instant::now();
    while runtime::nodes_alive(&run_id) > 0 && t0.elapsed() < std::time::Duration::from_secs(3) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    runtime::remove_run_resources(&run_id);
    if let Some(t) = timing {
        let _ = std::fs::remove_file(&t.baseline_socket);
    }
    result.map_err(|e| {
        eprintln!("launcher: run {run_id} failed: {e:#}");
        exit::RUN_FAILED
    })
}

/// Sums of squared estimation errors, matched tick by tick against the truth.
#[derive(Default)]
struct EstimationWatch {
    truths: std::collections::VecDeque<(u64, [f64; 12], [f64; 4])>,
    pending: std::collections::VecDeque<EstimatedState>,
    n: u64,
    pos2: f64,
    vel2: f64,
    att2: f64,
    rate2: f64,
    max_pos: f64,
    degraded: u64,
}

impl EstimationWatch {
    fn truth(&mut self, t: &Truth) {
        if self.truths.len() >= 4096 {
            self.truths.pop_front();
        }
        self.truths
            .push_back((t.header.sim_time_ns, t.x(), t.quat_gb));
        self.settle();
    }

    fn estimate(&mut self, e: &EstimatedState) {
        self.pending.push_back(*e);
        self.settle();
    }

    /// Compares every pending estimate whose tick's truth has arrived.
    fn settle(&mut self) {
        let Some(&(newest, _, _)) = self.truths.back() else {
            return;
        };
        while let Some(e) = self.pending.front().copied() {
            let t = e.header.sim_time_ns;
            if t > newest {
                break;
            }
            self.pending.pop_front();
            while self.truths.front().is_some_and(|(tt, _, _)| *tt < t) {
                self.truths.pop_front();
            }
            let Some(&(tt, x, q)) = self.truths.front() else {
                continue;
            };
            if tt != t {
                continue;
            }
            let d = |a: usize| (0..3).map(|i| (e.x[a + i] - x[a + i]).powi(2)).sum::<f64>();
            self.n += 1;
            self.pos2 += d(0);
            self.vel2 += d(6);
            self.rate2 += d(9);
            self.max_pos = self.max_pos.max(d(0).sqrt());
            // The angle between the two attitudes: 2 acos |<q, q_est>|.
            let dot: f64 = (0..4).map(|i| q[i] * e.quat_gb[i]).sum::<f64>().abs();
            let angle = 2.0 * dot.min(1.0).acos();
            self.att2 += angle * angle;
            if e.health != ipc_types::estimate_health::OK {
                self.degraded += 1;
            }
        }
    }

    fn figures(&self, mode: scenario::EstimatorMode) -> crate::summary::EstimationRms {
        let n = self.n.max(1) as f64;
        crate::summary::EstimationRms {
            mode: match mode {
                scenario::EstimatorMode::Truth => "truth",
                scenario::EstimatorMode::Filter => "filter",
            }
            .into(),
            samples: self.n,
            position_m: (self.pos2 / n).sqrt(),
            velocity_mps: (self.vel2 / n).sqrt(),
            attitude_rad: (self.att2 / n).sqrt(),
            body_rates_radps: (self.rate2 / n).sqrt(),
            max_position_m: self.max_pos,
            degraded_ticks: self.degraded,
        }
    }
}

/// What the launcher tracks of the flight.
struct Watch {
    timing: Option<crate::timing::TimingWatch>,
    estimation: EstimationWatch,
    wayset: scenario::Wayset,
    hold_ns: u64,
    end_ns: u64,
    entered_ns: Option<u64>,
    reached: bool,
    last_t_ns: u64,
    /// The tick whose truth ended the flight: what the others sent up to it still belongs
    /// to the flight, though it arrives after that truth (in lockstep a flight can run
    /// hundreds of ticks between two drains, the truth topic drained first).
    ended_at_ns: Option<u64>,
    next_seq: u64,
    digest: Fnv,
    guidance: GuidanceWatch,
    sup: Supervision,
    s: Summary,
}

impl Watch {
    fn truth(&mut self, t: &Truth) -> bool {
        let h = t.header;
        if h.seq != self.next_seq {
            self.s.truth_gaps += 1;
        }
        self.next_seq = h.seq + 1;
        self.s.truth_messages += 1;
        self.estimation.truth(t);
        self.sup.truth(t);
        if let Some(tw) = &mut self.timing {
            tw.truth(t);
        }
        runtime::digest::feed_truth(&mut self.digest, t);
        self.last_t_ns = h.sim_time_ns;
        fold_rotor_maxima(
            (&t.spin_radps, &t.tilt_eps_rad, &t.tilt_eta_rad),
            &mut self.s.max_spin_applied_radps,
            &mut self.s.max_tilt_rad,
        );
        self.s.plant_clamps = t.clamp_count;
        self.s.late_commands = t.late_commands;
        let x = t.x();
        if self.wayset.contains(&x) {
            let entered = *self.entered_ns.get_or_insert(h.sim_time_ns);
            let c = &self.wayset.center;
            let err =
                ((x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2) + (x[2] - c[2]).powi(2)).sqrt();
            self.s.max_position_error_after_entry_m = Some(
                self.s
                    .max_position_error_after_entry_m
                    .unwrap_or(0.0)
                    .max(err),
            );
            if h.sim_time_ns - entered >= self.hold_ns {
                self.reached = true;
                return true;
            }
        } else {
            self.entered_ns = None;
            self.s.max_position_error_after_entry_m = None;
        }
        h.sim_time_ns >= self.end_ns
    }

    fn plan(&mut self, p: &Plan) {
        let g = &mut self.guidance;
        g.plans += 1;
        let t_k = p.header.sim_time_ns;
        // Samples the guidance never took (it was stalled, or slower than its sampling
        // time) are deadlines missed too, counted as the guidance counts them: after the
        // plan of t_prev it owes the sample at the next multiple of t_s.
        if let Some(prev) = g.last_sample_ns
            && p.sample_ns > 0
        {
            let next = (prev / p.sample_ns + 1) * p.sample_ns;
            if t_k >= next + p.sample_ns {
                let skipped = (t_k - next) / p.sample_ns;
                g.deadline_misses += skipped;
                let detail = format!(
                    "{skipped} samples from t = {:.3} s skipped: no solve was ready for them",
                    next as f64 * 1e-9
                );
                self.sup.push(
                    t_k,
                    ipc_types::event_kind::DEADLINE_MISSED,
                    ipc_types::plan_status::PREVIOUS_SHIFTED,
                    "guidance",
                    &detail,
                );
            }
        }
        g.last_sample_ns = Some(t_k);
        g.solve_ms.push(p.solve_ns as f64 * 1e-6);
        g.iterations.push(u64::from(p.iterations));
        g.deadline_misses += u64::from(p.deadline_missed);
        if p.deadline_missed != 0 {
            let detail = format!(
                "solve of t = {:.3} s hit its budget after {} SQP iterations ({:.1} ms): {}",
                p.header.sim_time_ns as f64 * 1e-9,
                p.iterations,
                p.solve_ns as f64 * 1e-6,
                match p.status {
                    ipc_types::plan_status::CONVERGED => "converged",
                    ipc_types::plan_status::DEGRADED => "best acceptable iterate published",
                    _ => "previous plan shifted",
                }
            );
            self.sup.push(
                p.header.sim_time_ns,
                event_kind::DEADLINE_MISSED,
                p.status,
                "guidance",
                &detail,
            );
        }
        match p.status {
            ipc_types::plan_status::CONVERGED => {
                g.converged += 1;
                g.statuses.push('C');
            }
            ipc_types::plan_status::DEGRADED => {
                g.degraded += 1;
                g.statuses.push('D');
            }
            _ => {
                g.previous_shifted += 1;
                g.statuses.push('P');
            }
        }
        let n = p.horizon as usize;
        g.max_predicted_spin = p.spin_radps[..n]
            .iter()
            .flatten()
            .fold(g.max_predicted_spin, |m, v| m.max(*v));
    }

    fn actuators(&mut self, a: &Actuators) {
        fold_rotor_maxima(
            (&a.demand_spin_radps, &a.demand_eps_rad, &a.demand_eta_rad),
            &mut self.s.max_spin_demand_radps,
            &mut self.s.max_tilt_demand_rad,
        );
        if a.saturation & !saturation::LIMITS_OFF != 0 {
            self.s.saturated_commands += 1;
        }
    }
}

/// Folds four rotors' (spin, eps, eta) into the largest spin and the largest |tilt|.
fn fold_rotor_maxima(
    rotors: (&[f64; 4], &[f64; 4], &[f64; 4]),
    max_spin: &mut f64,
    max_tilt: &mut f64,
) {
    let (spin, eps, eta) = rotors;
    for k in 0..4 {
        *max_spin = max_spin.max(spin[k]);
        *max_tilt = max_tilt.max(eps[k].abs()).max(eta[k].abs());
    }
}

/// What the launcher gathers of `guidance/plan`.
#[derive(Default)]
struct GuidanceWatch {
    plans: u64,
    converged: u64,
    degraded: u64,
    previous_shifted: u64,
    deadline_misses: u64,
    solve_ms: Vec<f64>,
    iterations: Vec<u64>,
    max_predicted_spin: f64,
    statuses: String,
    /// The sampling instant of the newest plan.
    last_sample_ns: Option<u64>,
}

struct Ports {
    timing: Option<crate::timing::TimingPorts>,
    plans: Option<Sub<Plan>>,
    truth: Sub<Truth>,
    estimates: Sub<EstimatedState>,
    wrench: Sub<Wrench>,
    actuators: Sub<Actuators>,
    health: Vec<(ServiceId, Sub<Health>)>,
}

fn drain(
    ports: &Ports,
    watch: &mut Watch,
    done: &mut bool,
    last_health: &mut BTreeMap<&'static str, Health>,
) -> Result<()> {
    while let Some(t) = ports.truth.try_recv()? {
        if !*done {
            *done = watch.truth(&t);
            if *done {
                watch.ended_at_ns = Some(t.header.sim_time_ns);
            }
        }
    }
    // Whether a message of sim time `t_ns` is of the flight.
    let of_flight =
        |w: &Watch, done: bool, t_ns: u64| !done || w.ended_at_ns.is_some_and(|e| t_ns <= e);
    if let (Some(tp), Some(tw)) = (&ports.timing, &mut watch.timing) {
        tp.drain(tw)?;
    }
    while let Some(e) = ports.estimates.try_recv()? {
        if let Some(tw) = &mut watch.timing {
            tw.stage(1, &e.header);
        }
        if of_flight(watch, *done, e.header.sim_time_ns) {
            watch.estimation.estimate(&e);
        }
    }
    if let (Some(tp), Some(tw)) = (&ports.timing, &mut watch.timing) {
        tp.drain_wrench(tw)?;
    }
    while let Some(w) = ports.wrench.try_recv()? {
        if of_flight(watch, *done, w.header.sim_time_ns) {
            watch.sup.wrench(&w);
        }
    }
    while let Some(a) = ports.actuators.try_recv()? {
        if let Some(tw) = &mut watch.timing {
            tw.stage(3, &a.header);
        }
        if a.header.source_sim_time_ns <= watch.last_t_ns {
            watch.actuators(&a);
        }
        if of_flight(watch, *done, a.header.sim_time_ns) {
            watch.sup.actuators(&a);
        }
    }
    if let Some(sub) = &ports.plans {
        while let Some(p) = sub.try_recv()? {
            if of_flight(watch, *done, p.header.sim_time_ns) {
                watch.plan(&p);
            }
        }
    }
    for (id, sub) in &ports.health {
        while let Some(h) = sub.try_recv()? {
            if of_flight(watch, *done, h.header.sim_time_ns) {
                watch.sup.health(*id, &h);
            }
            last_health.insert(id.name(), h);
        }
    }
    Ok(())
}

fn run(
    args: &StartArgs,
    sc: &Scenario,
    run_id: &str,
    timing: Option<&TimingOptions>,
) -> Result<Summary> {
    let stop = StopFlag::install()?;
    let bins = bin_dir(args.bin_dir.as_deref())?;
    let bus = Bus::new(run_id, "launcher")?;
    // The run's shared memory is its user's alone (iceoryx2 leaves its node counter open to
    // everyone).
    runtime::restrict_run_files(run_id);
    // Every topic exists before any process starts, with the one QoS of the runtime.
    bus.ensure_topic::<Truth>(Topic::PlantTruth)?;
    bus.ensure_topic::<Imu>(Topic::PlantImu)?;
    bus.ensure_topic::<Mocap>(Topic::PlantMocap)?;
    bus.ensure_topic::<Range>(Topic::PlantRange)?;
    bus.ensure_topic::<ipc_types::Esc>(Topic::PlantEsc)?;
    bus.ensure_topic::<EstimatedState>(Topic::EstimatorState)?;
    bus.ensure_topic::<Setpoint>(Topic::CommanderSetpoint)?;
    bus.ensure_topic::<Wrench>(Topic::ControllerWrench)?;
    bus.ensure_topic::<Actuators>(Topic::MixerActuators)?;
    bus.ensure_topic::<RunControl>(Topic::LauncherControl)?;
    bus.ensure_topic::<Plan>(Topic::GuidancePlan)?;
    bus.ensure_topic::<Hops>(Topic::EstimatorHops)?;
    bus.ensure_topic::<Event>(Topic::LauncherEvents)?;
    let ports = Ports {
        timing: match timing {
            Some(_) => Some(crate::timing::TimingPorts::new(&bus)?),
            None => None,
        },
        plans: match sc.guidance {
            Some(_) => Some(bus.subscriber_unwoken(Topic::GuidancePlan)?),
            None => None,
        },
        // The launcher drains on its own cadence (SUPERVISOR_PERIOD): it is not one more
        // process to wake on every tick. The queues hold a second of 1 kHz messages.
        truth: bus.subscriber_unwoken(Topic::PlantTruth)?,
        estimates: bus.subscriber_unwoken(Topic::EstimatorState)?,
        wrench: bus.subscriber_unwoken(Topic::ControllerWrench)?,
        actuators: bus.subscriber_unwoken(Topic::MixerActuators)?,
        health: ServiceId::ALL
            .iter()
            .map(|&s| Ok((s, bus.subscriber_unwoken::<Health>(Topic::Health(s))?)))
            .collect::<Result<_>>()?,
    };
    let mut setpoint = bus.publisher::<Setpoint>(Topic::CommanderSetpoint, Delivery::Reliable)?;
    let mut control = bus.publisher::<RunControl>(Topic::LauncherControl, Delivery::Reliable)?;
    let events = bus.publisher::<Event>(Topic::LauncherEvents, Delivery::Reliable)?;
    let mut last_health: BTreeMap<&'static str, Health> = BTreeMap::new();
    let scenario_path = std::fs::canonicalize(&sc.file)
        .with_context(|| format!("resolving {}", sc.file.display()))?;

    let mut watch = Watch {
        timing: timing.map(|_| {
            crate::timing::TimingWatch::new(sc.estimator == scenario::EstimatorMode::Filter)
        }),
        estimation: EstimationWatch::default(),
        wayset: sc.wayset,
        hold_ns: (sc.hold_s * 1e9).round() as u64,
        end_ns: (sc.time_limit_s * 1e9).round() as u64,
        entered_ns: None,
        reached: false,
        last_t_ns: 0,
        ended_at_ns: None,
        next_seq: 0,
        digest: Fnv::default(),
        guidance: GuidanceWatch::default(),
        sup: Supervision::new(events, &sc.faults, sc.expect.fallback),
        s: Summary {
            run_id: run_id.into(),
            scenario: sc.name.clone(),
            scenario_file: sc.file.display().to_string(),
            mode: sc.mode.name().into(),
            ..Summary::default()
        },
    };
    let mut done = false;

    // Downstream first, so each is listening before anything flows.
    let mut procs: Vec<Proc> = Vec::new();
    let recording = (!args.no_record).then(|| args.output_dir.join(format!("{run_id}.mcap")));
    if let Some(path) = &recording {
        procs.push(Proc::spawn(
            &bins,
            ServiceId::Recorder.name(),
            run_id,
            &scenario_path,
            sc.mode.name(),
            &["--output".as_ref(), path.as_os_str()],
            &[],
        )?);
    }
    let downstream: Vec<ServiceId> = ServiceId::ALL
        .into_iter()
        .filter(|&id| {
            id != ServiceId::Plant
                && id != ServiceId::Recorder
                && (id != ServiceId::Guidance || sc.guidance.is_some())
        })
        .collect();
    let baseline_env: Vec<(&str, &std::ffi::OsStr)> = timing
        .map(|t| {
            vec![(
                runtime::baseline::BASELINE_ENV,
                t.baseline_socket.as_os_str(),
            )]
        })
        .unwrap_or_default();
    // A flight service's process (at the start, and again for a restart).
    let spawn_service = |id: ServiceId| {
        Proc::spawn(
            &bins,
            id.name(),
            run_id,
            &scenario_path,
            sc.mode.name(),
            &[],
            if id == ServiceId::Estimator {
                &baseline_env
            } else {
                &[]
            },
        )
    };
    for &id in &downstream {
        procs.push(spawn_service(id)?);
    }
    let ready = |lh: &BTreeMap<&'static str, Health>, id: ServiceId| {
        lh.get(id.name())
            .is_some_and(|h| h.state >= service_state::READY)
    };
    // The recorder too: its subscribers must exist before the mission goes out, since
    // setpoints keep no history (a recorder that came up late missed the first setpoint).
    let mut listening = downstream.clone();
    if recording.is_some() {
        listening.push(ServiceId::Recorder);
    }
    await_ready(
        &listening,
        &ports,
        &mut watch,
        &mut last_health,
        &mut procs,
        &stop,
        ready,
    )?;
    crate::supervise::publish_mission(&mut setpoint, &sc.mission)?;

    procs.push(Proc::spawn(
        &bins,
        ServiceId::Plant.name(),
        run_id,
        &scenario_path,
        sc.mode.name(),
        &[],
        &baseline_env,
    )?);
    await_ready(
        &[ServiceId::Plant],
        &ports,
        &mut watch,
        &mut last_health,
        &mut procs,
        &stop,
        ready,
    )?;
    // Cores and priorities, applied to every thread of each process now that all are READY.
    let mut realtime_settings = Vec::new();
    // A realtime run that asks for realtime settings also keeps the cores out of deep idle
    // states for its duration (PM QoS: 0 us wakeup latency while the file stays open): on a
    // virtual machine's halt-polling idle driver, an idle core otherwise exits to the host
    // and wakes tens of microseconds late.
    let _dma_latency = if sc.mode == scenario::TimeMode::Realtime && !sc.realtime.is_empty() {
        match hold_cpu_dma_latency() {
            Ok(f) => {
                realtime_settings.push("cpu_dma_latency: held at 0 us (no deep idle)".into());
                Some(f)
            }
            Err(e) => {
                let msg = format!("cpu_dma_latency: refused: {e}");
                eprintln!("launcher: {msg}");
                realtime_settings.push(msg);
                None
            }
        }
    } else {
        None
    };
    for rt in &sc.realtime {
        if sc.mode == scenario::TimeMode::Lockstep {
            // Lockstep waits poll: a SCHED_FIFO poller pinned beside the process it waits
            // for would starve it (a lockstep run of timing.toml crawled at ~1% of real time).
            realtime_settings.push(format!(
                "{}: not applied in lockstep (its waits poll; realtime settings are for realtime runs)",
                rt.service
            ));
            continue;
        }
        if let Some(p) = procs.iter().find(|p| p.name == rt.service) {
            let outcome = p.apply_realtime(rt.cpu, rt.priority);
            if outcome.contains("refused") {
                eprintln!("launcher: {outcome}");
            }
            realtime_settings.push(outcome);
        }
    }
    // Every publisher of the run exists now; the drains of await_ready have connected the
    // launcher's subscribers to them. The recorder connects on its own: wait until it says
    // every topic is, so it misses nothing. Then start simulated time.
    if recording.is_some() {
        let connected = |lh: &BTreeMap<&'static str, Health>, id: ServiceId| {
            lh.get(id.name())
                .is_some_and(|h| h.inputs_expected > 0 && h.inputs_connected >= h.inputs_expected)
        };
        await_ready(
            &[ServiceId::Recorder],
            &ports,
            &mut watch,
            &mut last_health,
            &mut procs,
            &stop,
            connected,
        )?;
    }
    let wall0 = clock::monotonic_ns();
    control.publish(0, 0, |c| c.command = run_command::START)?;
    let mut last_progress = (Instant::now(), 0u64);
    let mut recorder_gone = false;
    let mut failures = Vec::new();
    let mut player = FaultPlayer::new(&sc.faults);
    // Flight processes that exited and were not restarted (killed by a fault): the run
    // goes on without them, on the others' fallbacks.
    let mut gone: Vec<&'static str> = Vec::new();
    let mut restarts: BTreeMap<&'static str, u32> = BTreeMap::new();
    // A restarted controller's pid: it gets the mission once it is READY (its subscriber
    // exists then; the setpoints keep no history).
    let mut mission_for: Option<u32> = None;
    // Lockstep breakpoints (the plant PAUSED before the tick a kill or stall is due at): the
    // one resumed last; the processes killed and not yet reaped; the successors not yet
    // READY. The plant goes on once both lists are empty.
    let mut resumed_ns: Option<u64> = None;
    let mut unreaped: Vec<&'static str> = Vec::new();
    let mut unready: Vec<(&'static str, u32)> = Vec::new();
    let guidance_sample_ns = sc
        .guidance
        .as_ref()
        .map(|g| (g.sample_time_s * 1e9).round() as u64);
    'flight: while !done {
        ports.truth.wait(SUPERVISOR_PERIOD)?;
        drain(&ports, &mut watch, &mut done, &mut last_health)?;
        if let Some(pid) = mission_for
            && last_health
                .get(ServiceId::Controller.name())
                .is_some_and(|h| h.pid == pid && h.state >= service_state::READY)
        {
            crate::supervise::publish_mission(&mut setpoint, &sc.mission)?;
            mission_for = None;
        }
        let paused_ns = last_health
            .get(ServiceId::Plant.name())
            .filter(|h| h.state == service_state::PAUSED)
            .map(|h| h.header.sim_time_ns)
            .filter(|&t| resumed_ns != Some(t));
        let now_ns = paused_ns.map_or(watch.last_t_ns, |t| t.max(watch.last_t_ns));
        // A fault is played at the breakpoint once the guidance, which solves on its own
        // between the ticks, has published the plan of the last sample before it: then no
        // process is in the middle of anything.
        let guidance_idle = |t: u64| match guidance_sample_ns {
            Some(s) if !gone.contains(&ServiceId::Guidance.name()) && t > 0 => watch
                .guidance
                .last_sample_ns
                .is_some_and(|l| l >= (t - 1) / s * s),
            _ => true,
        };
        let play_ns = match paused_ns {
            Some(t) if guidance_idle(t) => t,
            _ => watch.last_t_ns,
        };
        // The plant resumes only once what was killed is reaped (a process already gone is
        // not reaped again).
        let killed = player.tick(play_ns, &procs, &mut watch.sup);
        unreaped.extend(killed.into_iter().filter(|n| !gone.contains(n)));
        for proc in procs.iter_mut() {
            let name = proc.name;
            if name == ServiceId::Recorder.name() || gone.contains(&name) {
                continue;
            }
            let Some(st) = proc.poll() else {
                continue;
            };
            let t_ns = now_ns;
            unreaped.retain(|&n| n != name);
            // Reaped: iceoryx2 sees the node dead; remove its ports so no publisher waits on
            // its queue, and so a successor starts clean.
            let cleaned = bus.cleanup_dead_nodes();
            let detail = format!("{st} (pid {}); {cleaned} dead node(s) cleaned", proc.pid());
            watch
                .sup
                .push(t_ns, event_kind::PROCESS_EXITED, 0, name, &detail);
            watch.sup.forget(name);
            eprintln!(
                "launcher: {name} exited at t = {:.3} s: {detail}",
                t_ns as f64 * 1e-9
            );
            let allowed = sc.restart.get(name).copied().unwrap_or(0);
            let made = restarts.entry(name).or_insert(0);
            if *made < allowed {
                *made += 1;
                let id = ServiceId::from_name(name).context("a service of the run")?;
                *proc = spawn_service(id)?;
                watch.sup.restarts += 1;
                let detail = format!("restart {} of {allowed}: pid {}", *made, proc.pid());
                watch
                    .sup
                    .push(t_ns, event_kind::PROCESS_RESTARTED, 0, name, &detail);
                eprintln!("launcher: {name} restarted ({detail})");
                if id == ServiceId::Controller {
                    mission_for = Some(proc.pid());
                }
                unready.push((name, proc.pid()));
            } else if player.killed(name) {
                gone.push(name);
            } else {
                failures.push(format!(
                    "process {name} (pid {}) exited during the run with {st}",
                    proc.pid()
                ));
                break 'flight;
            }
        }
        unready.retain(|&(name, pid)| {
            !last_health
                .get(name)
                .is_some_and(|h| h.pid == pid && h.state >= service_state::READY)
        });
        if let Some(t) = paused_ns
            && play_ns == t
            && unreaped.is_empty()
            && unready.is_empty()
            && mission_for.is_none()
        {
            control.publish(t, t, |c| c.command = run_command::RESUME)?;
            resumed_ns = Some(t);
        }
        // A killed plant takes simulated time with it: the run ends there (the others have
        // no clock left to fall back on).
        if gone.contains(&ServiceId::Plant.name()) {
            eprintln!(
                "launcher: the plant is gone at t = {:.3} s: the run ends",
                watch.last_t_ns as f64 * 1e-9
            );
            break 'flight;
        }
        let alive: Vec<&'static str> = procs
            .iter()
            .map(|p| p.name)
            .filter(|n| !gone.contains(n) && *n != ServiceId::Recorder.name())
            .collect();
        watch.sup.check_heartbeats(watch.last_t_ns, &alive);
        // A dead recorder must not hold up the flight: once it is reaped, remove its ports so
        // no reliable publisher waits on its queue.
        if !recorder_gone
            && let Some(r) = procs
                .iter_mut()
                .find(|p| p.name == ServiceId::Recorder.name())
            && let Some(st) = r.poll()
        {
            recorder_gone = true;
            unreaped.retain(|&n| n != ServiceId::Recorder.name());
            let n = bus.cleanup_dead_nodes();
            let detail = format!("{st} (pid {}); {n} dead node(s) cleaned", r.pid());
            // In the summary; the recording it was for cannot hold it any more.
            watch.sup.push(
                now_ns,
                event_kind::PROCESS_EXITED,
                0,
                ServiceId::Recorder.name(),
                &detail,
            );
            eprintln!(
                "launcher: the recorder exited at t = {:.3} s: {detail}; the flight goes on, the recording is incomplete",
                now_ns as f64 * 1e-9
            );
        }
        if watch.s.truth_messages != last_progress.1 {
            last_progress = (Instant::now(), watch.s.truth_messages);
        } else if last_progress.0.elapsed().as_secs_f64() > args.stall_timeout_s {
            failures.push(format!(
                "process stall: no plant/truth for {} s at t = {:.3} s",
                args.stall_timeout_s,
                watch.last_t_ns as f64 * 1e-9
            ));
            break;
        }
        if stop.is_set() {
            failures.push("process interrupted: the launcher got SIGINT or SIGTERM".into());
            break;
        }
    }
    player.resume_all(&procs);
    // What is still queued of the flight, then nothing more: the drains while the processes
    // stop ignore what comes (its events would miss the recording).
    drain(&ports, &mut watch, &mut done, &mut last_health)?;
    watch.ended_at_ns = None;
    let wall1 = clock::monotonic_ns();
    // CPU time of each process over the flight, read before it is stopped and reaped.
    let cpu: BTreeMap<&'static str, f64> = procs
        .iter()
        .filter_map(|p| Some((p.name, p.cpu_seconds()?)))
        .collect();

    // Stop upstream first; keep draining so no publisher is held on a full queue.
    let order = ServiceId::ALL;
    for id in order {
        if let Some(p) = procs.iter_mut().find(|p| p.name == id.name()) {
            // The run has ended: what still arrives is drained, not evaluated.
            let mut ignore = true;
            let clean = p.stop(Duration::from_secs(3), || {
                let _ = drain(&ports, &mut watch, &mut ignore, &mut last_health);
            });
            if !clean {
                failures.push(format!(
                    "process {} did not stop on SIGTERM within 3 s and was killed",
                    id.name()
                ));
            }
        }
    }
    let mut ignore = true;
    drain(&ports, &mut watch, &mut ignore, &mut last_health)?;

    let mut s = std::mem::take(&mut watch.s);
    s.reached_wayset = watch.reached;
    s.time_to_wayset_s = watch
        .entered_ns
        .filter(|_| watch.reached)
        .map(|t| t as f64 * 1e-9);
    s.sim_time_s = watch.last_t_ns as f64 * 1e-9;
    s.wall_time_s = (wall1 - wall0) as f64 * 1e-9;
    s.realtime_factor = if s.wall_time_s > 0.0 {
        s.sim_time_s / s.wall_time_s
    } else {
        0.0
    };
    s.truth_digest = format!("{:016x}", watch.digest.finish());
    s.estimation_rms = watch.estimation.figures(sc.estimator);
    s.realtime_settings = realtime_settings;
    s.faults = sc
        .faults
        .iter()
        .map(|f| format!("{} at {} s", f.name(), f.at_s))
        .collect();
    s.fault_response = watch.sup.response();
    s.restarts = watch.sup.restarts;
    s.envelope = watch.sup.envelope.clone();
    s.events = std::mem::take(&mut watch.sup.list);
    s.events_unlisted = watch.sup.unlisted;
    if let (Some(tw), Some(t)) = (watch.timing.take(), timing) {
        let title = format!("latency of run {run_id} ({}, load {})", sc.name, t.load);
        if let Err(e) = crate::timing::write_histograms(&tw, &t.histogram, &title) {
            eprintln!("launcher: {e:#}");
        }
        s.timing = Some(tw.figures(t.load, &s, &watch.guidance.solve_ms));
    }
    if sc.guidance.is_some() {
        let g = &mut watch.guidance;
        g.solve_ms.sort_by(f64::total_cmp);
        g.iterations.sort_unstable();
        s.guidance_deadline_misses = Some(g.deadline_misses);
        s.guidance = Some(crate::summary::GuidanceFigures {
            plans: g.plans,
            converged: g.converged,
            degraded: g.degraded,
            previous_shifted: g.previous_shifted,
            solve_ms: crate::summary::Percentiles::of(&g.solve_ms),
            iterations_p50: g
                .iterations
                .get(g.iterations.len() / 2)
                .copied()
                .unwrap_or(0),
            iterations_max: g.iterations.last().copied().unwrap_or(0),
            max_predicted_spin_radps: g.max_predicted_spin,
            statuses: std::mem::take(&mut g.statuses),
        });
    }
    for p in &mut procs {
        let h = last_health.get(p.name).copied().unwrap_or_default();
        let exit = match p.poll() {
            Some(st) if st.success() => "ok".to_string(),
            Some(st) if gone.contains(&p.name) || player.killed(p.name) => {
                format!("killed by the scenario's fault ({st})")
            }
            Some(st) => {
                failures.push(format!("process {} exited with {st}", p.name));
                st.to_string()
            }
            None => "running".into(),
        };
        s.services.insert(
            p.name.into(),
            ServiceFigures {
                steps: h.steps,
                mean_step_us: if h.steps > 0 {
                    h.step_wall_ns_total as f64 / h.steps as f64 * 1e-3
                } else {
                    0.0
                },
                max_step_us: h.step_wall_ns_max as f64 * 1e-3,
                rejected_inputs: h.rejected_inputs,
                deadline_misses: h.deadline_misses,
                limit_events: h.limit_events,
                cpu_s: cpu.get(p.name).copied().unwrap_or(0.0),
                cpu_share: cpu.get(p.name).copied().unwrap_or(0.0)
                    / ((wall1 - wall0) as f64 * 1e-9).max(1e-9),
                exit,
            },
        );
    }
    if let Some(path) = &recording {
        let h = last_health
            .get(ServiceId::Recorder.name())
            .copied()
            .unwrap_or_default();
        let exited_ok = s
            .services
            .get(ServiceId::Recorder.name())
            .is_some_and(|f| f.exit == "ok");
        s.recording = Some(path.display().to_string());
        s.recording_complete = Some(exited_ok && h.state == service_state::STOPPING);
        s.recording_gaps = Some(h.extra);
        s.recording_messages = Some(h.steps);
    }
    drop(procs);
    failures.retain(|f| !f.starts_with("process recorder"));
    failures.sort();
    failures.dedup();
    let mut expect_failures = Vec::new();
    let e = &sc.expect;
    if let Some(want) = e.reached_wayset
        && want != s.reached_wayset
    {
        expect_failures.push(format!(
            "expected reached_wayset = {want}, got {}",
            s.reached_wayset
        ));
    }
    if let Some(above) = e.max_spin_demand_above_radps
        && s.max_spin_demand_radps <= above
    {
        expect_failures.push(format!(
            "expected a demanded spin above {above} rad/s, got at most {:.3}",
            s.max_spin_demand_radps
        ));
    }
    if let Some(most) = e.max_tilt_at_most_rad
        && s.max_tilt_rad > most
    {
        expect_failures.push(format!(
            "expected no applied rotor tilt above {most} rad, got {:.6}",
            s.max_tilt_rad
        ));
    }
    if let Some(most) = e.guidance_deadline_misses_at_most {
        let misses = s.guidance_deadline_misses.unwrap_or(0);
        if misses > most {
            expect_failures.push(format!(
                "expected at most {most} guidance deadline misses, got {misses}"
            ));
        }
    }
    if let Some(most) = e.max_spin_applied_at_most_radps
        && s.max_spin_applied_radps > most
    {
        expect_failures.push(format!(
            "expected no applied spin above {most} rad/s, got {:.6}",
            s.max_spin_applied_radps
        ));
    }
    let est = &s.estimation_rms;
    for (name, bound, got) in [
        (
            "RMS position error",
            e.estimation_position_rms_at_most_m,
            est.position_m,
        ),
        (
            "RMS attitude error",
            e.estimation_attitude_rms_at_most_rad,
            est.attitude_rad,
        ),
        (
            "largest position error",
            e.estimation_position_max_at_most_m,
            est.max_position_m,
        ),
    ] {
        if let Some(most) = bound
            && got > most
        {
            expect_failures.push(format!(
                "expected an estimation {name} of at most {most}, got {got:.6}"
            ));
        }
    }
    if let Some(want) = e.fallback {
        match (&s.fault_response, e.fallback_within_s) {
            (Some(r), within) => match r.fallback_after_s {
                None => expect_failures.push(format!(
                    "expected the {} fallback after the first fault (t = {:.3} s): it never engaged",
                    want.name(),
                    r.first_fault_s
                )),
                Some(after) => {
                    if let Some(w) = within
                        && after > w
                    {
                        expect_failures.push(format!(
                            "expected the {} fallback within {w} s of the first fault, it took {after:.3} s",
                            want.name()
                        ));
                    }
                }
            },
            (None, _) => expect_failures.push(format!(
                "expected the {} fallback, but the scenario has no faults",
                want.name()
            )),
        }
    }
    let env = &s.envelope;
    for k in 0..3 {
        let axis = ["x", "y", "z"][k];
        if let Some(lo) = e.envelope_min_position_m
            && env.min_position_m[k] < lo[k]
        {
            expect_failures.push(format!(
                "expected the true {axis} to stay above {} m, it reached {:.4} m",
                lo[k], env.min_position_m[k]
            ));
        }
        if let Some(hi) = e.envelope_max_position_m
            && env.max_position_m[k] > hi[k]
        {
            expect_failures.push(format!(
                "expected the true {axis} to stay below {} m, it reached {:.4} m",
                hi[k], env.max_position_m[k]
            ));
        }
    }
    if let Some(most) = e.envelope_max_tilt_rad
        && env.max_tilt_rad > most
    {
        expect_failures.push(format!(
            "expected a tilt of at most {most} rad, got {:.4}",
            env.max_tilt_rad
        ));
    }
    // Judged on the recording; a run with --no-record has none to judge.
    if let Some(true) = e.recording_complete
        && recording.is_some()
    {
        let drops = sc
            .faults
            .iter()
            .any(|f| matches!(f.kind, scenario::faults::FaultKind::TopicDrop { .. }));
        if s.recording_complete != Some(true) {
            expect_failures
                .push("expected a complete recording: the recorder did not finish it".into());
        } else if s.recording_gaps.unwrap_or(0) > 0 && !drops {
            expect_failures.push(format!(
                "expected a complete recording: it has {} sequence gaps and no fault drops messages",
                s.recording_gaps.unwrap_or(0)
            ));
        }
    }
    if let Some(n) = e.restarts
        && s.restarts != n
    {
        expect_failures.push(format!("expected {n} process restarts, got {}", s.restarts));
    }
    if s.truth_gaps > 0 {
        expect_failures.push(format!(
            "plant/truth had {} gaps at the launcher",
            s.truth_gaps
        ));
    }
    s.expectations_met = expect_failures.is_empty() && failures.is_empty();
    s.failures = failures.into_iter().chain(expect_failures).collect();
    Ok(s)
}

/// Waits until every service of `ids` has reported READY, draining the launcher's queues
/// (which connects its subscribers to the new publishers) and watching the children. Drains
/// once more after the last READY, so the connections to the publishers created just before
/// it exist too.
fn await_ready(
    ids: &[ServiceId],
    ports: &Ports,
    watch: &mut Watch,
    last_health: &mut BTreeMap<&'static str, Health>,
    procs: &mut [Proc],
    stop: &StopFlag,
    ready: impl Fn(&BTreeMap<&'static str, Health>, ServiceId) -> bool,
) -> Result<()> {
    let t0 = Instant::now();
    let mut done = false;
    loop {
        drain(ports, watch, &mut done, last_health)?;
        if ids.iter().all(|&id| ready(last_health, id)) {
            drain(ports, watch, &mut done, last_health)?;
            return Ok(());
        }
        check_alive(procs)?;
        if t0.elapsed() > Duration::from_secs(20) {
            bail!(
                "services not ready after 20 s: {:?}",
                ids.iter()
                    .filter(|&&id| !ready(last_health, id))
                    .map(|id| id.name())
                    .collect::<Vec<_>>()
            );
        }
        if stop.is_set() {
            bail!("interrupted while starting");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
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
    for p in procs
        .iter_mut()
        .filter(|p| p.name != ServiceId::Recorder.name())
    {
        if let Some(st) = p.poll() {
            bail!(
                "process {} (pid {}) exited during the run with {st}",
                p.name,
                p.pid()
            );
        }
    }
    Ok(())
}
