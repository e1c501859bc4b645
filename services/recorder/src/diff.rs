//! Two recordings of one flight compared message by message: the determinism contract (two
//! lockstep runs of a scenario record the same payloads on every topic) and the verdict of a
//! replay (the replayed services' outputs against the recorded ones).
//!
//! - The k-th message of a topic in one file is compared with the k-th of the same topic in
//!   the other, whatever the files' interleaving of topics (the recorder drains topic by
//!   topic, so two files of one flight interleave differently).
//! - A wire type's messages are decoded into the type (either encoding; a type this build
//!   does not know is an error, not a difference) and compared byte for byte, after the
//!   fields that measure wall-clock time are zeroed ([`without_wall_clock`]). The derived
//!   JSON channels (`/tf`, `/rotors`) are compared as JSON.
//! - The first difference of each topic is kept (index, sequence number, simulated time,
//!   field, both values), and from it on, per numeric field, the largest and the RMS
//!   difference over the topic's messages.

use crate::read::{DecodeError, decode_data, type_name};
use ipc_types::{Health, Payload, Plan, Topic, TopicVisitor};
use serde::Serialize;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap, VecDeque};

/// Why two recordings could not be compared.
#[derive(Debug, thiserror::Error)]
pub enum DiffError {
    /// A file is not a readable MCAP recording (truncated, corrupt).
    #[error("{file}: {reason}")]
    File {
        /// The file as given.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// A message could not be decoded.
    #[error("{file}: {source}")]
    Decode {
        /// The file as given.
        file: String,
        /// The decoding error.
        source: DecodeError,
    },
}

/// The first difference on a topic.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Divergence {
    /// The topic (`/mixer/actuators`).
    pub topic: String,
    /// The message's index on the topic (0: its first).
    pub index: u64,
    /// Its publisher's sequence number (file a's).
    pub seq: u64,
    /// Its simulated time (ns; file a's).
    pub sim_time_ns: u64,
    /// The field (`spin_radps[2]`, `header.seq`), or `(message count)` when one file has
    /// fewer messages on the topic, or `(topic)` when one has none.
    pub field: String,
    /// File a's value.
    pub a: Value,
    /// File b's value.
    pub b: Value,
}

impl Divergence {
    /// One line: where, which field, and each file's value (`names` label them).
    pub fn describe(&self, names: (&str, &str)) -> String {
        format!(
            "{} message {} (seq {}, t = {:.3} s), {}: {} ({}), {} ({})",
            self.topic,
            self.index,
            self.seq,
            self.sim_time_ns as f64 * 1e-9,
            self.field,
            self.a,
            names.0,
            self.b,
            names.1
        )
    }
}

/// How far a numeric field is off, from its topic's first difference on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldDeviation {
    /// The field.
    pub field: String,
    /// The largest absolute difference.
    pub largest: f64,
    /// The RMS difference over the topic's messages from its first difference on.
    pub rms: f64,
}

impl std::fmt::Display for FieldDeviation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: largest {:.6e}, RMS {:.6e}",
            self.field, self.largest, self.rms
        )
    }
}

/// One topic's comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicDiff {
    /// The topic.
    pub topic: String,
    /// Messages in file a.
    pub a_messages: u64,
    /// Messages in file b.
    pub b_messages: u64,
    /// Pairs that differ.
    pub differing: u64,
    /// The first difference, if any.
    pub first: Option<Divergence>,
    /// The numeric fields that differ, largest first.
    pub deviations: Vec<FieldDeviation>,
}

/// The comparison of two recordings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Every topic compared has the same messages in both files.
    pub identical: bool,
    /// Message pairs compared.
    pub compared: u64,
    /// The earliest difference (in simulated time) over every topic.
    pub first: Option<Divergence>,
    /// Per topic, in name order.
    pub topics: Vec<TopicDiff>,
}

/// `m` without what measures wall-clock time, which no two runs share: every header's
/// publish stamp, a health report's pid and step times, a plan's solve time.
pub fn without_wall_clock<T: Payload>(mut m: T) -> T {
    m.header_mut().wall_publish_ns = 0;
    let any: &mut dyn std::any::Any = &mut m;
    if let Some(h) = any.downcast_mut::<Health>() {
        h.pid = 0;
        h.step_wall_ns_total = 0;
        h.step_wall_ns_max = 0;
    } else if let Some(p) = any.downcast_mut::<Plan>() {
        p.solve_ns = 0;
    }
    m
}

/// One message of a file: its topic's channel encoding and type, its bytes.
struct Msg<'a> {
    seq: u32,
    log_time: u64,
    encoding: String,
    type_name: Option<String>,
    data: std::borrow::Cow<'a, [u8]>,
}

/// Two messages of one wire type, compared: `None` when equal (after
/// [`without_wall_clock`]), else both as JSON.
type Comparer = fn(&str, &Msg, &Msg) -> Result<Option<(Value, Value, u64)>, DecodeError>;

fn compare_as<T: Payload>(
    topic: &str,
    a: &Msg,
    b: &Msg,
) -> Result<Option<(Value, Value, u64)>, DecodeError> {
    let x = without_wall_clock(decode_data::<T>(topic, &a.encoding, &a.data)?);
    let y = without_wall_clock(decode_data::<T>(topic, &b.encoding, &b.data)?);
    if x.wire_bytes() == y.wire_bytes() {
        return Ok(None);
    }
    let json = |v: &T| serde_json::to_value(v).unwrap_or(Value::Null);
    Ok(Some((json(&x), json(&y), x.header().sim_time_ns)))
}

/// The comparer of each wire type this build knows, by type name.
fn comparers() -> HashMap<&'static str, Comparer> {
    struct Table(HashMap<&'static str, Comparer>);
    impl TopicVisitor for Table {
        type Error = std::convert::Infallible;
        fn visit<T: Payload>(&mut self, _: Topic) -> Result<(), Self::Error> {
            self.0.insert(T::wire_name(), compare_as::<T>);
            Ok(())
        }
    }
    let mut t = Table(HashMap::new());
    let Ok(()) = ipc_types::visit_topics(&mut t);
    t.0
}

/// The leaves of `v` with their paths (`a.b[2]`), in order.
fn leaves(v: &Value, path: &str, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                leaves(x, &p, out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                leaves(x, &format!("{path}[{i}]"), out);
            }
        }
        leaf => out.push((path.to_string(), leaf.clone())),
    }
}

/// A topic's comparison as it goes: the messages of one file not yet met by the other's.
#[derive(Default)]
struct TopicState<'a> {
    a: VecDeque<(u64, Msg<'a>)>,
    b: VecDeque<(u64, Msg<'a>)>,
    a_count: u64,
    b_count: u64,
    differing: u64,
    first: Option<Divergence>,
    /// Pairs compared from the first difference on.
    since_first: u64,
    /// Per field: largest, sum of squares.
    dev: BTreeMap<String, (f64, f64)>,
}

/// Reads a whole recording's messages (they borrow `bytes`).
fn messages<'a>(
    file: &str,
    bytes: &'a [u8],
) -> Result<impl Iterator<Item = Result<(String, Msg<'a>), DiffError>> + 'a, DiffError> {
    let file = file.to_string();
    let stream = mcap::MessageStream::new(bytes).map_err(|e| DiffError::File {
        file: file.clone(),
        reason: format!("not an MCAP recording: {e}"),
    })?;
    Ok(stream.map(move |m| {
        let m = m.map_err(|e| DiffError::File {
            file: file.clone(),
            reason: format!("unreadable (truncated or corrupt): {e}"),
        })?;
        Ok((
            m.channel.topic.clone(),
            Msg {
                seq: m.sequence,
                log_time: m.log_time,
                encoding: m.channel.message_encoding.clone(),
                type_name: type_name(&m.channel).map(str::to_string),
                data: m.data,
            },
        ))
    }))
}

/// Compares recordings `a` and `b` (their bytes; `names` for errors) on the topics `keep`
/// accepts.
pub fn compare<'a>(
    a: &'a [u8],
    b: &'a [u8],
    names: (&str, &str),
    keep: &dyn Fn(&str) -> bool,
) -> Result<Report, DiffError> {
    let table = comparers();
    let mut topics: BTreeMap<String, TopicState<'a>> = BTreeMap::new();
    let mut streams = [messages(names.0, a)?, messages(names.1, b)?];
    let mut done = [false, false];
    let mut compared = 0;
    while !(done[0] && done[1]) {
        for side in 0..2 {
            if done[side] {
                continue;
            }
            let Some(next) = streams[side].next() else {
                done[side] = true;
                continue;
            };
            let (topic, msg) = next?;
            if !keep(&topic) {
                continue;
            }
            let st = topics.entry(topic.clone()).or_default();
            let (queue, count) = match side {
                0 => (&mut st.a, &mut st.a_count),
                _ => (&mut st.b, &mut st.b_count),
            };
            queue.push_back((*count, msg));
            *count += 1;
            while let (Some(_), Some(_)) = (st.a.front(), st.b.front()) {
                let (Some((k, x)), Some((_, y))) = (st.a.pop_front(), st.b.pop_front()) else {
                    break;
                };
                compared += 1;
                pair(&table, &topic, k, &x, &y, st, names)?;
            }
        }
    }
    let mut out = Vec::new();
    for (topic, mut st) in topics {
        if st.first.is_none() && st.a_count != st.b_count {
            let (index, seq, t) = match (st.a.front(), st.b.front()) {
                (Some((k, m)), _) | (None, Some((k, m))) => (*k, u64::from(m.seq), m.log_time),
                (None, None) => (st.a_count.min(st.b_count), 0, 0),
            };
            st.first = Some(Divergence {
                topic: topic.clone(),
                index,
                seq,
                sim_time_ns: t,
                field: if st.a_count == 0 || st.b_count == 0 {
                    "(topic)".into()
                } else {
                    "(message count)".into()
                },
                a: st.a_count.into(),
                b: st.b_count.into(),
            });
        }
        let n = st.since_first.max(1) as f64;
        let mut deviations: Vec<FieldDeviation> = st
            .dev
            .into_iter()
            .map(|(field, (largest, sq))| FieldDeviation {
                field,
                largest,
                rms: (sq / n).sqrt(),
            })
            .collect();
        deviations.sort_by(|x, y| y.largest.total_cmp(&x.largest));
        out.push(TopicDiff {
            topic,
            a_messages: st.a_count,
            b_messages: st.b_count,
            differing: st.differing,
            first: st.first,
            deviations,
        });
    }
    let first = out
        .iter()
        .filter_map(|t| t.first.clone())
        .min_by_key(|d| (d.sim_time_ns, d.topic.clone()));
    Ok(Report {
        identical: first.is_none(),
        compared,
        first,
        topics: out,
    })
}

/// Compares the `index`-th messages `x` (file a) and `y` (file b) of `topic`.
fn pair(
    table: &HashMap<&'static str, Comparer>,
    topic: &str,
    index: u64,
    x: &Msg,
    y: &Msg,
    st: &mut TopicState<'_>,
    names: (&str, &str),
) -> Result<(), DiffError> {
    let decode = |file: &str, e: DecodeError| DiffError::Decode {
        file: file.into(),
        source: e,
    };
    let differ = match (&x.type_name, &y.type_name) {
        (Some(tx), Some(ty)) if tx != ty => Some((
            serde_json::json!({ "(type)": tx }),
            serde_json::json!({ "(type)": ty }),
            x.log_time,
        )),
        (Some(t), Some(_)) => {
            let Some(cmp) = table.get(t.as_str()) else {
                return Err(decode(
                    names.0,
                    DecodeError::Malformed {
                        topic: topic.into(),
                        reason: format!("type '{t}' is not one this build knows"),
                    },
                ));
            };
            // Which file a decoding error is in: try each side alone when the pair fails.
            match cmp(topic, x, y) {
                Ok(d) => d,
                Err(e) => {
                    let side = if cmp(topic, x, x).is_err() {
                        names.0
                    } else {
                        names.1
                    };
                    return Err(decode(side, e));
                }
            }
        }
        _ => {
            let json = |file: &str, m: &Msg| {
                serde_json::from_slice::<Value>(&m.data).map_err(|e| {
                    decode(
                        file,
                        DecodeError::Malformed {
                            topic: topic.into(),
                            reason: format!("JSON: {e}"),
                        },
                    )
                })
            };
            let (va, vb) = (json(names.0, x)?, json(names.1, y)?);
            (va != vb).then_some((va, vb, x.log_time))
        }
    };
    if st.first.is_some() {
        st.since_first += 1;
    }
    let Some((va, vb, t)) = differ else {
        return Ok(());
    };
    st.differing += 1;
    let (mut la, mut lb) = (Vec::new(), Vec::new());
    leaves(&va, "", &mut la);
    leaves(&vb, "", &mut lb);
    if st.first.is_none() {
        st.since_first = 1;
        let (field, a, b) = la
            .iter()
            .zip(&lb)
            .find(|(p, q)| p != q)
            .map(|((f, a), (_, b))| (f.clone(), a.clone(), b.clone()))
            .unwrap_or_else(|| ("(shape)".into(), va.clone(), vb.clone()));
        st.first = Some(Divergence {
            topic: topic.into(),
            index,
            seq: u64::from(x.seq),
            sim_time_ns: t,
            field,
            a,
            b,
        });
    }
    for ((f, a), (_, b)) in la.iter().zip(&lb) {
        if let (Some(p), Some(q)) = (a.as_f64(), b.as_f64())
            && p.to_bits() != q.to_bits()
        {
            let d = (p - q).abs();
            let e = st.dev.entry(f.clone()).or_insert((0.0, 0.0));
            e.0 = e.0.max(d);
            e.1 += d * d;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::Encoding;
    use crate::sink::{Schema, Sink};
    use ipc_types::{Actuators, Imu};

    /// A recording of `imus` then `acts` (each its own channel) in `encoding`, as bytes.
    fn file(tag: &str, encoding: Encoding, imus: &[Imu], acts: &[Actuators]) -> Vec<u8> {
        // One file per call: the tests run in parallel.
        static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let path =
            std::env::temp_dir().join(format!("fs-diff-{}-{n}-{tag}.mcap", std::process::id()));
        let mut s = Sink::create(&path, true, &BTreeMap::new()).expect("create");
        fn channel<T: Payload>(s: &mut Sink, topic: &str, encoding: Encoding) -> usize {
            let meta =
                BTreeMap::from([("iceoryx2.type_name".to_string(), T::wire_name().to_string())]);
            let json = crate::schema::schema_of::<T>(T::wire_name());
            let msg = crate::schema::ros2msg_of::<T>().expect("definition");
            let schema = match encoding {
                Encoding::Cdr => Schema::Cdr(&msg),
                Encoding::Json => Schema::Json {
                    name: T::wire_name(),
                    schema: &json,
                },
            };
            s.add_channel(topic, schema, meta).expect("channel")
        }
        fn put<T: Payload>(s: &mut Sink, ch: usize, encoding: Encoding, m: &T) {
            let h = *m.header();
            match encoding {
                Encoding::Cdr => s.write_cdr(ch, h.seq, h.sim_time_ns, m.wire_bytes()),
                Encoding::Json => s.write(ch, h.seq, h.sim_time_ns, m),
            }
            .expect("write");
        }
        let (ci, ca) = (
            channel::<Imu>(&mut s, "/plant/imu", encoding),
            channel::<Actuators>(&mut s, "/mixer/actuators", encoding),
        );
        // Interleaved differently from file to file: the recorder drains topic by topic.
        match tag.len() % 2 {
            0 => {
                imus.iter().for_each(|m| put(&mut s, ci, encoding, m));
                acts.iter().for_each(|m| put(&mut s, ca, encoding, m));
            }
            _ => {
                acts.iter().for_each(|m| put(&mut s, ca, encoding, m));
                imus.iter().for_each(|m| put(&mut s, ci, encoding, m));
            }
        }
        s.finish().expect("finish");
        let bytes = std::fs::read(&path).expect("read");
        let _ = std::fs::remove_file(&path);
        bytes
    }

    fn flight(n: u64) -> (Vec<Imu>, Vec<Actuators>) {
        let stamp = |k: u64, wall: u64| ipc_types::Header {
            seq: k,
            sim_time_ns: k * 1_000_000,
            source_sim_time_ns: k * 1_000_000,
            wall_publish_ns: wall,
        };
        let imus = (0..n)
            .map(|k| Imu {
                header: stamp(k, 17 + k),
                gyro_radps: [k as f64 * 0.1, 0.0, -1.0],
                ..Imu::default()
            })
            .collect();
        let acts = (0..n)
            .map(|k| Actuators {
                header: stamp(k, 90 + 3 * k),
                spin_radps: [400.0 + k as f64; 4],
                ..Actuators::default()
            })
            .collect();
        (imus, acts)
    }

    fn all(_: &str) -> bool {
        true
    }

    /// The same messages, published at other wall times, interleaved otherwise and in the
    /// other encoding: identical.
    #[test]
    fn the_same_flight_is_identical_across_wall_times_interleavings_and_encodings() {
        let (i, a) = flight(50);
        let x = file("a", Encoding::Cdr, &i, &a);
        let (mut i2, mut a2) = flight(50);
        i2.iter_mut()
            .for_each(|m| m.header.wall_publish_ns += 12345);
        a2.iter_mut().for_each(|m| m.header.wall_publish_ns *= 7);
        let y = file("bb", Encoding::Json, &i2, &a2);
        let r = compare(&x, &y, ("x", "y"), &all).expect("compare");
        assert!(r.identical, "{r:#?}");
        assert_eq!(r.compared, 100);
        assert_eq!(r.topics.len(), 2);
    }

    /// One motor speed changed from message 20 on, by 0.5 rad/s and then 1.5: the first
    /// difference names the topic, index, time and field with both values; the deviation is
    /// the largest and the RMS over messages 20-49 (worked by hand).
    #[test]
    fn a_changed_field_is_named_with_its_first_tick_and_deviation() {
        let (i, a) = flight(50);
        let x = file("a", Encoding::Cdr, &i, &a);
        let mut a2 = a.clone();
        for (k, m) in a2.iter_mut().enumerate().skip(20) {
            m.spin_radps[2] += if k < 40 { 0.5 } else { 1.5 };
        }
        let y = file("b", Encoding::Cdr, &i, &a2);
        let r = compare(&x, &y, ("x", "y"), &all).expect("compare");
        assert!(!r.identical);
        let d = r.first.clone().expect("a difference");
        assert_eq!(
            (
                d.topic.as_str(),
                d.index,
                d.seq,
                d.sim_time_ns,
                d.field.as_str()
            ),
            ("/mixer/actuators", 20, 20, 20_000_000, "spin_radps[2]")
        );
        assert_eq!((d.a.as_f64(), d.b.as_f64()), (Some(420.0), Some(420.5)));
        let t = r
            .topics
            .iter()
            .find(|t| t.topic == "/mixer/actuators")
            .expect("topic");
        assert_eq!(t.differing, 30);
        assert_eq!(t.deviations.len(), 1);
        let f = &t.deviations[0];
        assert_eq!(f.largest, 1.5);
        // 20 messages off by 0.5, 10 by 1.5, over the 30 from the first difference on.
        let rms = ((20.0 * 0.25 + 10.0 * 2.25) / 30.0f64).sqrt();
        assert!((f.rms - rms).abs() < 1e-12, "{} against {rms}", f.rms);
        let imu = r
            .topics
            .iter()
            .find(|t| t.topic == "/plant/imu")
            .expect("imu");
        assert!(imu.first.is_none());
    }

    /// A file with fewer messages on a topic, or without the topic: named as such.
    #[test]
    fn missing_messages_and_topics_are_differences() {
        let (i, a) = flight(30);
        let x = file("a", Encoding::Cdr, &i, &a);
        let y = file("b", Encoding::Cdr, &i, &a[..25]);
        let r = compare(&x, &y, ("x", "y"), &all).expect("compare");
        let d = r.first.expect("a difference");
        assert_eq!(
            (d.field.as_str(), d.index, d.sim_time_ns),
            ("(message count)", 25, 25_000_000)
        );
        assert_eq!((d.a.as_u64(), d.b.as_u64()), (Some(30), Some(25)));
        let z = file("c", Encoding::Cdr, &i, &[]);
        let r = compare(&x, &z, ("x", "z"), &all).expect("compare");
        assert_eq!(r.first.expect("a difference").field, "(topic)");
        // Only the IMU compared: identical.
        let r = compare(&x, &z, ("x", "z"), &|t| t == "/plant/imu").expect("compare");
        assert!(r.identical && r.topics.len() == 1);
    }

    /// A truncated file is an error naming it, not a difference.
    #[test]
    fn a_truncated_recording_is_refused_by_name() {
        let (i, a) = flight(300);
        let x = file("a", Encoding::Cdr, &i, &a);
        let cut = &x[..x.len() / 2];
        let e = compare(&x, cut, ("x.mcap", "cut.mcap"), &all).expect_err("truncated");
        assert!(e.to_string().starts_with("cut.mcap: "), "{e}");
    }

    /// The wall-clock fields are the only ones zeroed.
    #[test]
    fn only_the_wall_clock_fields_are_masked() {
        let mut h = Health {
            pid: 9,
            steps: 4,
            step_wall_ns_total: 100,
            step_wall_ns_max: 50,
            ..Health::default()
        };
        h.header.wall_publish_ns = 77;
        h.header.seq = 3;
        let m = without_wall_clock(h);
        assert_eq!(
            (
                m.pid,
                m.step_wall_ns_total,
                m.step_wall_ns_max,
                m.header.wall_publish_ns
            ),
            (0, 0, 0, 0)
        );
        assert_eq!((m.steps, m.header.seq), (4, 3));
        let p = Plan {
            solve_ns: 5,
            iterations: 2,
            ..Plan::default()
        };
        let q = without_wall_clock(p);
        assert_eq!((q.solve_ns, q.iterations), (0, 2));
    }
}
