//! The MAVLink endpoint's delays, from real runs of the release binaries (build them first:
//! `cargo build --release`), every time on CLOCK_MONOTONIC:
//!
//! - telemetry delay: a realtime paper-a with `--mavlink` to a UDP socket of this bench,
//!   ATTITUDE at 200 Hz; for every ATTITUDE received, the time from the estimate's
//!   publication (`estimator/state`'s `wall_publish_ns`, from the recording) to its arrival;
//! - command-to-effect latency: this bench as a ground station flies `mavlink-tilt-quad`
//!   (arm, take-off, offboard) and sends 40 offboard setpoints, each a new position; for
//!   each, the time from its send to the publication of the first actuator command computed
//!   from it (the `mixer/actuators` of the tick whose wrench first carries its target);
//!
//! p50, p99 and max over N runs of each.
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

/// A ground station's frame of `m` (system 255, component 190).
fn frame(seq: &mut u8, m: &mavlink::dialects::common::MavMessage) -> Vec<u8> {
    *seq = seq.wrapping_add(1);
    mavlink_endpoint::frames::encode(
        mavlink::MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: *seq,
        },
        m,
    )
}

/// One command-to-effect run: the latencies (us) of its setpoints.
fn command_run(k: usize, dir: &std::path::Path) -> Vec<f64> {
    use mavlink::dialects::common::*;
    let gcs = std::net::UdpSocket::bind("127.0.0.1:0").expect("a socket");
    gcs.set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    let addr = gcs.local_addr().expect("address").to_string();
    let id = format!("bench-command-{}-{k}", std::process::id());
    let mut child = Command::new(workspace().join("target/release/launcher"))
        .args(["start", "scenarios/mavlink-tilt-quad.toml", "--run-id", &id])
        .args(["--mavlink", &addr, "--set", "mavlink.bind=\"127.0.0.1:0\""])
        .args(["--set", "end.time-limit-s=20.0", "--output-dir"])
        .arg(dir)
        .current_dir(workspace())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("the launcher");
    let mut buf = [0u8; 2048];
    let mut seq = 0u8;
    let vehicle = loop {
        if let Ok((_, from)) = gcs.recv_from(&mut buf) {
            break from;
        }
    };
    let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        mavlink_version: 3,
        ..Default::default()
    });
    let command = |c: MavCmd, p: [f32; 7]| {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: c,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    };
    let setpoint = |north: f32| {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: north,
            y: 0.0,
            z: -1.0,
            type_mask: PositionTargetTypemask::from_bits_truncate(0b1111_1111_1000),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        })
    };
    let t0 = std::time::Instant::now();
    let mut sent: Vec<(f64, u64)> = Vec::new();
    let mut last_beat = 0.0;
    let mut step = 0;
    let mut north = 0.0f32;
    // On the ground 2 s (the estimator settles), then arm.
    let mut next_at = 2.0;
    while child.try_wait().expect("wait").is_none() {
        let _ = gcs.recv_from(&mut buf);
        let t = t0.elapsed().as_secs_f64();
        if t - last_beat >= 0.5 {
            last_beat = t;
            let _ = gcs.send_to(&frame(&mut seq, &heartbeat), vehicle);
        }
        if t < next_at {
            continue;
        }
        let m = match step {
            0 => command(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
            1 => command(
                MavCmd::MAV_CMD_NAV_TAKEOFF,
                [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN],
            ),
            2..=11 => setpoint(0.0),
            12 => command(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ),
            13..=52 => {
                north = (step - 12) as f32 * 0.01;
                sent.push((north as f64, monotonic_ns()));
                setpoint(north)
            }
            _ => setpoint(north),
        };
        let _ = gcs.send_to(&frame(&mut seq, &m), vehicle);
        next_at = t + match step {
            0 => 0.2,
            1 => 4.0,
            2..=12 => 0.05,
            _ => 0.2,
        };
        step += 1;
    }
    let bytes = std::fs::read(dir.join(format!("{id}.mcap"))).expect("the recording");
    let mut targets: Vec<(u64, f64)> = Vec::new();
    let mut first_tick: BTreeMap<u64, u64> = BTreeMap::new();
    let mut actuator_wall: BTreeMap<u64, u64> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("MCAP") {
        let m = m.expect("a message");
        let topic = m.channel.topic.as_str();
        if !matches!(
            topic,
            "/commander/target" | "/controller/wrench" | "/mixer/actuators"
        ) {
            continue;
        }
        let v = recorder::read::to_json(&m).expect("decoded");
        let h = &v["header"];
        match topic {
            "/commander/target" => targets.push((
                v["seq"].as_u64().expect("seq"),
                v["pos_g_m"][1].as_f64().expect("y"),
            )),
            "/controller/wrench" => {
                let i = v["setpoint_index"].as_u64().expect("index");
                if i >= 1 << 31 {
                    first_tick
                        .entry(i - (1 << 31))
                        .or_insert(h["sim_time_ns"].as_u64().expect("tick"));
                }
            }
            _ => {
                actuator_wall
                    .entry(h["source_sim_time_ns"].as_u64().expect("tick"))
                    .or_insert(h["wall_publish_ns"].as_u64().expect("wall"));
            }
        }
    }
    eprintln!(
        "run {k}: {} setpoints sent, {} targets, {} flown",
        sent.len(),
        targets.len(),
        first_tick.len()
    );
    sent.iter()
        .filter_map(|(north, at)| {
            // ENU y is NED north.
            let (seq, _) = targets.iter().find(|(_, y)| (y - north).abs() < 1e-6)?;
            let wall = actuator_wall.get(first_tick.get(seq)?)?;
            Some((*wall as f64 - *at as f64) * 1e-3)
        })
        .collect()
}

/// p50, p99 and max of `v` (sorted here).
fn quantiles(v: &mut [f64]) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99), q(1.0))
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
    let mut effect: Vec<f64> = Vec::new();
    for k in 0..runs {
        let d = command_run(k, &dir);
        println!(
            "run {k}: {} setpoints timed to their first actuator command",
            d.len()
        );
        effect.extend(d);
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!all.is_empty(), "no ATTITUDE received");
    assert!(!effect.is_empty(), "no setpoint reached the actuators");
    let (p50, p99, max) = quantiles(&mut all);
    println!(
        "mavlink telemetry delay (estimate published -> ATTITUDE at the ground station's socket), {} messages: p50 {p50:.0} us, p99 {p99:.0} us, max {max:.0} us",
        all.len()
    );
    let (p50, p99, max) = quantiles(&mut effect);
    println!(
        "mavlink command-to-effect latency (setpoint sent -> first actuator command from it), {} setpoints: p50 {p50:.0} us, p99 {p99:.0} us, max {max:.0} us",
        effect.len()
    );
}
