//! The commander from outside: a pymavlink ground station flies a realtime run of the
//! tilt-quad from the ground (refused take-off, arm, take-off to 1 m, an offboard square,
//! land, the vehicle disarming itself), and every step is checked against the recording,
//! not only against the ground station's word: the decisions with their reasons, each
//! run-time target and the tick the controller first flew it, the flown positions. Then
//! the ground station falls silent in the air and the link-lost failsafe lands the vehicle.

use e2e::{ChildGuard, recorded, recording, run_id, start_json, workspace};
use ipc_types::{command_source, refusal, request_kind};
use serde_json::Value;
use std::io::BufRead;
use std::process::{Command, Stdio};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(240);

/// `controller/wrench`'s `setpoint_index` while target `seq` is in force.
const TARGET_INDEX: u64 = 1 << 31;

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port()
}

fn u(v: &Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or_else(|| panic!("{k} in {v}"))
}

/// Flies `mavlink-tilt-quad` in realtime for `limit_s` with the ground station
/// `mavlink_fly.py` given `flags`; its JSON, the summary and the recording.
fn fly(name: &str, limit_s: f64, flags: &[&str]) -> Option<(Value, Value, Vec<u8>)> {
    let py = e2e::python_with(&["pymavlink"])?;
    let port = free_udp_port();
    let id = run_id(name);
    let mut gcs = ChildGuard(
        Command::new(&py)
            .arg(workspace().join("tests/python/mavlink_fly.py"))
            .arg(port.to_string())
            .args(flags)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("python runs"),
    );
    let mut line = String::new();
    std::io::BufReader::new(gcs.0.stderr.take().expect("stderr"))
        .read_line(&mut line)
        .expect("the ground station's first line");
    assert_eq!(line.trim(), "listening");
    let stdout = gcs.0.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::BufReader::new(stdout)
            .read_line(&mut s)
            .expect("its answer");
        s
    });
    let s = start_json(
        "mavlink-tilt-quad.toml",
        &id,
        &[
            "--mavlink",
            &format!("127.0.0.1:{port}"),
            "--set",
            "mavlink.bind=\"127.0.0.1:0\"",
            "--set",
            &format!("end.time-limit-s={limit_s}"),
        ],
        WATCHDOG,
    );
    let st = e2e::wait_child(&mut gcs, Duration::from_secs(60), "the ground station");
    let answer = reader.join().expect("read");
    assert!(st.success(), "the ground station failed: {st}: {answer}");
    let g: Value = serde_json::from_str(&answer).expect("its JSON");
    assert_eq!(s["failures"], serde_json::json!([]), "{}", s["failures"]);
    Some((g, s, recording(&id)))
}

/// The decisions of the ground link's requests and the commander's own, in order.
fn decisions(mcap: &[u8]) -> Vec<Value> {
    recorded(mcap, "/commander/decision")
}

/// Each target's first tick in the controller: the first wrench carrying it.
fn first_flown(mcap: &[u8], seq: u64) -> Option<u64> {
    recorded(mcap, "/controller/wrench")
        .iter()
        .find(|w| u(w, "setpoint_index") == TARGET_INDEX + seq)
        .map(|w| u(&w["header"], "sim_time_ns"))
}

#[test]
fn a_ground_station_arms_takes_off_flies_an_offboard_square_and_lands_the_tilt_quad() {
    let Some((g, s, mcap)) = fly("commander-fly", 30.0, &[]) else {
        return;
    };
    // The ground station's word: MAV_RESULT 0 accepted, 2 denied.
    let steps = &g["steps"];
    for (step, want) in [
        ("takeoff_unarmed", 2),
        ("arm", 0),
        ("arm_again", 2),
        ("takeoff", 0),
        ("disarm_in_air", 2),
        ("offboard", 0),
        ("land", 0),
        ("takeoff_disarmed", 2),
    ] {
        assert_eq!(steps[step].as_u64(), Some(want), "{step}: {g}");
    }
    let texts: Vec<&str> = g["texts"]
        .as_array()
        .expect("texts")
        .iter()
        .filter_map(|t| t.as_str())
        .collect();
    assert!(
        texts.contains(&"refused: takeoff: the vehicle is not armed"),
        "{texts:?}"
    );

    // The recording's word: the ground link's decisions in the order asked, each refusal
    // with its reason, and the commander's own moves.
    let ds = decisions(&mcap);
    let mine: Vec<(u64, u64)> = ds
        .iter()
        .filter(|d| u(d, "source") == command_source::MAVLINK as u64)
        .filter(|d| u(d, "kind") != request_kind::GOTO as u64)
        .map(|d| (u(d, "kind"), u(d, "refusal")))
        .collect();
    use request_kind as K;
    let r = |x: u32| x as u64;
    assert_eq!(
        mine,
        vec![
            (r(K::TAKEOFF), r(refusal::NOT_ARMED)),
            (r(K::ARM), r(refusal::NONE)),
            (r(K::ARM), r(refusal::ALREADY_ARMED)),
            (r(K::TAKEOFF), r(refusal::NONE)),
            (r(K::DISARM), r(refusal::NOT_ON_GROUND)),
            (r(K::LAND), r(refusal::NONE)),
            (r(K::TAKEOFF), r(refusal::NOT_ARMED)),
        ],
        "{ds:?}"
    );
    let own: Vec<u64> = ds
        .iter()
        .filter(|d| u(d, "source") == command_source::COMMANDER as u64 && u(d, "kind") != 0)
        .map(|d| u(d, "kind"))
        .collect();
    assert_eq!(
        own,
        vec![r(K::HOLD), r(K::DISARM)],
        "take-off reached, landed"
    );

    // Every target was flown from its tick: the controller's first wrench with it is at
    // or after its `valid_from_ns`, and (in realtime, the commander 5 ticks ahead) within
    // 50 ms of it.
    let targets = recorded(&mcap, "/commander/target");
    assert!(
        targets.len() >= 8,
        "arm, take-off, 5 setpoints, land, disarm: {targets:?}"
    );
    for t in &targets {
        let seq = u(t, "seq");
        let from = u(t, "valid_from_ns");
        let flown = first_flown(&mcap, seq);
        // A setpoint superseded within its lead is never flown; every other is.
        let next_from = targets
            .iter()
            .find(|n| u(n, "seq") == seq + 1)
            .map(|n| u(n, "valid_from_ns"));
        if next_from.is_some_and(|n| n <= from) {
            continue;
        }
        let flown = flown.unwrap_or_else(|| panic!("target {seq} never flown: {t}"));
        assert!(
            flown >= from && flown <= from + 50_000_000,
            "target {seq} valid from {from} first flown at {flown}"
        );
    }

    // The flight: up to 1 m, through the square's corners (NED north 1 is ENU y 1), down,
    // the rotors stopped at the end.
    let truth = recorded(&mcap, "/plant/truth");
    let pos = |t: &Value| -> [f64; 3] {
        serde_json::from_value(t["pos_g_m"].clone()).expect("a position")
    };
    let top = truth.iter().map(|t| pos(t)[2]).fold(f64::MIN, f64::max);
    assert!((0.95..1.1).contains(&top), "highest {top} m");
    for corner in [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0]] {
        let nearest = truth
            .iter()
            .map(|t| {
                let p = pos(t);
                ((p[0] - corner[0]).powi(2) + (p[1] - corner[1]).powi(2) + (p[2] - 1.0).powi(2))
                    .sqrt()
            })
            .fold(f64::MAX, f64::min);
        assert!(nearest < 0.1, "corner {corner:?}: nearest {nearest} m");
    }
    let last = truth.last().expect("truth");
    assert_eq!(
        u(last, "ground_contact"),
        1,
        "on the ground at the end: {last}"
    );
    let spins: Vec<f64> = serde_json::from_value(last["spin_radps"].clone()).expect("spins");
    assert!(
        spins.iter().all(|w| w.abs() < 1e-6),
        "rotors stopped: {spins:?}"
    );
    // The summary has the commander's moves as events.
    let events = s["events"].as_array().expect("events");
    assert!(
        events.iter().any(|e| e["kind"] == "commander"),
        "{events:?}"
    );
}

#[test]
fn a_ground_station_gone_silent_in_the_air_lands_the_vehicle_within_its_timeout() {
    let Some((g, _s, mcap)) = fly("commander-lost", 25.0, &["--stop-beating-after-takeoff"]) else {
        return;
    };
    assert!(g["landed_s"].as_f64().is_some(), "{g}");
    let ds = decisions(&mcap);
    // The last ground-station heartbeat, then the failsafe within the timeout (3 s) and a
    // beat (0.5 s) plus the commander's lead.
    let beats: Vec<u64> = recorded(&mcap, "/commander/request")
        .iter()
        .filter(|r| u(r, "kind") == request_kind::LINK_ALIVE as u64)
        .map(|r| u(&r["header"], "sim_time_ns"))
        .collect();
    let last_beat = *beats.last().expect("heartbeats");
    let failsafe = ds
        .iter()
        .find(|d| {
            u(d, "source") == command_source::COMMANDER as u64
                && u(d, "kind") == request_kind::LAND as u64
        })
        .unwrap_or_else(|| panic!("no failsafe landing: {ds:?}"));
    let at = u(&failsafe["header"], "sim_time_ns");
    assert!(
        at > last_beat + 3_000_000_000 && at < last_beat + 3_100_000_000,
        "last beat {last_beat}, failsafe at {at}"
    );
    // Landed and disarmed by the commander after it.
    assert!(
        ds.iter()
            .any(|d| u(d, "source") == command_source::COMMANDER as u64
                && u(d, "kind") == request_kind::DISARM as u64
                && u(&d["header"], "sim_time_ns") > at),
        "{ds:?}"
    );
    // No connection check while the link was lost.
    let checks: Vec<u64> = recorded(&mcap, "/commander/check")
        .iter()
        .filter(|c| u(c, "sent") == 1)
        .map(|c| u(&c["header"], "sim_time_ns"))
        .collect();
    assert!(
        !checks.iter().any(|&c| c > at + 100_000_000),
        "checks went on after the link was lost"
    );
}
