//! Scenario B of seed 000 end to end, through the real binaries over real shared memory;
//! determinism in lockstep, on the truth and on the filter; the realtime clock.

use e2e::{count, digest, floats, num, recorded, run_id, test_logs};
use std::time::{Duration, Instant};

const WATCHDOG: Duration = Duration::from_secs(180);

fn start(file: &str, id: &str, extra: &[&str]) -> serde_json::Value {
    e2e::start_json(file, id, extra, WATCHDOG)
}

/// Seed 000's Fig. 3: the unconstrained allocation of scenario B's step demands a spin of
/// about 2177 rad/s (this stack: 2177.35); within 2 %.
const PAPER_B_MAX_SPIN_RADPS: f64 = 2177.0;

#[test]
fn paper_b_reaches_the_wayset_demanding_the_papers_spin() {
    let j = e2e::flown("paper-b.toml", &[]);
    assert_eq!(j["reached_wayset"], true, "{j}");
    let demand = num(&j, "max_spin_demand_radps");
    assert!(
        (demand / PAPER_B_MAX_SPIN_RADPS - 1.0).abs() < 0.02,
        "max demanded spin {demand} rad/s, the paper's is {PAPER_B_MAX_SPIN_RADPS}"
    );
    // Limits off: the demand is applied as it is, as in the paper's Fig. 3.
    assert_eq!(num(&j, "max_spin_applied_radps"), demand, "{j}");
    assert_eq!(count(&j, "plant_clamps"), 0, "{j}");
    let t = num(&j, "time_to_wayset_s");
    assert!(t > 0.0 && t < num(&j, "sim_time_s"), "{j}");
    assert_eq!(count(&j, "truth_gaps"), 0);
    assert_eq!(
        count(&j, "late_commands"),
        0,
        "lockstep: no command is late"
    );
    // One truth per tick from t = 0 to the end.
    let ticks = (num(&j, "sim_time_s") * 1000.0).round() as u64 + 1;
    assert_eq!(count(&j, "truth_messages"), ticks, "{j}");
    for s in ["plant", "estimator", "controller", "mixer"] {
        assert_eq!(j["services"][s]["exit"], "ok", "{s}: {j}");
        // Every tick of the flight was stepped (a few more may follow its end).
        assert!(count(&j["services"][s], "steps") >= ticks - 1, "{s}: {j}");
    }
    assert!(num(&j, "realtime_factor") > 0.0);
    assert!((num(&j, "max_tilt_rad") - num(&j, "max_tilt_demand_rad")).abs() < 1e-12);
}

/// With the limits on, the mixer itself never commands a spin above omega_max or a tilt
/// beyond +-pi/2 (read from its own commands in the recording, not from the plant, which
/// would clamp them), so the plant has nothing to clamp.
#[test]
fn paper_b_limited_commands_stay_inside_the_bounds() {
    let f = e2e::flight("paper-b-limited.toml", &[]);
    let j = f.json();
    assert_eq!(j["reached_wayset"], true, "{j}");
    assert_eq!(count(&j, "plant_clamps"), 0, "{j}");
    assert!(
        num(&j, "max_spin_demand_radps") > 754.0,
        "the step saturates: {j}"
    );
    assert!(count(&j, "saturated_commands") > 0, "{j}");
    let acts = recorded(&f.mcap(), "/mixer/actuators");
    assert!(acts.len() as u64 >= count(&j, "truth_messages") - 1);
    let (mut spin, mut tilt, mut demand) = (0.0f64, 0.0f64, 0.0f64);
    for a in &acts {
        spin = floats(a, "spin_radps").into_iter().fold(spin, f64::max);
        demand = floats(a, "demand_spin_radps")
            .into_iter()
            .fold(demand, f64::max);
        for key in ["tilt_eps_rad", "tilt_eta_rad"] {
            tilt = floats(a, key)
                .into_iter()
                .map(f64::abs)
                .fold(tilt, f64::max);
        }
    }
    assert!(spin <= 754.0 + 1e-9, "the mixer commanded {spin} rad/s");
    assert!(tilt <= std::f64::consts::FRAC_PI_2 + 1e-9, "tilt {tilt}");
    assert!(demand > 754.0, "its demand was above the bound: {demand}");
}

#[test]
fn two_lockstep_runs_give_identical_truth() {
    let a = e2e::flown("paper-b-limited.toml", &[]);
    let b = start("paper-b-limited.toml", &run_id("det-b"), &["--no-record"]);
    assert!(count(&a, "truth_messages") > 500);
    assert_eq!(a["truth_messages"], b["truth_messages"]);
    assert_eq!(digest(&a), digest(&b), "plant/truth sequences differ");
    assert_eq!(num(&a, "sim_time_s"), num(&b, "sim_time_s"));
}

/// Determinism on the filter (seeded sensor noise, biases, latencies and dropouts, the
/// estimator's gating): two runs of paper-a-sensors, the second beside a busy process that
/// takes a core, give the same truth to the bit.
#[test]
fn lockstep_on_the_filter_is_deterministic_under_load() {
    let a = e2e::flown("paper-a-sensors.toml", &[]);
    assert_eq!(a["estimation_rms"]["mode"], "filter");
    let busy = e2e::ChildGuard(
        std::process::Command::new(e2e::bin("launcher"))
            .arg("busy")
            .spawn()
            .expect("a busy process"),
    );
    let b = start(
        "paper-a-sensors.toml",
        &run_id("det-filter-b"),
        &["--no-record"],
    );
    drop(busy);
    assert!(count(&a, "truth_messages") > 1000);
    assert_eq!(a["truth_messages"], b["truth_messages"]);
    assert_eq!(
        digest(&a),
        digest(&b),
        "the filter's flight differs under load"
    );
    // (The summary's estimation RMS is not compared: the launcher's count of the last
    // estimates before the stop can differ by a tick.)
}

/// In realtime the plant ticks on the wall clock: no tick is published before its
/// deadline (the truth's publish clock, from the recording), the flight takes at least its
/// simulated time in wall time, and no more than a tenth longer: a plant falling behind the
/// clock fails (the launcher's own figure says the same).
#[test]
fn realtime_mode_flies_on_the_wall_clock() {
    let _rt = e2e::realtime_lock();
    let id = run_id("realtime");
    let t0 = Instant::now();
    let j = start("paper-b.toml", &id, &["--mode", "realtime"]);
    let wall = t0.elapsed().as_secs_f64();
    assert_eq!(j["mode"], "realtime");
    assert_eq!(j["reached_wayset"], true, "{j}");
    let sim = num(&j, "sim_time_s");
    assert!(wall >= sim, "{sim} s simulated in {wall} s of wall time");
    assert!(num(&j, "wall_time_s") >= sim - 2e-3, "{j}");
    let rtf = num(&j, "realtime_factor");
    assert!((0.9..=1.002).contains(&rtf), "realtime factor {rtf}");
    let truth = recorded(&e2e::recording(&id), "/plant/truth");
    let wall_ns = |m: &serde_json::Value| m["header"]["wall_publish_ns"].as_u64().expect("wall");
    let start_ns = wall_ns(&truth[0]);
    for m in &truth {
        let due = e2e::sim_ns(m);
        let at = wall_ns(m) - start_ns;
        // Tick 0's own step (tens of microseconds) is all the first stamp can be late by.
        assert!(at + 200_000 >= due, "tick {due} ns published at {at} ns");
    }
    let last = truth.last().expect("ticks");
    let span = (wall_ns(last) - start_ns) as f64 * 1e-9;
    assert!(
        span <= 1.1 * e2e::sim_ns(last) as f64 * 1e-9 + 0.05,
        "{span} s of wall time"
    );
    // A late command is a tick the plant held the previous one for: rare on a machine
    // that runs nothing else.
    let late = count(&j, "late_commands");
    assert!(
        late * 20 <= count(&j, "truth_messages"),
        "{late} late commands"
    );
    let _ = std::fs::remove_file(test_logs().join(format!("{id}.mcap")));
}
