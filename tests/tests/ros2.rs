//! The run on a ROS 2 graph of rmw_zenoh (`[bridge.ros2]`), seen and commanded by an
//! independent ROS 2 peer from the package registry: zenoh-ros2-sdk (rmw_zenoh's protocol in
//! pure Python, no ROS install), a client of the bridge's router. Its discovery lists the
//! run's topics with their ROS 2 types; what it decodes of odometry, IMU, /tf and /clock
//! equals the recording; its bad goals are refused, each with its reason, and its good one
//! is flown there.

use e2e::{recorded, run_id};
use serde_json::Value;
use std::collections::HashMap;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(120);

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("a number: {v}"))
}

/// The recording's messages of `topic` by their simulated time.
fn by_time(mcap: &[u8], topic: &str) -> HashMap<u64, Value> {
    recorded(mcap, topic)
        .into_iter()
        .map(|m| (m["header"]["sim_time_ns"].as_u64().expect("a time"), m))
        .collect()
}

#[test]
fn a_ros2_peer_sees_the_run_in_standard_types_and_flies_it_to_a_goal() {
    let Some(py) = e2e::python_with(&["zenoh_ros2_sdk", "rosbags"]) else {
        return;
    };
    let lock = e2e::realtime_lock();
    let id = run_id("ros2");
    let ns = format!("/fs_{}", id.replace('-', "_"));
    let port = e2e::free_port();
    let listen = format!("bridge.ros2.listen=[\"tcp/127.0.0.1:{port}\"]");
    let run = {
        let (id, listen) = (id.clone(), listen.clone());
        let mark = e2e::UnderLock::of(&lock);
        std::thread::spawn(move || {
            let _m = mark();
            e2e::start_json(
                "ros2-tilt-quad.toml",
                &id,
                &["--set", &listen, "--set", "end.time-limit-s=32"],
                WATCHDOG,
            )
        })
    };
    e2e::wait_flying(&id, Duration::from_secs(2));
    let goal = [1.0, 0.5, 1.2];
    let route = [[0.5, 0.0, 1.3], [0.0, -0.5, 1.0]];
    let out = std::process::Command::new(&py)
        .arg(e2e::workspace().join("tests/python/ros2_peer.py"))
        .args([port.to_string(), ns.clone(), "2".into(), "8".into()])
        .args(goal.map(|g| g.to_string()))
        .args(route.iter().flatten().map(|g| g.to_string()))
        .output()
        .expect("python runs");
    let summary = run.join().expect("the run");
    assert!(
        out.status.success(),
        "the ROS 2 peer failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let peer: Value = serde_json::from_slice(&out.stdout).expect("its JSON");
    assert_eq!(summary["failures"], serde_json::json!([]), "{summary}");
    // The graph, as `ros2 topic list -t` shows it.
    let topics = &peer["topics"];
    for (name, ty) in [
        (format!("{ns}/odom"), "nav_msgs/msg/Odometry"),
        (format!("{ns}/truth/odom"), "nav_msgs/msg/Odometry"),
        (format!("{ns}/pose"), "geometry_msgs/msg/PoseStamped"),
        (format!("{ns}/imu"), "sensor_msgs/msg/Imu"),
        (format!("{ns}/goal_pose"), "geometry_msgs/msg/PoseStamped"),
        (format!("{ns}/waypoints"), "nav_msgs/msg/Path"),
        ("/tf".into(), "tf2_msgs/msg/TFMessage"),
        ("/clock".into(), "rosgraph_msgs/msg/Clock"),
        ("/rosout".into(), "rcl_interfaces/msg/Log"),
    ] {
        assert_eq!(topics[&name], serde_json::json!([ty]), "{name}: {topics}");
    }
    // What it decoded equals the recording, message by message (by the header's stamp, the
    // simulated time).
    let mcap = e2e::recording(&id);
    let truth = by_time(&mcap, "/plant/truth");
    let est = by_time(&mcap, "/estimator/state");
    let imu = by_time(&mcap, "/plant/imu");
    let body = format!("{}/base_link", ns.trim_start_matches('/'));
    let check_odom = |key: &str, rec: &HashMap<u64, Value>, pos: &str| {
        let rows = peer[key].as_array().expect("rows");
        assert!(rows.len() > 1000, "{key}: {} messages in 2 s", rows.len());
        for r in rows {
            let m = &rec[&r[0].as_u64().expect("stamp")];
            assert_eq!(
                (r[1].as_str(), r[2].as_str()),
                (Some("map"), Some(body.as_str()))
            );
            for i in 0..3 {
                assert_eq!(f(&r[3 + i]), f(&m[pos][i]), "{key} position: {r} vs {m}");
            }
            // x, y, z, w against the stack's w, x, y, z.
            for (i, j) in [(6, 1), (7, 2), (8, 3), (9, 0)] {
                assert_eq!(f(&r[i]), f(&m["quat_gb"][j]), "{key} orientation: {r}");
            }
        }
    };
    check_odom("truth_odom", &truth, "pos_g_m");
    let est_pos: HashMap<u64, Value> = est
        .iter()
        .map(|(t, m)| {
            let mut m = m.clone();
            m["pos"] = serde_json::json!([m["x"][0], m["x"][1], m["x"][2]]);
            (*t, m)
        })
        .collect();
    check_odom("odom", &est_pos, "pos");
    let rows = peer["imu"].as_array().expect("imu");
    assert!(rows.len() > 1000, "{} IMU messages", rows.len());
    for r in rows {
        let m = &imu[&r[0].as_u64().expect("stamp")];
        for i in 0..3 {
            assert_eq!(f(&r[1 + i]), f(&m["gyro_radps"][i]), "{r} vs {m}");
            assert_eq!(f(&r[4 + i]), f(&m["accel_mps2"][i]), "{r} vs {m}");
        }
        assert_eq!(f(&r[7]), -1.0, "no orientation: its covariance[0] is -1");
    }
    for r in peer["tf"].as_array().expect("tf") {
        let m = &est_pos[&r[0].as_u64().expect("stamp")];
        assert_eq!(
            (r[1].as_str(), r[2].as_str()),
            (Some("map"), Some(body.as_str()))
        );
        for i in 0..3 {
            assert_eq!(f(&r[3 + i]), f(&m["pos"][i]), "{r}");
        }
    }
    // /clock: the plant's ticks, in order (in realtime a subscriber that cannot keep up
    // loses some: Zenoh drops a put to a congested link rather than hold the bridge).
    let clock: Vec<u64> = peer["clock"]
        .as_array()
        .expect("clock")
        .iter()
        .map(|c| c.as_u64().expect("ns"))
        .collect();
    assert!(clock.len() > 1000, "{} clock messages", clock.len());
    assert!(clock.windows(2).all(|w| w[1] > w[0]), "{clock:?}");
    assert!(clock.iter().all(|t| t % 1_000_000 == 0), "whole ticks");
    assert!(clock.iter().all(|t| truth.contains_key(t)));
    // The bad goals refused before the commander, each with its reason; the good one and
    // the path passed and accepted.
    let r = &summary["bridge"]["ros2"];
    let reasons: Vec<&str> = r["goals_refused"]
        .as_array()
        .expect("refusals")
        .iter()
        .filter_map(|g| g["reason"].as_str())
        .collect();
    assert_eq!(reasons.len(), 4, "{reasons:?}");
    for (i, says) in [
        "not finite",
        "above the ground",
        "frame 'odom' is unknown",
        "another type, std_msgs::msg::dds_::String_",
    ]
    .iter()
    .enumerate()
    {
        assert!(reasons[i].contains(says), "{i}: {reasons:?}");
    }
    assert_eq!(r["goals_passed"], 1 + route.len() as u64, "{r}");
    let decisions: Vec<(u64, u64)> = recorded(&mcap, "/commander/decision")
        .into_iter()
        .filter(|d| d["source"] == ipc_types::command_source::ROS2)
        .map(|d| {
            (
                d["kind"].as_u64().expect("kind"),
                d["refusal"].as_u64().expect("refusal"),
            )
        })
        .collect();
    use ipc_types::request_kind as K;
    let ok = |k: u32| (k as u64, ipc_types::refusal::NONE as u64);
    assert_eq!(
        decisions,
        vec![
            ok(K::GOTO),
            ok(K::MISSION_CLEAR),
            ok(K::MISSION_ITEM),
            ok(K::MISSION_ITEM),
            ok(K::MISSION_START)
        ],
        "the goal, then the path uploaded and started"
    );
    // The goal reached (held there before the path came), then the path flown: the vehicle
    // passes its first waypoint and ends on its last.
    let flown = recorded(&mcap, "/plant/truth");
    let near = |p: &[f64; 3], within: f64| {
        flown.iter().any(|m| {
            (0..3).all(|i| (m["pos_g_m"][i].as_f64().expect("a position") - p[i]).abs() < within)
        })
    };
    assert!(near(&goal, 0.05), "never at the goal {goal:?}");
    assert!(near(&route[0], 0.15), "never by the path's first waypoint");
    // Both items reached (the commander's word), the vehicle holding where it reached the
    // last, within the acceptance radius (0.15 m) of it.
    let reached = recorded(&mcap, "/commander/decision")
        .last()
        .map(|d| d["mission_reached"].as_u64().unwrap_or(0));
    assert_eq!(
        reached,
        Some(route.len() as u64),
        "the path's items reached"
    );
    let last = flown.last().expect("truth");
    let off: f64 = (0..3)
        .map(|i| (f(&last["pos_g_m"][i]) - route[1][i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        off < 0.16,
        "ended {off} m from the path's end {:?}: {last}",
        route[1]
    );
    // The graph's topics in the report, with what each published.
    let published: HashMap<String, u64> = r["topics"]
        .as_array()
        .expect("topics")
        .iter()
        .map(|t| {
            (
                t["name"].as_str().unwrap_or("").to_string(),
                t["count"].as_u64().unwrap_or(0),
            )
        })
        .collect();
    assert_eq!(published["/clock"], truth.len() as u64);
    assert_eq!(published[&format!("{ns}/odom")], est.len() as u64);
    drop(lock);
}

/// `rec` exported as a bag into `bag` (its views under `/quad1`), read by rosbags
/// (`tests/python/rosbag2_read.py`, with the message package's types when `package`): what
/// it read.
fn export_and_read(py: &str, rec: &std::path::Path, bag: &std::path::Path, package: bool) -> Value {
    let _ = std::fs::remove_dir_all(bag);
    let (rec, dir) = (rec.to_str().expect("utf-8"), bag.to_str().expect("utf-8"));
    let out = e2e::launcher(
        &["export", rec, "--rosbag2", dir, "--namespace", "/quad1"],
        WATCHDOG,
    );
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    let mut cmd = std::process::Command::new(py);
    cmd.arg(e2e::workspace().join("tests/python/rosbag2_read.py"))
        .arg(bag);
    if package {
        cmd.arg(e2e::workspace().join("ros2/flightstack"));
    }
    let read = cmd.output().expect("python runs");
    assert!(
        read.status.success(),
        "{}",
        String::from_utf8_lossy(&read.stderr)
    );
    serde_json::from_slice(&read.stdout).expect("its JSON")
}

/// `launcher export --rosbag2`: a lockstep flight as a ROS 2 bag that the `rosbags` package
/// reads whole: every message of every topic decoded, each recorded topic's count equal to
/// `launcher inspect`'s, each standard view's equal to its source's, every type's hash as
/// rosbags computes it from the bag's definitions equal to the one the bag names, and the
/// views' values the recording's.
#[test]
fn an_exported_bag_is_read_whole_by_rosbags() {
    let Some(py) = e2e::python_with(&["rosbags"]) else {
        return;
    };
    let f = e2e::flight("paper-a.toml", &[]);
    let mcap = f.recording.expect("recorded");
    let rec = mcap.to_str().expect("utf-8");
    let bag = e2e::test_logs().join(format!("{}-bag", run_id("export")));
    let r = export_and_read(&py, &mcap, &bag, true);
    let again = e2e::launcher(
        &["export", rec, "--rosbag2", bag.to_str().expect("utf-8")],
        WATCHDOG,
    );
    assert_eq!(
        again.code, 2,
        "an existing directory is refused: {}",
        again.stderr
    );
    let inspect = e2e::launcher(&["inspect", rec, "--json"], WATCHDOG).json();
    let count = |t: &str| r["counts"][t].as_u64().unwrap_or(0);
    // Every topic's messages all decoded, as many as the metadata lists.
    for (topic, n) in r["listed"].as_object().expect("listed") {
        assert_eq!(Some(count(topic)), n.as_u64(), "{topic}");
    }
    // The recording's CDR topics, as many as inspect counts.
    let mut cdr = 0;
    for t in inspect["topics"].as_array().expect("topics") {
        let topic = t["topic"].as_str().expect("topic");
        if !t["schema"]
            .as_str()
            .is_some_and(|s| s.starts_with("flightstack/msg/"))
        {
            continue;
        }
        cdr += 1;
        assert_eq!(Some(count(topic)), t["messages"].as_u64(), "{topic}");
    }
    assert!(cdr > 15, "{cdr} CDR topics");
    // The views, one per message of their source.
    let n = |topic: &str| {
        inspect["topics"]
            .as_array()
            .expect("topics")
            .iter()
            .find(|t| t["topic"] == topic)
            .and_then(|t| t["messages"].as_u64())
            .unwrap_or_else(|| panic!("{topic} in {inspect}"))
    };
    for (view, source, ty) in [
        ("/quad1/odom", "/estimator/state", "nav_msgs/msg/Odometry"),
        ("/quad1/truth/odom", "/plant/truth", "nav_msgs/msg/Odometry"),
        (
            "/quad1/pose",
            "/estimator/state",
            "geometry_msgs/msg/PoseStamped",
        ),
        ("/quad1/imu", "/plant/imu", "sensor_msgs/msg/Imu"),
        ("/tf", "/estimator/state", "tf2_msgs/msg/TFMessage"),
        ("/clock", "/plant/truth", "rosgraph_msgs/msg/Clock"),
        ("/quad1/plan", "/guidance/plan", "nav_msgs/msg/Path"),
    ] {
        assert_eq!(count(view), n(source), "{view}");
        assert_eq!(r["types"][view], ty, "{view}");
    }
    for (topic, h) in r["hashes"].as_object().expect("hashes") {
        assert_eq!(h[0], h[1], "{topic}: rosbags' hash, the bag's");
        assert!(
            h[0].as_str().is_some_and(|s| s.starts_with("RIHS01_")),
            "{topic}: {h}"
        );
    }
    // The values: the last tick's.
    let bytes = std::fs::read(&mcap).expect("the recording");
    let truth = recorded(&bytes, "/plant/truth");
    let last = truth.last().expect("truth");
    assert_eq!(r["last"]["/clock"], last["header"]["sim_time_ns"]);
    assert_eq!(r["last"]["/quad1/truth/odom"], last["pos_g_m"]);
    assert!(
        r["counts"].get("/quad1/reference").is_none(),
        "paper-a flies no reference"
    );

    // The quad-X's reference as a path: out on the first tick and once a second of
    // simulated time after, each the scenario's whole circle (centre-m = [0, 0, 1],
    // radius-m = 1.8 in quadx-circle.toml), its poses 50 ms apart.
    let q = e2e::flight("quadx-circle.toml", &[]);
    let qmcap = q.recording.expect("recorded");
    let qbag = e2e::test_logs().join(format!("{}-bag", run_id("export-quadx")));
    let r = export_and_read(&py, &qmcap, &qbag, false);
    let qbytes = std::fs::read(&qmcap).expect("the recording");
    let ticks = recorded(&qbytes, "/plant/truth");
    let end_ns = ticks.last().expect("truth")["header"]["sim_time_ns"]
        .as_u64()
        .expect("ns");
    assert_eq!(r["types"]["/quad1/reference"], "nav_msgs/msg/Path");
    assert_eq!(
        r["counts"]["/quad1/reference"].as_u64(),
        Some(end_ns / 1_000_000_000 + 1),
        "once a second to {end_ns} ns"
    );
    let path = &r["last"]["/quad1/reference"];
    // start-s = 1 before the circle, 10 loops at 4 m/s of a 1.8 m circle, two 2 s ramps.
    let duration_s = 1.0 + 10.0 * std::f64::consts::TAU * 1.8 / 4.0 + 2.0 * 2.0;
    let poses = path[0].as_u64().expect("poses");
    assert_eq!(poses, (duration_s / 0.05).ceil() as u64 + 1, "{path}");
    for end in path[1].as_array().expect("its ends") {
        let p: Vec<f64> = end
            .as_array()
            .expect("xyz")
            .iter()
            .map(|v| v.as_f64().expect("a number"))
            .collect();
        assert!(
            (p[0].hypot(p[1]) - 1.8).abs() < 1e-9 && (p[2] - 1.0).abs() < 1e-12,
            "{p:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&qbag);
}

/// In lockstep, `/clock` advances with the plant's tick, and a ROS 2 node that follows
/// simulated time sees every tick, each once, in order: simulated time starts once `/clock`
/// has a subscriber (`wait-for-subscribers`), and a put waits for a slow one (the Python
/// node decodes every message) rather than drop it.
#[test]
fn in_lockstep_a_node_that_follows_sim_time_sees_every_tick_in_order() {
    let Some(py) = e2e::python_with(&["zenoh_ros2_sdk", "rosbags"]) else {
        return;
    };
    let id = run_id("ros2-lockstep");
    let ns = format!("/fs_{}", id.replace('-', "_"));
    let port = e2e::free_port();
    let file = e2e::variant("paper-a.toml", &format!("{id}-scenario"), |t| {
        format!(
            "{t}\n[bridge.ros2]\nlisten = [\"tcp/127.0.0.1:{port}\"]\nwait-for-subscribers = true\n"
        )
    });
    // The run (it waits for the node), then the node (it waits for the run's router).
    let run = {
        let (file, id) = (file.clone(), id.clone());
        std::thread::spawn(move || e2e::start_json(&file, &id, &[], WATCHDOG))
    };
    let mut node = e2e::ChildGuard(
        std::process::Command::new(&py)
            .arg(e2e::workspace().join("tests/python/ros2_follow.py"))
            .args([port.to_string(), ns])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .expect("python runs"),
    );
    // Its answer read as it comes (more than a pipe holds).
    let mut stdout = node.0.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut text).expect("its output");
        text
    });
    let st = e2e::wait_child(&mut node, Duration::from_secs(90), "the ROS 2 node");
    let summary = run.join().expect("the run");
    let text = reader.join().expect("read");
    assert!(st.success(), "the ROS 2 node failed: {st}");
    assert_eq!(summary["failures"], serde_json::json!([]), "{summary}");
    let got: Value = serde_json::from_str(&text).expect("its JSON");
    let mcap = e2e::recording(&id);
    let ticks: Vec<u64> = recorded(&mcap, "/plant/truth")
        .iter()
        .map(|m| m["header"]["sim_time_ns"].as_u64().expect("a time"))
        .collect();
    let stamps = |k: &str| -> Vec<u64> {
        got[k]
            .as_array()
            .expect("a list")
            .iter()
            .map(|v| v.as_u64().expect("ns"))
            .collect()
    };
    assert!(ticks.len() > 3000, "{} ticks", ticks.len());
    assert_eq!(
        stamps("clock"),
        ticks,
        "/clock: every tick of the plant, once, in order"
    );
    assert_eq!(
        stamps("odom"),
        ticks,
        "the truth's odometry: every tick, in order"
    );
}

/// `ros2/flightstack/` is what `launcher ros2-package` generates from `ipc-types`: every file
/// the same, no other message file.
#[test]
fn the_checked_in_ros2_package_is_the_generated_one() {
    let files = recorder::ros2pkg::files().expect("the package");
    let dir = e2e::workspace().join("ros2/flightstack");
    let stale = "out of date: ./target/release/launcher ros2-package";
    for (path, text) in &files {
        let on_disk = std::fs::read_to_string(dir.join(path)).unwrap_or_default();
        assert!(on_disk == *text, "ros2/flightstack/{path} is {stale}");
    }
    let mut there: Vec<String> = std::fs::read_dir(dir.join("msg"))
        .expect("ros2/flightstack/msg")
        .filter_map(|e| e.ok())
        .map(|e| format!("msg/{}", e.file_name().to_string_lossy()))
        .collect();
    there.sort();
    let mut want: Vec<String> = files
        .iter()
        .map(|f| f.0.clone())
        .filter(|p| p.starts_with("msg/"))
        .collect();
    want.sort();
    assert_eq!(there, want, "ros2/flightstack/msg is {stale}");
}

/// The stack's own types' hashes, computed from their definitions, do not change from one
/// build to the next (a change of a wire type changes them, and its version with them).
#[test]
fn own_types_hashes_are_stable() {
    let hash = |m: recorder::schema::Ros2Msg| {
        let defs = bridge::ros2::msg::defs_of_ros2msg(&m.name, &m.text);
        bridge::ros2::msg::type_hash(&defs, &m.name).expect("a hash")
    };
    let truth = hash(recorder::schema::ros2msg_of::<ipc_types::Truth>().expect("Truth"));
    let header = hash(recorder::schema::ros2msg_of::<ipc_types::Header>().expect("Header"));
    // Pinned from this tree (rosbags computes the same from ros2/flightstack/msg).
    assert_eq!(
        truth,
        "RIHS01_125613af68934446e653f7454be6ca03e659abe017f0a146c24fe5322707837d"
    );
    assert_eq!(
        header,
        "RIHS01_4d54f5ce985af5e63e757e99df4710949e17e32167e0f730c0b308c318a54003"
    );
}
