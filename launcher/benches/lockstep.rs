//! The lockstep benchmark, from real runs of the release binaries (build
//! them first: `cargo build --release`): `scenarios/bench-lockstep.toml` (20 s of paper-b's
//! step and hover) recorded and with `--no-record`, N runs each (default 5, alternated so a
//! slow spell of the machine hits both), and the median real-time factor of each, their
//! ratio, the recorder's cost per message and its share of a core.
//!
//! `cargo bench -p launcher --bench lockstep [-- --runs N] [-- --scenario FILE]`

use std::path::PathBuf;
use std::process::Command;

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run(scenario: &str, record: bool) -> serde_json::Value {
    let root = workspace();
    let dir = std::env::temp_dir().join(format!("fs-bench-lockstep-{}", std::process::id()));
    let mut cmd = Command::new(root.join("target/release/launcher"));
    cmd.arg("start").arg(root.join(scenario)).arg("--json");
    if record {
        cmd.arg("--output-dir").arg(&dir);
    } else {
        cmd.arg("--no-record");
    }
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("launcher (build it with cargo build --release): {e}"));
    let _ = std::fs::remove_dir_all(&dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| {
        panic!(
            "{scenario}: no JSON summary ({e}):\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs: usize = arg(&args, "--runs")
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let scenario = arg(&args, "--scenario").unwrap_or("scenarios/bench-lockstep.toml".into());
    let (mut with, mut without, mut rec_us, mut rec_cpu) = (vec![], vec![], vec![], vec![]);
    for k in 0..runs {
        let r = run(&scenario, true);
        let n = run(&scenario, false);
        let f = |j: &serde_json::Value| j["realtime_factor"].as_f64().unwrap_or(f64::NAN);
        let recorder = &r["services"]["recorder"];
        println!(
            "run {}: recorded {:.1}x, not recorded {:.1}x; recorder {:.2} us/message, {:.1}% of a core",
            k + 1,
            f(&r),
            f(&n),
            recorder["mean_step_us"].as_f64().unwrap_or(f64::NAN),
            recorder["cpu_share"]
                .as_f64()
                .map_or(f64::NAN, |s| 100.0 * s)
        );
        with.push(f(&r));
        without.push(f(&n));
        rec_us.push(recorder["mean_step_us"].as_f64().unwrap_or(f64::NAN));
        rec_cpu.push(
            recorder["cpu_share"]
                .as_f64()
                .map_or(f64::NAN, |s| 100.0 * s),
        );
    }
    let (w, n) = (median(with), median(without));
    println!(
        "{scenario}, {runs} runs each, median: recorded {w:.1}x real time, not recorded {n:.1}x; recorded/not {:.0}%; recorder {:.2} us/message, {:.1}% of a core",
        100.0 * w / n,
        median(rec_us),
        median(rec_cpu)
    );
}
