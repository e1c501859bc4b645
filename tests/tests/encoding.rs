//! The recording's encodings end to end: a CDR recording (each message's shared-memory bytes
//! after the encapsulation header) holds the values of the JSON recording of the same
//! lockstep run, read by an independent CDR implementation; the `truth_digest` recomputed
//! from either recording equals the summary's; the stock Python `mcap` reader with
//! `mcap-ros2-support` decodes the CDR recording from its message definitions alone.

use e2e::{run_id, start_json};
use ipc_types::{Payload, Plan, Topic, TopicVisitor};
use std::collections::BTreeMap;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(300);

/// A lockstep run of paper-a-sensors (every sensor, the guidance) recorded in `encoding`:
/// its summary and its recording.
fn recorded_run(tag: &str, encoding: &str) -> (serde_json::Value, Vec<u8>) {
    let id = run_id(&format!("enc-{tag}"));
    let j = start_json(
        "paper-a-sensors.toml",
        &id,
        &["--encoding", encoding],
        WATCHDOG,
    );
    assert_eq!(j["recording_complete"], true, "{j}");
    let file = j["recording"].as_str().expect("recording path").to_string();
    let bytes = std::fs::read(&file).expect("the recording");
    let _ = std::fs::remove_file(&file);
    (j, bytes)
}

/// Each topic's messages in publish order.
fn by_topic(bytes: &[u8]) -> BTreeMap<String, Vec<mcap::Message<'_>>> {
    let mut out: BTreeMap<String, Vec<mcap::Message>> = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).expect("an MCAP file") {
        let m = m.expect("a message");
        out.entry(m.channel.topic.clone()).or_default().push(m);
    }
    for v in out.values_mut() {
        v.sort_by_key(|m| m.sequence);
    }
    out
}

/// The digest of a recording's first `n` truth messages, as the launcher digests the
/// flight's (the recording goes on for the few ticks the plant ran while the run stopped).
fn truth_digest(topics: &BTreeMap<String, Vec<mcap::Message>>, n: usize) -> String {
    let mut d = runtime::digest::Fnv::default();
    let truth = &topics["/plant/truth"];
    assert!(
        truth.len() >= n,
        "{} truth messages recorded, {n} flown",
        truth.len()
    );
    for m in &truth[..n] {
        let t: ipc_types::Truth = recorder::read::decode(m).expect("a Truth");
        runtime::digest::feed_truth(&mut d, &t);
    }
    format!("{:016x}", d.finish())
}

/// Compares, topic by topic, the CDR recording's messages read by the `cdr` crate with the
/// JSON recording's read by serde_json, every field but the wall-clock ones.
struct Compare<'a> {
    cdr: &'a BTreeMap<String, Vec<mcap::Message<'a>>>,
    json: &'a BTreeMap<String, Vec<mcap::Message<'a>>>,
    /// Messages compared, per topic.
    compared: BTreeMap<String, usize>,
}

impl TopicVisitor for Compare<'_> {
    type Error = String;

    fn visit<T: Payload>(&mut self, topic: Topic) -> Result<(), String> {
        let name = format!("/{}", topic.path());
        let (a, b) = (self.cdr.get(&name), self.json.get(&name));
        let (Some(a), Some(b)) = (a, b) else {
            // Recorded in neither (no such topic in this vehicle's run) or a bug.
            return if a.is_some() != b.is_some() {
                Err(format!("{name} is in one recording only"))
            } else {
                Ok(())
            };
        };
        for m in a {
            assert_eq!(m.channel.message_encoding, "cdr", "{name}");
            let schema = m.channel.schema.as_ref().expect("a schema");
            assert_eq!(schema.encoding, "ros2msg", "{name}");
        }
        // Health carries wall times, step counts of wall-clock loops and process ids.
        if matches!(topic, Topic::Health(_)) {
            return Ok(());
        }
        // The same flight; each recording goes on for the ticks its plant ran while the run
        // stopped, a few more or fewer.
        let n = a.len().min(b.len());
        if n + 100 < a.len().max(b.len()) {
            return Err(format!(
                "{name}: {} CDR messages, {} JSON",
                a.len(),
                b.len()
            ));
        }
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            let mut x: T = cdr::deserialize(&x.data).map_err(|e| format!("{name} #{k}: {e}"))?;
            let mut y: T =
                serde_json::from_slice(&y.data).map_err(|e| format!("{name} #{k}: {e}"))?;
            for m in [&mut x, &mut y] {
                m.header_mut().wall_publish_ns = 0;
                if let Some(p) = (m as &mut dyn std::any::Any).downcast_mut::<Plan>() {
                    p.solve_ns = 0;
                }
            }
            if x.wire_bytes() != y.wire_bytes() {
                return Err(format!("{name} #{k}: CDR {x:?}\n  JSON {y:?}"));
            }
        }
        self.compared.insert(name, n);
        Ok(())
    }
}

#[test]
fn cdr_and_json_recordings_of_one_lockstep_run_hold_the_same_values() {
    // CDR is the default encoding: the suite's flight.
    let cdr_flight = e2e::flight("paper-a-sensors.toml", &[]);
    let jc = cdr_flight.json();
    assert_eq!(jc["recording_complete"], true, "{jc}");
    let cdr_bytes = cdr_flight.mcap();
    let (jj, json_bytes) = recorded_run("json", "json");
    assert_eq!(e2e::digest(&jc), e2e::digest(&jj), "lockstep: one flight");
    let (cdr, json) = (by_topic(&cdr_bytes), by_topic(&json_bytes));
    // The digest of the truth sequence recorded is the summary's.
    let n = |j: &serde_json::Value| j["truth_messages"].as_u64().expect("count") as usize;
    assert_eq!(truth_digest(&cdr, n(&jc)), e2e::digest(&jc));
    assert_eq!(truth_digest(&json, n(&jj)), e2e::digest(&jj));
    let mut c = Compare {
        cdr: &cdr,
        json: &json,
        compared: BTreeMap::new(),
    };
    ipc_types::visit_topics(&mut c).unwrap_or_else(|e| panic!("{e}"));
    assert!(c.compared["/plant/truth"] >= n(&jc), "{:?}", c.compared);
    for t in [
        "/plant/truth",
        "/plant/imu",
        "/estimator/state",
        "/controller/wrench",
        "/mixer/actuators",
        "/plant/esc",
        "/plant/mocap",
        "/plant/range",
        "/guidance/plan",
        "/launcher/control",
    ] {
        assert!(
            c.compared.get(t).is_some_and(|&n| n > 0),
            "{t}: {:?}",
            c.compared
        );
    }
    // The derived Foxglove views are JSON in both.
    assert_eq!(cdr["/tf"][0].channel.message_encoding, "json");
    // The CDR recording is the smaller.
    assert!(
        cdr_bytes.len() < json_bytes.len(),
        "{} >= {}",
        cdr_bytes.len(),
        json_bytes.len()
    );
}

#[test]
fn python_decodes_the_cdr_recording_from_its_schemas_alone() {
    let Some(py) = e2e::python_with(&["mcap", "mcap_ros2.decoder"]) else {
        return;
    };
    // The guided flight's topics, and the commander's setpoints of a flight that has them
    // (the guided one has none): each with messages, every one decoded the same.
    for (file, topics) in [
        (
            "paper-a-sensors.toml",
            &[
                "/plant/truth",
                "/estimator/state",
                "/mixer/actuators",
                "/guidance/plan",
            ][..],
        ),
        (
            "quad-plus-roll-step.toml",
            &["/commander/setpoint", "/commander/check"][..],
        ),
    ] {
        let f = e2e::flight(file, &[]);
        let bytes = f.mcap();
        let script = e2e::workspace().join("tests/python/decode_ros2.py");
        let out = std::process::Command::new(&py)
            .arg(&script)
            .arg(f.recording.as_ref().expect("recorded"))
            .args(topics)
            .output()
            .expect("python runs");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let mut from_python: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
        for line in String::from_utf8_lossy(&out.stdout).lines() {
            let v: serde_json::Value = serde_json::from_str(line).expect("a JSON line");
            from_python
                .entry(v["topic"].as_str().expect("topic").to_string())
                .or_default()
                .push(v["message"].clone());
        }
        for t in topics {
            let ours: Vec<serde_json::Value> = e2e::recorded(&bytes, t)
                .iter()
                .map(e2e::ros2_flat)
                .collect();
            let theirs = from_python.get(*t).cloned().unwrap_or_default();
            assert!(!ours.is_empty(), "{file}: {t}: nothing recorded");
            assert_eq!(theirs.len(), ours.len(), "{file}: {t}");
            for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
                assert_eq!(a, b, "{file}: {t} #{k}");
            }
        }
    }
}
