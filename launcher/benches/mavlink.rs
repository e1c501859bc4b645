//! Telemetry delay of the MAVLink endpoint, from real runs of the release binaries (build
//! them first: `cargo build --release`): a realtime paper-a with `--mavlink` to a UDP socket
//! of this bench, ATTITUDE at 200 Hz; for every ATTITUDE received, the time from the
//! estimate's publication (`estimator/state`'s `wall_publish_ns`, from the recording) to its
//! arrival at the socket, both on CLOCK_MONOTONIC; p50, p99 and max over N runs.
//!
//! `cargo bench -p launcher --bench mavlink [-- --runs N]`

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .canonicalize()
        .expect("the workspace")
}

fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid, writable timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// One run: the delays (us) of its ATTITUDE messages.
fn run(k: usize, dir: &std::path::Path) -> Vec<f64> {
    let gcs = std::net::UdpSocket::bind("127.0.0.1:0").expect("a socket");
    gcs.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let addr = gcs.local_addr().expect("address").to_string();
    let id = format!("bench-mavlink-{}-{k}", std::process::id());
    let mut child = Command::new(workspace().join("target/release/launcher"))
        .args([
            "start",
            "scenarios/paper-a.toml",
            "--mode",
            "realtime",
            "--run-id",
            &id,
        ])
        .args(["--mavlink", &addr, "--set", "mavlink.bind=\"127.0.0.1:0\""])
        .args(["--set", "mavlink.rates-hz.ATTITUDE=200.0", "--output-dir"])
        .arg(dir)
        .current_dir(workspace())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the launcher");
    let mut got: Vec<(u64, u64)> = Vec::new();
    let mut buf = [0u8; 2048];
    loop {
        match gcs.recv_from(&mut buf) {
            Ok((n, _)) if n > 14 && buf[0] == 0xFD && buf[7] == 30 && buf[8] == 0 => {
                let t = monotonic_ns();
                let ms = u32::from_le_bytes([buf[10], buf[11], buf[12], buf[13]]) as u64;
                got.push((ms * 1_000_000, t));
            }
            Ok(_) => {}
            Err(_) => {
                if child.try_wait().expect("wait").is_some() {
                    break;
                }
            }
        }
    }
    let bytes = std::fs::read(dir.join(format!("{id}.mcap"))).expect("the recording");
    let mut published: BTreeMap<u64, u64> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("MCAP") {
        let m = m.expect("a message");
        if m.channel.topic == "/estimator/state" {
            let v = recorder::read::to_json(&m).expect("decoded");
            let h = &v["header"];
            published.insert(
                h["sim_time_ns"].as_u64().expect("sim time"),
                h["wall_publish_ns"].as_u64().expect("wall"),
            );
        }
    }
    got.iter()
        .filter(|(t, _)| *t > 0)
        .filter_map(|(t, at)| published.get(t).map(|p| (*at as f64 - *p as f64) * 1e-3))
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let runs: usize = args
        .iter()
        .position(|a| a == "--runs")
        .and_then(|i| args.get(i + 1))
        .map_or(3, |n| n.parse().expect("--runs N"));
    let dir = std::env::temp_dir().join(format!("bench-mavlink-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a directory");
    let mut all: Vec<f64> = Vec::new();
    for k in 0..runs {
        let d = run(k, &dir);
        println!("run {k}: {} ATTITUDE messages timed", d.len());
        all.extend(d);
    }
    let _ = std::fs::remove_dir_all(&dir);
    all.sort_by(f64::total_cmp);
    let q = |p: f64| all[((all.len() - 1) as f64 * p).round() as usize];
    assert!(!all.is_empty(), "no ATTITUDE received");
    println!(
        "mavlink telemetry delay (estimate published -> ATTITUDE at the ground station's socket), {} messages: p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        all.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    );
}
