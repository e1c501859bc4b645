//! Scenario B of seed 000 end to end, through the real binaries over real shared memory.

use e2e::{num, run_id};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(180);

fn start(file: &str, id: &str, extra: &[&str]) -> serde_json::Value {
    e2e::start_json(file, id, extra, WATCHDOG)
}

#[test]
fn paper_b_reaches_the_wayset_demanding_more_than_omega_max() {
    let j = start("paper-b.toml", &run_id("paper-b"), &[]);
    assert_eq!(j["reached_wayset"], true, "{j}");
    assert!(num(&j, "max_spin_demand_radps") > 754.0, "{j}");
    // Limits off: the demand is applied, as in the paper's Fig. 3.
    assert!(num(&j, "max_spin_applied_radps") > 754.0, "{j}");
    let t = num(&j, "time_to_wayset_s");
    assert!(t > 0.0 && t < num(&j, "sim_time_s"), "{j}");
    assert_eq!(j["truth_gaps"], 0);
    for s in ["plant", "estimator", "controller", "mixer"] {
        assert_eq!(j["services"][s]["exit"], "ok", "{s}: {j}");
        assert!(
            j["services"][s]["steps"].as_u64().unwrap_or(0) > 400,
            "{s}: {j}"
        );
    }
    for key in ["realtime_factor", "max_tilt_rad", "sim_time_s"] {
        assert!(num(&j, key) > 0.0, "{key}: {j}");
    }
}

#[test]
fn paper_b_limited_never_applies_more_than_omega_max() {
    let j = start("paper-b-limited.toml", &run_id("paper-b-limited"), &[]);
    assert!(num(&j, "max_spin_applied_radps") <= 754.0, "{j}");
    assert!(
        num(&j, "max_spin_demand_radps") > 754.0,
        "the step saturates: {j}"
    );
    assert!(
        num(&j, "max_tilt_rad") <= std::f64::consts::FRAC_PI_2 + 1e-9,
        "{j}"
    );
    assert!(j["saturated_commands"].as_u64().unwrap_or(0) > 0, "{j}");
    assert_eq!(j["reached_wayset"], true, "{j}");
}

#[test]
fn two_lockstep_runs_give_identical_truth() {
    let a = start("paper-b-limited.toml", &run_id("det-a"), &[]);
    let b = start("paper-b-limited.toml", &run_id("det-b"), &[]);
    assert_eq!(a["truth_messages"], b["truth_messages"]);
    assert!(a["truth_messages"].as_u64().unwrap_or(0) > 500);
    assert_eq!(
        a["truth_digest"], b["truth_digest"],
        "plant/truth sequences differ"
    );
    assert_eq!(a["sim_time_s"], b["sim_time_s"]);
}

#[test]
fn realtime_mode_flies_on_the_wall_clock() {
    let j = start("paper-b.toml", &run_id("realtime"), &["--mode", "realtime"]);
    assert_eq!(j["mode"], "realtime");
    assert_eq!(j["reached_wayset"], true, "{j}");
    assert!(j["late_commands"].is_u64(), "{j}");
}
