//! A controller written in Python (`python/examples/pd_controller.py`, a
//! `flightstack.Service`) beside the Rust controller, from real runs of the release binaries
//! (build them first: `cargo build --release`, and install the package: `pip install
//! ./python` into the Python that `FS_PYTHON` names, default `python3`):
//!
//! - lockstep: `scenarios/bench-lockstep.toml` (20 s of paper-b's step and hover, not
//!   recorded) with each controller, N runs each alternated: the median real-time factor
//!   and the controller's mean step;
//! - real time: `launcher timing scenarios/timing.toml` with each controller: end-to-end
//!   latency (sensor to actuator command) p50, p99, p99.9 and late commands;
//! - following `plant/truth` of a realtime run from Python, event-driven through the native
//!   module against the stock `iceoryx2` package's polling (every 1 ms; skipped without
//!   `pip install iceoryx2==0.10.0`): CPU share of the follower and delay from publication.
//!
//! `cargo bench -p launcher --bench python [-- --runs N] [-- --duration S] [-- --follow S]`

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .canonicalize()
        .expect("the workspace")
}

fn launcher() -> PathBuf {
    workspace().join("target/release/launcher")
}

fn python() -> String {
    std::env::var("FS_PYTHON").unwrap_or_else(|_| "python3".into())
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .cloned()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// `base` with its controller played by the Python example, written into `dir`.
fn with_python(dir: &Path, base: &str) -> PathBuf {
    let root = workspace();
    let stem = Path::new(base)
        .file_stem()
        .expect("a name")
        .to_string_lossy()
        .into_owned();
    let file = dir.join(format!("{stem}-python.toml"));
    let text = format!(
        "extends = \"{}\"\n\n[external.controller]\ncommand = [\"{}\", \"{}\"]\n",
        root.join(base).display(),
        python(),
        root.join("python/examples/pd_controller.py").display()
    );
    std::fs::write(&file, text).expect("writing the scenario");
    file
}

fn last_json(out: &std::process::Output, what: &str) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| {
        panic!(
            "{what}: no JSON ({e}):\n{stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

fn lockstep(file: &Path) -> serde_json::Value {
    let out = Command::new(launcher())
        .arg("start")
        .arg(file)
        .args(["--json", "--no-record"])
        .output()
        .unwrap_or_else(|e| panic!("launcher (build it with cargo build --release): {e}"));
    last_json(&out, &file.display().to_string())
}

fn timing(file: &Path, duration: u64, dir: &Path) -> serde_json::Value {
    let out = Command::new(launcher())
        .arg("timing")
        .arg(file)
        .args([
            "--duration",
            &duration.to_string(),
            "--json",
            "--output-dir",
        ])
        .arg(dir)
        .output()
        .expect("launcher timing");
    last_json(&out, &format!("timing {}", file.display()))
}

/// Follows `plant/truth` of a realtime run for `seconds` each way, one after the other.
fn follow(seconds: f64, dir: &Path) -> Vec<serde_json::Value> {
    let id = format!("bench-py-{}", std::process::id());
    let mut run = Command::new(launcher())
        .arg("start")
        .arg(workspace().join("scenarios/bench-lockstep.toml"))
        .args(["--mode", "realtime", "--no-record", "--run-id", &id])
        .arg("--set")
        .arg(format!("end.hold-s={}", 2.0 * seconds + 10.0))
        .arg("--output-dir")
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("launcher start");
    // The run's plant publishes within seconds.
    let t0 = Instant::now();
    while runtime::run_resources(&id).is_empty() && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(2));
    let script = workspace().join("python/benches/follow.py");
    let mut out = Vec::new();
    for how in ["native", "polling"] {
        let o = Command::new(python())
            .arg(&script)
            .args([&id, how, &seconds.to_string()])
            .output()
            .expect("python follow.py");
        if o.status.success() {
            out.push(last_json(&o, how));
        } else {
            let err = String::from_utf8_lossy(&o.stderr);
            let why = err.lines().last().unwrap_or("").to_string();
            out.push(serde_json::json!({ "how": how, "skipped": why }));
        }
    }
    // SAFETY: kill(2) on our own child, not yet reaped.
    unsafe { libc::kill(run.id() as libc::pid_t, libc::SIGTERM) };
    let _ = run.wait();
    out
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs: usize = arg(&args, "--runs")
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let duration: u64 = arg(&args, "--duration")
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    let follow_s: f64 = arg(&args, "--follow")
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let dir = std::env::temp_dir().join(format!("fs-bench-python-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a directory");
    let root = workspace();
    println!("python: {}", python());

    // Lockstep.
    let rust_file = root.join("scenarios/bench-lockstep.toml");
    let py_file = with_python(&dir, "scenarios/bench-lockstep.toml");
    let (mut rust, mut py, mut rust_us, mut py_us) = (vec![], vec![], vec![], vec![]);
    for k in 0..runs {
        let r = lockstep(&rust_file);
        let p = lockstep(&py_file);
        let f = |j: &serde_json::Value| j["realtime_factor"].as_f64().unwrap_or(f64::NAN);
        let us = |j: &serde_json::Value| {
            j["services"]["controller"]["mean_step_us"]
                .as_f64()
                .unwrap_or(f64::NAN)
        };
        assert_eq!(
            r["truth_digest"], p["truth_digest"],
            "the Python controller flew another flight"
        );
        println!(
            "lockstep run {}: Rust controller {:.1}x ({:.1} us a step), Python {:.1}x ({:.1} us a step)",
            k + 1,
            f(&r),
            us(&r),
            f(&p),
            us(&p)
        );
        rust.push(f(&r));
        py.push(f(&p));
        rust_us.push(us(&r));
        py_us.push(us(&p));
    }
    println!(
        "lockstep median of {runs}: Rust controller {:.1}x real time ({:.1} us a step), Python controller {:.1}x ({:.1} us a step); the same truth digest",
        median(rust),
        median(rust_us),
        median(py),
        median(py_us)
    );

    // Real time.
    let rust_timing = root.join("scenarios/timing.toml");
    let py_timing = with_python(&dir, "scenarios/timing.toml");
    for (who, file) in [("Rust", &rust_timing), ("Python", &py_timing)] {
        let t = timing(file, duration, &dir);
        let e = &t["e2e_latency_us"];
        let ticks = t["timing"]["ticks"].as_u64().unwrap_or(0);
        println!(
            "realtime {duration} s, {who} controller: end to end p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us; {} late commands of {ticks} ticks",
            e["p50"].as_f64().unwrap_or(f64::NAN),
            e["p99"].as_f64().unwrap_or(f64::NAN),
            e["p99.9"].as_f64().unwrap_or(f64::NAN),
            e["max"].as_f64().unwrap_or(f64::NAN),
            t["late_commands"]
        );
    }

    // Following plant/truth.
    for f in follow(follow_s, &dir) {
        match f.get("skipped") {
            Some(why) => println!("follow plant/truth, {}: skipped: {why}", f["how"]),
            None => println!(
                "follow plant/truth {follow_s} s, {}: {} messages, {} gaps, {:.2}% of a core, delay from publication p50 {:.0} us, p99 {:.0} us",
                f["how"].as_str().unwrap_or(""),
                f["messages"],
                f["gaps"],
                100.0 * f["cpu_share"].as_f64().unwrap_or(f64::NAN),
                f["delay_us"]["p50"].as_f64().unwrap_or(f64::NAN),
                f["delay_us"]["p99"].as_f64().unwrap_or(f64::NAN),
            ),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
