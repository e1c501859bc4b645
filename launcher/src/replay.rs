//! `launcher replay <recording.mcap> --service <name>[,<name>...] [--set <table>.<key>=<value>]...
//! [--output-dir DIR] [--json]`: the named services started as real processes in a fresh run
//! namespace, fed their inputs from a lockstep recording (the same topics, types and bytes,
//! in recorded order, one tick at a time), their outputs recorded by the real recorder into
//! a new file and compared with the recorded ones message by message.
//!
//! - **Pacing.** Tick k's inputs go out once the services have answered tick k-1: as many
//!   messages on each output topic as the recording has up to k-1. No wall clock: as fast as
//!   the services go.
//! - **Order within a tick**, as the stack publishes them: the commander's, the plant's (the
//!   estimator's trigger last: the IMU, or the truth in truth mode), the estimate, the plan,
//!   the wrench. An input that a replayed service produces is taken from it, not the file.
//! - **The verdict** ([`recorder::diff`]): `identical` (every output payload equal, byte for
//!   byte, the wall-clock fields aside), or the first divergence (topic, sequence number,
//!   simulated time, field, both values) and each field's largest and RMS deviation. Exit 0
//!   identical, 1 divergent, 2 bad input (refused before anything starts), 3 a failed run.
//! - **`--set`** changes the scenario stored in the recording before the services start,
//!   with the keys and validation of a scenario file: "what does k1 = 200 change on this
//!   flight?" is one command.

use crate::procs::{Proc, bin_dir};
use anyhow::{Context, Result, anyhow};
use ipc_types::{Health, Payload, ServiceId, Topic, service_state};
use runtime::{Bus, Delivery, Message, Pub, Sub};
use scenario::Scenario;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Arguments of `launcher replay`.
#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The recording (lockstep, either encoding).
    pub recording: PathBuf,
    /// The services to replay: estimator, controller, mixer, guidance, or a chain of them
    /// (`controller,mixer`).
    #[arg(long, value_delimiter = ',', required = true)]
    pub service: Vec<String>,
    /// Change the recorded scenario before the services start: `KEY=VALUE`, the key a path
    /// (`controller.k1`, `faults[0].at-s`), the value in TOML; repeatable.
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// Directory of the replay's recording, `<dir>/<run-id>.mcap`.
    #[arg(long, default_value = "logs")]
    pub output_dir: PathBuf,
    /// Directory of the service binaries; default: the launcher's own.
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Print the report as one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// The inputs a service takes (those its scenario does not use are simply not in the file).
fn inputs(id: ServiceId) -> &'static [Topic] {
    match id {
        ServiceId::Estimator => &[
            Topic::PlantImu,
            Topic::PlantMocap,
            Topic::PlantRange,
            Topic::PlantTruth,
        ],
        ServiceId::Controller => &[
            Topic::CommanderSetpoint,
            Topic::PlantEsc,
            Topic::PlantImu,
            Topic::EstimatorState,
            Topic::GuidancePlan,
        ],
        ServiceId::Mixer => &[
            Topic::CommanderCheck,
            Topic::PlantBattery,
            Topic::PlantEsc,
            Topic::PlantImu,
            Topic::ControllerWrench,
        ],
        ServiceId::Guidance => &[Topic::EstimatorState],
        ServiceId::Plant | ServiceId::Bridge | ServiceId::Recorder | ServiceId::Mavlink => &[],
    }
}

/// The outputs of a service that the verdict compares (the estimator's `hops` are wall-clock
/// latencies, its health reports supervision: neither is compared).
fn outputs(id: ServiceId) -> &'static [Topic] {
    match id {
        ServiceId::Estimator => &[Topic::EstimatorState],
        ServiceId::Controller => &[Topic::ControllerWrench, Topic::CommanderReference],
        ServiceId::Mixer => &[Topic::MixerActuators],
        ServiceId::Guidance => &[Topic::GuidancePlan],
        ServiceId::Plant | ServiceId::Bridge | ServiceId::Recorder | ServiceId::Mavlink => &[],
    }
}

/// The order of a tick's inputs, as the stack publishes them: the commander's, the plant's
/// with the estimator's trigger last, then each stage of the chain.
fn stage(topic: Topic, trigger: Topic) -> u32 {
    match topic {
        Topic::CommanderSetpoint => 0,
        Topic::CommanderCheck => 1,
        Topic::PlantBattery => 2,
        Topic::PlantEsc => 3,
        Topic::PlantMocap => 4,
        Topic::PlantRange => 5,
        t if t == trigger => 7,
        Topic::PlantImu | Topic::PlantTruth => 6,
        Topic::EstimatorState => 8,
        Topic::GuidancePlan => 9,
        _ => 10,
    }
}

/// A publisher of recorded messages of one topic.
trait Feed {
    /// Publishes the recorded message `data` (its channel's `encoding`) as it was.
    fn send(&mut self, encoding: &str, data: &[u8]) -> Result<()>;
    /// Connects subscribers that appeared since.
    fn connect(&self) -> Result<()>;
}

struct Typed<T: Payload>(Pub<T>, Topic);

impl<T: Payload> Feed for Typed<T> {
    fn send(&mut self, encoding: &str, data: &[u8]) -> Result<()> {
        let m: T = recorder::read::decode_data(&format!("/{}", self.1.path()), encoding, data)?;
        Ok(self.0.republish(&m)?)
    }
    fn connect(&self) -> Result<()> {
        Ok(self.0.update_connections()?)
    }
}

/// The topics a replay feeds a service from the recording: the inputs of some service.
const INPUTS: [Topic; 11] = [
    Topic::PlantImu,
    Topic::PlantMocap,
    Topic::PlantRange,
    Topic::PlantTruth,
    Topic::PlantEsc,
    Topic::PlantBattery,
    Topic::EstimatorState,
    Topic::GuidancePlan,
    Topic::ControllerWrench,
    Topic::CommanderSetpoint,
    Topic::CommanderCheck,
];

/// The replayer's publisher of `topic`, of its payload type from the topic table.
fn feed(bus: &Bus, topic: Topic) -> Result<Box<dyn Feed>> {
    struct Make<'a>(&'a Bus, Topic, Option<Box<dyn Feed>>);
    impl ipc_types::TopicVisitor for Make<'_> {
        type Error = anyhow::Error;
        fn visit<T: Payload>(&mut self, topic: Topic) -> Result<()> {
            if topic == self.1 {
                self.2 = Some(Box::new(Typed(
                    self.0.publisher::<T>(topic, Delivery::Reliable)?,
                    topic,
                )));
            }
            Ok(())
        }
    }
    if !INPUTS.contains(&topic) {
        return Err(anyhow!("{} is no input a replay feeds", topic.path()));
    }
    let mut m = Make(bus, topic, None);
    ipc_types::visit_topics(&mut m)?;
    m.2.ok_or_else(|| anyhow!("{} is not a topic of the table", topic.path()))
}

/// Counts what a replayed service publishes on one topic.
trait Count {
    fn drain(&mut self) -> Result<u64>;
}

impl<T: Message> Count for Sub<T> {
    fn drain(&mut self) -> Result<u64> {
        let mut n = 0;
        while self.with_next(|_| ())?.is_some() {
            n += 1;
        }
        Ok(n)
    }
}

/// The replayer's counter of `topic`'s messages.
fn counter(bus: &Bus, topic: Topic) -> Result<Box<dyn Count>> {
    struct Make<'a>(&'a Bus, Topic, Option<Box<dyn Count>>);
    impl ipc_types::TopicVisitor for Make<'_> {
        type Error = anyhow::Error;
        fn visit<T: Payload>(&mut self, topic: Topic) -> Result<()> {
            if topic == self.1 {
                self.2 = Some(Box::new(self.0.subscriber_unwoken::<T>(topic)?));
            }
            Ok(())
        }
    }
    let mut m = Make(bus, topic, None);
    ipc_types::visit_topics(&mut m)?;
    m.2.ok_or_else(|| anyhow!("{} is not a topic of the table", topic.path()))
}

/// One recorded input to feed: its tick's simulated time, its order, the bytes.
struct Input {
    t_ns: u64,
    stage: u32,
    topic: usize,
    encoding: String,
    data: Vec<u8>,
}

/// What a recording gives a replay: the scenario, the inputs, the output counts per tick.
struct Recorded {
    scenario_text: String,
    /// The topics fed, in the order `Input::topic` counts.
    fed: Vec<Topic>,
    inputs: Vec<Input>,
    /// Per output topic, the simulated times of its messages, in order.
    outputs: Vec<(Topic, Vec<u64>)>,
    /// Messages per topic.
    counts: BTreeMap<String, u64>,
}

/// The scenario stored in the recording at `path` (`bytes`), its `extends` resolved, and the
/// mode it was recorded in (the run's metadata).
pub fn recorded_scenario(path: &Path, bytes: &[u8]) -> Result<(String, Option<String>), String> {
    let name = path.display();
    let summary = mcap::Summary::read(bytes)
        .map_err(|e| format!("{name}: not a readable MCAP recording: {e}"))?
        .ok_or_else(|| format!("{name}: no summary (the recorder did not finish the file)"))?;
    let idx = summary
        .attachment_indexes
        .iter()
        .find(|i| i.name == "scenario.toml")
        .ok_or_else(|| format!("{name}: no scenario.toml attached"))?;
    let a =
        mcap::read::attachment(bytes, idx).map_err(|e| format!("{name}: bad attachment: {e}"))?;
    let mode = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "run")
        .and_then(|m| mcap::read::metadata(bytes, m).ok())
        .and_then(|m| m.metadata.get("mode").cloned());
    Ok((String::from_utf8_lossy(&a.data).into_owned(), mode))
}

/// Reads what the replay of `services` needs from the recording at `path` (`bytes`).
fn read_recording(
    path: &Path,
    bytes: &[u8],
    services: &[ServiceId],
    trigger_of: impl Fn(&Scenario) -> Topic,
) -> Result<(Recorded, Scenario), String> {
    let name = path.display();
    let (scenario_text, mode) = recorded_scenario(path, bytes)?;
    let sc = Scenario::parse(Path::new("scenario.toml"), &scenario_text)
        .map_err(|e| format!("{name}: the recorded scenario: {e}"))?;
    if mode.as_deref() != Some("lockstep") {
        return Err(format!(
            "{name}: recorded in mode {}: a replay feeds a lockstep recording tick by tick",
            mode.as_deref().unwrap_or("(unknown)")
        ));
    }
    let mut produced: Vec<Topic> = Vec::new();
    let mut fed: Vec<Topic> = Vec::new();
    for &s in services {
        produced.extend(
            outputs(s)
                .iter()
                .filter(|t| !produced.contains(t))
                .copied()
                .collect::<Vec<_>>(),
        );
    }
    for &s in services {
        for t in inputs(s) {
            if !produced.contains(t) && !fed.contains(t) {
                fed.push(*t);
            }
        }
    }
    let trigger = trigger_of(&sc);
    let mut inputs = Vec::new();
    let mut outputs: Vec<(Topic, Vec<u64>)> = produced.iter().map(|&t| (t, Vec::new())).collect();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let by_path: std::collections::HashMap<String, Topic> = Topic::ALL
        .iter()
        .map(|&t| (format!("/{}", t.path()), t))
        .collect();
    for m in mcap::MessageStream::new(bytes).map_err(|e| format!("{name}: {e}"))? {
        let m = m.map_err(|e| format!("{name}: unreadable (truncated or corrupt): {e}"))?;
        let Some(&topic) = by_path.get(&m.channel.topic) else {
            continue;
        };
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        let known = recorder::read::type_name(&m.channel) == Some(topic.payload_name());
        if (fed.contains(&topic) || produced.contains(&topic)) && !known {
            return Err(format!(
                "{name}: {} is recorded as {}, which this build does not know (it has {})",
                m.channel.topic,
                recorder::read::type_name(&m.channel).unwrap_or("no type"),
                topic.payload_name()
            ));
        }
        if let Some(i) = fed.iter().position(|&t| t == topic) {
            inputs.push(Input {
                t_ns: m.log_time,
                stage: stage(topic, trigger),
                topic: i,
                encoding: m.channel.message_encoding.clone(),
                data: m.data.into_owned(),
            });
        } else if let Some((_, v)) = outputs.iter_mut().find(|(t, _)| *t == topic) {
            v.push(m.log_time);
        }
    }
    // Each service's trigger must be there (the side inputs may be absent: a scenario
    // without motion capture has none).
    for &s in services {
        let need: &[Topic] = match s {
            ServiceId::Estimator => &[trigger],
            ServiceId::Controller => &[Topic::EstimatorState, Topic::PlantImu],
            ServiceId::Mixer => &[Topic::ControllerWrench, Topic::PlantImu],
            _ => &[Topic::EstimatorState],
        };
        for t in need {
            let path = format!("/{}", t.path());
            if counts.get(&path).copied().unwrap_or(0) == 0 {
                return Err(format!(
                    "{name}: no {path} recorded, which the {} needs (a recording made with a topic filter?)",
                    s.name()
                ));
            }
        }
    }
    // Recorded order: by tick, then as the stack publishes within a tick, then as recorded.
    inputs.sort_by_key(|i| (i.t_ns, i.stage));
    Ok((
        Recorded {
            scenario_text,
            fed,
            inputs,
            outputs,
            counts,
        },
        sc,
    ))
}

/// What `replay` reports.
#[derive(Serialize)]
struct ReplayReport<'a> {
    recording: String,
    replay_recording: String,
    services: Vec<&'static str>,
    set: &'a [String],
    /// Ticks fed.
    ticks: u64,
    wall_s: f64,
    ticks_per_s: f64,
    #[serde(flatten)]
    verdict: recorder::diff::Report,
}

/// Runs `replay`; returns the exit code.
pub fn replay(args: &ReplayArgs) -> crate::Outcome {
    let bad = crate::Failure::bad;
    let mut services = Vec::new();
    for name in &args.service {
        match ServiceId::from_name(name.trim()) {
            Some(
                s @ (ServiceId::Estimator
                | ServiceId::Controller
                | ServiceId::Mixer
                | ServiceId::Guidance),
            ) => {
                if !services.contains(&s) {
                    services.push(s);
                }
            }
            _ => {
                return Err(bad(format!(
                    "--service {name}: not a service a replay runs (estimator, controller, mixer, guidance)"
                )));
            }
        }
    }
    let name = args.recording.display().to_string();
    let bytes =
        std::fs::read(&args.recording).map_err(|e| bad(format!("{name}: cannot read: {e}")))?;
    let trigger_of = |sc: &Scenario| estimator::Trigger::of(sc.estimator).topic();
    let (rec, recorded_sc) =
        read_recording(&args.recording, &bytes, &services, trigger_of).map_err(bad)?;
    if services.contains(&ServiceId::Guidance) && recorded_sc.guidance.is_none() {
        return Err(bad(format!(
            "{name}: the recorded scenario flies without guidance"
        )));
    }
    let text = scenario::set::apply_to_text(&rec.scenario_text, &args.set).map_err(bad)?;
    let sc = Scenario::parse(Path::new("scenario.toml"), &text)
        .map_err(|e| bad(format!("--set: the changed scenario: {e}")))?;
    if trigger_of(&sc) != trigger_of(&recorded_sc) {
        return Err(bad(
            "--set: the estimator's mode decides what a replay feeds; it cannot change".to_string(),
        ));
    }
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() % 100_000_000)
        .unwrap_or(0);
    let run_id = format!("replay-{}-{t}", std::process::id());
    std::fs::create_dir_all(&args.output_dir)
        .map_err(|e| bad(format!("{}: {e}", args.output_dir.display())))?;
    let scenario_file = args.output_dir.join(format!("{run_id}.toml"));
    let out_file = args.output_dir.join(format!("{run_id}.mcap"));
    std::fs::write(&scenario_file, &text)
        .map_err(|e| crate::Failure::failed(format!("{}: {e}", scenario_file.display())))?;
    let t0 = Instant::now();
    let fed = run(
        args,
        &run_id,
        &services,
        &rec,
        &sc,
        &scenario_file,
        &out_file,
    );
    runtime::remove_run_resources(&run_id);
    let ticks =
        fed.map_err(|e| crate::Failure::RunFailed(e.context(format!("replay {run_id} failed"))))?;
    let wall_s = t0.elapsed().as_secs_f64();
    let replayed = std::fs::read(&out_file)
        .map_err(|e| crate::Failure::failed(format!("{}: {e}", out_file.display())))?;
    let compared: BTreeSet<String> = services
        .iter()
        .flat_map(|&s| outputs(s))
        .map(|t| format!("/{}", t.path()))
        .filter(|p| rec.counts.contains_key(p))
        .collect();
    let out_name = out_file.display().to_string();
    let verdict = recorder::diff::compare(&bytes, &replayed, (&name, &out_name), &|t| {
        compared.contains(t)
    })
    .map_err(|e| crate::Failure::failed(format!("replay: {e}")))?;
    print(&verdict, &services, ticks, wall_s, &out_name);
    let code = match verdict.identical {
        true => crate::exit::OK,
        false => crate::exit::EXPECTATION_FAILED,
    };
    if args.json {
        let r = ReplayReport {
            recording: name,
            replay_recording: out_name,
            services: services.iter().map(|s| s.name()).collect(),
            set: &args.set,
            ticks,
            wall_s,
            ticks_per_s: ticks as f64 / wall_s.max(1e-9),
            verdict,
        };
        match serde_json::to_string(&r) {
            Ok(j) => println!("{j}"),
            Err(e) => eprintln!("launcher replay: {e}"),
        }
    }
    Ok(code)
}

/// The verdict as text.
fn print(v: &recorder::diff::Report, services: &[ServiceId], ticks: u64, wall_s: f64, out: &str) {
    let names: Vec<&str> = services.iter().map(|s| s.name()).collect();
    println!(
        "replayed {} over {ticks} ticks in {wall_s:.2} s ({:.0} ticks/s), outputs recorded in {out}",
        names.join(", "),
        ticks as f64 / wall_s.max(1e-9)
    );
    if v.identical {
        println!(
            "identical: {} output messages, every payload equal to the recording's",
            v.compared
        );
        return;
    }
    if let Some(d) = &v.first {
        println!("diverged: {}", d.describe(("recorded", "replayed")));
    }
    for t in v.topics.iter().filter(|t| t.first.is_some()) {
        println!(
            "  {}: {} of {} messages differ (replayed {})",
            t.topic, t.differing, t.a_messages, t.b_messages
        );
        for f in t.deviations.iter().take(5) {
            println!("    {f}");
        }
    }
}

/// Starts the recorder and the services of the replay run, feeds the inputs tick by tick,
/// stops them; the ticks fed.
fn run(
    args: &ReplayArgs,
    run_id: &str,
    services: &[ServiceId],
    rec: &Recorded,
    sc: &Scenario,
    scenario_file: &Path,
    out_file: &Path,
) -> Result<u64> {
    let bins = bin_dir(args.bin_dir.as_deref())?;
    let bus = Bus::new(run_id, "replay", runtime::WaitMode::Poll)?;
    runtime::restrict_run_files(run_id);
    bus.create_all_topics()?;
    let mut feeds: Vec<Box<dyn Feed>> = rec
        .fed
        .iter()
        .map(|&t| feed(&bus, t))
        .collect::<Result<_>>()?;
    let out_topics: Vec<Topic> = rec.outputs.iter().map(|(t, _)| *t).collect();
    let mut counters: Vec<Box<dyn Count>> = out_topics
        .iter()
        .map(|&t| counter(&bus, t))
        .collect::<Result<_>>()?;
    let health: Vec<(ServiceId, Sub<Health>)> = services
        .iter()
        .chain(&[ServiceId::Recorder])
        .map(|&s| Ok((s, bus.subscriber_unwoken::<Health>(Topic::Health(s))?)))
        .collect::<Result<_>>()?;
    let mode = "lockstep";
    let mut procs = vec![Proc::spawn(
        &bins,
        ServiceId::Recorder,
        run_id,
        scenario_file,
        mode,
        &["--output".as_ref(), out_file.as_os_str()],
        &[],
    )?];
    await_ready(&health, &[ServiceId::Recorder], &mut procs)?;
    for &s in services {
        procs.push(Proc::spawn(
            &bins,
            s,
            run_id,
            scenario_file,
            mode,
            &[],
            &[],
        )?);
    }
    await_ready(&health, services, &mut procs)?;
    for f in &feeds {
        f.connect()?;
    }
    let fed = feed_ticks(rec, &mut feeds, &mut counters, &out_topics, sc, &mut procs);
    // The services first (their last outputs reach the recorder), then the recorder, which
    // finishes the file.
    for p in procs.iter_mut().rev() {
        p.stop(Duration::from_secs(3), || {});
    }
    fed
}

/// Waits until each of `ids` reports READY (or later) on its health topic.
fn await_ready(
    health: &[(ServiceId, Sub<Health>)],
    ids: &[ServiceId],
    procs: &mut [Proc],
) -> Result<()> {
    let t0 = Instant::now();
    let mut ready = BTreeSet::new();
    while ready.len() < ids.len() {
        for (s, sub) in health {
            while let Some(h) = sub.try_recv()? {
                if h.state >= service_state::READY && ids.contains(s) {
                    ready.insert(*s);
                }
            }
        }
        for p in procs.iter_mut() {
            if let Some(st) = p.poll() {
                return Err(anyhow!("{} exited before it was ready: {st}", p.id.name()));
            }
        }
        if t0.elapsed() > Duration::from_secs(20) {
            let missing: Vec<&str> = ids
                .iter()
                .filter(|s| !ready.contains(s))
                .map(|s| s.name())
                .collect();
            return Err(anyhow!("not ready after 20 s: {}", missing.join(", ")));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

/// Feeds the inputs tick by tick, each tick once the outputs of the one before are in.
fn feed_ticks(
    rec: &Recorded,
    feeds: &mut [Box<dyn Feed>],
    counters: &mut [Box<dyn Count>],
    out_topics: &[Topic],
    sc: &Scenario,
    procs: &mut [Proc],
) -> Result<u64> {
    let grace = sc.fallbacks.grace(3) + Duration::from_secs(2);
    let mut seen = vec![0u64; out_topics.len()];
    let mut ticks = 0;
    let mut i = 0;
    let expected = |t_ns: u64| -> Vec<u64> {
        rec.outputs
            .iter()
            .map(|(_, times)| times.partition_point(|&x| x <= t_ns) as u64)
            .collect()
    };
    while i < rec.inputs.len() {
        let t_ns = rec.inputs[i].t_ns;
        while i < rec.inputs.len() && rec.inputs[i].t_ns == t_ns {
            let m = &rec.inputs[i];
            feeds[m.topic]
                .send(&m.encoding, &m.data)
                .with_context(|| format!("feeding {} at t = {t_ns} ns", rec.fed[m.topic].path()))?;
            i += 1;
        }
        ticks += 1;
        // This tick answered: as many outputs as the recording has up to it.
        let want = expected(t_ns);
        let since = Instant::now();
        loop {
            for (k, c) in counters.iter_mut().enumerate() {
                seen[k] += c.drain()?;
            }
            if seen.iter().zip(&want).all(|(s, w)| s >= w) {
                break;
            }
            if since.elapsed() > grace {
                // A diverged service (no output where the recording has one): the verdict
                // tells from the files.
                return Ok(ticks);
            }
            for p in procs.iter_mut() {
                if let Some(st) = p.poll() {
                    return Err(anyhow!("{} exited during the replay: {st}", p.id.name()));
                }
            }
            std::thread::yield_now();
        }
    }
    Ok(ticks)
}
