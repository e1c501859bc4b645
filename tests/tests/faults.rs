//! Every fault scenario of `scenarios/faults/` end to end through the real processes: the
//! launcher exits 0 only when the scenario's own expectations hold (the fallback engaged
//! within its bound, the envelope kept, the recording complete), and each test checks the
//! fallback again from the recording itself, that the other processes ran to the end and
//! stopped cleanly, and that the recording holds every message up to the end.
//!
//! Each scenario is flown once for the suite (`e2e::flight`: the digests test checks the
//! same lockstep flights); a realtime one flies alone (`e2e::realtime_lock`), judged on a
//! simulated time that follows the wall clock.

use e2e::{floats, num, recorded, run_id, sim_ns, start_json, test_logs};
use serde_json::Value;
use std::time::Duration;

/// One fault run: its summary and its recording.
struct Run {
    j: Value,
    mcap: Vec<u8>,
}

impl Run {
    fn topic(&self, t: &str) -> Vec<Value> {
        recorded(&self.mcap, t)
    }

    fn service(&self, name: &str) -> &Value {
        &self.j["services"][name]
    }

    fn response(&self, key: &str) -> f64 {
        num(&self.j["fault_response"], key)
    }
}

/// Flies `scenarios/faults/<name>.toml` (once for the suite: the digests test shares the
/// lockstep ones); `killed` names the process the fault kills (and that is not restarted),
/// every other one must have run to the end and stopped cleanly.
fn run(name: &str, killed: Option<&str>) -> Run {
    let f = e2e::flight(&format!("faults/{name}.toml"), &[]);
    let j = f.json();
    assert_eq!(j["expectations_met"], true, "{name}: {:#}", j["failures"]);
    for (svc, f) in j["services"].as_object().expect("services") {
        let exit = f["exit"].as_str().unwrap_or("");
        if Some(svc.as_str()) == killed {
            assert!(exit.starts_with("killed by the scenario"), "{svc}: {exit}");
        } else {
            assert_eq!(
                exit, "ok",
                "{name}: {svc} did not run to the end and stop cleanly"
            );
        }
    }
    let r = Run { j, mcap: f.mcap() };
    // The recording is complete and holds every tick up to the end.
    assert_eq!(r.j["recording_complete"], true, "{name}");
    let truth = r.topic("/plant/truth");
    let ticks = (num(&r.j, "sim_time_s") * 1000.0).round() as usize + 1;
    assert_eq!(truth.len(), ticks, "{name}: plant/truth ticks recorded");
    for (k, t) in truth.iter().enumerate() {
        assert_eq!(sim_ns(t), k as u64 * 1_000_000, "{name}: tick {k}");
    }
    // Every event of the summary is in the recording (its kind, service and simulated time,
    // its detail as far as the wire's 96 bytes hold it), the fault's injection among them.
    let events = r.topic("/launcher/events");
    let listed = r.j["events"].as_array().expect("events");
    assert!(!listed.is_empty(), "{name}: no events");
    for e in listed {
        let t_ns = (num(e, "t_s") * 1e9).round() as u64;
        let detail = e["detail"].as_str().unwrap_or_default();
        let found = events.iter().any(|m| {
            let kind = u32::try_from(m["kind"].as_u64().unwrap_or(0)).unwrap_or(0);
            let d = m["detail"].as_str().unwrap_or_default();
            ipc_types::event_kind::name(kind) == e["kind"]
                && m["service"] == e["service"]
                && sim_ns(m).abs_diff(t_ns) <= 1_000
                && d.is_empty() == detail.is_empty()
                && detail.starts_with(d)
        });
        assert!(
            found,
            "{name}: the summary's event {e} is not in the recording"
        );
    }
    assert!(
        events
            .iter()
            .any(|e| e["kind"] == ipc_types::event_kind::FAULT_INJECTED),
        "{name}: no fault-injected event recorded"
    );
    r
}

/// The flight ended at the waypoint (1, 0, 2): within `x_tol` along the path, 5 cm in height.
fn ends_at_waypoint(r: &Run, x_tol: f64) {
    let last = r.topic("/plant/truth").pop().expect("truth");
    let p = floats(&last, "pos_g_m");
    assert!(
        (p[0] - 1.0).abs() < x_tol && (p[2] - 2.0).abs() < 0.05,
        "ended at {p:?}"
    );
}

/// The first recorded message of `topic` at or after `t_ns` whose `key` equals `value`.
fn first_with(r: &Run, topic: &str, key: &str, value: u32, t_ns: u64) -> Option<u64> {
    r.topic(topic)
        .iter()
        .find(|m| sim_ns(m) >= t_ns && m[key] == value)
        .map(sim_ns)
}

/// A lockstep run with a kill is reproducible to the bit: the plant holds before the
/// fault's tick until the launcher has played it, reaped the process and seen a restarted
/// successor READY, so the fault hits the same state in every run, exactly at its time.
#[test]
fn lockstep_process_faults_are_reproducible() {
    for (name, killed, at_s) in [
        ("kill-controller", Some("controller"), 2.0),
        ("restart-controller", None, 2.0),
        ("kill-guidance", Some("guidance"), 1.0),
    ] {
        // The suite's flight (checked by `run`), and one of this test's own.
        let a = run(name, killed).j;
        let b = start_json(
            &format!("faults/{name}.toml"),
            &run_id(&format!("again-{name}")),
            &["--no-record"],
            Duration::from_secs(180),
        );
        assert_eq!(e2e::digest(&a), e2e::digest(&b), "{name}");
        assert_eq!(e2e::digest(&a), e2e::pinned_digest(name), "{name}");
        for j in [&a, &b] {
            let first = num(&j["fault_response"], "first_fault_s");
            assert!((first - at_s).abs() < 1e-9, "{name}: played at {first}");
        }
    }
}

#[test]
fn kill_controller_engages_motors_off_within_50_ms() {
    let r = run("kill-controller", Some("controller"));
    assert!(r.response("fallback_after_s") <= 0.05);
    // From the recording: motors off from the failsafe on, for every tick to the end.
    let t = first_with(
        &r,
        "/mixer/actuators",
        "failsafe",
        ipc_types::failsafe::MOTORS_OFF,
        2_000_000_000,
    )
    .expect("motors off recorded");
    assert!(t <= 2_050_000_000, "link loss noticed at {t} ns");
    for a in r
        .topic("/mixer/actuators")
        .iter()
        .filter(|a| sim_ns(a) >= t)
    {
        assert_eq!(a["failsafe"], ipc_types::failsafe::MOTORS_OFF);
        assert_eq!(floats(a, "spin_radps"), vec![0.0; 4]);
    }
    // The vehicle falls once the motors are off: the fallback was real.
    let last = r.topic("/plant/truth").pop().expect("truth");
    assert!(floats(&last, "vel_g_mps")[2] < -2.0, "{last}");
}

#[test]
fn kill_controller_with_descend_failsafe_descends_upright() {
    let r = run("kill-controller-descend", Some("controller"));
    assert!(r.response("fallback_after_s") <= 0.05);
    // From the failsafe on, the rotors give 90 % of the weight along the body's z axis: the
    // vertical acceleration is g (0.9 cos(roll) cos(pitch) - 1), integrated here over the
    // recorded attitude (1 ms steps), against the recorded change of vertical speed.
    let from_ns = (r.response("fallback_at_s") * 1e9).round() as u64;
    let truth: Vec<Value> = r
        .topic("/plant/truth")
        .into_iter()
        .filter(|t| sim_ns(t) >= from_ns)
        .collect();
    let g = 9.81;
    let predicted: f64 = truth[..truth.len() - 1]
        .iter()
        .map(|t| {
            let e = floats(t, "euler_rad");
            g * (0.9 * e[0].cos() * e[1].cos() - 1.0) * 1e-3
        })
        .sum();
    let vz = |t: &Value| floats(t, "vel_g_mps")[2];
    let flown = vz(truth.last().expect("truth")) - vz(&truth[0]);
    assert!(
        (flown / predicted - 1.0).abs() < 0.02 && flown < -0.9,
        "vertical speed changed by {flown} m/s, the thrust gives {predicted} m/s"
    );
    assert!(num(&r.j["envelope"], "max_tilt_rad") < 0.35);
}

#[test]
fn restarted_controller_rejoins_and_flies_on() {
    let r = run("restart-controller", None);
    assert_eq!(r.j["restarts"], 1);
    // The successor publishes nominal wrenches again soon after the restart.
    let back = first_with(
        &r,
        "/controller/wrench",
        "mode",
        ipc_types::control_mode::NOMINAL,
        2_001_000_000,
    )
    .expect("the successor flies nominal");
    assert!(back < 2_500_000_000, "nominal again at {back} ns");
    ends_at_waypoint(&r, 0.1);
}

#[test]
fn restarted_mixer_serves_the_waiting_plant_and_rejoins() {
    let r = run("restart-mixer", None);
    assert_eq!(r.j["restarts"], 1);
    // The successor serves the tick the plant waits on, then follows the controller again:
    // no failsafe, and the flight reaches the waypoint.
    let acts = r.topic("/mixer/actuators");
    assert!(
        acts.iter()
            .all(|a| a["failsafe"] == ipc_types::failsafe::NONE
                || a["failsafe"] == ipc_types::failsafe::HOLD_LAST)
    );
    ends_at_waypoint(&r, 0.06);
}

#[test]
fn restarted_estimator_starts_from_a_fix_and_the_flight_goes_on() {
    let r = run("restart-estimator", None);
    assert_eq!(r.j["restarts"], 1);
    // The successor publishes again from a fix (the controller held, or dead-reckoned,
    // meanwhile), and its estimates are good: the flight goes on to the waypoint.
    let back = r
        .topic("/estimator/state")
        .iter()
        .map(sim_ns)
        .find(|t| *t > 2_000_000_000)
        .expect("estimates again");
    assert!(back < 2_100_000_000, "{back}");
    assert!(num(&r.j["estimation_rms"], "max_position_m") < 0.05);
    ends_at_waypoint(&r, 0.06);
}

#[test]
fn restarted_guidance_plans_again() {
    let r = run("restart-guidance", None);
    assert_eq!(r.j["restarts"], 1);
    // The successor's plans (cold start from the state it first gets) take over within a
    // few samples, and the flight reaches the waypoint.
    let plans = r.topic("/guidance/plan");
    let again = plans
        .iter()
        .map(sim_ns)
        .find(|t| *t > 1_000_000_000)
        .expect("plans again");
    assert!(again < 1_400_000_000, "{again}");
    ends_at_waypoint(&r, 0.06);
}

#[test]
fn kill_estimator_dead_reckons_a_controlled_descent() {
    let r = run("kill-estimator", Some("estimator"));
    assert!(r.response("fallback_after_s") <= 0.03);
    // Descending at about the commanded 0.5 m/s from half a second after the kill to the
    // end, on every tick (dead reckoning on the IMU drifts: 0.54 m/s at 2.5 s, 0.67 m/s at
    // 4 s), level, the mixer never in failsafe.
    for t in r
        .topic("/plant/truth")
        .iter()
        .filter(|t| sim_ns(t) >= 2_500_000_000)
    {
        let v = floats(t, "vel_g_mps");
        assert!(
            (v[2] + 0.5).abs() < 0.2,
            "{}: descent rate {v:?}",
            sim_ns(t)
        );
    }
    assert!(num(&r.j["envelope"], "max_tilt_rad") < 0.35);
    assert!(
        r.topic("/mixer/actuators")
            .iter()
            .all(|a| a["failsafe"] == ipc_types::failsafe::NONE),
        "the mixer kept getting commands"
    );
}

#[test]
fn kill_guidance_follows_the_shifted_plan_then_holds() {
    let r = run("kill-guidance", Some("guidance"));
    let stale = first_with(
        &r,
        "/controller/wrench",
        "mode",
        ipc_types::control_mode::STALE_PLAN,
        1_000_000_000,
    )
    .expect("stale plan");
    let hold = first_with(
        &r,
        "/controller/wrench",
        "mode",
        ipc_types::control_mode::HOLD,
        stale,
    )
    .expect("hold after the horizon");
    // The last plan (t = 1.0 s) covers 20 samples of 0.1 s: hold once they run out.
    assert!(
        stale <= 1_250_000_000 && (2_850_000_000..=3_050_000_000).contains(&hold),
        "{stale} {hold}"
    );
}

#[test]
fn stalled_controller_is_noticed_and_recovers() {
    let r = run("stall-controller", None);
    assert!(r.response("fallback_after_s") <= 0.05);
    // Back to normal after the stall.
    let back = first_with(
        &r,
        "/mixer/actuators",
        "failsafe",
        ipc_types::failsafe::NONE,
        2_100_000_000,
    )
    .expect("the link comes back");
    assert!(back < 2_600_000_000, "{back}");
}

#[test]
fn dropped_wrench_topic_engages_the_failsafe_and_recovers() {
    let r = run("drop-wrench", None);
    assert!(r.response("fallback_after_s") <= 0.05);
    // The drop ends at 2.2 s: the next wrench clears the failsafe within a few ticks, and
    // it never engages again.
    let back = first_with(
        &r,
        "/mixer/actuators",
        "failsafe",
        ipc_types::failsafe::NONE,
        2_200_000_000,
    )
    .expect("the link comes back");
    assert!(back <= 2_210_000_000, "back at {back} ns");
    assert!(
        r.topic("/mixer/actuators")
            .iter()
            .filter(|a| sim_ns(a) >= back)
            .all(|a| a["failsafe"] == ipc_types::failsafe::NONE),
        "the failsafe engaged again"
    );
    assert!(
        r.j["recording_gaps"].as_u64().unwrap_or(0) > 0,
        "the drop shows as a gap"
    );
}

#[test]
fn delayed_wrench_topic_flies_on_late_commands() {
    let r = run("delay-wrench", None);
    assert!(
        num(&r.j, "late_commands") > 500.0,
        "the delayed commands were late at the plant"
    );
    assert!(r.topic("/mixer/actuators").iter().all(|a| {
        a["failsafe"] != ipc_types::failsafe::MOTORS_OFF
            && a["failsafe"] != ipc_types::failsafe::DESCEND
    }));
}

#[test]
fn corrupt_state_is_rejected_and_counted() {
    let r = run("corrupt-state", None);
    assert!(r.response("fallback_after_s") <= 0.02);
    // 50 ticks of NaN estimates: every one rejected by the controller.
    assert!(num(r.service("controller"), "rejected_inputs") >= 50.0);
    assert!(num(r.service("guidance"), "rejected_inputs") >= 1.0);
}

#[test]
fn out_of_range_wrench_is_rejected_and_held() {
    let r = run("corrupt-wrench", None);
    // 20 ticks of spoilt wrenches (2.000 to 2.019 s): each rejected...
    assert_eq!(num(r.service("mixer"), "rejected_inputs"), 20.0);
    // ... and its tick served by the last valid allocation, held as it was (the one of
    // t = 1.999 s), flagged HOLD_LAST; the next valid wrench is allocated again.
    let acts = r.topic("/mixer/actuators");
    let at = |t_ms: u64| {
        acts.iter()
            .find(|a| sim_ns(a) == t_ms * 1_000_000)
            .unwrap_or_else(|| panic!("no command of {t_ms} ms"))
    };
    let last_valid = at(1999);
    assert_eq!(last_valid["failsafe"], ipc_types::failsafe::NONE);
    for t in 2000..2020 {
        let a = at(t);
        assert_eq!(a["failsafe"], ipc_types::failsafe::HOLD_LAST, "{t} ms");
        for key in ["spin_radps", "tilt_eps_rad", "tilt_eta_rad"] {
            assert_eq!(floats(a, key), floats(last_valid, key), "{t} ms: {key}");
        }
    }
    assert_eq!(at(2020)["failsafe"], ipc_types::failsafe::NONE);
    assert!(r.topic("/mixer/actuators").iter().all(|a| {
        floats(a, "spin_radps")
            .iter()
            .all(|w| w.is_finite() && *w < 754.0)
    }));
}

#[test]
fn frozen_motion_capture_is_rejected_and_the_estimate_holds() {
    let r = run("freeze-mocap", None);
    // 100 samples repeated over the second: all refused.
    assert!(num(r.service("estimator"), "rejected_inputs") >= 95.0);
    assert!(num(&r.j["estimation_rms"], "max_position_m") < 0.1);
}

#[test]
fn wind_gust_pushes_and_is_rejected() {
    let r = run("wind-gust", None);
    let y_max = floats(&r.j["envelope"], "max_position_m")[1];
    assert!(
        y_max > 0.02 && y_max < 0.2,
        "the gust moved the vehicle {y_max} m"
    );
    let last = r.topic("/plant/truth").pop().expect("truth");
    // Back inside the wayset's half-width across the path (the NMPC steers into the box).
    assert!(
        floats(&last, "pos_g_m")[1].abs() < 0.05,
        "back on the path: {last}"
    );
}

#[test]
fn force_torque_step_is_held() {
    let r = run("force-torque", None);
    let z_min = floats(&r.j["envelope"], "min_position_m")[2];
    assert!(z_min < 1.995 && z_min > 1.8, "{z_min}");
}

/// The rotor fault tests: the mixer took rotor 1 for failed from its telemetry, marked
/// every later command, and the three rotors left flew the vehicle to the waypoint.
fn reallocated(r: &Run, within_ns: u64) {
    let bit = ipc_types::saturation::rotor_failed(1);
    let acts = r.topic("/mixer/actuators");
    let first = acts
        .iter()
        .find(|a| a["saturation"].as_u64().unwrap_or(0) as u32 & bit != 0)
        .map(sim_ns)
        .expect("rotor 1 taken for failed");
    assert!(
        (2_000_000_000..=2_000_000_000 + within_ns).contains(&first),
        "{first}"
    );
    assert!(
        acts.iter()
            .filter(|a| sim_ns(a) >= first)
            .all(|a| a["saturation"].as_u64().unwrap_or(0) as u32 & bit != 0)
    );
    ends_at_waypoint(r, 0.06);
}

#[test]
fn stuck_rotor_is_flown_around() {
    let r = run("rotor-stuck", None);
    let last = r.topic("/plant/truth").pop().expect("truth");
    let stuck = floats(&r.topic("/plant/truth")[2001], "spin_radps")[0];
    assert_eq!(
        floats(&last, "spin_radps")[0],
        stuck,
        "rotor 1 stayed stuck"
    );
    reallocated(&r, 500_000_000);
}

#[test]
fn lost_rotor_is_flown_around() {
    let r = run("rotor-lost", None);
    let last = r.topic("/plant/truth").pop().expect("truth");
    assert_eq!(floats(&last, "spin_radps")[0], 0.0);
    reallocated(&r, 30_000_000);
    assert!(floats(&r.j["envelope"], "min_position_m")[2] > 1.9);
}

/// Motors cut 2 m up: the vehicle falls onto the ground plane and lies there. The contact
/// comes when free fall from the height at the cut says, at the speed it says; from then on
/// the truth is at rest on z = 0, flagged on the ground; every other process runs to the
/// run's end and stops cleanly (the estimator, held back by a guidance that nobody waits
/// for, used to die of the stop signal in its blocked send).
#[test]
fn a_vehicle_with_its_motors_cut_falls_to_the_ground_and_lies_there() {
    let r = run("kill-controller-fall", Some("controller"));
    let env = &r.j["envelope"];
    assert_eq!(env["ground_contacts"], 1, "{env}");
    let truth = r.topic("/plant/truth");
    // The motors are off from the failsafe's tick on: free fall from there.
    let cut_s = num(&r.j["fault_response"], "fallback_at_s");
    let at_cut = truth
        .iter()
        .find(|m| sim_ns(m) as f64 * 1e-9 >= cut_s)
        .expect("the cut's truth");
    let (z0, vz0) = (floats(at_cut, "pos_g_m")[2], floats(at_cut, "vel_g_mps")[2]);
    let g = 9.81;
    // z0 + vz0 t - g t^2 / 2 = 0.
    let fall_s = (vz0 + (vz0 * vz0 + 2.0 * g * z0).sqrt()) / g;
    let first = num(env, "first_ground_contact_s");
    assert!(
        (first - (cut_s + fall_s)).abs() <= 0.0015,
        "contact at {first} s, free fall says {}",
        cut_s + fall_s
    );
    let v_down = (vz0 * vz0 + 2.0 * g * z0).sqrt();
    let speed = num(env, "max_impact_speed_mps");
    let v_h = floats(at_cut, "vel_g_mps")[0];
    let expect = (v_down * v_down + v_h * v_h).sqrt();
    assert!(
        (speed - expect).abs() < 0.05,
        "hit at {speed} m/s, expected {expect}"
    );
    for m in truth
        .iter()
        .filter(|m| sim_ns(m) as f64 * 1e-9 > first + 0.002)
    {
        assert_eq!(m["ground_contact"], 1, "{m}");
        assert_eq!(floats(m, "pos_g_m")[2], 0.0);
        assert!(floats(m, "vel_g_mps").iter().all(|v| *v == 0.0), "{m}");
    }
    assert!(num(&r.j, "sim_time_s") >= 4.0);
}

/// The row `launcher fault-table --json` gives `scenarios/faults/<name>.toml` (it exits 0:
/// both runs went and the faulted one met its expectations).
fn fault_table_row(name: &str) -> Value {
    let _serial = e2e::realtime_lock();
    let out_dir = test_logs().join("fault-table");
    let file = format!("scenarios/faults/{name}.toml");
    let out = e2e::launcher(
        &[
            "fault-table",
            &file,
            "--json",
            "--output-dir",
            out_dir.to_str().expect("utf-8"),
        ],
        Duration::from_secs(120),
    );
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    serde_json::from_str(out.stdout.lines().last().expect("a row")).expect("JSON")
}

/// A controller killed between two guidance samples and restarted: its successor gets the
/// plans the plan topic keeps for a late subscriber, so it never holds, and the flight is
/// the clean one to the bit (`fault-table`: no deviation at any tick).
#[test]
fn restarted_controller_flies_on_the_current_plan() {
    let r = run("restart-ctrl-guided", None);
    assert_eq!(r.j["restarts"], 1);
    // By the event's type on the recorded topic, not by a name: the restart is there (so
    // the kinds compare), and no change of the controller's mode.
    let events = r.topic("/launcher/events");
    let of = |kind: u32| events.iter().filter(|e| e["kind"] == kind).count();
    assert_eq!(
        of(ipc_types::event_kind::PROCESS_RESTARTED),
        1,
        "{events:?}"
    );
    assert_eq!(
        of(ipc_types::event_kind::CONTROL_MODE),
        0,
        "the successor changed mode: {events:?}"
    );
    let row = fault_table_row("restart-ctrl-guided");
    assert_eq!(row["deviation"]["ticks"], 6001);
    assert_eq!(num(&row["deviation"], "max_position_m"), 0.0);
}

/// `launcher fault-table` runs a fault scenario and its clean twin and reports the row:
/// the fallback and its delay from the summary, no message lost, and the deviation of the
/// two recorded flights (the corrupted wrenches move the vehicle by a little, not nothing).
#[test]
fn fault_table_reports_a_row_against_the_clean_twin() {
    let row = fault_table_row("corrupt-wrench");
    assert_eq!(row["scenario"], "corrupt-wrench");
    assert_eq!(row["fault_response"]["fallback"], "mixer-rejects");
    assert_eq!(row["recording_gaps"], 0);
    assert!(num(&row["fault_response"], "fallback_after_s") <= 0.02);
    let d = &row["deviation"];
    assert_eq!(d["ticks"], 6001);
    let worst = num(d, "max_position_m");
    assert!(worst > 1e-4 && worst < 0.05, "{worst}");
}

/// A kill of the recorder at a lockstep breakpoint: the launcher reaps it (the plant is
/// held until it has), the flight goes on to its time limit at the waypoint, and the file
/// the recorder left reads back up to about the kill.
#[test]
fn killed_recorder_is_reaped_and_the_flight_goes_on() {
    let _serial = e2e::realtime_lock();
    let id = run_id("fault-kill-recorder");
    let j = start_json(
        "faults/kill-recorder.toml",
        &id,
        &[],
        Duration::from_secs(120),
    );
    assert_eq!(j["expectations_met"], true, "{:#}", j["failures"]);
    assert_eq!(j["recording_complete"], false);
    assert!((num(&j, "sim_time_s") - 6.0).abs() < 1e-9);
    for (svc, f) in j["services"].as_object().expect("services") {
        let exit = f["exit"].as_str().unwrap_or("");
        if svc == "recorder" {
            assert!(exit.starts_with("killed by the scenario"), "{exit}");
        } else {
            assert_eq!(exit, "ok", "{svc}");
        }
    }
    assert!(
        j["events"]
            .as_array()
            .expect("events")
            .iter()
            .any(|e| e["kind"] == "process-exited" && e["service"] == "recorder")
    );
    // Readable up to the last chunk the recorder completed, every tick before it there, and
    // nothing past the kill. What is lost is the chunk it was filling (~0.25 s of this run's
    // topics) and what was still queued to it: ~0.54 s on a loaded machine.
    let mcap = e2e::recording(&id);
    let mut ticks: Vec<u64> = mcap::MessageStream::new(&mcap)
        .expect("an MCAP file")
        .map_while(Result::ok)
        .filter(|m| m.channel.topic == "/plant/truth")
        .map(|m| m.log_time)
        .collect();
    ticks.sort_unstable();
    let last = *ticks.last().expect("some truth readable");
    assert!(
        (1_000_000_000..=2_000_000_000).contains(&last),
        "readable up to {last} ns"
    );
    assert_eq!(
        ticks,
        (0..=last / 1_000_000)
            .map(|k| k * 1_000_000)
            .collect::<Vec<u64>>(),
        "a tick missing before the last readable one"
    );
    let p = floats(&j["envelope"], "max_position_m");
    assert!((p[0] - 1.0).abs() < 0.05, "{p:?}");
}

/// A realtime plant stopped for half a second (SIGSTOP) goes on from where its clock is when
/// it resumes: its schedule slips by the stall, counted in the summary, instead of flying
/// the 500 missed ticks back to back, so simulated time keeps the wall clock's pace for
/// what lives on it (a ground station's heartbeats). Read from the recording: the truth's
/// publish times advance one tick of wall time per tick after the stall, not in a burst.
#[test]
fn a_stalled_realtime_plant_slips_its_clock_instead_of_catching_up() {
    let id = run_id("plant-slip");
    let j = start_json(
        "paper-a.toml",
        &id,
        &[
            "--mode",
            "realtime",
            "--set",
            "faults=[{kind=\"stall\",service=\"plant\",at-s=1.0,duration-s=0.5}]",
            "--set",
            "end.time-limit-s=3.0",
            "--set",
            "end.hold-s=100.0",
            "--set",
            "expect={}",
        ],
        Duration::from_secs(120),
    );
    let slip = num(&j, "clock_slip_s");
    assert!((0.45..0.7).contains(&slip), "slipped {slip} s");
    let truth = recorded(&e2e::recording(&id), "/plant/truth");
    let wall = |m: &Value| m["header"]["wall_publish_ns"].as_u64().expect("wall") as f64 * 1e-9;
    let k = truth
        .windows(2)
        .position(|w| wall(&w[1]) - wall(&w[0]) > 0.4)
        .expect("the stall's gap in the truth's publish times");
    assert!(
        (sim_ns(&truth[k]) as f64 * 1e-9 - 1.0).abs() < 0.05,
        "the gap at t = {} s",
        sim_ns(&truth[k]) as f64 * 1e-9
    );
    // The 200 ticks after it take 200 ms of wall time (a catch-up would fly them in a few).
    let after = wall(&truth[k + 201]) - wall(&truth[k + 1]);
    assert!(
        (0.18..0.3).contains(&after),
        "200 ticks in {after:.3} s of wall time"
    );
}
