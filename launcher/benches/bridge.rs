//! The Zenoh bridge's figures on this machine's loopback (the veth figures need the
//! namespace hosts, still to come), from real runs of the release binaries (build them
//! first: `cargo build --release`): a realtime `scenarios/paper-a-sensors.toml` run, its
//! `plant/truth` and `estimator/state` exported by `bridge`; this process subscribes to the
//! truth twice, over Zenoh and over the run's shared memory (a woken subscriber), and takes
//! each message's delay from its publication (`wall_publish_ns`, CLOCK_MONOTONIC); and the
//! bridge's share of a core.
//!
//! `cargo bench -p launcher --bench bridge`

use ipc_types::{Topic, Truth};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

fn quantiles(mut v: Vec<f64>) -> String {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return "no samples".into();
    }
    let q = |p: f64| v[((p * v.len() as f64) as usize).min(v.len() - 1)];
    format!(
        "p50 {:.0} us, p99 {:.0} us, p99.9 {:.0} us, max {:.0} us ({} messages)",
        q(0.5),
        q(0.99),
        q(0.999),
        v[v.len() - 1],
        v.len()
    )
}

/// utime + stime of `pid`, in seconds (clock ticks of 100 Hz).
fn cpu_s(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn main() {
    let root = workspace();
    let id = format!("bench-bridge-{}", std::process::id());
    let mut run = Command::new(root.join("target/release/launcher"))
        .arg("start")
        .arg(root.join("scenarios/paper-a-sensors.toml"))
        .args(["--mode", "realtime", "--no-record", "--run-id", &id])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the launcher (build it with cargo build --release)");
    let t0 = Instant::now();
    while !runtime::runs_present().contains(&id) {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the run never appeared"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut bridge = Command::new(root.join("target/release/bridge"))
        .args(["--run", &id, "--export", "plant/truth,estimator/state"])
        .args(["--listen", &endpoint])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the bridge");
    let bridge_pid = bridge.id();
    let started = Instant::now();

    let link = bridge::Link {
        listen: Vec::new(),
        connect: vec![endpoint],
    };
    let session = link.open().expect("a zenoh session");
    let remote = Arc::new(Mutex::new(Vec::new()));
    let r = remote.clone();
    let _sub = session
        .declare_subscriber(bridge::key(&id, Topic::PlantTruth))
        .callback(move |s| {
            let now = runtime::clock::monotonic_ns();
            let a = s.attachment().map(|a| a.to_bytes());
            if let Ok((m, _)) =
                bridge::accept::<Truth>(Topic::PlantTruth, &s.payload().to_bytes(), a.as_deref())
            {
                let d = now.saturating_sub(m.header.wall_publish_ns) as f64 / 1e3;
                r.lock().unwrap_or_else(|p| p.into_inner()).push(d);
            }
        })
        .wait()
        .expect("a subscriber");

    // The same topic over shared memory, woken as a flight service is in realtime (a
    // blocking wait: the thread is left blocked when the run ends, and ends with the process).
    let local_id = id.clone();
    let local = Arc::new(Mutex::new(Vec::new()));
    let l = local.clone();
    std::thread::spawn(move || {
        let bus = runtime::Bus::new(&local_id, "bench-local", runtime::WaitMode::Block)
            .expect("a node in the run");
        let sub = bus
            .subscriber::<Truth>(Topic::PlantTruth)
            .expect("a subscriber");
        loop {
            let _ = sub.wait(Duration::from_millis(100));
            while let Ok(Some(m)) = sub.try_recv() {
                let now = runtime::clock::monotonic_ns();
                let d = now.saturating_sub(m.header.wall_publish_ns) as f64 / 1e3;
                l.lock().unwrap_or_else(|p| p.into_inner()).push(d);
            }
        }
    });

    let mut last_cpu = None;
    while run.try_wait().ok().flatten().is_none() {
        last_cpu = cpu_s(bridge_pid).map(|c| (c, started.elapsed()));
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = bridge.wait();
    let local = std::mem::take(&mut *local.lock().unwrap_or_else(|p| p.into_inner()));
    drop(_sub);
    let _ = session.close().wait();
    let remote = std::mem::take(&mut *remote.lock().unwrap_or_else(|p| p.into_inner()));
    println!("realtime paper-a-sensors, plant/truth publish to this process:");
    println!(
        "  over shared memory (woken subscriber): {}",
        quantiles(local)
    );
    println!(
        "  over the bridge and Zenoh (loopback TCP): {}",
        quantiles(remote)
    );
    if let Some((cpu, wall)) = last_cpu {
        println!(
            "  bridge (2 topics, 1 kHz each): {:.1}% of a core ({cpu:.2} s over {:.1} s)",
            100.0 * cpu / wall.as_secs_f64(),
            wall.as_secs_f64()
        );
    }
    // The shared-memory thread is still blocked in its wait; the process ends it.
    std::process::exit(0);
}
