//! The Zenoh bridge's figures, from real runs of the release binaries (build them first:
//! `cargo build --release`): a realtime `scenarios/paper-a-sensors.toml` run, every topic of
//! its flight exported by `bridge`; this process subscribes to the truth twice, over Zenoh
//! and over the run's shared memory (a woken subscriber), and takes each message's delay
//! from its publication (`wall_publish_ns`, CLOCK_MONOTONIC: one kernel); it counts what
//! arrives over Zenoh per topic and the sequence gaps; and the bridge's share of a core.
//!
//! As root (with `ip`), the run and its bridge are on another "host": a network namespace
//! joined to this one by a veth pair, so the Zenoh hop crosses it (the run's shared memory
//! stays this machine's, for the local hop of the same run). Otherwise, or with
//! `FS_BENCH_LOOPBACK=1`, the loopback.
//!
//! Then the ROS 2 side beside it: a realtime `scenarios/ros2-tilt-quad.toml` run on the
//! loopback (its bridge the ROS 2 graph's router), this process a Zenoh client subscribed to
//! the truth's odometry on its rmw_zenoh key; each message's delay from the truth's
//! publication (matched by its stamp, the simulated time, with the truth over shared memory),
//! and the bridge's share of a core publishing every ROS 2 topic.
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

/// A network namespace joined to this one by a veth pair: `10.77.<k>.1` inside, `.2` here.
struct Veth {
    ns: String,
}

impl Veth {
    fn new() -> Option<Self> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 || std::env::var_os("FS_BENCH_LOOPBACK").is_some() {
            return None;
        }
        let pid = std::process::id();
        let k = pid % 200 + 20;
        let ns = format!("fsbench-{pid}");
        let (a, b) = (format!("fsba{pid}"), format!("fsbb{pid}"));
        let ip = |args: &[&str]| {
            Command::new("ip")
                .args(args)
                .status()
                .is_ok_and(|s| s.success())
        };
        let inside = |args: &[&str]| {
            let mut v = vec!["netns", "exec", ns.as_str(), "ip"];
            v.extend_from_slice(args);
            ip(&v)
        };
        let ok = ip(&["netns", "add", &ns])
            && ip(&["link", "add", &a, "type", "veth", "peer", "name", &b])
            && ip(&["link", "set", &a, "netns", &ns])
            && inside(&["addr", "add", &format!("10.77.{k}.1/30"), "dev", &a])
            && inside(&["link", "set", &a, "up"])
            && inside(&["link", "set", "lo", "up"])
            && ip(&["addr", "add", &format!("10.77.{k}.2/30"), "dev", &b])
            && ip(&["link", "set", &b, "up"]);
        let v = Self { ns };
        if !ok {
            eprintln!("no veth pair here: the loopback instead");
            return None;
        }
        Some(v)
    }

    fn address(&self) -> String {
        format!("10.77.{}.1", std::process::id() % 200 + 20)
    }

    /// `cmd` inside the namespace.
    fn command(&self, program: PathBuf) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.ns]).arg(program);
        c
    }
}

impl Drop for Veth {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "del", &self.ns]).status();
    }
}

fn main() {
    let root = workspace();
    let id = format!("bench-bridge-{}", std::process::id());
    let veth = Veth::new();
    let program = |name: &str| {
        let p = root.join("target/release").join(name);
        match &veth {
            Some(v) => v.command(p),
            None => Command::new(p),
        }
    };
    let mut run = program("launcher")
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
    let host = veth.as_ref().map_or("127.0.0.1".into(), Veth::address);
    let endpoint = format!("tcp/{host}:{}", free_port());
    let flight: Vec<String> = Topic::ALL
        .iter()
        .filter(|t| !matches!(t, Topic::PlantBattery | Topic::CommanderReference))
        .map(|t| t.path())
        .collect();
    let mut bridge = program("bridge")
        .args(["--run", &id, "--export", &flight.join(",")])
        .args(["--listen", &endpoint])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the bridge");
    // `ip netns exec` execs the bridge in place: the child's pid is the bridge's.
    let bridge_pid = bridge.id();
    let started = Instant::now();

    let link = bridge::Link {
        listen: Vec::new(),
        connect: vec![endpoint.clone()],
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
    // Every topic: messages and sequence gaps.
    let counts = Arc::new(Mutex::new(std::collections::BTreeMap::<
        String,
        (u64, u64, u64),
    >::new()));
    let c = counts.clone();
    let _all = session
        .declare_subscriber(bridge::run_keys(&id))
        .callback(move |s| {
            let Some(a) = s
                .attachment()
                .and_then(|a| bridge::Attachment::decode(&a.to_bytes()).ok())
            else {
                return;
            };
            let mut m = c.lock().unwrap_or_else(|p| p.into_inner());
            let e = m
                .entry(s.key_expr().to_string())
                .or_insert((0, 0, u64::MAX));
            e.0 += 1;
            if e.2 != u64::MAX && a.header.seq > e.2 + 1 {
                e.1 += a.header.seq - e.2 - 1;
            }
            e.2 = a.header.seq;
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
    let wall = started.elapsed().as_secs_f64();
    let local = std::mem::take(&mut *local.lock().unwrap_or_else(|p| p.into_inner()));
    drop(_sub);
    drop(_all);
    let _ = session.close().wait();
    let remote = std::mem::take(&mut *remote.lock().unwrap_or_else(|p| p.into_inner()));
    let path = match &veth {
        Some(_) => format!("TCP over a veth pair to another network namespace, {endpoint}"),
        None => format!("loopback TCP, {endpoint}"),
    };
    println!("realtime paper-a-sensors, plant/truth publish to this process:");
    println!(
        "  over shared memory (woken subscriber): {}",
        quantiles(local)
    );
    println!(
        "  over the bridge and Zenoh ({path}): {}",
        quantiles(remote)
    );
    let counts = counts.lock().unwrap_or_else(|p| p.into_inner()).clone();
    let (n, gaps): (u64, u64) = counts.values().fold((0, 0), |a, c| (a.0 + c.0, a.1 + c.1));
    println!(
        "  carried over Zenoh: {n} messages of {} topics in {wall:.1} s ({:.0} msgs/s), {gaps} lost (sequence gaps)",
        counts.len(),
        n as f64 / wall
    );
    if let Some((cpu, wall)) = last_cpu {
        println!(
            "  bridge ({} topics): {:.1}% of a core ({cpu:.2} s over {:.1} s)",
            flight.len(),
            100.0 * cpu / wall.as_secs_f64(),
            wall.as_secs_f64()
        );
    }
    drop(veth);
    ros2_side(&root);
    // The shared-memory threads are still blocked in their waits; the process ends them.
    std::process::exit(0);
}

/// The pid of run `id`'s bridge.
fn bridge_of(id: &str) -> Option<u32> {
    std::fs::read_dir("/proc").ok()?.find_map(|e| {
        let e = e.ok()?;
        let pid: u32 = e.file_name().to_str()?.parse().ok()?;
        let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
        let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
        let is_bridge = args.first().is_some_and(|a| a.ends_with(b"/bridge"));
        let of_run = args
            .windows(2)
            .any(|w| w[0] == b"--run-id" && w[1] == id.as_bytes());
        (is_bridge && of_run).then_some(pid)
    })
}

/// The ROS 2 side's figures: the truth's odometry to a ROS 2 subscriber on the loopback.
fn ros2_side(root: &std::path::Path) {
    use bridge::ros2::{graph, msg};
    let id = format!("bench-ros2-{}", std::process::id());
    let port = free_port();
    let listen = format!("bridge.ros2.listen=[\"tcp/127.0.0.1:{port}\"]");
    let mut run = Command::new(root.join("target/release/launcher"))
        .arg("start")
        .arg(root.join("scenarios/ros2-tilt-quad.toml"))
        .args(["--no-record", "--run-id", &id, "--set", &listen])
        .args(["--set", "end.time-limit-s=20"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the launcher");
    let t0 = Instant::now();
    let bridge_pid = loop {
        if let Some(p) = bridge_of(&id).filter(|_| runtime::runs_present().contains(&id)) {
            break p;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the run's bridge never appeared"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    std::thread::sleep(Duration::from_millis(500));
    // The truth over shared memory: each tick's publication.
    let published = Arc::new(Mutex::new(std::collections::HashMap::<u64, u64>::new()));
    let p = published.clone();
    let local_id = id.clone();
    std::thread::spawn(move || {
        let bus = runtime::Bus::new(&local_id, "bench-ros2", runtime::WaitMode::Block)
            .expect("a node in the run");
        let sub = bus
            .subscriber::<Truth>(Topic::PlantTruth)
            .expect("a subscriber");
        loop {
            let _ = sub.wait(Duration::from_millis(100));
            while let Ok(Some(m)) = sub.try_recv() {
                let mut p = p.lock().unwrap_or_else(|e| e.into_inner());
                p.insert(m.header.sim_time_ns, m.header.wall_publish_ns);
            }
        }
    });
    // A ROS 2 subscriber of the truth's odometry: its key, as an rmw_zenoh node's.
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").expect("mode");
    c.insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))
        .expect("endpoints");
    c.insert_json5("scouting/multicast/enabled", "false")
        .expect("scouting");
    let session = zenoh::open(c).wait().expect("a zenoh client");
    let ty = "nav_msgs/msg/Odometry";
    let ns = format!("/fs_{}", id.replace('-', "_"));
    let key = graph::topic_key(
        0,
        &format!("{ns}/truth/odom"),
        &msg::dds_name(ty),
        &msg::type_hash(msg::STANDARD, ty).expect("a hash"),
    );
    let arrived = Arc::new(Mutex::new(Vec::<(u64, u64)>::new()));
    let a = arrived.clone();
    let _sub = session
        .declare_subscriber(key)
        .callback(move |s| {
            let now = runtime::clock::monotonic_ns();
            let b = s.payload().to_bytes();
            // The header's stamp: sec (i32) and nanosec (u32) after the encapsulation.
            if b.len() >= 12 {
                let sec = i32::from_le_bytes([b[4], b[5], b[6], b[7]]) as u64;
                let nsec = u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as u64;
                a.lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((sec * 1_000_000_000 + nsec, now));
            }
        })
        .wait()
        .expect("a subscriber");
    let started = Instant::now();
    let cpu0 = cpu_s(bridge_pid);
    let mut last_cpu = None;
    while run.try_wait().ok().flatten().is_none() {
        if let (Some(c0), Some(c)) = (cpu0, cpu_s(bridge_pid)) {
            last_cpu = Some((c - c0, started.elapsed()));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(_sub);
    let _ = session.close().wait();
    let published = published.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let arrived = std::mem::take(&mut *arrived.lock().unwrap_or_else(|e| e.into_inner()));
    let delays: Vec<f64> = arrived
        .iter()
        .filter_map(|(t, now)| {
            published
                .get(t)
                .map(|w| now.saturating_sub(*w) as f64 / 1e3)
        })
        .collect();
    println!(
        "realtime ros2-tilt-quad, plant/truth publish to a ROS 2 subscriber (nav_msgs/Odometry on rmw_zenoh's key, loopback TCP, the bridge the router):"
    );
    println!("  {}", quantiles(delays));
    if let Some((cpu, wall)) = last_cpu {
        println!(
            "  bridge (9 ROS 2 topics, 6 of them at 1 kHz): {:.1}% of a core ({cpu:.2} s over {:.1} s)",
            100.0 * cpu / wall.as_secs_f64(),
            wall.as_secs_f64()
        );
    }
}
