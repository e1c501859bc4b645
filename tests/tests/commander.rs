//! The commander from outside: a pymavlink ground station flies realtime runs of the
//! tilt-quad and the quad-X from the ground (a refused take-off, arm, take-off to 1 m, an
//! offboard square, land, the vehicle disarming itself), and MAVSDK's action and offboard
//! plugins fly the tilt-quad; every step is checked against the recording, not only
//! against the ground station's word: the decisions with their reasons, each run-time
//! target and the tick the controller first flew it, the flown positions. Then the ground
//! station falls silent in the air and the link-lost failsafe lands the vehicle; and a mission
//! is uploaded, downloaded and flown on both vehicles by the mission protocol.

use e2e::{recorded, recording, run_id};
use ipc_types::{command_source, refusal, request_kind, target_kind};
use serde_json::Value;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(240);

/// `controller/wrench`'s `setpoint_index` while target `seq` is in force.
const TARGET_INDEX: u64 = 1 << 31;

fn u(v: &Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or_else(|| panic!("{k} in {v}"))
}

/// A ground station of `tests/python/`: its file and the package it needs.
#[derive(Clone, Copy)]
enum Station {
    Pymavlink,
    Mavsdk,
}

/// Flies `scenario` in realtime for `limit_s` with a ground station given `flags`; its
/// JSON, the summary and the recording.
fn fly(
    scenario: &str,
    station: Station,
    name: &str,
    limit_s: f64,
    flags: &[&str],
) -> Option<(Value, Value, Vec<u8>)> {
    let (script, package) = match station {
        Station::Pymavlink => ("mavlink_fly.py", "pymavlink"),
        Station::Mavsdk => ("mavsdk_fly.py", "mavsdk"),
    };
    let limit = format!("end.time-limit-s={limit_s}");
    // (MAVSDK's flights once saw 3.9 s of simulated time between two heartbeats sent 1 s
    // apart: the realtime plant, stalled 2.9 s, flew the missed ticks back to back. It
    // slips its schedule now, `a_stalled_realtime_plant_slips_its_clock_instead_of_catching_up`.)
    let args = vec!["--set", "mavlink.bind=\"127.0.0.1:0\"", "--set", &limit];
    let f = e2e::fly_station(
        script,
        package,
        flags,
        scenario,
        &run_id(name),
        &args,
        WATCHDOG,
    )?;
    let s = f.summary;
    assert_eq!(s["failures"], serde_json::json!([]), "{}", s["failures"]);
    Some((f.answer, s, f.mcap))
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

/// What a pymavlink station's session of `mavlink_fly.py` said and did: each step's ACK,
/// and the ground link's decisions in the recording, in the order asked, each refusal with
/// its reason.
fn assert_the_station_was_answered(g: &Value, mcap: &[u8]) {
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
    // The recording's word.
    let ds = decisions(mcap);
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
}

/// The flight of a session that took off, flew the offboard square and landed, from the
/// recording: the commander's own moves (take-off reached, landed), every target flown
/// from its tick, up to 1 m, through the square's corners (NED north 1 is ENU y 1), down,
/// the rotors stopped at the end; the commander's moves in the summary's events.
fn assert_the_square_was_flown(s: &Value, mcap: &[u8], top_m: f64) {
    use request_kind as K;
    let r = |x: u32| x as u64;
    let ds = decisions(mcap);
    let own: Vec<u64> = ds
        .iter()
        .filter(|d| u(d, "source") == command_source::COMMANDER as u64 && u(d, "kind") != 0)
        .map(|d| u(d, "kind"))
        .collect();
    // Landed: disarmed; before it at most the take-off reached (a hold), unless the
    // station moved on within 5 cm of the altitude.
    assert_eq!(own.last(), Some(&r(K::DISARM)), "landed: {own:?}");
    assert!(
        own[..own.len() - 1].iter().all(|&k| k == r(K::HOLD)),
        "{own:?}"
    );
    let accepted: Vec<u64> = ds
        .iter()
        .filter(|d| u(d, "source") == command_source::MAVLINK as u64 && u(d, "refusal") == 0)
        .map(|d| u(d, "kind"))
        .filter(|&k| k != r(K::SET_PARAM))
        .collect();
    assert_eq!(accepted[..2], [r(K::ARM), r(K::TAKEOFF)], "{accepted:?}");
    assert_eq!(accepted.last(), Some(&r(K::LAND)), "{accepted:?}");
    let gotos = accepted.iter().filter(|&&k| k == r(K::GOTO)).count();
    assert!(gotos >= 5, "the square's setpoints: {accepted:?}");

    // Every target was flown from its tick: the controller's first wrench with it is at
    // or after its `valid_from_ns`, and (in realtime, the commander 5 ticks ahead) within
    // 50 ms of it; a target superseded before its tick is never flown.
    let targets = recorded(mcap, "/commander/target");
    for t in &targets {
        let seq = u(t, "seq");
        let from = u(t, "valid_from_ns");
        let next_from = targets
            .iter()
            .find(|n| u(n, "seq") == seq + 1)
            .map(|n| u(n, "valid_from_ns"));
        if next_from.is_some_and(|n| n <= from) {
            continue;
        }
        let flown =
            first_flown(mcap, seq).unwrap_or_else(|| panic!("target {seq} never flown: {t}"));
        assert!(
            flown >= from && flown <= from + 50_000_000,
            "target {seq} valid from {from} first flown at {flown}"
        );
    }

    let truth = recorded(mcap, "/plant/truth");
    let pos = |t: &Value| -> [f64; 3] {
        serde_json::from_value(t["pos_g_m"].clone()).expect("a position")
    };
    let top = truth.iter().map(|t| pos(t)[2]).fold(f64::MIN, f64::max);
    assert!((top - top_m).abs() < 0.07, "highest {top} m, not {top_m}");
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
        spins.iter().all(|w| w.abs() < 1.0),
        "rotors stopped: {spins:?}"
    );
    let events = s["events"].as_array().expect("events");
    assert!(
        events.iter().any(|e| e["kind"] == "commander"),
        "{events:?}"
    );
}

#[test]
fn a_pymavlink_station_arms_takes_off_flies_an_offboard_square_and_lands_the_tilt_quad() {
    let Some((g, s, mcap)) = fly(
        "mavlink-tilt-quad.toml",
        Station::Pymavlink,
        "commander-tilt",
        30.0,
        &[],
    ) else {
        return;
    };
    assert_the_station_was_answered(&g, &mcap);
    assert_the_square_was_flown(&s, &mcap, 1.0);
    assert_it_flies_again_without_the_station(&s, &mcap);
}

/// `launcher start --from` a ground station's session, in lockstep and without the
/// station: twice the same flight to the bit, each recorded target sent again and first
/// flown exactly at its tick (under guidance, which plans toward position targets instead,
/// the idle ones), the square flown again.
fn assert_it_flies_again_without_the_station(s: &Value, mcap: &[u8]) {
    let source = s["run_id"].as_str().expect("id");
    let rec = e2e::test_logs().join(format!("{source}.mcap"));
    let rec = rec.to_str().expect("utf-8 path");
    let logs = e2e::test_logs();
    let logs = logs.to_str().expect("utf-8 path");
    let original = recorded(mcap, "/commander/target");
    let mut digests = Vec::new();
    for k in 0..2 {
        // Named after the flight it re-flies: two tests re-fly at once (the lockstep lock is
        // shared), and one id for both had one run remove the other's (CI, 2026-12-24).
        let id = format!("{source}-again-{k}");
        let lock = e2e::lockstep_lock();
        let out = e2e::launcher(
            &[
                "start",
                "--from",
                rec,
                "--mode",
                "lockstep",
                "--run-id",
                &id,
                "--output-dir",
                logs,
                "--json",
            ],
            WATCHDOG,
        );
        drop(lock);
        assert_eq!(out.code, 0, "{}", out.stderr);
        let j = out.json();
        assert!(
            j["mavlink"].is_null(),
            "no endpoint in a re-flight: {}",
            j["mavlink"]
        );
        digests.push(e2e::digest(&j));
        let again = recording(&id);
        let targets = recorded(&again, "/commander/target");
        let key = |t: &Value| (u(t, "seq"), u(t, "valid_from_ns"), t["pos_g_m"].to_string());
        assert_eq!(
            targets.iter().map(key).collect::<Vec<_>>(),
            original.iter().map(key).collect::<Vec<_>>(),
            "the re-flight's targets"
        );
        let gain = |p: &Value| (u(p, "seq"), u(p, "valid_from_ns"), p["value"].to_string());
        assert_eq!(
            recorded(&again, "/commander/param")
                .iter()
                .map(gain)
                .collect::<Vec<_>>(),
            recorded(mcap, "/commander/param")
                .iter()
                .map(gain)
                .collect::<Vec<_>>(),
            "the re-flight's gains"
        );
        for t in &targets {
            let seq = u(t, "seq");
            let next = targets.iter().find(|n| u(n, "seq") == seq + 1);
            if next.is_some_and(|n| u(n, "valid_from_ns") <= u(t, "valid_from_ns")) {
                continue;
            }
            if s["guidance"].is_object() && u(t, "kind") == target_kind::POSITION as u64 {
                continue;
            }
            assert_eq!(
                first_flown(&again, seq),
                Some(u(t, "valid_from_ns")),
                "target {seq} lands on its tick"
            );
        }
        let truth = recorded(&again, "/plant/truth");
        let top = truth
            .iter()
            .map(|t| t["pos_g_m"][2].as_f64().expect("z"))
            .fold(f64::MIN, f64::max);
        assert!((0.95..1.1).contains(&top), "highest {top} m");
        let last = truth.last().expect("truth");
        assert_eq!(u(last, "ground_contact"), 1, "landed again: {last}");
    }
    assert_eq!(digests[0], digests[1], "two re-flights differ");
}

/// The tilt-quad retuned in flight by the parameter protocol: the list names seed 000's
/// gains at the scenario's values; a negative k3 is refused (its PARAM_VALUE the value
/// kept); k3 = k4 = 4 are sent to the controller from a tick the decision names; and the
/// flown step of 0.5 m north under them has the rise of the critically damped loop
/// r'' = k3 (r_bar - r) - k4 r' (its half-way time solved here, against the paper
/// gains' seven times faster one on the step back). Re-flown from the recording without
/// the station, the gains land on their ticks again.
#[test]
fn a_gain_set_in_flight_retunes_the_tilt_quad_s_position_loop() {
    let Some((g, s, mcap)) = fly(
        "mavlink-tilt-quad.toml",
        Station::Pymavlink,
        "commander-gains",
        40.0,
        &["--gains"],
    ) else {
        return;
    };
    let f = |v: &Value| v.as_f64().unwrap_or_else(|| panic!("a number: {v}"));
    for (name, want) in [
        ("PD_K1", 225.0),
        ("PD_K2", 30.0),
        ("PD_K3", 225.0),
        ("PD_K4", 30.0),
    ] {
        assert_eq!(f(&g["listed"][name]), want, "{name} listed: {g}");
    }
    let set = &g["set"];
    for (k, want) in [
        ("cruise", 50.0),
        ("bad", 225.0),
        ("k3", 4.0),
        ("k4", 4.0),
        ("k3_back", 225.0),
        ("k4_back", 30.0),
    ] {
        assert_eq!(f(&set[k]), want, "{k}: {set}");
    }
    // Each accepted gain sent once, numbered, from the tick its decision names.
    let gains = recorded(&mcap, "/commander/param");
    let sent: Vec<(u64, u64, f64)> = gains
        .iter()
        .map(|p| (u(p, "seq"), u(p, "gain"), f(&p["value"])))
        .collect();
    assert_eq!(
        sent,
        [(1, 2, 4.0), (2, 3, 4.0), (3, 2, 225.0), (4, 3, 30.0)],
        "the gains sent"
    );
    let granted: Vec<u64> = decisions(&mcap)
        .iter()
        .filter(|d| u(d, "kind") == request_kind::SET_PARAM as u64 && u(d, "refusal") == 0)
        .map(|d| u(d, "valid_from_ns"))
        .filter(|&t| t > 0)
        .collect();
    let ticks: Vec<u64> = gains.iter().map(|p| u(p, "valid_from_ns")).collect();
    assert_eq!(granted, ticks, "each gain's tick is its decision's");
    // The two steps: the position targets 0.5 m north (the ground frame's y) and back.
    let targets = recorded(&mcap, "/commander/target");
    let step_at = |north: f64, after: u64| {
        targets
            .iter()
            .find(|t| {
                u(t, "kind") == target_kind::POSITION as u64
                    && (f(&t["pos_g_m"][1]) - north).abs() < 1e-6
                    && u(t, "valid_from_ns") > after
            })
            .map(|t| u(t, "valid_from_ns"))
            .unwrap_or_else(|| panic!("no step to {north} m north after {after}"))
    };
    let out = step_at(0.5, ticks[1]);
    let back = step_at(0.0, ticks[3]);
    let truth = recorded(&mcap, "/plant/truth");
    // The time from a step's tick until the flown position is half-way.
    let half_way = |from: u64, start: f64, end: f64| {
        let t = truth
            .iter()
            .map(|m| (u(&m["header"], "sim_time_ns"), f(&m["pos_g_m"][1])))
            .find(|&(t, y)| t >= from && (y - start) / (end - start) >= 0.5)
            .unwrap_or_else(|| panic!("never half-way from {start} to {end}"))
            .0;
        (t - from) as f64 * 1e-9
    };
    // (1 + w t) exp(-w t) = 1/2 for the critically damped pair at w = sqrt(k3) = 2 rad/s.
    let (mut lo, mut hi) = (0.0_f64, 10.0_f64);
    for _ in 0..100 {
        let x = 0.5 * (lo + hi);
        if (1.0 + x) * (-x).exp() > 0.5 {
            lo = x
        } else {
            hi = x
        }
    }
    let slow = lo / 2.0;
    let flown = half_way(out, 0.0, 0.5);
    assert!(
        (flown - slow).abs() < 0.1 * slow,
        "half-way in {flown:.3} s under k3 = k4 = 4, against {slow:.3} s"
    );
    let fast = half_way(back, 0.5, 0.0);
    assert!(
        fast < slow / 4.0,
        "half-way back in {fast:.3} s under the paper's gains ({:.3} s designed)",
        lo / 15.0
    );
    assert_it_flies_again_without_the_station(&s, &mcap);
}

#[test]
fn a_pymavlink_station_flies_the_quad_x_the_same_way() {
    let Some((g, s, mcap)) = fly(
        "mavlink-quadx.toml",
        Station::Pymavlink,
        "commander-quadx",
        30.0,
        &[],
    ) else {
        return;
    };
    assert_the_station_was_answered(&g, &mcap);
    assert_the_square_was_flown(&s, &mcap, 1.0);
}

#[test]
fn mavsdk_s_action_and_offboard_plugins_fly_the_tilt_quad() {
    let Some((g, s, mcap)) = fly(
        "mavlink-tilt-quad.toml",
        Station::Mavsdk,
        "commander-mavsdk",
        30.0,
        &[],
    ) else {
        return;
    };
    for step in [
        "set_link_lost",
        "set_takeoff_altitude",
        "arm",
        "takeoff",
        "offboard",
        "land",
    ] {
        assert_eq!(g["steps"][step], "ok", "{step}: {g}");
    }
    assert_ne!(
        g["steps"]["bad_param"], "ok",
        "a negative landing speed: {g}"
    );
    // The parameter list: every parameter under its PX4 name, with the scenario's values.
    let params = &g["params"];
    for (name, value) in [
        ("MIS_TAKEOFF_ALT", 1.0),
        ("MPC_Z_VEL_MAX_UP", 0.5),
        ("MPC_LAND_SPEED", 0.3),
        ("MPC_XY_CRUISE", 1.0),
        ("COM_DL_LOSS_T", 3.0),
        ("NAV_DLL_ACT", 3.0),
        ("GF_ACTION", 0.0),
    ] {
        let got = params[name]
            .as_f64()
            .unwrap_or_else(|| panic!("{name} in {params}"));
        assert!((got - value).abs() < 1e-6, "{name} = {got}, not {value}");
    }
    assert_eq!(g["link_lost"].as_f64(), Some(1.0), "NAV_DLL_ACT read back");
    assert!((g["takeoff_altitude"].as_f64().expect("altitude") - 1.2).abs() < 1e-6);
    // The sets are in the recording as decided requests, the refused one refused.
    let sets: Vec<u64> = decisions(&mcap)
        .iter()
        .filter(|d| u(d, "kind") == request_kind::SET_PARAM as u64)
        .map(|d| u(d, "refusal"))
        .collect();
    // MAVSDK sends a refused set again until it gives up.
    let refused = refusal::BAD_PARAMETER as u64;
    assert!(
        sets.len() >= 3
            && sets[0] == 0
            && sets[sets.len() - 1] == 0
            && sets[1..sets.len() - 1].iter().all(|&r| r == refused),
        "the sets: {sets:?}"
    );
    // The take-off flew the altitude set in flight.
    assert_the_square_was_flown(&s, &mcap, 1.2);
}

#[test]
fn a_ground_station_gone_silent_in_the_air_lands_the_vehicle_within_its_timeout() {
    let Some((g, _s, mcap)) = fly(
        "mavlink-tilt-quad.toml",
        Station::Pymavlink,
        "commander-lost",
        25.0,
        &["--stop-beating-after-takeoff"],
    ) else {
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

/// A mission session of `mavlink_fly.py --mission` on `scenario`: the station's word (an
/// upload with an item not flown refused, the good one accepted and downloaded the same, a
/// start refused unarmed and accepted armed, every item reached in turn) and the recording's
/// (each item decided, the targets where the items say in the ground frame, the vehicle
/// through the waypoints and landed 1 m east, disarmed by the commander). The summary and
/// the recording, for more checks.
fn assert_the_mission_was_flown(scenario: &str, name: &str) -> Option<(Value, Vec<u8>)> {
    use request_kind as K;
    let (g, s, mcap) = fly(scenario, Station::Pymavlink, name, 40.0, &["--mission"])?;
    // MAV_MISSION_RESULT: 3 unsupported, 0 accepted; MAV_RESULT: 2 denied, 0 accepted.
    assert_eq!(g["bad_upload"], 3, "{g}");
    assert_eq!(g["upload"], 0, "{g}");
    assert_eq!(g["downloaded"], g["uploaded"], "the download is the upload");
    for (step, want) in [("start_unarmed", 2), ("arm", 0), ("start", 0)] {
        assert_eq!(g["steps"][step], want, "{step}: {g}");
    }
    assert!(
        g["texts"]
            .as_array()
            .expect("texts")
            .iter()
            .any(|t| t.as_str().is_some_and(|t| t.contains("mission item 1"))),
        "the refusal's STATUSTEXT: {g}"
    );
    assert_eq!(
        g["mission"]["reached"],
        serde_json::json!([0, 1, 2, 3, 4]),
        "{g}"
    );
    let current: Vec<u64> = serde_json::from_value(g["mission"]["current"].clone()).expect("seqs");
    assert!(
        current.windows(2).all(|w| w[0] < w[1]) && current.last() == Some(&4),
        "MISSION_CURRENT: {current:?}"
    );

    // The recording: the refused upload never reached the commander; the good one did as
    // a clear and five items, each accepted.
    let ds = decisions(&mcap);
    let ground: Vec<(u64, u64)> = ds
        .iter()
        .filter(|d| u(d, "source") == command_source::MAVLINK as u64)
        .map(|d| (u(d, "kind"), u(d, "refusal")))
        .filter(|&(k, _)| k != K::LINK_ALIVE as u64)
        .collect();
    let r = |x: u32| x as u64;
    let mut want = vec![(r(K::MISSION_CLEAR), 0)];
    want.extend([(r(K::MISSION_ITEM), 0); 5]);
    want.extend([
        (r(K::MISSION_START), r(refusal::NOT_ARMED)),
        (r(K::ARM), 0),
        (r(K::MISSION_START), 0),
    ]);
    assert_eq!(ground, want, "the ground link's decisions");
    assert_the_mission_s_flight(&s, &mcap, 5, Some(0.5));
    assert_held_at_the_waypoint_north(&s, &mcap);
    Some((s, mcap))
}

/// The waypoint north of `mavlink_fly.py --mission` is held 1.5 s (its param 1) once
/// reached: the next target comes no sooner, and the commander says it holds.
fn assert_held_at_the_waypoint_north(s: &Value, mcap: &[u8]) {
    let targets = recorded(mcap, "/commander/target");
    let truth = recorded(mcap, "/plant/truth");
    let pos = |t: &Value| -> [f64; 3] {
        serde_json::from_value(t["pos_g_m"].clone()).expect("a position")
    };
    let near = |p: [f64; 3], r: f64| {
        truth
            .iter()
            .find(|t| {
                let q = pos(t);
                (0..3).map(|i| (q[i] - p[i]).powi(2)).sum::<f64>().sqrt() < r
            })
            .map(e2e::sim_ns)
    };
    // Reached within NAV_ACC_RAD (0.15 m; the commander's estimate is within millimetres
    // of the truth).
    let north_ns = near([0.0, 1.0, 1.0], 0.15).expect("at the waypoint north");
    let next_ns = targets
        .iter()
        .find(|t| {
            t["pos_g_m"][0]
                .as_f64()
                .is_some_and(|x| (x - 1.0).abs() < 2e-3)
        })
        .map(e2e::sim_ns)
        .expect("the target north-east");
    let held_s = (next_ns as f64 - north_ns as f64) * 1e-9;
    assert!(
        (1.45..1.6).contains(&held_s),
        "held {held_s:.3} s at the waypoint north"
    );
    let events = s["events"].as_array().expect("events");
    assert!(
        events.iter().any(|e| e["detail"]
            .as_str()
            .is_some_and(|t| t == "mission: item 1 reached, holding")),
        "{events:?}"
    );
}

/// The recording of a mission flown from the ground: a climb to 1 m, 1 m north, north-east
/// (at `speed`), over 1 m east and down there; the commander's own decisions through it,
/// the last its disarm with all `items` reached.
fn assert_the_mission_s_flight(s: &Value, mcap: &[u8], items: u64, speed: Option<f64>) {
    let ds = decisions(mcap);
    let last = ds.last().expect("decisions");
    assert_eq!(
        (
            u(last, "kind"),
            u(last, "mission_count"),
            u(last, "mission_reached")
        ),
        (request_kind::DISARM as u64, items, items),
        "landed, every item reached: {last}"
    );
    // The targets (ENU: north is y): the climb, 1 m north, then north-east.
    let targets = recorded(mcap, "/commander/target");
    // Each where its item says; the one over the landing at the height flown there (within
    // the acceptance radius).
    let at = |p: [f64; 3], speed: Option<f64>| {
        targets.iter().any(|t| {
            let q: [f64; 3] = serde_json::from_value(t["pos_g_m"].clone()).expect("pos");
            (0..2).all(|i| (q[i] - p[i]).abs() < 2e-3)
                && (q[2] - p[2]).abs() < 0.15
                && speed.is_none_or(|v| (t["speed_mps"].as_f64().expect("speed") - v).abs() < 1e-9)
        })
    };
    let truth = recorded(mcap, "/plant/truth");
    let pos = |t: &Value| -> [f64; 3] {
        serde_json::from_value(t["pos_g_m"].clone()).expect("a position")
    };
    assert!(at([0.0, 0.0, 1.0], None), "the take-off: {targets:?}");
    assert!(at([0.0, 1.0, 1.0], None), "1 m north: {targets:?}");
    assert!(at([1.0, 1.0, 1.0], speed), "north-east: {targets:?}");
    assert!(at([1.0, 0.0, 1.0], speed), "over the landing: {targets:?}");
    for p in [[0.0, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.0, 1.0]] {
        let nearest = truth
            .iter()
            .map(|t| {
                let q = pos(t);
                (0..3).map(|i| (q[i] - p[i]).powi(2)).sum::<f64>().sqrt()
            })
            .fold(f64::MAX, f64::min);
        assert!(nearest < 0.15, "{p:?}: nearest {nearest} m");
    }
    let end = truth.last().expect("truth");
    let q = pos(end);
    assert!(
        u(end, "ground_contact") == 1 && (q[0] - 1.0).abs() < 0.1 && q[1].abs() < 0.1,
        "landed 1 m east: {end}"
    );
    let events = s["events"].as_array().expect("events");
    assert!(
        events.iter().any(|e| e["detail"]
            .as_str()
            .is_some_and(|t| t.starts_with("mission: item "))),
        "{events:?}"
    );
}

#[test]
fn a_pymavlink_station_uploads_downloads_and_flies_a_mission_on_the_tilt_quad() {
    let Some((s, _)) = assert_the_mission_was_flown("mavlink-tilt-quad.toml", "mission-tilt")
    else {
        return;
    };
    assert_a_restarted_controller_flies_on(&s);
}

/// A restarted controller gets the run-time target in force again (the launcher sends it
/// and those after it once the successor is READY): the mission session re-flown in
/// lockstep with the controller killed mid-mission (12 s) and restarted flies on through
/// the rest of the mission to the landing 1 m east; from the restart on every wrench flies
/// a target (none the scenario's idle mission item, which is all a successor knew before).
fn assert_a_restarted_controller_flies_on(s: &Value) {
    let source = s["run_id"].as_str().expect("id");
    let rec = e2e::test_logs().join(format!("{source}.mcap"));
    let logs = e2e::test_logs();
    let id = run_id("mission-restart");
    let _lock = e2e::lockstep_lock();
    let out = e2e::launcher(
        &[
            "start",
            "--from",
            rec.to_str().expect("utf-8 path"),
            "--mode",
            "lockstep",
            "--run-id",
            &id,
            "--output-dir",
            logs.to_str().expect("utf-8 path"),
            "--json",
            "--set",
            "restart.controller={policy=\"on-failure\",max-restarts=1}",
            "--set",
            "faults=[{kind=\"kill\",service=\"controller\",at-s=12.0}]",
        ],
        WATCHDOG,
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let j = out.json();
    assert_eq!(j["restarts"], 1, "{}", j["restarts"]);
    let mcap = recording(&id);
    let after: Vec<u64> = recorded(&mcap, "/controller/wrench")
        .iter()
        .filter(|w| e2e::sim_ns(w) > 12_000_000_000)
        .map(|w| u(w, "setpoint_index"))
        .collect();
    assert!(
        after.len() > 10_000,
        "{} wrenches after the kill",
        after.len()
    );
    assert!(
        after.iter().all(|&i| i > TARGET_INDEX),
        "a wrench of the mission after the restart: {:?}",
        after.iter().find(|&&i| i <= TARGET_INDEX)
    );
    let truth = recorded(&mcap, "/plant/truth");
    let end = truth.last().expect("truth");
    let q: [f64; 3] = serde_json::from_value(end["pos_g_m"].clone()).expect("pos");
    assert!(
        u(end, "ground_contact") == 1 && (q[0] - 1.0).abs() < 0.1 && q[1].abs() < 0.1,
        "landed 1 m east after the restart: {end}"
    );
}

#[test]
fn a_pymavlink_station_flies_the_same_mission_on_the_quad_x() {
    assert_the_mission_was_flown("mavlink-quadx.toml", "mission-quadx");
}

/// The same mission on the tilt-quad under its NMPC guidance: the guidance plans toward each
/// run-time target (the take-off, the waypoints, the landing), and the controller flies its
/// plans, not the targets' ramps, from the take-off to the landing; the motors stay stopped
/// while disarmed on the ground, before and after; every plan keeps the rotor spins within
/// omega_max.
#[test]
fn a_pymavlink_station_flies_the_mission_through_the_tilt_quad_s_guidance() {
    let Some((s, mcap)) = assert_the_mission_was_flown("mavlink-guided.toml", "mission-guided")
    else {
        return;
    };
    let targets = recorded(&mcap, "/commander/target");
    let from = |k: u32| {
        targets
            .iter()
            .filter(|t| u(t, "kind") == k as u64)
            .map(|t| u(t, "valid_from_ns"))
            .collect::<Vec<_>>()
    };
    // Idle from the arm, and again from the disarm after the landing. The take-off may
    // hold from the arm's own tick: the two requests can come within one estimate (once in
    // CI, the realtime plant stalled 1.5 s over them).
    let idle = from(target_kind::IDLE);
    let flying = from(target_kind::POSITION);
    let (up, down) = (flying[0], *idle.last().expect("the disarm"));
    assert!(idle[0] <= up && up < down, "{targets:?}");
    let wrenches = recorded(&mcap, "/controller/wrench");
    let mut planned = 0;
    for w in &wrenches {
        let t = e2e::sim_ns(w);
        let force: Vec<f64> = serde_json::from_value(w["force_b_n"].clone()).expect("force");
        let index = u(w, "setpoint_index");
        if t < up || t >= down {
            assert!(
                force.iter().all(|f| *f == 0.0),
                "motors stopped on the ground: {w}"
            );
        } else if t >= up + 200_000_000 {
            // The plan's wrench (index u32::MAX) from the first plan after the take-off on.
            assert_eq!(index, u32::MAX as u64, "a plan flown: {w}");
            planned += 1;
        }
    }
    assert!(
        planned > 5000,
        "{planned} ticks flown by the guidance's plans"
    );
    let plans = recorded(&mcap, "/guidance/plan");
    assert!(plans.len() > 100, "{} plans", plans.len());
    for p in &plans {
        let spins: Vec<Vec<f64>> = serde_json::from_value(p["spin_radps"].clone()).expect("spins");
        let top = spins.iter().flatten().fold(0.0f64, |a, b| a.max(*b));
        assert!(
            top <= 754.0 + 1e-6,
            "a plan's spin {top} rad/s: {}",
            p["start_ns"]
        );
    }
    assert_eq!(s["guidance"]["no_plan"], 0, "{}", s["guidance"]);
    assert_it_flies_again_without_the_station(&s, &mcap);
}

/// Seed 003's "+" quad, which has no position loop, through a mission of altitude items: a
/// waypoint with a position is refused; a take-off to 0.6 m, loiters where it is at 1.0 m
/// for 2 s and at 0.5 m for 1 s, a landing. Every item reached (by its height, the
/// horizontal drift of the vehicle not counted), each loiter held its time in the
/// recording, and the motors stopped once landed.
#[test]
fn a_pymavlink_station_flies_the_plus_quad_through_altitude_items() {
    let Some((g, s, mcap)) = fly(
        "mavlink-quad-plus.toml",
        Station::Pymavlink,
        "mission-plus",
        40.0,
        &["--altitudes"],
    ) else {
        return;
    };
    // MAV_MISSION_ACCEPTED is 0.
    assert_ne!(g["bad_upload"].as_u64(), Some(0), "a position refused: {g}");
    assert_eq!(g["upload"].as_u64(), Some(0), "{g}");
    for step in ["arm", "start"] {
        assert_eq!(g["steps"][step].as_u64(), Some(0), "{step}: {g}");
    }
    let reached: Vec<u64> =
        serde_json::from_value(g["mission"]["reached"].clone()).expect("reached");
    assert_eq!(reached, [0, 1, 2, 3], "{g}");
    let f = |v: &Value| v.as_f64().unwrap_or_else(|| panic!("a number: {v}"));
    let heights: Vec<(u64, f64)> = recorded(&mcap, "/commander/target")
        .iter()
        .filter(|t| u(t, "kind") == target_kind::POSITION as u64)
        .map(|t| (u(t, "valid_from_ns"), f(&t["pos_g_m"][2])))
        .collect();
    let at = |z: f64| {
        heights
            .iter()
            .find(|h| (h.1 - z).abs() < 1e-6)
            .unwrap_or_else(|| panic!("no target at {z} m: {heights:?}"))
            .0
    };
    let (up, high, low) = (at(0.6), at(1.0), at(0.5));
    assert!(up < high && high < low, "{heights:?}");
    let truth: Vec<(u64, f64)> = recorded(&mcap, "/plant/truth")
        .iter()
        .map(|m| (u(&m["header"], "sim_time_ns"), f(&m["pos_g_m"][2])))
        .collect();
    // Each loiter: reached within the acceptance radius (0.15 m), then held that long
    // before the next item's target.
    let radius = 0.15;
    for (z, from, next, hold_s) in [(1.0, high, low, 2.0), (0.5, low, u64::MAX, 1.0)] {
        let arrived = truth
            .iter()
            .find(|&&(t, h)| t >= from && (h - z).abs() < radius)
            .unwrap_or_else(|| panic!("never at {z} m"))
            .0;
        let next = match next {
            u64::MAX => heights
                .iter()
                .map(|h| h.0)
                .chain(
                    recorded(&mcap, "/commander/decision")
                        .iter()
                        .filter(|d| u(d, "kind") == request_kind::LAND as u64)
                        .map(|d| u(d, "valid_from_ns")),
                )
                .filter(|&t| t > arrived)
                .min()
                .expect("a landing after the last loiter"),
            n => n,
        };
        let held = (next - arrived) as f64 * 1e-9;
        assert!(
            held >= hold_s - 0.05 && held < hold_s + 1.0,
            "{z} m held {held:.3} s before the next item"
        );
        let off = truth
            .iter()
            .filter(|&&(t, _)| t >= arrived && t < next)
            .map(|&(_, h)| (h - z).abs())
            .fold(0.0, f64::max);
        assert!(off < radius, "{z} m: {off:.3} m off while held");
    }
    let last = recorded(&mcap, "/plant/truth").pop().expect("truth");
    assert_eq!(u(&last, "ground_contact"), 1, "landed: {last}");
    assert_eq!(s["failures"], serde_json::json!([]));
}

#[test]
fn mavsdk_s_mission_plugin_uploads_downloads_and_flies_a_mission_on_the_tilt_quad() {
    let Some((g, s, mcap)) = fly(
        "mavlink-tilt-quad.toml",
        Station::Mavsdk,
        "mission-mavsdk",
        40.0,
        &["--mission"],
    ) else {
        return;
    };
    for step in ["upload", "arm", "start"] {
        assert_eq!(g["steps"][step], "ok", "{step}: {g}");
    }
    // Downloaded as uploaded: north and east (m), altitude, speed.
    let got: Vec<[f64; 4]> = serde_json::from_value(g["downloaded"].clone()).expect("items");
    let want = [
        [1.0, 0.0, 1.0, 1.0],
        [1.0, 1.0, 1.0, 0.5],
        [0.0, 1.0, 1.0, 0.5],
    ];
    assert_eq!(got.len(), want.len(), "{g}");
    for (a, b) in got.iter().zip(&want) {
        assert!(
            (0..4).all(|i| (a[i] - b[i]).abs() < 0.01),
            "downloaded {a:?}, uploaded {b:?}"
        );
    }
    // MAVSDK's progress, in its own items: ends at all three done.
    let progress = g["progress"].as_array().expect("progress");
    assert_eq!(
        progress.last(),
        Some(&serde_json::json!([3, 3])),
        "{progress:?}"
    );
    let count = decisions(&mcap)
        .last()
        .map(|d| u(d, "mission_count"))
        .expect("decisions");
    assert!(count >= 3, "MAVSDK's items and its speed items: {count}");
    assert_the_mission_s_flight(&s, &mcap, count, None);
}

/// The roll of a body-to-ground quaternion `[w, x, y, z]` as seed 003's Z-Y-X angle (rad).
fn zyx_roll(q: &Value) -> f64 {
    let q: [f64; 4] = serde_json::from_value(q.clone()).expect("a quaternion");
    let [w, x, y, z] = q;
    (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y))
}

/// Seed 003's "+" quad flown by pymavlink's MANUAL_CONTROL sticks, as the paper's GUI flew
/// it: MANUAL refused before any sticks; in MANUAL each motor at the throttle of the sticks
/// (40 % keeps it on the ground, 47 % climbs), in ALTCTL the altitude held and a half roll
/// stick a 10 degree roll reference, then a landing; each checked against the recording's
/// targets, rotor speeds and attitude.
#[test]
fn a_pymavlink_station_flies_the_plus_quad_in_its_manual_and_single_axis_modes() {
    let Some((g, s, mcap)) = fly(
        "mavlink-quad-plus.toml",
        Station::Pymavlink,
        "commander-plus",
        40.0,
        &["--manual"],
    ) else {
        return;
    };
    for (step, want) in [
        ("manual_no_sticks", 2),
        ("arm", 0),
        ("manual", 0),
        ("altctl", 0),
        ("land", 0),
    ] {
        assert_eq!(g["steps"][step], want, "{step}: {g}");
    }
    assert_eq!(
        g["ground_40"].as_f64(),
        Some(0.0),
        "40 % is below the hover: {g}"
    );
    let targets = recorded(&mcap, "/commander/target");
    let kind = |t: &Value| u(t, "kind") as u32;
    let throttles = |t: &Value| -> [f64; 4] {
        serde_json::from_value(t["throttle_pct"].clone()).expect("throttles")
    };
    // The window of simulated time each target was in force.
    let window = |i: usize| {
        let from = u(&targets[i], "valid_from_ns");
        let to = targets
            .get(i + 1)
            .map_or(u64::MAX, |n| u(n, "valid_from_ns"));
        (from, to)
    };
    let find = |f: &dyn Fn(&Value) -> bool| {
        targets
            .iter()
            .position(f)
            .unwrap_or_else(|| panic!("no such target in {targets:?}"))
    };
    let at40 = find(&|t| kind(t) == target_kind::MANUAL && throttles(t) == [40.0; 4]);
    let at47 = find(&|t| kind(t) == target_kind::MANUAL && throttles(t) == [47.0; 4]);
    let rolled = find(&|t| {
        kind(t) == target_kind::ATTITUDE && t["roll_rad"].as_f64().is_some_and(|r| r > 0.0)
    });
    // The altitude held: the single-axis mode's last level target before the roll (each
    // stick change is a target, the altitude the same).
    let held = rolled - 1;
    assert!(
        kind(&targets[held]) == target_kind::ATTITUDE && targets[held]["roll_rad"] == 0.0,
        "{}",
        targets[held]
    );
    let ten = 10f64.to_radians();
    assert!(
        (targets[rolled]["roll_rad"].as_f64().expect("roll") - ten).abs() < 1e-12,
        "a half stick is 10 deg: {}",
        targets[rolled]
    );
    let truth = recorded(&mcap, "/plant/truth");
    let during = |(from, to): (u64, u64)| -> Vec<&Value> {
        truth
            .iter()
            .filter(|t| (from..to).contains(&u(&t["header"], "sim_time_ns")))
            .collect()
    };
    let z = |t: &Value| t["pos_g_m"][2].as_f64().expect("z");
    // Each motor at the speed of its throttle once the motors' lag (50 ms) has passed:
    // the throttle map of the scenario, omega(u) = -0.03 u^2 + 10.95 u.
    let omega = |u: f64| -0.03 * u * u + 10.95 * u;
    for (i, pct) in [(at40, 40.0), (at47, 47.0)] {
        let (from, to) = window(i);
        let settled = during((from + 300_000_000, to));
        assert!(!settled.is_empty(), "target {i} held too briefly");
        for t in &settled {
            let spins: Vec<f64> = serde_json::from_value(t["spin_radps"].clone()).expect("spins");
            assert!(
                spins
                    .iter()
                    .all(|w| (w.abs() - omega(pct)).abs() < 0.01 * omega(pct)),
                "{pct} %: {spins:?}, not {}",
                omega(pct)
            );
        }
    }
    assert!(
        during(window(at40)).iter().all(|t| z(t) == 0.0),
        "40 % stays on the ground"
    );
    assert!(
        during(window(at47)).iter().any(|t| z(t) > 0.3),
        "47 % climbs"
    );
    // The altitude held: the vehicle settles near the target's altitude, barely moving.
    let hold_alt = targets[held]["pos_g_m"][2].as_f64().expect("z");
    let end_of_hold = *during(window(held)).last().expect("truth");
    assert!(
        (z(end_of_hold) - hold_alt).abs() < 0.15
            && end_of_hold["vel_g_mps"][2].as_f64().expect("vz").abs() < 0.05,
        "held at {hold_alt} m: {end_of_hold}"
    );
    // The roll reference flown: a right roll (+x, FLU) to about 10 deg, never beyond it
    // by more than 1 deg; the vehicle drifts to its right (-y) with no position loop.
    let roll_window = during(window(rolled));
    let most = roll_window
        .iter()
        .map(|t| zyx_roll(&t["quat_gb"]))
        .fold(f64::MIN, f64::max);
    assert!(
        most > 0.7 * ten && most < ten + 1f64.to_radians(),
        "the roll reached {} deg",
        most.to_degrees()
    );
    assert!(
        (g["rolled"].as_f64().expect("roll") - most).abs() < 2f64.to_radians(),
        "the station saw the roll: {g}"
    );
    let last = truth.last().expect("truth");
    assert!(
        last["pos_g_m"][1].as_f64().expect("y") < -0.5,
        "drifted right: {last}"
    );
    assert_eq!(u(last, "ground_contact"), 1, "landed: {last}");
    let ds = decisions(&mcap);
    let end = ds.last().expect("decisions");
    assert_eq!(
        u(end, "kind"),
        request_kind::DISARM as u64,
        "disarmed by the commander: {end}"
    );
    // The switch to ALTCTL while the sticks kept changing (every message): once in the
    // single-axis mode, no stick change put it back in MANUAL.
    let modes: Vec<u64> = ds
        .iter()
        .filter(|d| u(d, "kind") == request_kind::MANUAL as u64)
        .map(|d| u(d, "mode"))
        .collect();
    let manual = ipc_types::command_mode::MANUAL as u64;
    let attitude = ipc_types::command_mode::ATTITUDE as u64;
    let first = modes
        .iter()
        .position(|&m| m == attitude)
        .expect("the single-axis mode");
    assert!(
        modes[..first].iter().all(|&m| m == manual)
            && modes[first..].iter().all(|&m| m == attitude),
        "the manual decisions' modes: {modes:?}"
    );
    assert!(
        modes.len() > first + 10,
        "the sticks' changes decided: {modes:?}"
    );
    assert!(s["failures"].as_array().is_some_and(|f| f.is_empty()));
}
