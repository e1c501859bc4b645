//! `launcher timing` runs and reports (a smoke run: timings belong to the benchmark, so no
//! figure is asserted, only that each is there and counted).

use e2e::{bin, run_id, test_logs};
use std::process::Command;

#[test]
fn launcher_timing_runs_and_reports() {
    let id = run_id("timing");
    let out_dir = test_logs();
    let out = Command::new(bin("launcher"))
        .args(["timing"])
        .arg(e2e::scenario("paper-b.toml"))
        .args(["--duration", "1", "--load", "1", "--json", "--run-id", &id])
        .arg("--output-dir")
        .arg(&out_dir)
        .output()
        .expect("launcher runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "launcher timing failed: {}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let last = stdout.lines().last().expect("a JSON line");
    let j: serde_json::Value = serde_json::from_str(last).expect("JSON");
    for key in ["e2e_latency_us", "tick_error_us"] {
        for p in ["p50", "p90", "p99", "p99.9", "max"] {
            assert!(j[key][p].is_number(), "{key}.{p} missing: {j}");
        }
    }
    assert!(j["late_commands"].is_u64(), "{j}");
    assert!(j["guidance_deadline_misses"].is_u64(), "{j}");
    let t = &j["timing"];
    assert!(t["samples"].as_u64().expect("samples") > 100, "{t}");
    assert!(t["iceoryx2_hop_us"]["p50"].is_number() && t["uds_hop_us"]["p50"].is_number());
    assert!(
        t["uds_hop_us"]["max"].as_f64().expect("uds") > 0.0,
        "no baseline samples: {t}"
    );
    assert_eq!(t["load"], 1);
    for ext in ["json", "svg", "toml"] {
        let f = out_dir.join(format!("{id}.{ext}"));
        assert!(f.exists(), "{} missing", f.display());
    }
    e2e::assert_no_resources(&id);
}

/// A core the system refuses is reported with the reason, and the run goes on.
#[test]
fn a_refused_realtime_setting_is_reported_and_the_run_goes_on() {
    let text = std::fs::read_to_string(e2e::scenario("paper-b.toml")).expect("paper-b");
    let dir = test_logs();
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("paper-b-bad-cpu.toml");
    std::fs::write(&file, format!("{text}\n[realtime.mixer]\ncpu = 1000\n")).expect("write");
    let j = e2e::start_json(
        file.to_str().expect("utf-8 path"),
        &run_id("rt-refused"),
        &["--no-record"],
        std::time::Duration::from_secs(120),
    );
    let settings: Vec<String> = j["realtime_settings"]
        .as_array()
        .expect("realtime_settings")
        .iter()
        .map(|v| v.as_str().expect("text").to_string())
        .collect();
    assert!(
        settings
            .iter()
            .any(|s| s.starts_with("mixer:") && s.contains("cpu 1000 refused")),
        "{settings:?}"
    );
    assert_eq!(j["reached_wayset"], true, "{j}");
}
