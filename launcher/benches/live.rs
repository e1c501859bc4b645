//! The live view's figures, from real runs of the release binaries (build them first:
//! `cargo build --release`) and the protocol client of the tests
//! (`tests/python/foxglove_client.py`, a Python with `websockets` and `mcap-ros2-support`:
//! `FS_PYTHON`, default `target/ci-venv/bin/python`):
//!
//! - lockstep: `scenarios/bench-lockstep.toml` recorded, N runs without a viewer and N with
//!   `--live` and a client that never reads (alternated): the median real-time factors, the
//!   truth digests (equal), the stalled client's drops;
//! - realtime: `scenarios/paper-a-sensors.toml` with `--live` and a client reading
//!   `/plant/truth` and `/estimator/state`: the delay from a message's publication to its
//!   arrival at the client (p50, p99, p99.9), and the recorder's share of a core with and
//!   without the live view.
//!
//! `cargo bench -p launcher --bench live [-- --runs N]`

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn python() -> String {
    std::env::var("FS_PYTHON").unwrap_or_else(|_| {
        workspace()
            .join("target/ci-venv/bin/python")
            .to_string_lossy()
            .into_owned()
    })
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

fn client(args: &[&str]) -> Child {
    Command::new(python())
        .arg(workspace().join("tests/python/foxglove_client.py"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the client (FS_PYTHON: a Python with websockets and mcap-ros2-support)")
}

fn start(scenario: &str, extra: &[&str]) -> serde_json::Value {
    let root = workspace();
    let dir = std::env::temp_dir().join(format!("fs-bench-live-{}", std::process::id()));
    let out = Command::new(root.join("target/release/launcher"))
        .arg("start")
        .arg(root.join(scenario))
        .arg("--json")
        .arg("--output-dir")
        .arg(&dir)
        .args(extra)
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

fn rtf(j: &serde_json::Value) -> f64 {
    j["realtime_factor"].as_f64().unwrap_or(f64::NAN)
}

fn recorder_cpu(j: &serde_json::Value) -> f64 {
    100.0
        * j["services"]["recorder"]["cpu_share"]
            .as_f64()
            .unwrap_or(f64::NAN)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs: usize = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);

    // Lockstep, with and without a stalled viewer.
    let (mut without, mut with) = (Vec::new(), Vec::new());
    let mut digests = std::collections::BTreeSet::new();
    for k in 0..runs {
        let plain = start("scenarios/bench-lockstep.toml", &[]);
        let addr = format!("127.0.0.1:{}", free_port());
        let mut stalled = client(&[&format!("ws://{addr}"), "--stall"]);
        let live = start(
            "scenarios/bench-lockstep.toml",
            &["--live", &addr, "--live-clients", "1"],
        );
        let _ = stalled.kill();
        let _ = stalled.wait();
        let c = &live["live"]["clients"][0];
        println!(
            "run {}: lockstep {:.1}x without a viewer, {:.1}x with a stalled one ({} sent, {} dropped, {} unsent); digests {} {}",
            k + 1,
            rtf(&plain),
            rtf(&live),
            c["sent"],
            c["dropped"],
            c["unsent"],
            plain["truth_digest"],
            live["truth_digest"]
        );
        digests.insert(plain["truth_digest"].to_string());
        digests.insert(live["truth_digest"].to_string());
        without.push(rtf(&plain));
        with.push(rtf(&live));
    }
    let (a, b) = (median(without), median(with));
    println!(
        "lockstep bench-lockstep, recorded: median {a:.1}x without a viewer, {b:.1}x with a stalled one ({:.0}%); {} distinct truth digest(s)",
        100.0 * b / a,
        digests.len()
    );

    // Realtime paper-a-sensors: the live view's delay and cost.
    let plain = start("scenarios/paper-a-sensors.toml", &["--mode", "realtime"]);
    let addr = format!("127.0.0.1:{}", free_port());
    let report = std::env::temp_dir().join(format!("fs-bench-live-{}.json", std::process::id()));
    let mut reader = client(&[
        &format!("ws://{addr}"),
        "--subscribe",
        "/plant/truth,/estimator/state",
        "--latency",
        "--out",
        report.to_str().expect("utf-8"),
    ]);
    let live = start(
        "scenarios/paper-a-sensors.toml",
        &["--mode", "realtime", "--live", &addr, "--live-clients", "1"],
    );
    let mut waited = Duration::ZERO;
    while reader.try_wait().ok().flatten().is_none() && waited < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(50));
        waited += Duration::from_millis(50);
    }
    let _ = reader.kill();
    let r: serde_json::Value = std::fs::read(&report)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_default();
    let _ = std::fs::remove_file(&report);
    for t in ["/plant/truth", "/estimator/state"] {
        let l = &r["topics"][t]["latency_us"];
        println!(
            "realtime paper-a-sensors: {t} publish to a local client: p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us ({} messages)",
            l["p50"].as_f64().unwrap_or(f64::NAN),
            l["p99"].as_f64().unwrap_or(f64::NAN),
            l["p999"].as_f64().unwrap_or(f64::NAN),
            l["max"].as_f64().unwrap_or(f64::NAN),
            l["n"]
        );
    }
    println!(
        "realtime paper-a-sensors: recorder {:.1}% of a core without the live view, {:.1}% with it and one client; the client dropped {}",
        recorder_cpu(&plain),
        recorder_cpu(&live),
        live["live"]["clients"][0]["dropped"]
    );
}
