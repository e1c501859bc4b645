//! `launcher timing <scenario> [--duration S] [--load N] [--json]`: the stack's timing on this
//! machine, in realtime mode.
//!
//! The scenario runs in realtime for `--duration` seconds of simulated time (the wayset does
//! not end it), optionally beside N busy processes. Every figure comes from the message
//! headers (`CLOCK_MONOTONIC` publish stamps, matched by the simulated time of the sensor
//! sample they were computed from): the latency of each hop and end to end (sensor sample to
//! actuator command), the lateness of each tick against the plant's absolute schedule, late
//! commands, guidance solve times and deadline misses; and the plant-to-estimator hop over
//! iceoryx2 and, side by side in the same run and the same two processes, over a Unix domain
//! datagram socket. Writes `logs/timing-<run-id>.json` and `logs/timing-<run-id>.svg` (the
//! latency histograms).

use crate::dist::Dist;
use crate::start::{ModeArg, Observer, StartArgs, execute, exit_code};
use crate::summary::{Percentiles5, Summary, TimingFigures};
use anyhow::{Context, Result};
use ipc_types::{Header, Hops, Imu, Topic, Truth};
use runtime::{Bus, Sub};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Arguments of `launcher timing`.
#[derive(clap::Args)]
pub struct TimingArgs {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Simulated (= wall) seconds to run.
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Competing busy processes to run meanwhile.
    #[arg(long, default_value_t = 0)]
    pub load: usize,
    /// Print the report as one JSON object on the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Directory of the report, the plot and the derived scenario.
    #[arg(long, default_value = "logs")]
    pub output_dir: PathBuf,
    /// Run id; default: `timing-<pid>-<time>`.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Directory of the service binaries; default: the launcher's own.
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
}

/// The timing run's own subscriptions: the IMU (the chain's start in mode filter) and the
/// baseline hops. The other stages come from the launcher's drains.
struct TimingPorts {
    imu: Sub<Imu>,
    hops: Sub<Hops>,
}

impl TimingPorts {
    /// Subscribes (unwoken: the launcher drains on its own cadence).
    fn new(bus: &Bus) -> Result<Self> {
        Ok(Self {
            imu: bus.subscriber_unwoken(Topic::PlantImu)?,
            hops: bus.subscriber_unwoken(Topic::EstimatorHops)?,
        })
    }

    /// Drains the sensor and hop messages.
    fn drain(&self, w: &mut TimingWatch) -> Result<()> {
        while let Some(m) = self.imu.try_recv()? {
            if w.trigger_is_imu {
                w.stage(0, &m.header);
            }
        }
        while let Some(h) = self.hops.try_recv()? {
            let n = (h.iceoryx2_count as usize).min(h.iceoryx2_ns.len());
            for &v in &h.iceoryx2_ns[..n] {
                w.iceoryx2.record_ns(i128::from(v));
            }
            let n = (h.uds_count as usize).min(h.uds_ns.len());
            for &v in &h.uds_ns[..n] {
                w.uds.record_ns(i128::from(v));
            }
        }
        Ok(())
    }
}

/// The timing measurement as an observer of a run.
struct TimingObserver {
    ports: Option<TimingPorts>,
    watch: Option<TimingWatch>,
    baseline_socket: PathBuf,
    load: usize,
    histogram: PathBuf,
    title: String,
}

impl Observer for TimingObserver {
    fn env(&self) -> Vec<(&'static str, std::ffi::OsString)> {
        vec![(
            runtime::baseline::BASELINE_ENV,
            self.baseline_socket.clone().into_os_string(),
        )]
    }

    fn attach(&mut self, bus: &Bus, sc: &scenario::Scenario) -> Result<()> {
        self.ports = Some(TimingPorts::new(bus)?);
        self.watch = Some(TimingWatch::new(
            sc.estimator == scenario::EstimatorMode::Filter,
        ));
        self.title = format!(
            "latency of run {} ({}, load {})",
            bus.run_id(),
            sc.name,
            self.load
        );
        Ok(())
    }

    fn truth(&mut self, t: &Truth) {
        if let Some(w) = &mut self.watch {
            w.truth(t);
        }
    }

    fn drained(&mut self, topic: Topic, header: &Header) {
        let stage = match topic {
            Topic::EstimatorState => 1,
            Topic::ControllerWrench => 2,
            Topic::MixerActuators => 3,
            _ => return,
        };
        if let Some(w) = &mut self.watch {
            w.stage(stage, header);
        }
    }

    fn drain(&mut self) -> Result<()> {
        match (&self.ports, &mut self.watch) {
            (Some(p), Some(w)) => p.drain(w),
            _ => Ok(()),
        }
    }

    fn finish(&mut self, summary: &mut Summary, guidance_solve: &Dist) {
        // The ports go while the run's shared memory is still there (it is removed next).
        self.ports = None;
        let Some(w) = self.watch.take() else {
            return;
        };
        if let Err(e) = write_histograms(&w, &self.histogram, &self.title) {
            eprintln!("launcher: {e:#}");
        }
        summary.timing = Some(w.figures(self.load, summary, guidance_solve));
    }
}

impl Drop for TimingObserver {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.baseline_socket);
    }
}

/// Ticks whose schedule offset is kept before the origin of the tick errors is fixed.
const ORIGIN_TICKS: usize = 1000;

/// Each tick's lateness against the plant's absolute schedule, whose origin (the smallest
/// offset of publish time to simulated time) is only known at the end: the first
/// [`ORIGIN_TICKS`] offsets fix a provisional origin (their smallest), the rest is recorded
/// from it, and the smallest offset of all shifts the figures at the end.
#[derive(Default)]
pub struct TickErrors {
    first: Vec<i128>,
    origin: Option<i128>,
    min: Option<i128>,
    dist: Dist,
}

impl TickErrors {
    /// A tick published `offset_ns` after its simulated time.
    pub fn offset(&mut self, offset_ns: i128) {
        self.min = Some(self.min.map_or(offset_ns, |m| m.min(offset_ns)));
        match self.origin {
            Some(o) => self.dist.record_ns(offset_ns - o),
            None => {
                self.first.push(offset_ns);
                if self.first.len() == ORIGIN_TICKS {
                    self.fix_origin();
                }
            }
        }
    }

    fn fix_origin(&mut self) {
        let o = self.first.iter().copied().min().unwrap_or(0);
        self.origin = Some(o);
        for x in std::mem::take(&mut self.first) {
            self.dist.record_ns(x - o);
        }
    }

    /// The tick errors (us) against the smallest offset of all.
    fn percentiles_us(mut self) -> Percentiles5 {
        if self.origin.is_none() {
            self.fix_origin();
        }
        let shift = self.origin.zip(self.min).map_or(0, |(o, m)| o - m);
        self.dist.percentiles_us(shift as f64 * 1e-3)
    }
}

/// The publish stamps of each tick's chain, and what they give.
pub struct TimingWatch {
    trigger_is_imu: bool,
    /// Per tick: wall publish of sensor, estimate, wrench, actuators (0: not seen yet).
    chains: BTreeMap<u64, [u64; 4]>,
    e2e: Dist,
    hops: [Dist; 3],
    incomplete: u64,
    tick_errors: TickErrors,
    iceoryx2: Dist,
    uds: Dist,
    last_truth: Option<Truth>,
}

impl TimingWatch {
    /// A watch whose chains start at `plant/imu` (the filter's clock) or `plant/truth`.
    pub fn new(trigger_is_imu: bool) -> Self {
        Self {
            trigger_is_imu,
            chains: BTreeMap::new(),
            e2e: Dist::default(),
            hops: Default::default(),
            incomplete: 0,
            tick_errors: TickErrors::default(),
            iceoryx2: Dist::default(),
            uds: Dist::default(),
            last_truth: None,
        }
    }

    /// A truth message: the tick's schedule, and the chain's start in truth mode.
    pub fn truth(&mut self, t: &Truth) {
        // Tick 0 is published as the plant starts, before its schedule's first deadline.
        if t.header.sim_time_ns > 0 {
            self.tick_errors
                .offset(i128::from(t.header.wall_publish_ns) - i128::from(t.header.sim_time_ns));
        }
        if !self.trigger_is_imu {
            self.stage(0, &t.header);
        }
        self.last_truth = Some(*t);
    }

    /// Stage `i` of the chain of the tick this message was computed from.
    pub fn stage(&mut self, i: usize, h: &Header) {
        let t = h.source_sim_time_ns;
        let e = self.chains.entry(t).or_insert([0; 4]);
        if e[i] == 0 {
            e[i] = h.wall_publish_ns.max(1);
        }
        if e.iter().all(|&w| w > 0) {
            let e = *e;
            self.chains.remove(&t);
            let ns = |a: u64, b: u64| i128::from(b) - i128::from(a);
            self.e2e.record_ns(ns(e[0], e[3]));
            for k in 0..3 {
                self.hops[k].record_ns(ns(e[k], e[k + 1]));
            }
        }
        // A chain 200 ms older than the newest will not complete.
        while let Some((&old, _)) = self.chains.first_key_value() {
            if old + 200_000_000 >= t {
                break;
            }
            self.chains.remove(&old);
            self.incomplete += 1;
        }
    }

    /// The figures, once the run is over.
    pub fn figures(self, load: usize, s: &Summary, guidance_solve: &Dist) -> TimingFigures {
        let iox = self.iceoryx2.percentiles_us(0.0);
        let uds = self.uds.percentiles_us(0.0);
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        TimingFigures {
            load,
            trigger: if self.trigger_is_imu {
                "plant/imu"
            } else {
                "plant/truth"
            }
            .into(),
            samples: self.e2e.len(),
            incomplete_chains: self.incomplete + self.chains.len() as u64,
            e2e_latency_us: self.e2e.percentiles_us(0.0),
            hop_plant_estimator_us: self.hops[0].percentiles_us(0.0),
            hop_estimator_controller_us: self.hops[1].percentiles_us(0.0),
            hop_controller_mixer_us: self.hops[2].percentiles_us(0.0),
            tick_error_us: self.tick_errors.percentiles_us(),
            late_commands: self.last_truth.map_or(0, |t| t.late_commands),
            ticks: s.truth_messages,
            guidance_deadline_misses: s.guidance_deadline_misses.unwrap_or(0),
            guidance_solve_ms: guidance_solve.percentiles5_ms(),
            uds_over_iceoryx2_p50: ratio(uds.p50, iox.p50),
            uds_over_iceoryx2_p99: ratio(uds.p99, iox.p99),
            iceoryx2_hop_us: iox,
            uds_hop_us: uds,
        }
    }

    /// The histograms: (name, their percentiles, each value in us with its count).
    fn histograms(&self) -> Vec<crate::plot::Histogram> {
        [
            ("end to end (sensor to actuator command)", &self.e2e),
            ("plant -> estimator over iceoryx2", &self.iceoryx2),
            ("plant -> estimator over a Unix socket", &self.uds),
        ]
        .into_iter()
        .map(|(name, d)| crate::plot::Histogram {
            name,
            percentiles: d.percentiles_us(0.0),
            samples: d.len(),
            weighted_us: d.weighted_us(),
        })
        .collect()
    }
}

/// The scenario as a timing run: realtime, `duration` long, never ended by the wayset, no
/// expectations (a timing run measures, it does not judge the flight).
fn derived_scenario(text: &str, duration: f64) -> Result<String> {
    let mut t: toml::Table = text.parse().context("re-reading the scenario")?;
    let table = |t: &mut toml::Table, k: &str| -> Result<toml::Table> {
        Ok(match t.remove(k) {
            Some(toml::Value::Table(x)) => x,
            _ => toml::Table::new(),
        })
    };
    let mut run = table(&mut t, "run")?;
    run.insert("mode".into(), "realtime".into());
    t.insert("run".into(), toml::Value::Table(run));
    let mut end = table(&mut t, "end")?;
    end.insert("time-limit-s".into(), duration.into());
    end.insert("hold-s".into(), (duration + 1.0).into());
    t.insert("end".into(), toml::Value::Table(end));
    t.remove("expect");
    Ok(toml::to_string(&t)?)
}

/// Busy processes competing for the cores.
struct Load(Vec<std::process::Child>);

impl Load {
    fn start(n: usize) -> Result<Self> {
        let exe = std::env::current_exe().context("locating the launcher")?;
        let kids = (0..n)
            .map(|_| {
                std::process::Command::new(&exe)
                    .arg("busy")
                    .stdin(std::process::Stdio::null())
                    .stdout(std::process::Stdio::null())
                    .spawn()
                    .context("starting a busy process")
            })
            .collect::<Result<_>>()?;
        Ok(Self(kids))
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for k in &mut self.0 {
            let _ = k.kill();
            let _ = k.wait();
        }
    }
}

/// `launcher busy`: spins until killed (the competing load of `launcher timing`).
pub fn busy() -> u8 {
    let mut x = 0u64;
    loop {
        x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
    }
}

fn line(name: &str, p: &Percentiles5, unit: &str) {
    println!(
        "  {name:<34} p50 {:>8.1}  p90 {:>8.1}  p99 {:>8.1}  p99.9 {:>8.1}  max {:>9.1} {unit}",
        p.p50, p.p90, p.p99, p.p99_9, p.max
    );
}

/// Runs `launcher timing`; returns the exit code.
pub fn timing(args: &TimingArgs) -> crate::Outcome {
    use crate::Failure;
    if !(args.duration > 0.0 && args.duration <= 3600.0) {
        return Err(Failure::bad(format!(
            "--duration: must lie in (0, 3600] s, got {}",
            args.duration
        )));
    }
    if args.load > 64 {
        return Err(Failure::bad(format!(
            "--load: at most 64 busy processes, got {}",
            args.load
        )));
    }
    // A bad scenario is refused with its own message before anything is derived from it.
    scenario::Scenario::load(&args.scenario)
        .map_err(|e| Failure::bad(format!("invalid scenario: {e}")))?;
    measure(args).map_err(|e| match e.downcast::<Failure>() {
        Ok(f) => f,
        Err(e) => Failure::RunFailed(e.context("timing")),
    })
}

/// The timing run of a valid scenario, and its report.
fn measure(args: &TimingArgs) -> Result<u8> {
    let text = scenario::resolved_text(&args.scenario)?;
    let run_id = args.run_id.clone().unwrap_or_else(|| {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis() % 100_000_000)
            .unwrap_or(0);
        format!("timing-{}-{t}", std::process::id())
    });
    std::fs::create_dir_all(&args.output_dir)
        .with_context(|| format!("creating {}", args.output_dir.display()))?;
    let derived = args.output_dir.join(format!("{run_id}.toml"));
    std::fs::write(&derived, derived_scenario(&text, args.duration)?)
        .with_context(|| format!("writing {}", derived.display()))?;
    let start = StartArgs {
        scenario: Some(derived.clone()),
        from: None,
        set: Vec::new(),
        json: false,
        run_id: Some(run_id.clone()),
        bin_dir: args.bin_dir.clone(),
        no_record: true,
        live: None,
        live_clients: 0,
        remote: Vec::new(),
        mavlink: None,
        output_dir: args.output_dir.clone(),
        encoding: recorder::node::Encoding::default(),
        mode: Some(ModeArg::Realtime),
        stall_timeout_s: 10.0,
        one_core: None,
    };
    let svg = args.output_dir.join(format!("{run_id}.svg"));
    let mut observer = TimingObserver {
        ports: None,
        watch: None,
        baseline_socket: std::env::temp_dir().join(format!("fs_{run_id}_baseline.sock")),
        load: args.load,
        histogram: svg.clone(),
        title: String::new(),
    };
    let load = Load::start(args.load)?;
    let result = execute(&start, &mut observer);
    drop(load);
    drop(observer);
    let summary = result?;
    let t = summary.timing.clone().unwrap_or_default();
    println!(
        "timing of {} ({} s realtime, {} competing busy processes, chain from {}), run {}",
        args.scenario.display(),
        args.duration,
        args.load,
        t.trigger,
        summary.run_id
    );
    line("end to end (sensor -> command)", &t.e2e_latency_us, "us");
    line("  plant -> estimator", &t.hop_plant_estimator_us, "us");
    line(
        "  estimator -> controller",
        &t.hop_estimator_controller_us,
        "us",
    );
    line("  controller -> mixer", &t.hop_controller_mixer_us, "us");
    line("tick error (vs 1 kHz schedule)", &t.tick_error_us, "us");
    line("hop over iceoryx2", &t.iceoryx2_hop_us, "us");
    line("same hop over a Unix socket", &t.uds_hop_us, "us");
    if summary.guidance.is_some() {
        line("guidance solve", &t.guidance_solve_ms, "ms");
    }
    println!(
        "  late actuator commands {} of {} ticks ({:.3}%), guidance deadline misses {}, chains {} complete / {} incomplete",
        t.late_commands,
        t.ticks,
        100.0 * t.late_commands as f64 / (t.ticks.max(1) as f64),
        t.guidance_deadline_misses,
        t.samples,
        t.incomplete_chains
    );
    println!(
        "  Unix socket / iceoryx2: {:.2}x at p50, {:.2}x at p99",
        t.uds_over_iceoryx2_p50, t.uds_over_iceoryx2_p99
    );
    for r in &summary.realtime_settings {
        println!("  realtime: {r}");
    }
    for f in &summary.failures {
        println!("  FAILED: {f}");
    }
    let report = serde_json::json!({
        "run_id": summary.run_id,
        "scenario": args.scenario.display().to_string(),
        "duration_s": args.duration,
        "e2e_latency_us": t.e2e_latency_us,
        "late_commands": t.late_commands,
        "tick_error_us": t.tick_error_us,
        "guidance_deadline_misses": t.guidance_deadline_misses,
        "timing": t,
        "summary": summary,
    });
    let json_path = args.output_dir.join(format!("{run_id}.json"));
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    println!(
        "  report {}, histograms {}",
        json_path.display(),
        svg.display()
    );
    if args.json {
        println!("{report}");
    }
    Ok(exit_code(&summary))
}

/// Writes the histogram plot of a finished watch (called by the run, which holds the raw
/// samples).
pub fn write_histograms(w: &TimingWatch, path: &std::path::Path, title: &str) -> Result<()> {
    let svg = crate::plot::histograms(title, &w.histograms())?;
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_derived_scenario_is_realtime_and_runs_its_duration() {
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-b.toml"),
        )
        .expect("paper-b");
        let d = derived_scenario(&text, 7.5).expect("derived");
        let sc = scenario::Scenario::parse(std::path::Path::new("d.toml"), &d).expect("valid");
        assert_eq!(sc.mode, scenario::TimeMode::Realtime);
        assert_eq!(sc.time_limit_ns, 7_500_000_000);
        assert!(sc.hold_ns > 7_500_000_000);
        assert_eq!(sc.expect.reached_wayset, None);
    }

    /// Tick errors against the smallest offset of all, though it came after the first
    /// thousand ticks: by hand, offsets 100 us + k % 10 us, then one of 95 us.
    #[test]
    fn tick_errors_are_against_the_smallest_offset() {
        let mut t = TickErrors::default();
        for k in 0..5000 {
            t.offset(100_000 + (k % 10) * 1000);
        }
        t.offset(95_000);
        let p = t.percentiles_us();
        // Errors 5..14 us (and one 0): p50 9 or 10, max 14.
        assert!((p.max - 14.0).abs() < 0.02, "{p:?}");
        assert!((p.p50 - 9.0).abs() < 1.02, "{p:?}");
    }

    #[test]
    fn chains_give_hops_and_stale_ones_are_dropped() {
        let mut w = TimingWatch::new(true);
        let h = |t: u64, wall: u64| Header {
            seq: 0,
            sim_time_ns: t,
            source_sim_time_ns: t,
            wall_publish_ns: wall,
        };
        for (i, wall) in [1_000_000u64, 1_010_000, 1_020_000, 1_050_000]
            .iter()
            .enumerate()
        {
            w.stage(i, &h(0, *wall));
        }
        assert_eq!(w.e2e.len(), 1);
        assert!((w.e2e.percentiles_us(0.0).max - 50.0).abs() < 0.05);
        assert!((w.hops[2].percentiles_us(0.0).p50 - 30.0).abs() < 0.03);
        w.stage(0, &h(1_000_000, 5));
        w.stage(3, &h(400_000_000, 9));
        assert_eq!(w.incomplete, 1);
    }
}
