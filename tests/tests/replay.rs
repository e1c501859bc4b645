//! `launcher replay` through the real binaries: each service of a lockstep recording, and a
//! chain of them, fed the recorded inputs replays identical; a changed gain diverges at the
//! first tick it can matter; a fault recording replays identical (its rejected inputs
//! rejected again); bad input is refused before anything starts.

use e2e::{launcher, recorded, rewrite, run_id, start_json, test_logs, without_topic};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(180);

/// The suite's lockstep flight of `file`, recorded: its recording's path.
fn fly(file: &str) -> String {
    let f = e2e::flight(file, &[]);
    assert_eq!(f.out.code, 0, "{}", f.out.stderr);
    f.recording
        .expect("recorded")
        .to_str()
        .expect("utf-8 path")
        .to_string()
}

fn path_of(id: &str) -> String {
    test_logs()
        .join(format!("{id}.mcap"))
        .to_str()
        .expect("utf-8 path")
        .to_string()
}

/// `launcher replay <recording> --service <services> <extra> --json`: exit code and
/// report.
fn replay(file: &str, services: &str, extra: &[&str]) -> (i32, serde_json::Value, String) {
    let logs = test_logs();
    let mut args = vec![
        "replay",
        file,
        "--service",
        services,
        "--output-dir",
        logs.to_str().expect("utf-8 path"),
        "--json",
    ];
    args.extend_from_slice(extra);
    let out = launcher(&args, WATCHDOG);
    let j = match out.code {
        0 | 1 => out.json(),
        _ => serde_json::Value::Null,
    };
    (out.code, j, format!("{}\n{}", out.stdout, out.stderr))
}

#[test]
fn each_service_and_the_chain_of_a_sensor_flight_replay_identical() {
    let id = fly("paper-a-sensors.toml");
    for (services, topic, at_least) in [
        ("estimator", "/estimator/state", 4000),
        ("controller", "/controller/wrench", 4000),
        ("mixer", "/mixer/actuators", 4000),
        ("guidance", "/guidance/plan", 40),
        ("estimator,controller,mixer", "/mixer/actuators", 4000),
    ] {
        let (code, j, text) = replay(&id, services, &[]);
        assert_eq!(code, 0, "{services}: {text}");
        assert_eq!(j["identical"], true, "{services}: {text}");
        let t = e2e::compared_topic(&j, topic)
            .unwrap_or_else(|| panic!("{services}: {topic} not compared: {j}"));
        assert!(
            t["b_messages"].as_u64().unwrap_or(0) >= at_least,
            "{services}: {t}"
        );
        assert_eq!(t["a_messages"], t["b_messages"], "{services}: {t}");
        // The replay's own recording holds the replayed outputs.
        let replayed =
            std::fs::read(j["replay_recording"].as_str().expect("a path")).expect("read");
        assert_eq!(
            recorded(&replayed, topic).len() as u64,
            t["b_messages"].as_u64().expect("a count")
        );
    }
    // A chain's inner inputs come from the chain: the replay of estimator,controller,mixer
    // compares three topics, and feeds no recorded estimate or wrench.
    let (_, j, _) = replay(&id, "estimator,controller,mixer", &[]);
    assert_eq!(
        e2e::compared_topics(&j),
        ["/controller/wrench", "/estimator/state", "/mixer/actuators"]
    );
}

/// A JSON recording replays as a CDR one does: the replayer decodes each input into its wire
/// type and publishes those bytes.
#[test]
fn a_json_recording_replays_identical() {
    let id = run_id("replay-json");
    start_json("paper-a.toml", &id, &["--encoding", "json"], WATCHDOG);
    let (code, j, text) = replay(&path_of(&id), "controller,mixer", &[]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(j["identical"], true, "{text}");
    let t = e2e::compared_topic(&j, "/mixer/actuators").expect("actuators compared");
    assert!(t["b_messages"].as_u64().unwrap_or(0) > 4000, "{t}");
}

/// paper-a flies on the truth and starts at rest: the velocity is exactly zero at t = 0 and
/// not a tick later (checked in the recording). The velocity gain k4 can therefore only act
/// from the second tick on, the position gain k3 (a 1 m step) from the first.
#[test]
fn a_changed_gain_diverges_at_the_first_tick_it_can_matter() {
    let id = fly("paper-a.toml");
    let truth = recorded(&std::fs::read(&id).expect("the recording"), "/plant/truth");
    let speed = |m: &serde_json::Value| {
        m["vel_g_mps"]
            .as_array()
            .expect("velocity")
            .iter()
            .map(|v| v.as_f64().expect("a number").abs())
            .fold(0.0, f64::max)
    };
    assert_eq!(speed(&truth[0]), 0.0);
    assert!(speed(&truth[1]) > 0.0);
    for (set, index) in [("controller.k4=20.0", 1), ("controller.k3=200.0", 0)] {
        let (code, j, text) = replay(&id, "controller", &["--set", set]);
        assert_eq!(code, 1, "{set}: {text}");
        let d = &j["first"];
        assert_eq!(d["topic"], "/controller/wrench", "{set}: {d}");
        assert_eq!(d["index"], index, "{set}: {d}");
        assert_eq!(d["sim_time_ns"], index * 1_000_000, "{set}: {d}");
        assert!(
            d["field"]
                .as_str()
                .is_some_and(|f| f.starts_with("force_b_n")),
            "{set}: {d}"
        );
        assert!(text.contains("diverged: /controller/wrench"), "{text}");
    }
    // The same value set again changes nothing.
    let (code, j, text) = replay(&id, "controller", &["--set", "controller.k4=30.0"]);
    assert_eq!(
        (code, &j["identical"]),
        (0, &serde_json::Value::Bool(true)),
        "{text}"
    );
}

/// Corrupted estimates (NaN and out-of-range, `corrupt-state`) are rejected by the
/// controller in flight; replayed, they are rejected again, and the wrenches are the same.
#[test]
fn a_fault_recording_replays_identical() {
    let id = fly("faults/corrupt-state.toml");
    let (code, j, text) = replay(&id, "controller,mixer", &[]);
    assert_eq!(code, 0, "{text}");
    assert_eq!(j["identical"], true, "{text}");
    let replayed = std::fs::read(j["replay_recording"].as_str().expect("a path")).expect("read");
    let rejected = |bytes: &[u8]| {
        recorded(bytes, "/health/controller")
            .iter()
            .filter_map(|h| h["rejected_inputs"].as_u64())
            .max()
            .unwrap_or(0)
    };
    let before = rejected(&std::fs::read(&id).expect("the recording"));
    assert!(before > 0, "the flight rejected nothing");
    assert_eq!(rejected(&replayed), before);
}

#[test]
fn bad_input_is_refused_before_anything_starts() {
    let file = fly("paper-b.toml");
    let cases: [(&[&str], &str); 5] = [
        (
            &["replay", &file, "--service", "plant"],
            "--service plant: not a service a replay runs",
        ),
        (
            &[
                "replay",
                &file,
                "--service",
                "controller",
                "--set",
                "controller.no-such-key=1",
            ],
            "no-such-key",
        ),
        (
            &[
                "replay",
                &file,
                "--service",
                "controller",
                "--set",
                "controller.k1",
            ],
            "--set controller.k1: expected KEY=VALUE",
        ),
        (
            &["replay", &file, "--service", "guidance"],
            "flies without guidance",
        ),
        (
            &["replay", "/nonexistent.mcap", "--service", "mixer"],
            "/nonexistent.mcap: cannot read",
        ),
    ];
    for (args, says) in cases {
        let out = launcher(args, WATCHDOG);
        assert_eq!(out.code, 2, "{args:?}: {}", out.stderr);
        assert!(out.stderr.contains(says), "{args:?}: {}", out.stderr);
    }
    // Without the topic a service needs (a recording made with a topic filter): refused,
    // naming it.
    let filtered = test_logs().join("no-wrench.mcap");
    without_topic(
        &std::fs::read(&file).expect("read"),
        "/controller/wrench",
        &filtered,
    );
    let filtered = filtered.to_str().expect("utf-8 path");
    let out = launcher(&["replay", filtered, "--service", "mixer"], WATCHDOG);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("no /controller/wrench recorded, which the mixer needs"),
        "{}",
        out.stderr
    );
    // A type this build does not know (another version of the wrench): refused, naming it.
    let renamed = test_logs().join("wrench-v0.mcap");
    retyped(
        &std::fs::read(&file).expect("read"),
        "/controller/wrench",
        "fs.controller.Wrench.v0",
        &renamed,
    );
    let renamed = renamed.to_str().expect("utf-8 path");
    let out = launcher(&["replay", renamed, "--service", "mixer"], WATCHDOG);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(
        out.stderr
            .contains("fs.controller.Wrench.v0, which this build does not know"),
        "{}",
        out.stderr
    );
    // A realtime recording: refused, its inputs cannot be paced tick by tick.
    let rt = run_id("replay-rt");
    start_json("paper-b.toml", &rt, &["--mode", "realtime"], WATCHDOG);
    let rt_file = path_of(&rt);
    let out = launcher(&["replay", &rt_file, "--service", "mixer"], WATCHDOG);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(
        out.stderr.contains("recorded in mode realtime"),
        "{}",
        out.stderr
    );
    // Truncated: refused with the file's name.
    let bytes = std::fs::read(&file).expect("read");
    let cut = test_logs().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let cut = cut.to_str().expect("utf-8 path");
    let out = launcher(&["replay", cut, "--service", "mixer"], WATCHDOG);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(out.stderr.contains(cut), "{}", out.stderr);
}

/// A copy of recording `src` whose channel `topic` names the wire type `name`, at `dst`.
fn retyped(src: &[u8], topic: &str, name: &str, dst: &std::path::Path) {
    rewrite(src, dst, |mut m| {
        if m.channel.topic == topic {
            let mut c = (*m.channel).clone();
            c.metadata
                .insert("iceoryx2.type_name".into(), name.to_string());
            m.channel = std::sync::Arc::new(c);
        }
        Some(m)
    });
}

/// `launcher start --from` flies a recording's scenario again: unchanged, the same flight to
/// the byte (`launcher diff`); with a changed gain, `launcher compare` gives the deviation.
#[test]
fn a_recorded_flight_flies_again_from_its_recording() {
    let file = fly("paper-a.toml");
    let logs = test_logs();
    let logs = logs.to_str().expect("utf-8 path");
    let again = run_id("from-again");
    let out = launcher(
        &[
            "start",
            "--from",
            &file,
            "--run-id",
            &again,
            "--output-dir",
            logs,
            "--json",
        ],
        WATCHDOG,
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let diff = launcher(&["diff", &file, &path_of(&again)], WATCHDOG);
    assert_eq!(diff.code, 0, "{}", diff.stdout);
    let changed = run_id("from-k4");
    let out = launcher(
        &[
            "start",
            "--from",
            &file,
            "--set",
            "controller.k4=20.0",
            "--run-id",
            &changed,
            "--output-dir",
            logs,
            "--json",
        ],
        WATCHDOG,
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let cmp = launcher(&["compare", &file, &path_of(&changed), "--json"], WATCHDOG);
    assert_eq!(cmp.code, 0, "{}", cmp.stderr);
    assert!(
        e2e::num(&cmp.json(), "max_position_m") > 1e-3,
        "{}",
        cmp.stdout
    );
    // A key the scenario does not have: refused.
    let bad = launcher(
        &[
            "start",
            "--from",
            &file,
            "--set",
            "controller.k9=1",
            "--output-dir",
            logs,
        ],
        WATCHDOG,
    );
    assert_eq!(bad.code, 2, "{}", bad.stderr);
    assert!(bad.stderr.contains("k9"), "{}", bad.stderr);
}

/// `launcher start <file> --set KEY=VALUE` on a scenario file: the key a path into the
/// resolved scenario (`extends` followed), array elements included. The run flies the changed
/// scenario, written next to its recording; what cannot be set is refused before anything
/// starts, naming the `--set`.
#[test]
fn start_flies_a_scenario_file_changed_by_set_and_refuses_what_it_cannot_set() {
    let j = e2e::flown(
        "paper-a.toml",
        &["--set", "wayset.center-position-m=[1.2, 0, 1]"],
    );
    assert_eq!(j["expectations_met"], true, "{}", j["failures"]);
    // The paper's wayset is at x = 1 m: this flight goes 20 cm further, and no further.
    let reach = j["envelope"]["max_position_m"][0].as_f64().expect("x");
    assert!((1.15..1.3).contains(&reach), "x reached {reach}");
    let file = j["scenario_file"].as_str().expect("scenario_file");
    assert!(file.contains("paper-a-set-"), "{file}");
    let flown = std::fs::read_to_string(file).expect("the changed scenario, written");
    assert!(flown.contains("center-position-m = [1.2, 0, 1]"), "{flown}");
    // `extends` resolved: the file stands alone.
    assert!(
        !flown.contains("extends") && flown.contains("[vehicle]"),
        "{flown}"
    );

    // An element of an array of tables, in a scenario that extends another.
    let j = e2e::flown("faults/wind-gust.toml", &["--set", "faults[0].at-s=1.5"]);
    assert_eq!(e2e::num(&j["fault_response"], "first_fault_s"), 1.5);
    let gust = j["events"]
        .as_array()
        .expect("events")
        .iter()
        .find(|e| e["kind"] == "fault-injected")
        .unwrap_or_else(|| panic!("no fault event: {}", j["events"]));
    assert!((e2e::num(gust, "t_s") - 1.5).abs() < 1e-9, "{gust}");

    let logs = test_logs();
    let logs = logs.to_str().expect("utf-8");
    for (file, set, says) in [
        (
            "paper-a.toml",
            "wayset.centre-position-m=[1.2, 0, 1]",
            "centre-position-m",
        ),
        (
            "paper-a.toml",
            "faults[0].at-s=1.5",
            "faults does not exist",
        ),
        (
            "faults/wind-gust.toml",
            "faults[1].at-s=1.5",
            "faults has no element 1: it has 1",
        ),
        (
            "paper-a.toml",
            "wayset.center-position-m=1.2",
            "center-position-m",
        ),
        (
            "paper-a.toml",
            "wayset.center-position-m",
            "expected KEY=VALUE",
        ),
    ] {
        let path = e2e::scenario(file);
        let out = launcher(
            &[
                "start",
                path.to_str().expect("utf-8"),
                "--set",
                set,
                "--output-dir",
                logs,
            ],
            WATCHDOG,
        );
        assert_eq!(out.code, 2, "{set}: {}", out.stderr);
        assert!(
            out.stderr.contains(says) && out.stderr.contains(set.split('=').next().unwrap_or(set)),
            "{set}: {}",
            out.stderr
        );
        // Refused before the changed scenario is written: the error names the user's file
        // when it is the scenario that refuses, and no changed file names it.
        if says.ends_with("-position-m") {
            assert!(
                out.stderr.contains(path.to_str().expect("utf-8")) && !out.stderr.contains("-set-"),
                "{set}: {}",
                out.stderr
            );
        }
    }
}
