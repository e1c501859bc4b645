//! The Zenoh bridge, through the real binaries on the loopback: a recorder attached over
//! Zenoh records what the run's own recorder records (the same bytes, in sequence, without a
//! gap), and a sample with a type name or size the bridge does not know is refused and
//! counted, never published. A lockstep run whose `[bridge]` waits for its subscribers is
//! recorded over Zenoh complete: the same messages, topic by topic, as its own recording.

use e2e::{ChildGuard, free_port, recording, run_id, test_logs, wait_child};
use ipc_types::{Payload, Topic};
use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::Duration;
use zenoh::Wait;

const WATCHDOG: Duration = Duration::from_secs(120);

/// Every topic a flight publishes (not the recorder's own health; not the ground link's,
/// which these runs do not have).
fn all_topics() -> String {
    let mut v: Vec<String> = Topic::ALL
        .iter()
        .filter(|t| !t.is_ground_link())
        .map(|t| t.path())
        .collect();
    for s in ipc_types::ServiceId::ALL {
        if !matches!(
            s,
            ipc_types::ServiceId::Recorder | ipc_types::ServiceId::Mavlink
        ) {
            v.push(Topic::Health(s).path());
        }
    }
    v.join(",")
}

fn bridge(id: &str, args: &[&str]) -> ChildGuard {
    ChildGuard(
        Command::new(e2e::bin("bridge"))
            .args(["--run", id])
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("the bridge starts"),
    )
}

/// The bridge's report (its last stdout line) once it has ended with the run.
fn counts(mut b: ChildGuard) -> serde_json::Value {
    let st = wait_child(&mut b, WATCHDOG, "the bridge");
    assert!(st.success(), "the bridge: {st}");
    let mut out = String::new();
    use std::io::Read;
    b.0.stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut out)
        .expect("read");
    serde_json::from_str(out.lines().last().unwrap_or_default()).expect("the bridge's JSON")
}

/// Per topic: sequence number -> payload bytes (after the CDR header).
fn by_seq(bytes: &[u8]) -> BTreeMap<String, BTreeMap<u32, Vec<u8>>> {
    let mut out: BTreeMap<String, BTreeMap<u32, Vec<u8>>> = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).expect("MCAP") {
        let m = m.expect("a message");
        if m.channel.message_encoding == "cdr" {
            out.entry(m.channel.topic.clone())
                .or_default()
                .insert(m.sequence, m.data[4..].to_vec());
        }
    }
    out
}

#[test]
fn a_recorder_over_zenoh_records_what_the_run_records() {
    let _rt = e2e::realtime_lock();
    let id = run_id("zenoh-record");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut run = e2e::spawn_realtime_paper_a(&id);
    e2e::wait_flying(&id, Duration::from_millis(200));
    let b = bridge(&id, &["--export", &all_topics(), "--listen", &endpoint]);
    let remote = test_logs().join(format!("{id}-remote.mcap"));
    let mut rec = ChildGuard(
        Command::new(e2e::bin("recorder"))
            .args(["attach", "--zenoh", &endpoint, "--output"])
            .arg(&remote)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("recorder attach starts"),
    );
    wait_child(&mut run, WATCHDOG, "the run");
    let st = wait_child(&mut rec, WATCHDOG, "the remote recorder");
    assert!(st.success(), "recorder attach --zenoh: {st}");
    let carried = counts(b);
    let local = by_seq(&recording(&id));
    let far = by_seq(&std::fs::read(&remote).expect("the remote recording"));
    let truth = &far["/plant/truth"];
    assert!(truth.len() >= 1000, "{} truth messages", truth.len());
    // Every topic the run kept sending is carried: each with ten messages or more in the
    // run's own recording is in the remote one (a rare one, such as the events, may have
    // sent all it had before the bridge joined).
    for (topic, msgs) in &local {
        if msgs.len() >= 10 && topic != "/health/recorder" {
            assert!(
                far.contains_key(topic),
                "{topic}: never carried ({} sent)",
                msgs.len()
            );
        }
    }
    for (topic, msgs) in &far {
        let Some(here) = local.get(topic) else {
            panic!("{topic}: not in the run's own recording");
        };
        let (first, last) = match (msgs.keys().next(), msgs.keys().last()) {
            (Some(a), Some(b)) => (*a, *b),
            _ => continue,
        };
        // From the first message it got to the run's end, byte for byte. In realtime a
        // subscriber that falls behind loses messages rather than delay the run (the
        // bridge's too, its queues a second deep): once in CI, one IMU sample in 3966 on a
        // loaded machine. So at most one in a thousand may be missing here; the lockstep
        // test below holds every one.
        let span = last - first + 1;
        let missing = span - msgs.len() as u32;
        assert!(
            missing <= span / 1000,
            "{topic}: {missing} of {span} missing between {first} and {last}"
        );
        for (seq, payload) in msgs {
            assert_eq!(
                here.get(seq),
                Some(payload),
                "{topic} {seq}: not the run's bytes"
            );
        }
        assert_eq!(
            here.keys().last(),
            Some(&last),
            "{topic}: the remote recording ends early"
        );
    }
    assert!(
        carried
            .as_array()
            .expect("counts")
            .iter()
            .all(|c| c["refused"] == 0),
        "{carried}"
    );
    e2e::assert_no_resources(&id);
}

#[test]
fn a_lockstep_run_recorded_over_zenoh_equals_its_own_recording() {
    // Not beside the realtime runs of this file: they would lose messages to its load.
    let _rt = e2e::realtime_lock();
    let id = run_id("zenoh-lockstep");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let file = e2e::variant("paper-a.toml", &format!("{id}-bridge"), |t| {
        format!(
            "{t}\n[bridge]\nexport = [\"all\"]\nlisten = [\"{endpoint}\"]\nwait-for-subscribers = true\n"
        )
    });
    let logs = test_logs();
    let mut run = ChildGuard(
        Command::new(e2e::bin("launcher"))
            .args(["start", &file, "--json", "--run-id", &id, "--output-dir"])
            .arg(&logs)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("the launcher starts"),
    );
    let remote = logs.join(format!("{id}-remote.mcap"));
    // The run holds simulated time until this recorder has subscribed to every topic.
    std::thread::sleep(Duration::from_millis(500));
    let mut rec = ChildGuard(
        Command::new(e2e::bin("recorder"))
            .args(["attach", "--zenoh", &endpoint, "--run", &id, "--output"])
            .arg(&remote)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("recorder attach starts"),
    );
    let st = wait_child(&mut run, WATCHDOG, "the run");
    assert!(st.success(), "the run: {st}");
    let st = wait_child(&mut rec, WATCHDOG, "the remote recorder");
    assert!(st.success(), "recorder attach --zenoh: {st}");
    let mut local = by_seq(&recording(&id));
    // The bridge's own health is not exported.
    local.remove("/health/bridge");
    let far = by_seq(&std::fs::read(&remote).expect("the remote recording"));
    assert!(local["/plant/truth"].len() > 4000);
    let names =
        |m: &BTreeMap<String, BTreeMap<u32, Vec<u8>>>| m.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&far), names(&local));
    for (topic, msgs) in &local {
        assert_eq!(far[topic].len(), msgs.len(), "{topic}: the counts");
        assert!(&far[topic] == msgs, "{topic}: not the same messages");
    }
    e2e::assert_no_resources(&id);
}

#[test]
fn a_sample_of_an_unknown_type_or_size_is_refused_and_counted() {
    let _rt = e2e::realtime_lock();
    let id = run_id("zenoh-refuse");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut run = e2e::spawn_realtime_paper_a(&id);
    e2e::wait_flying(&id, Duration::from_millis(200));
    let b = bridge(&id, &["--import", "estimator/hops", "--listen", &endpoint]);
    let link = bridge::Link {
        listen: Vec::new(),
        connect: vec![endpoint.clone()],
    };
    let session = link.open().expect("a zenoh session");
    let key = bridge::key(&id, Topic::EstimatorHops);
    let publisher = session
        .declare_publisher(key.clone())
        .wait()
        .expect("a publisher");
    // Until the two sessions have met and the bridge's subscription has reached this one.
    let t0 = std::time::Instant::now();
    while !publisher
        .matching_status()
        .wait()
        .is_ok_and(|m| m.matching())
    {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the bridge never subscribed"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let hops = ipc_types::Hops::default();
    let good = bridge::Attachment::of(&hops);
    let put = |payload: Vec<u8>, attachment: Option<Vec<u8>>| {
        let mut p = publisher.put(payload);
        if let Some(a) = attachment {
            p = p.attachment(a);
        }
        p.wait().expect("put");
    };
    let mut unknown = good.clone();
    unknown.type_name = "fs.estimator.Hops.v9".into();
    put(hops.wire_bytes().to_vec(), Some(unknown.encode()));
    put(hops.wire_bytes()[..64].to_vec(), Some(good.encode()));
    put(hops.wire_bytes().to_vec(), None);
    for k in 0..3u64 {
        let m = ipc_types::Hops {
            header: ipc_types::Header {
                seq: k,
                ..Default::default()
            },
            ..hops
        };
        put(
            m.wire_bytes().to_vec(),
            Some(bridge::Attachment::of(&m).encode()),
        );
    }
    wait_child(&mut run, WATCHDOG, "the run");
    let c = counts(b);
    let hops_count = &c[0];
    assert_eq!(hops_count["topic"], "estimator/hops", "{c}");
    assert_eq!(hops_count["refused"], 3, "{c}");
    assert_eq!(hops_count["carried"], 3, "{c}");
    assert!(
        hops_count["first_refusal"]
            .as_str()
            .is_some_and(|r| r.contains("fs.estimator.Hops.v9")),
        "{c}"
    );
    // What was published is the three good samples, and the run's recorder has them.
    let recorded = by_seq(&recording(&id));
    let got = recorded.get("/estimator/hops").map_or(0, BTreeMap::len);
    assert_eq!(got, 3, "the run recorded {got} hops");
    drop(publisher);
    let _ = session.close().wait();
    e2e::assert_no_resources(&id);
}
