//! The determinism contract, through the real binaries: two lockstep runs of one scenario
//! record the same payloads on every topic (`launcher diff`: identical, the wall-clock
//! fields aside), and a changed gain is found where it first acts.

use e2e::{launcher, run_id, start_json, test_logs, variant};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(180);

/// Flies `file` in lockstep, recorded; the recording's path.
fn fly(file: &str, tag: &str) -> String {
    let id = run_id(tag);
    start_json(file, &id, &[], WATCHDOG);
    test_logs()
        .join(format!("{id}.mcap"))
        .to_str()
        .expect("utf-8 path")
        .to_string()
}

/// The first difference on `topic` of a `launcher diff --json` report (its simulated time).
fn first_on(j: &serde_json::Value, topic: &str) -> Option<u64> {
    e2e::compared_topic(j, topic).and_then(|t| t["first"]["sim_time_ns"].as_u64())
}

/// A run with a kill and a restart records the same events too (no pid in them).
#[test]
fn a_restart_flight_records_the_same_events_every_time() {
    let a = fly("faults/restart-estimator.toml", "det-restart-a");
    let b = fly("faults/restart-estimator.toml", "det-restart-b");
    let out = launcher(&["diff", &a, &b, "--json"], WATCHDOG);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    let j = out.json();
    let events = e2e::compared_topic(&j, "/launcher/events").expect("the events compared");
    assert!(events["a_messages"].as_u64().unwrap_or(0) >= 2, "{events}");
}

#[test]
fn two_lockstep_runs_record_the_same_payloads_on_every_topic() {
    let a = fly("paper-a-sensors.toml", "det-a");
    let b = fly("paper-a-sensors.toml", "det-b");
    let out = launcher(&["diff", &a, &b, "--json"], WATCHDOG);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    let j = out.json();
    assert_eq!(j["identical"], true, "{j}");
    // Every topic of the flight, the health topics among them, and the derived views.
    let topics = e2e::compared_topics(&j);
    for t in [
        "/plant/truth",
        "/plant/imu",
        "/plant/mocap",
        "/estimator/state",
        "/guidance/plan",
        "/controller/wrench",
        "/mixer/actuators",
        "/health/controller",
        "/tf",
    ] {
        assert!(topics.contains(&t), "{t} not compared: {topics:?}");
    }
    assert!(e2e::num(&j, "compared") > 30_000.0, "{j}");
}

/// paper-a with the position gain k1 = 200 instead of 225: the first difference is the
/// controller's wrench; the mixer's command differs from that tick on, the vehicle's state
/// only after it (a tick later), and nothing upstream of the controller differs before it.
#[test]
fn a_changed_gain_is_found_where_it_first_acts() {
    let a = fly("paper-a.toml", "det-k1-a");
    let file = variant("paper-a.toml", "det-k1", |t| {
        assert!(t.contains("k1 = 225.0"), "paper-a's k1");
        t.replace("k1 = 225.0", "k1 = 200.0")
    });
    let b = fly(&file, "det-k1-b");
    let out = launcher(&["diff", &a, &b, "--json"], WATCHDOG);
    assert_eq!(out.code, 1, "{}\n{}", out.stdout, out.stderr);
    let j = out.json();
    assert_eq!(j["identical"], false);
    let first = &j["first"];
    assert_eq!(first["topic"], "/controller/wrench", "{first}");
    let t = first["sim_time_ns"].as_u64().expect("a time");
    assert_eq!(first_on(&j, "/mixer/actuators"), Some(t), "{j}");
    for topic in ["/plant/truth", "/estimator/state"] {
        let later = first_on(&j, topic).expect("the flight changes");
        assert!(
            later > t,
            "{topic} differs at {later}, before the wrench at {t}"
        );
    }
    assert!(
        out.stdout.contains("first difference: /controller/wrench"),
        "{}",
        out.stdout
    );
    // A topic neither file has is bad input.
    let bad = launcher(&["diff", &a, &b, "--topic", "/no/such"], WATCHDOG);
    assert_eq!(bad.code, 2, "{}", bad.stderr);
    assert!(
        bad.stderr
            .contains("neither recording has the topic /no/such"),
        "{}",
        bad.stderr
    );
}
