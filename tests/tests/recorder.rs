//! The MCAP recorder end to end: what it records reads back exactly; a SIGKILL of the
//! recorder leaves a readable file and the flight goes on; a truncated file is a clear error.

use e2e::{launcher, run_id, start_json, test_logs};
use std::time::{Duration, Instant};

const WATCHDOG: Duration = Duration::from_secs(300);

fn messages(bytes: &[u8]) -> Vec<mcap::Message<'_>> {
    mcap::MessageStream::new(bytes)
        .expect("an MCAP file")
        .map(|m| m.expect("a message"))
        .collect()
}

#[test]
fn a_recorded_run_reads_back_exactly() {
    let j = start_json("paper-b.toml", &run_id("rec"), &[], WATCHDOG);
    let file = j["recording"].as_str().expect("recording path").to_string();
    assert_eq!(j["recording_complete"], true, "{j}");
    assert_eq!(j["recording_gaps"], 0, "{j}");
    let bytes = std::fs::read(&file).expect("the recording");
    let summary = mcap::Summary::read(&bytes)
        .expect("valid")
        .expect("a summary");
    let topics: std::collections::BTreeSet<String> =
        summary.channels.values().map(|c| c.topic.clone()).collect();
    for t in [
        "/plant/truth",
        "/estimator/state",
        "/controller/wrench",
        "/mixer/actuators",
        "/commander/setpoint",
        "/launcher/control",
        "/health/plant",
        "/health/mixer",
        "/tf",
        "/rotors",
    ] {
        assert!(topics.contains(t), "{t} missing from {topics:?}");
    }
    // Every message the 1 kHz publishers sent is there: sequence numbers 0..n without a hole,
    // so the count equals the publisher's last sequence number + 1.
    let msgs = messages(&bytes);
    for topic in [
        "/plant/truth",
        "/estimator/state",
        "/controller/wrench",
        "/mixer/actuators",
    ] {
        let seqs: Vec<u32> = msgs
            .iter()
            .filter(|m| m.channel.topic == topic)
            .map(|m| m.sequence)
            .collect();
        assert!(seqs.len() > 900, "{topic}: {}", seqs.len());
        assert!(
            seqs.iter().enumerate().all(|(k, &s)| s as usize == k),
            "{topic}: a hole in the sequence"
        );
        assert_eq!(
            msgs.iter().filter(|m| m.channel.topic == topic).count(),
            *seqs.last().expect("some") as usize + 1
        );
        let ch = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .expect("channel");
        assert!(
            ch.metadata.contains_key("iceoryx2.type_name") && ch.schema.is_some(),
            "{topic}"
        );
    }
    // The payloads decode to the values sent: the truth sequence read back has the digest the
    // launcher computed from the messages it received over shared memory.
    let n = j["truth_messages"].as_u64().expect("count") as usize;
    let mut d = runtime::digest::Fnv::default();
    for m in msgs
        .iter()
        .filter(|m| m.channel.topic == "/plant/truth")
        .take(n)
    {
        let t: ipc_types::Truth = recorder::read::decode(m).expect("a Truth");
        runtime::digest::feed_truth(&mut d, &t);
    }
    assert_eq!(format!("{:016x}", d.finish()), e2e::digest(&j));
    // The scenario is attached, and inspect reads it all.
    let out = launcher(&["inspect", &file, "--json"], Duration::from_secs(60));
    assert_eq!(out.code, 0, "{}", out.stderr);
    let r = out.json();
    assert_eq!(r["complete"], true);
    assert_eq!(r["gaps"], 0);
    assert!(
        r["scenario"]
            .as_str()
            .expect("scenario")
            .contains("paper-b")
    );
    let _ = std::fs::remove_file(&file);
}

/// Size of the main recording of run `id` on disk (0 while it does not exist).
fn recorded_bytes(id: &str) -> u64 {
    std::fs::metadata(test_logs().join(format!("{id}.mcap"))).map_or(0, |m| m.len())
}

/// The recorder is killed once its first chunks are on disk (1.5 MB: at least two whole
/// chunks of about 0.6 MB compressed; the chunk being written is on disk too, without its
/// final length), early in a realtime flight (the flight has seconds left whatever the
/// machine's speed, so the kill always lands mid-flight).
#[test]
fn a_killed_recorder_leaves_a_readable_file_and_the_flight_goes_on() {
    let _rt = e2e::realtime_lock();
    let id = run_id("rec-kill");
    let file = test_logs().join(format!("{id}.mcap"));
    let killer = {
        let id = id.clone();
        std::thread::spawn(move || {
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(60) {
                if recorded_bytes(&id) > 1_500_000
                    && let Some(pid) = e2e::service_pid(&id, "recorder")
                {
                    // SAFETY: kill(2) of the recorder process found by its command line.
                    unsafe { libc::kill(pid, libc::SIGKILL) };
                    return true;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            false
        })
    };
    let j = start_json("paper-a.toml", &id, &["--mode", "realtime"], WATCHDOG);
    assert!(
        killer.join().expect("killer"),
        "the recorder was never killed"
    );
    // The flight did not notice: it reached the wayset and the launcher exited 0.
    assert_eq!(j["reached_wayset"], true, "{j}");
    assert_eq!(j["recording_complete"], false, "{j}");
    for s in ["plant", "estimator", "controller", "mixer", "guidance"] {
        assert_eq!(j["services"][s]["exit"], "ok", "{s}: {j}");
    }
    // Everything up to the last completed chunk reads back.
    let bytes = std::fs::read(&file).expect("the recording");
    let mut n = 0;
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        match m {
            Ok(_) => n += 1,
            Err(_) => break,
        }
    }
    assert!(n > 1000, "only {n} messages readable");
    let out = launcher(
        &["inspect", file.to_str().expect("utf-8")],
        Duration::from_secs(60),
    );
    assert_eq!(out.code, 2, "{}", out.stdout);
    assert!(
        out.stderr.contains("not a finished MCAP recording")
            && out.stderr.contains("messages readable"),
        "{}",
        out.stderr
    );
    let _ = std::fs::remove_file(&file);
}

#[test]
fn a_truncated_recording_is_a_clear_error() {
    let j = start_json("paper-b.toml", &run_id("rec-trunc"), &[], WATCHDOG);
    let file = j["recording"].as_str().expect("recording").to_string();
    let bytes = std::fs::read(&file).expect("the recording");
    let cut = test_logs().join(format!("{}-cut.mcap", run_id("rec-trunc")));
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let out = launcher(
        &["inspect", cut.to_str().expect("utf-8")],
        Duration::from_secs(60),
    );
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains("not a finished MCAP recording"),
        "{}",
        out.stderr
    );
    std::fs::write(&cut, b"not an mcap file at all").expect("write");
    let out = launcher(
        &["inspect", cut.to_str().expect("utf-8")],
        Duration::from_secs(60),
    );
    assert_eq!(out.code, 2);
    assert!(
        out.stderr.contains(cut.to_str().expect("utf-8")),
        "{}",
        out.stderr
    );
    let _ = std::fs::remove_file(&cut);
    let _ = std::fs::remove_file(&file);
}

/// Two recorders attach to a realtime flight once its own recorder has a chunk on disk
/// (the plant has flown a while, and seconds are left), record from then on to the end, and
/// agree with each other.
#[test]
fn attached_recorders_record_from_then_on_and_agree() {
    let rt = e2e::realtime_lock();
    let id = run_id("attach");
    let flight = {
        let id = id.clone();
        let mark = e2e::UnderLock::of(&rt);
        std::thread::spawn(move || {
            let _under = mark();
            start_json("paper-a.toml", &id, &["--mode", "realtime"], WATCHDOG)
        })
    };
    let t0 = Instant::now();
    // The header and schemas take ~3 kB; a chunk is ~100 times that.
    while !runtime::runs_present().contains(&id) || recorded_bytes(&id) < 20_000 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the run never appeared"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let files: Vec<std::path::PathBuf> = ["a", "b"]
        .iter()
        .map(|k| test_logs().join(format!("{id}-attach-{k}.mcap")))
        .collect();
    let children: Vec<e2e::ChildGuard> = files
        .iter()
        .map(|f| {
            e2e::ChildGuard(
                std::process::Command::new(e2e::bin("recorder"))
                    .args([
                        "attach",
                        "--run",
                        &id,
                        "--output",
                        f.to_str().expect("utf-8"),
                    ])
                    .spawn()
                    .expect("recorder attach"),
            )
        })
        .collect();
    let j = flight.join().expect("flight");
    assert_eq!(j["reached_wayset"], true, "{j}");
    let truth_sent = e2e::count(&j, "truth_messages") as u32;
    for mut c in children {
        let t0 = Instant::now();
        loop {
            if let Some(st) = c.0.try_wait().expect("wait") {
                assert!(st.success(), "recorder attach failed: {st}");
                break;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "recorder attach did not end with the run"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    let mut truth: Vec<std::collections::BTreeMap<u32, Vec<u8>>> = Vec::new();
    for f in &files {
        let bytes = std::fs::read(f).expect("attached recording");
        assert!(
            mcap::Summary::read(&bytes).expect("valid").is_some(),
            "{}: not finished",
            f.display()
        );
        let t: std::collections::BTreeMap<u32, Vec<u8>> = messages(&bytes)
            .into_iter()
            .filter(|m| m.channel.topic == "/plant/truth")
            .map(|m| (m.sequence, m.data.into_owned()))
            .collect();
        let first = *t.keys().next().expect("truth recorded");
        let last = *t.keys().last().expect("truth recorded");
        // From then on: it joined mid-run, and missed nothing after it joined.
        assert!(
            first > 0,
            "{}: recorded from the start, not from when it attached",
            f.display()
        );
        assert_eq!(
            t.len() as u32,
            last - first + 1,
            "{}: a hole after joining",
            f.display()
        );
        // ... to the end of the run.
        assert!(
            last + 1 >= truth_sent,
            "{}: recorded up to {last} of {truth_sent}",
            f.display()
        );
        truth.push(t);
        let _ = std::fs::remove_file(f);
    }
    // Two recorders in parallel got the same messages where both were attached: every one
    // from the later start to the end.
    let common: Vec<&u32> = truth[0]
        .keys()
        .filter(|k| truth[1].contains_key(k))
        .collect();
    let later = truth
        .iter()
        .map(|t| *t.keys().next().expect("some"))
        .max()
        .expect("two");
    let end = truth
        .iter()
        .map(|t| *t.keys().last().expect("some"))
        .min()
        .expect("two");
    assert_eq!(common.len() as u32, end - later + 1, "messages in common");
    assert!(common.len() > 1000, "{} messages in common", common.len());
    for k in common {
        assert_eq!(
            truth[0][k], truth[1][k],
            "truth {k} differs between the two recordings"
        );
    }
    // And each is the run's own recording from where it joined: the same bytes for every
    // message it has.
    let own_bytes = e2e::recording(&id);
    let own: std::collections::BTreeMap<u32, Vec<u8>> = messages(&own_bytes)
        .into_iter()
        .filter(|m| m.channel.topic == "/plant/truth")
        .map(|m| (m.sequence, m.data.into_owned()))
        .collect();
    // (It goes on for the few ticks the plant ran while the run stopped.)
    assert!(own.len() as u32 >= truth_sent, "the run's own recording");
    for t in &truth {
        for (k, bytes) in t {
            assert_eq!(
                own.get(k),
                Some(bytes),
                "truth {k}: not the run's own bytes"
            );
        }
    }
}
