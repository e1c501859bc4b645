//! The live view, through the real binaries and a Foxglove WebSocket client written to the
//! published protocol (`tests/python/foxglove_client.py`): what a client receives is what the
//! run records, a client that never reads changes nothing in the flight and has its drops
//! counted, and `recorder live` serves a running system it attaches to, here or over Zenoh
//! (a ground station).

use e2e::{ChildGuard, free_port, pinned_digest, run_id, test_logs, workspace};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(240);

fn python() -> Option<String> {
    e2e::python_with(&["websockets", "mcap", "mcap_ros2.decoder"])
}

/// `foxglove_client.py` with `args`, its stderr kept in `<log>.err`.
fn client(py: &str, log: &Path, args: &[&str]) -> ChildGuard {
    std::fs::create_dir_all(test_logs()).expect("the tests' log directory");
    let err = std::fs::File::create(log.with_extension("err")).expect("client log");
    ChildGuard(
        Command::new(py)
            .arg(workspace().join("tests/python/foxglove_client.py"))
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(err)
            .spawn()
            .expect("the client starts"),
    )
}

/// Waits for a reading client to end (the server closed), and reads its report.
fn report_of(mut c: ChildGuard, out: &Path) -> serde_json::Value {
    let st = e2e::wait_child(&mut c, WATCHDOG, "the client");
    let err = std::fs::read_to_string(out.with_extension("err")).unwrap_or_default();
    assert!(st.success(), "the client failed: {st}\n{err}");
    let text = std::fs::read_to_string(out).expect("the client's report");
    serde_json::from_str(&text).expect("JSON")
}

/// The live view's report of the client subscribed to `n` topics.
fn served(live: &serde_json::Value, n: usize) -> &serde_json::Value {
    live["clients"]
        .as_array()
        .expect("clients")
        .iter()
        .find(|c| c["topics"].as_array().is_some_and(|t| t.len() == n))
        .unwrap_or_else(|| panic!("no client subscribed to {n} topics: {live}"))
}

/// `queued = sent + dropped + unsent`, for every client.
fn accounted(live: &serde_json::Value) {
    for c in live["clients"].as_array().expect("clients") {
        let n = |k: &str| c[k].as_u64().unwrap_or_else(|| panic!("{k} in {c}"));
        assert_eq!(n("queued"), n("sent") + n("dropped") + n("unsent"), "{c}");
    }
}

/// Checks a reading client's report against the recording: every message it received has
/// the recording's bytes and decodes to the recording's values.
fn same_as_recorded(report: &serde_json::Value, topic: &str) -> u64 {
    let t = &report["topics"][topic];
    let received = t["received"].as_u64().expect("received");
    assert_eq!(t["same_bytes"].as_u64(), Some(received), "{topic}: {t}");
    assert_eq!(t["same_values"].as_u64(), Some(received), "{topic}: {t}");
    assert!(t["first_difference"].is_null(), "{topic}: {t}");
    received
}

fn path(p: PathBuf) -> String {
    p.to_str().expect("utf-8 path").to_string()
}

#[test]
fn a_live_lockstep_run_serves_what_it_records_and_a_stalled_client_changes_nothing() {
    let Some(py) = python() else { return };
    let id = run_id("live-lockstep");
    let url = format!("ws://127.0.0.1:{}", free_port());
    let addr = url.trim_start_matches("ws://").to_string();
    let out = test_logs().join(format!("{id}-client.json"));
    let rec = path(test_logs().join(format!("{id}.mcap")));
    let reader = client(
        &py,
        &out,
        &[
            &url,
            "--subscribe",
            "/plant/truth,/tf",
            "--out",
            &path(out.clone()),
            "--recording",
            &rec,
        ],
    );
    let stalled = test_logs().join(format!("{id}-stalled.json"));
    let _stalled = client(&py, &stalled, &[&url, "--stall"]);
    // Simulated time starts once both clients have subscribed.
    let j = e2e::start_json(
        "paper-a-sensors.toml",
        &id,
        &["--live", &addr, "--live-clients", "2"],
        WATCHDOG,
    );
    // The flight is the one without a viewer, to the bit.
    assert_eq!(j["truth_digest"], pinned_digest("paper-a-sensors"), "{j}");
    assert_eq!(j["recording_complete"], true);
    let live = &j["live"];
    assert_eq!(live["clients"].as_array().map(Vec::len), Some(2), "{live}");
    accounted(live);
    // The stalled client could not take the run: its drops are counted.
    let s = served(live, live_channels(live));
    assert!(s["dropped"].as_u64().unwrap_or(0) > 0, "{s}");

    let r = report_of(reader, &out);
    let truth = same_as_recorded(&r, "/plant/truth");
    let tf = same_as_recorded(&r, "/tf");
    assert!(truth >= 1000, "{r}");
    assert!(tf >= 100, "{r}");
    // What the server says it sent this client is what the client read (messages and time
    // messages); what it dropped is what the client is missing from the recording.
    let c = served(live, 2);
    let sent = c["sent"].as_u64().expect("sent");
    let dropped = c["dropped"].as_u64().expect("dropped");
    let time = r["time_messages"].as_u64().expect("time messages");
    assert_eq!(sent, truth + tf + time, "{c}\n{r}");
    let recorded = r["topics"]["/plant/truth"]["recorded"]
        .as_u64()
        .unwrap_or(0)
        + r["topics"]["/tf"]["recorded"].as_u64().unwrap_or(0);
    assert!(truth + tf + dropped >= recorded, "{c}\n{r}");
    if dropped == 0 {
        assert_eq!(truth + tf, recorded, "{r}");
    }
    eprintln!(
        "live lockstep: realtime factor {:.1}, reader {truth} truth + {tf} tf, stalled client dropped {}",
        j["realtime_factor"].as_f64().unwrap_or(0.0),
        s["dropped"]
    );
}

/// The number of channels the stalled client subscribed to (all of them).
fn live_channels(live: &serde_json::Value) -> usize {
    live["clients"]
        .as_array()
        .expect("clients")
        .iter()
        .filter_map(|c| c["topics"].as_array().map(Vec::len))
        .max()
        .unwrap_or(0)
}

/// A client of `ws://addr` subscribed to the truth and the estimate, checking them against
/// run `id`'s recording once it ends; and the file of its report.
fn truth_and_state_client(py: &str, id: &str, addr: &str) -> (ChildGuard, PathBuf) {
    let out = test_logs().join(format!("{id}-client.json"));
    let reader = client(
        py,
        &out,
        &[
            &format!("ws://{addr}"),
            "--subscribe",
            "/plant/truth,/estimator/state",
            "--out",
            &path(out.clone()),
            "--recording",
            &path(test_logs().join(format!("{id}.mcap"))),
        ],
    );
    (reader, out)
}

#[test]
fn recorder_live_attaches_to_a_running_system_and_serves_what_it_records() {
    let Some(py) = python() else { return };
    let _rt = e2e::realtime_lock();
    let id = run_id("live-attach");
    let mut run = e2e::spawn_realtime_paper_a(&id);
    e2e::wait_flying(&id, Duration::from_millis(300));
    let addr = format!("127.0.0.1:{}", free_port());
    let live_report = test_logs().join(format!("{id}-live.json"));
    let server = ChildGuard(
        Command::new(e2e::bin("recorder"))
            .args(["live", "--run", &id, &addr, "--report"])
            .arg(&live_report)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("recorder live starts"),
    );
    let (reader, out) = truth_and_state_client(&py, &id, &addr);
    // The run flies to its end; `recorder live` ends with it, closing its clients.
    e2e::wait_child(&mut run, WATCHDOG, "the run");
    let r = report_of(reader, &out);
    let mut server = server;
    let st = server.0.wait().expect("recorder live ends");
    assert!(st.success(), "recorder live: {st}");
    let truth = same_as_recorded(&r, "/plant/truth");
    let state = same_as_recorded(&r, "/estimator/state");
    assert!(truth >= 1000 && state >= 1000, "{r}");
    let live: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&live_report).expect("the live report"))
            .expect("JSON");
    accounted(&live);
    e2e::assert_no_resources(&id);
}

#[test]
fn a_ground_station_serves_live_what_comes_over_zenoh() {
    let Some(py) = python() else { return };
    let _rt = e2e::realtime_lock();
    let id = run_id("live-zenoh");
    let mut run = e2e::spawn_realtime_paper_a(&id);
    e2e::wait_flying(&id, Duration::from_millis(300));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut bridge = ChildGuard(
        Command::new(e2e::bin("bridge"))
            .args(["--run", &id, "--export", "plant/truth,estimator/state"])
            .args(["--listen", &endpoint])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("the bridge starts"),
    );
    let addr = format!("127.0.0.1:{}", free_port());
    let server = ChildGuard(
        Command::new(e2e::bin("recorder"))
            .args(["live", "--zenoh", &endpoint, "--run", &id, &addr])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("recorder live --zenoh starts"),
    );
    let (reader, out) = truth_and_state_client(&py, &id, &addr);
    e2e::wait_child(&mut run, WATCHDOG, "the run");
    let r = report_of(reader, &out);
    let mut server = server;
    let st = server.0.wait().expect("recorder live ends");
    assert!(st.success(), "recorder live --zenoh: {st}");
    let st = e2e::wait_child(&mut bridge, WATCHDOG, "the bridge");
    assert!(st.success(), "the bridge: {st}");
    // What the station served is the run's own bytes, as its recorder wrote them.
    let truth = same_as_recorded(&r, "/plant/truth");
    let state = same_as_recorded(&r, "/estimator/state");
    assert!(truth >= 1000 && state >= 1000, "{r}");
    e2e::assert_no_resources(&id);
}

#[test]
fn a_live_address_that_cannot_be_served_is_refused_before_anything_starts() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    let taken = taken.local_addr().expect("its address").to_string();
    for (addr, reason) in [
        ("127.0.0.1:99999", "not an address"),
        ("no-such-host.invalid:1", "not an address"),
        (taken.as_str(), "cannot listen there"),
    ] {
        let id = run_id("live-bad");
        let out = e2e::start_output("paper-a.toml", &id, &["--live", addr], WATCHDOG);
        assert_eq!(out.code, 2, "{addr}: {}", out.stderr);
        assert!(
            out.stderr.contains(&format!("--live {addr}")) && out.stderr.contains(reason),
            "{addr}: {}",
            out.stderr
        );
        assert!(
            runtime::run_resources(&id).is_empty(),
            "{addr}: the run started"
        );
    }
}

/// The official Foxglove client (`@foxglove/ws-protocol`, npm, `tests/node/`) publishes goals
/// as Foxglove's 3D panel does: the live view of a run whose commander accepts `foxglove`
/// offers client publish, refuses a goal in an unknown frame and one of another type, each
/// with its reason, and the commander flies the good one (its decision recorded, the
/// vehicle there at the end).
#[test]
fn a_foxglove_client_publishes_a_goal_the_vehicle_flies() {
    let modules = workspace().join("tests/node/node_modules/@foxglove/ws-protocol");
    let node_runs = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !node_runs || !modules.exists() {
        e2e::skip("no node with tests/node's modules (npm install --prefix tests/node)");
        return;
    }
    let lock = e2e::realtime_lock();
    let id = run_id("live-goal");
    let file = e2e::variant("ros2-tilt-quad.toml", &format!("{id}-scenario"), |t| {
        let t = e2e::replace(&t, "[bridge.ros2]\nlisten = [\"tcp/127.0.0.1:7447\"]\n", "");
        e2e::replace(
            &t,
            "[commander]\n",
            "[commander]\naccept = [\"foxglove\"]\n",
        )
    });
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let run = {
        let (id, addr, file) = (id.clone(), addr.clone(), file.clone());
        let mark = e2e::UnderLock::of(&lock);
        std::thread::spawn(move || {
            let _m = mark();
            e2e::start_json(
                &file,
                &id,
                &["--live", &addr, "--set", "end.time-limit-s=16"],
                WATCHDOG,
            )
        })
    };
    let goal = [1.0, -0.5, 1.3];
    let out = Command::new("node")
        .arg(workspace().join("tests/node/foxglove_goal.mjs"))
        .arg(port.to_string())
        .args(goal.map(|g| g.to_string()))
        .arg("8")
        .output()
        .expect("node runs");
    let summary = run.join().expect("the run");
    assert!(
        out.status.success(),
        "the Foxglove client failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(summary["failures"], serde_json::json!([]), "{summary}");
    let said: serde_json::Value = serde_json::from_slice(&out.stdout).expect("its JSON");
    let caps: Vec<&str> = said["capabilities"]
        .as_array()
        .expect("capabilities")
        .iter()
        .filter_map(|c| c.as_str())
        .collect();
    assert!(caps.contains(&"clientPublish"), "{said}");
    let goals = &summary["live"]["goals"];
    assert_eq!(goals["passed"], 1, "{goals}");
    let reasons: Vec<&str> = goals["refused"]
        .as_array()
        .expect("refused")
        .iter()
        .filter_map(|r| r["reason"].as_str())
        .collect();
    assert_eq!(reasons.len(), 2, "{reasons:?}");
    assert!(
        reasons[0].contains("frame 'odom' is unknown"),
        "{reasons:?}"
    );
    assert!(
        reasons[1].contains("another type, std_msgs/msg/String"),
        "{reasons:?}"
    );
    let mcap = e2e::recording(&id);
    let decisions: Vec<serde_json::Value> = e2e::recorded(&mcap, "/commander/decision")
        .into_iter()
        .filter(|d| d["source"] == ipc_types::command_source::FOXGLOVE)
        .collect();
    assert_eq!(decisions.len(), 1, "{decisions:?}");
    assert_eq!(decisions[0]["kind"], ipc_types::request_kind::GOTO);
    assert_eq!(decisions[0]["refusal"], ipc_types::refusal::NONE);
    let last = e2e::recorded(&mcap, "/plant/truth").pop().expect("truth");
    for i in 0..3 {
        let p = last["pos_g_m"][i].as_f64().expect("a position");
        assert!(
            (p - goal[i]).abs() < 0.05,
            "ended at {last} (goal {goal:?})"
        );
    }
    drop(lock);
}
