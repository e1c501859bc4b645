//! The MAVLink endpoint from outside, as a ground station sees it: a pymavlink ground
//! station connects over UDP to a realtime flight, and every telemetry field it decoded is
//! the recorded estimate converted to NED / FRD here, independently; every frame it got or
//! sent is in the recording with its outcome. A fuzzer then throws 10,000 random and
//! mutated datagrams at a lockstep flight, which flies bit for bit as it does without them.

use e2e::{ChildGuard, recorded, recording, run_id, sim_ns, start_json, test_logs, workspace};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::BufRead;
use std::process::{Command, Stdio};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(240);

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

/// A recorded frame: direction, outcome name, message id, its bytes.
struct Frame {
    t_ns: u64,
    out: bool,
    outcome: String,
    msg_id: u32,
    bytes: Vec<u8>,
}

fn frames(mcap: &[u8]) -> Vec<Frame> {
    recorded(mcap, "/mavlink/frames")
        .iter()
        .map(|f| {
            let len = f["len"].as_u64().expect("len") as usize;
            let bytes: Vec<u8> = f["bytes"]
                .as_array()
                .expect("bytes")
                .iter()
                .take(len.min(280))
                .map(|b| b.as_u64().expect("a byte") as u8)
                .collect();
            Frame {
                t_ns: sim_ns(f),
                out: f["direction"] == 1,
                outcome: ipc_types::frame_outcome::NAMES
                    [f["outcome"].as_u64().expect("outcome") as usize]
                    .into(),
                msg_id: f["msg_id"].as_u64().expect("id") as u32,
                bytes,
            }
        })
        .collect()
}

/// The attitude matrix FRD body to NED of the stack's quaternion `[w, x, y, z]` (body FLU
/// to ground ENU), written out: the rotation matrix of the quaternion, its rows taken
/// north = y, east = x, down = -z, its columns forward = x, right = -y, down = -z.
fn ned_matrix(q: &[f64]) -> [[f64; 3]; 3] {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    let row = |i: usize, s: f64| [s * r[i][0], -s * r[i][1], -s * r[i][2]];
    [row(1, 1.0), row(0, 1.0), row(2, -1.0)]
}

/// The point at `north`, `east` (m) from the origin (deg), by the great-circle destination
/// formula (bearing and angular distance), on a sphere of 6371 km.
fn destination(lat0: f64, lon0: f64, north: f64, east: f64) -> (f64, f64) {
    let (p0, l0) = (lat0.to_radians(), lon0.to_radians());
    let c = north.hypot(east) / 6_371_000.0;
    let theta = east.atan2(north);
    let p = (p0.sin() * c.cos() + p0.cos() * c.sin() * theta.cos()).asin();
    let l = l0 + (theta.sin() * c.sin() * p0.cos()).atan2(c.cos() - p0.sin() * p.sin());
    (p.to_degrees(), l.to_degrees())
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 2e-6 * b.abs().max(1.0),
        "{what}: sent {a}, the recorded estimate gives {b}"
    );
}

fn f(m: &Value, k: &str) -> f64 {
    m[k].as_f64().unwrap_or_else(|| panic!("{k} in {m}"))
}

#[test]
fn a_pymavlink_ground_station_reads_the_recorded_flight_in_ned() {
    let Some(py) = e2e::python_with(&["pymavlink"]) else {
        return;
    };
    // The realtime lock before the station starts, which waits for the vehicle only so
    // long.
    let _lock = e2e::realtime_lock();
    let port = e2e::free_udp_port();
    let id = run_id("mavlink-gcs");
    let out = test_logs().join(format!("{id}.gcs.json"));
    let _ = std::fs::remove_file(&out);
    let mut gcs = ChildGuard(
        Command::new(&py)
            .arg(workspace().join("tests/python/mavlink_gcs.py"))
            .arg(port.to_string())
            .arg(&out)
            .stdout(Stdio::piped())
            .spawn()
            .expect("python runs"),
    );
    let mut line = String::new();
    std::io::BufReader::new(gcs.0.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("the ground station's first line");
    assert_eq!(line.trim(), "listening");
    let gcs_addr = format!("127.0.0.1:{port}");
    let s = start_json(
        "paper-a.toml",
        &id,
        &[
            "--mode",
            "realtime",
            "--mavlink",
            &gcs_addr,
            "--set",
            "mavlink.bind=\"127.0.0.1:0\"",
        ],
        WATCHDOG,
    );
    let st = e2e::wait_child(&mut gcs, Duration::from_secs(60), "the ground station");
    assert!(st.success(), "the ground station failed: {st}");
    let g: Value =
        serde_json::from_slice(&std::fs::read(&out).expect("its messages")).expect("JSON");
    let got = g["received"].as_array().expect("received");
    let sent: Vec<Vec<u8>> = g["sent"]
        .as_array()
        .expect("sent")
        .iter()
        .map(|s| hex(s.as_str().expect("hex")))
        .collect();
    let mcap = recording(&id);
    let rec = frames(&mcap);

    // Every frame the ground station got was recorded as sent, byte for byte; every frame
    // it sent was recorded as received, with its outcome.
    let out_frames: std::collections::HashSet<&[u8]> = rec
        .iter()
        .filter(|f| f.out)
        .map(|f| f.bytes.as_slice())
        .collect();
    for m in got {
        let b = hex(m["_bytes"].as_str().expect("bytes"));
        assert!(
            out_frames.contains(b.as_slice()),
            "not recorded as sent: {m}"
        );
        assert_eq!(
            (m["_sys"].as_u64(), m["_comp"].as_u64()),
            (Some(1), Some(1))
        );
    }
    // Its heartbeats go on after the run has ended, unanswered: those are the frames that
    // may be missing, and only at the end.
    let outcome_of = |b: &[u8]| {
        rec.iter()
            .find(|f| !f.out && f.bytes == b)
            .map(|f| f.outcome.clone())
    };
    let outcomes: Vec<Option<String>> = sent.iter().map(|b| outcome_of(b)).collect();
    let heard = outcomes
        .iter()
        .rposition(Option::is_some)
        .expect("frames received")
        + 1;
    assert!(
        sent[heard..].iter().all(|b| b[7] == 0),
        "only trailing heartbeats may go unrecorded: {outcomes:?}"
    );
    // Heartbeats and the two requests accepted; then the NaN interval and the unknown
    // command refused, the request for system 7 not for this one.
    let outcomes: Vec<String> = outcomes[..heard]
        .iter()
        .map(|o| {
            o.clone()
                .unwrap_or_else(|| panic!("a frame not recorded: {outcomes:?}"))
        })
        .collect();
    let commands: Vec<&str> = outcomes
        .iter()
        .map(|s| s.as_str())
        .filter(|o| *o != "accepted")
        .collect();
    assert_eq!(
        commands,
        ["refused", "refused", "not-for-us"],
        "{outcomes:?}"
    );
    let m = s["mavlink"].clone();
    assert_eq!(m["datagrams_in"].as_u64(), Some(heard as u64), "{m}");
    let mut by: BTreeMap<String, u64> = BTreeMap::new();
    for f in rec.iter().filter(|f| !f.out) {
        *by.entry(f.outcome.clone()).or_default() += 1;
    }
    let summary_by: BTreeMap<String, u64> =
        serde_json::from_value(m["frames_in"].clone()).expect("frames_in");
    assert_eq!(by, summary_by);
    assert_eq!(
        m["frames_out"].as_u64(),
        Some(rec.iter().filter(|f| f.out).count() as u64)
    );

    let of = |kind: &'static str| got.iter().filter(move |m| m["mavpackettype"] == kind);
    let hb: Vec<&Value> = of("HEARTBEAT").collect();
    assert!(!hb.is_empty());
    for h in &hb {
        assert_eq!(
            (f(h, "type"), f(h, "autopilot")),
            (2.0, 12.0),
            "a PX4 quadrotor: {h}"
        );
        assert_eq!(
            f(h, "custom_mode"),
            ((4u32 << 16) | (4 << 24)) as f64,
            "AUTO.MISSION"
        );
    }
    assert!(
        hb.iter().any(|h| (f(h, "base_mode") as u32) & 128 != 0),
        "armed while flying"
    );
    let acks: Vec<(f64, f64)> = of("COMMAND_ACK")
        .map(|a| (f(a, "command"), f(a, "result")))
        .collect();
    assert!(
        acks.contains(&(511.0, 0.0)) && acks.contains(&(512.0, 0.0)),
        "{acks:?}"
    );
    assert!(
        acks.contains(&(511.0, 2.0)),
        "the NaN interval denied: {acks:?}"
    );
    assert!(
        acks.contains(&(31999.0, 3.0)),
        "the unknown command unsupported: {acks:?}"
    );
    let v = of("AUTOPILOT_VERSION").next().expect("AUTOPILOT_VERSION");
    assert!((f(v, "capabilities") as u64) & 8192 != 0, "MAVLink 2: {v}");

    // Every field against the recorded estimate of its instant.
    let states: BTreeMap<u64, Value> = recorded(&mcap, "/estimator/state")
        .into_iter()
        .map(|m| (sim_ns(&m), m))
        .collect();
    let first = states.values().next().expect("estimates").clone();
    let home_up = first["x"][2].as_f64().expect("z");
    let state = |m: &Value| {
        let t = f(m, "time_boot_ms") as u64 * 1_000_000;
        states
            .get(&t)
            .unwrap_or_else(|| panic!("no estimate at {t} ns for {m}"))
    };
    let x = |st: &Value, i: usize| st["x"][i].as_f64().expect("x");
    let mut n = BTreeMap::<&str, usize>::new();
    for m in got {
        let kind = m["mavpackettype"].as_str().expect("type");
        match kind {
            "ATTITUDE" | "ATTITUDE_QUATERNION" => {
                let st = state(m);
                let q: Vec<f64> = st["quat_gb"]
                    .as_array()
                    .expect("q")
                    .iter()
                    .map(|v| v.as_f64().expect("q"))
                    .collect();
                let r = ned_matrix(&q);
                if kind == "ATTITUDE" {
                    close(f(m, "roll"), r[2][1].atan2(r[2][2]), "roll");
                    close(f(m, "pitch"), (-r[2][0]).asin(), "pitch");
                    close(f(m, "yaw"), r[1][0].atan2(r[0][0]), "yaw");
                } else {
                    // The received quaternion's own matrix is the one converted here.
                    let direct = {
                        let (w, a, b, c) = (f(m, "q1"), f(m, "q2"), f(m, "q3"), f(m, "q4"));
                        [
                            [
                                1.0 - 2.0 * (b * b + c * c),
                                2.0 * (a * b - w * c),
                                2.0 * (a * c + w * b),
                            ],
                            [
                                2.0 * (a * b + w * c),
                                1.0 - 2.0 * (a * a + c * c),
                                2.0 * (b * c - w * a),
                            ],
                            [
                                2.0 * (a * c - w * b),
                                2.0 * (b * c + w * a),
                                1.0 - 2.0 * (a * a + b * b),
                            ],
                        ]
                    };
                    for i in 0..3 {
                        for j in 0..3 {
                            assert!((direct[i][j] - r[i][j]).abs() < 1e-6, "{m}: R[{i}][{j}]");
                        }
                    }
                }
                close(f(m, "rollspeed"), x(st, 9), "roll rate");
                close(f(m, "pitchspeed"), -x(st, 10), "pitch rate");
                close(f(m, "yawspeed"), -x(st, 11), "yaw rate");
            }
            "LOCAL_POSITION_NED" => {
                let st = state(m);
                for (k, v) in [
                    ("x", x(st, 1)),
                    ("y", x(st, 0)),
                    ("z", -x(st, 2)),
                    ("vx", x(st, 7)),
                    ("vy", x(st, 6)),
                    ("vz", -x(st, 8)),
                ] {
                    close(f(m, k), v, k);
                }
            }
            "GLOBAL_POSITION_INT" => {
                let st = state(m);
                let (lat, lon) = destination(47.397742, 8.545594, x(st, 1), x(st, 0));
                let int = |k: &str, v: f64| {
                    assert!(
                        (f(m, k) - v.round()).abs() <= 1.0,
                        "{k}: sent {}, expected {v}",
                        f(m, k)
                    )
                };
                int("lat", lat * 1e7);
                int("lon", lon * 1e7);
                int("alt", (488.0 + x(st, 2)) * 1e3);
                int("relative_alt", (x(st, 2) - home_up) * 1e3);
                int("vx", x(st, 7) * 100.0);
                int("vy", x(st, 6) * 100.0);
                int("vz", -x(st, 8) * 100.0);
                let q: Vec<f64> = st["quat_gb"]
                    .as_array()
                    .expect("q")
                    .iter()
                    .map(|v| v.as_f64().expect("q"))
                    .collect();
                let r = ned_matrix(&q);
                let hdg = (r[1][0].atan2(r[0][0]).to_degrees().rem_euclid(360.0) * 100.0).round()
                    % 36000.0;
                assert!(
                    (f(m, "hdg") - hdg).abs() <= 1.0,
                    "hdg {} vs {hdg}",
                    f(m, "hdg")
                );
            }
            "EXTENDED_SYS_STATE" => {
                assert_eq!(f(m, "landed_state"), 2.0, "paper-a flies from 1 m up")
            }
            _ => continue,
        }
        *n.entry(kind).or_default() += 1;
    }
    for kind in [
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT",
        "EXTENDED_SYS_STATE",
    ] {
        assert!(
            n.get(kind).copied().unwrap_or(0) >= 5,
            "too few {kind}: {n:?}"
        );
    }

    // ATTITUDE at 20 Hz of simulated time until the request, 50 Hz after it.
    let ack_t = rec
        .iter()
        .find(|f| f.out && f.msg_id == 77 && f.bytes[10..12] == 511u16.to_le_bytes())
        .map(|f| f.t_ns)
        .expect("the interval's ack");
    let end_t = rec
        .iter()
        .filter(|f| f.out && f.msg_id == 30)
        .map(|f| f.t_ns)
        .max()
        .expect("attitudes");
    let after = rec
        .iter()
        .filter(|f| f.out && f.msg_id == 30 && f.t_ns > ack_t + 100_000_000)
        .count() as f64;
    let rate = after / ((end_t - ack_t - 100_000_000) as f64 * 1e-9);
    assert!(
        (45.0..=55.0).contains(&rate),
        "ATTITUDE at {rate:.1} Hz after asking for 50"
    );
}

/// A generator of the fuzzer's choices (xorshift64*), seeded: the same frames every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// MAVLink's checksum (CRC-16/MCRF4XX, X.25) of `bytes` and the message's extra byte.
fn crc(bytes: &[u8], extra: u8) -> u16 {
    let mut c: u16 = 0xFFFF;
    for &b in bytes.iter().chain([extra].iter()) {
        let mut t = b ^ (c & 0xFF) as u8;
        t ^= t << 4;
        c = (c >> 8) ^ ((t as u16) << 8) ^ ((t as u16) << 3) ^ ((t as u16) >> 4);
    }
    c
}

/// A well-formed MAVLink 2 COMMAND_LONG (id 76, extra CRC 152) from system 255.
fn command_long(seq: u8, command: u16, params: [f32; 7]) -> Vec<u8> {
    let mut p = Vec::with_capacity(33);
    for x in params {
        p.extend_from_slice(&x.to_le_bytes());
    }
    p.extend_from_slice(&command.to_le_bytes());
    p.extend_from_slice(&[1, 1, 0]);
    let mut f = vec![0xFD, p.len() as u8, 0, 0, seq, 255, 190, 76, 0, 0];
    f.extend_from_slice(&p);
    let c = crc(&f[1..], 152);
    f.extend_from_slice(&c.to_le_bytes());
    f
}

/// The fuzzer's datagram number `k`: random bytes, a frame of the vehicle's own mutated (a
/// byte flipped, cut short, another id, glued to garbage and a second frame), or a
/// well-formed command that must be refused (a non-finite or out-of-range interval, a
/// command no dialect has).
fn fuzzed(k: usize, r: &mut Rng, templates: &[Vec<u8>]) -> Vec<u8> {
    let t = &templates[r.below(templates.len())];
    match k % 7 {
        0 => (0..r.below(300)).map(|_| r.next() as u8).collect(),
        1 => {
            let mut f = t.clone();
            let i = 1 + r.below(f.len() - 1);
            f[i] ^= 1 + (r.next() % 255) as u8;
            f
        }
        2 => t[..r.below(t.len())].to_vec(),
        3 => {
            let mut f = t.clone();
            f[7] = r.next() as u8;
            f[8] = r.next() as u8;
            f
        }
        4 => {
            let bad = [f32::NAN, f32::INFINITY, -5.0, 3.5, 1e12][r.below(5)];
            command_long(k as u8, 511, [30.0, bad, 0.0, 0.0, 0.0, 0.0, 0.0])
        }
        5 => {
            let p = [f32::NAN, 1.0, -1.0, 1e30, 0.0][r.below(5)];
            command_long(k as u8, 50_000 + r.below(15_000) as u16, [p; 7])
        }
        _ => {
            let mut f = t.clone();
            f.extend((0..r.below(20)).map(|_| r.next() as u8 & 0x7F));
            f.extend_from_slice(&templates[r.below(templates.len())]);
            f
        }
    }
}

const FUZZED: usize = 10_000;
/// The fuzzer waits for the endpoint after every so many datagrams (see `fly_fuzzed`).
const SYNC_EVERY: usize = 50;
/// The datagrams the fuzzed flight receives: the fuzzer's and its syncs.
const DATAGRAMS: usize = FUZZED + FUZZED / SYNC_EVERY;

/// Flies paper-a in lockstep with an endpoint, held 4 s at its wayset so the flight
/// outlasts the fuzzing; with `fuzz`, 10,000 datagrams go to the endpoint once simulated
/// time has started. Returns the summary.
fn fly_fuzzed(name: &str, fuzz: bool) -> Value {
    let gcs = std::net::UdpSocket::bind("127.0.0.1:0").expect("a socket");
    gcs.set_read_timeout(Some(Duration::from_secs(60)))
        .expect("timeout");
    let addr = gcs.local_addr().expect("its address").to_string();
    let id = run_id(name);
    let run = {
        let id = id.clone();
        std::thread::spawn(move || {
            start_json(
                "paper-a.toml",
                &id,
                &[
                    "--mavlink",
                    &addr,
                    "--set",
                    "mavlink.bind=\"127.0.0.1:0\"",
                    "--set",
                    "end.hold-s=4.0",
                ],
                WATCHDOG,
            )
        })
    };
    if fuzz {
        // The vehicle's frames are the templates; its address is theirs. Simulated time has
        // started once an ATTITUDE comes (its time_boot_ms past 0).
        let mut templates: Vec<Vec<u8>> = Vec::new();
        let mut buf = [0u8; 2048];
        let vehicle = loop {
            let (n, from) = gcs.recv_from(&mut buf).expect("the vehicle's telemetry");
            let f = buf[..n].to_vec();
            let flying = f[7] == 30 && u32::from_le_bytes([f[10], f[11], f[12], f[13]]) > 0;
            if !templates.contains(&f) {
                templates.push(f);
            }
            if flying && templates.len() >= 8 {
                break from;
            }
        };
        let mut r = Rng(0x9E37_79B9_7F4A_7C15);
        for k in 0..FUZZED {
            gcs.send_to(&fuzzed(k, &mut r, &templates), vehicle)
                .expect("sent");
            // Every SYNC_EVERY datagrams a REQUEST_MESSAGE, and nothing more is sent until
            // its ACK is back: a datagram on the loopback is never lost but to a full queue,
            // and this one is never more than SYNC_EVERY deep, however late the endpoint is
            // scheduled on a loaded machine (a sleep between bursts was not enough in CI).
            if k % SYNC_EVERY == SYNC_EVERY - 1 {
                gcs.send_to(
                    &command_long(0, 512, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
                    vehicle,
                )
                .expect("sent");
                loop {
                    let (n, _) = gcs.recv_from(&mut buf).expect("the sync's ack");
                    if n >= 12 && buf[7] == 77 && buf[8] == 0 && buf[10..12] == 512u16.to_le_bytes()
                    {
                        break;
                    }
                }
            }
        }
    }
    run.join().expect("the run")
}

#[test]
fn ten_thousand_bad_frames_are_each_counted_and_never_change_the_flight() {
    let calm = fly_fuzzed("mavlink-calm", false);
    let s = fly_fuzzed("mavlink-fuzz", true);
    assert_eq!(s["failures"], serde_json::json!([]), "{}", s["failures"]);
    assert_eq!(
        s["services"]["mavlink"]["exit"], "ok",
        "{}",
        s["services"]["mavlink"]
    );
    assert_eq!(
        e2e::digest(&s),
        e2e::digest(&calm),
        "the fuzzed flight differs from the calm one"
    );
    let m = &s["mavlink"];
    assert_eq!(
        m["datagrams_in"].as_u64(),
        Some(DATAGRAMS as u64),
        "every datagram received: {m}"
    );
    let by: BTreeMap<String, u64> =
        serde_json::from_value(m["frames_in"].clone()).expect("frames_in");
    eprintln!("the fuzzed datagrams' spans by outcome: {by:?}");
    for outcome in [
        "accepted",
        "not-a-frame",
        "truncated",
        "bad-crc",
        "unknown-id",
        "refused",
        "ignored",
    ] {
        assert!(
            by.get(outcome).copied().unwrap_or(0) > 0,
            "no {outcome} among {by:?}"
        );
    }
    // Every span of every datagram is in the recording with its outcome.
    let rec = frames(&recording(s["run_id"].as_str().expect("run id")));
    let mut recorded_by: BTreeMap<String, u64> = BTreeMap::new();
    for f in rec.iter().filter(|f| !f.out) {
        *recorded_by.entry(f.outcome.clone()).or_default() += 1;
    }
    assert_eq!(recorded_by, by);
    // A refused command was answered: the ACKs of the bad intervals say DENIED (2), of the
    // unknown commands UNSUPPORTED (3).
    let acks = &m["commands"];
    assert!(
        acks["511"]["MAV_RESULT_DENIED"].as_u64().unwrap_or(0) > 0,
        "{acks}"
    );
    assert!(
        acks.as_object()
            .expect("commands")
            .keys()
            .any(|k| k.parse::<u32>().is_ok_and(|c| c >= 50_000)),
        "{acks}"
    );
}

#[test]
fn mavsdk_finds_a_px4_multicopter_and_reads_its_recorded_telemetry() {
    let Some(py) = e2e::python_with(&["mavsdk"]) else {
        return;
    };
    // The realtime lock before the station starts, which waits for the vehicle only so
    // long.
    let _lock = e2e::realtime_lock();
    let port = e2e::free_udp_port();
    let id = run_id("mavlink-mavsdk");
    let mut gcs = ChildGuard(
        Command::new(&py)
            .arg(workspace().join("tests/python/mavsdk_telemetry.py"))
            .arg(port.to_string())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("python runs"),
    );
    let mut out = std::io::BufReader::new(gcs.0.stdout.take().expect("stdout"));
    let mut line = String::new();
    out.read_line(&mut line).expect("MAVSDK's first line");
    assert_eq!(line.trim(), "listening");
    let gcs_addr = format!("127.0.0.1:{port}");
    let s = start_json(
        "paper-a.toml",
        &id,
        &[
            "--mode",
            "realtime",
            "--mavlink",
            &gcs_addr,
            "--set",
            "mavlink.bind=\"127.0.0.1:0\"",
            "--set",
            "end.hold-s=3.0",
        ],
        WATCHDOG,
    );
    assert_eq!(s["failures"], serde_json::json!([]), "{}", s["failures"]);
    let mut report = String::new();
    out.read_line(&mut report).expect("MAVSDK's report");
    let st = e2e::wait_child(&mut gcs, Duration::from_secs(30), "the MAVSDK script");
    assert!(st.success(), "the MAVSDK script failed: {st}");
    let g: Value = serde_json::from_str(&report).unwrap_or_else(|e| panic!("{e}: {report}"));
    // MAVSDK's Autopilot.PX4 = 1, Vehicle.MULTICOPTER = 3, LandedState.IN_AIR = 2,
    // FlightMode.MISSION = 4.
    assert_eq!(
        (
            g["system_id"].as_u64(),
            g["autopilot"].as_u64(),
            g["vehicle"].as_u64()
        ),
        (Some(1), Some(1), Some(3)),
        "{g}"
    );
    assert_eq!(
        (
            g["landed"].as_u64(),
            g["armed"].as_bool(),
            g["flight_mode"].as_u64()
        ),
        (Some(2), Some(true), Some(4)),
        "{g}"
    );
    let mcap = recording(&id);
    let states: BTreeMap<u64, Value> = recorded(&mcap, "/estimator/state")
        .into_iter()
        .map(|m| (sim_ns(&m), m))
        .collect();
    let x = |st: &Value, i: usize| st["x"][i].as_f64().expect("x");
    let first = states.values().next().expect("estimates");
    let (lat0, lon0) = destination(47.397742, 8.545594, x(first, 1), x(first, 0));
    let home = &g["home"];
    let h = |i: usize| home[i].as_f64().expect("a number");
    assert!(
        (h(0) - lat0).abs() < 2e-7 && (h(1) - lon0).abs() < 2e-7,
        "{home}"
    );
    assert!((h(2) - (488.0 + x(first, 2))).abs() < 2e-3, "{home}");
    // Every position lies on the recorded path; every attitude is the recorded estimate's
    // of its instant, in degrees.
    let (mut lat_range, mut lon_range) = ((f64::MAX, f64::MIN), (f64::MAX, f64::MIN));
    for st in states.values() {
        let (la, lo) = destination(47.397742, 8.545594, x(st, 1), x(st, 0));
        lat_range = (lat_range.0.min(la), lat_range.1.max(la));
        lon_range = (lon_range.0.min(lo), lon_range.1.max(lo));
    }
    let ps = g["positions"].as_array().expect("positions");
    assert_eq!(ps.len(), 5);
    for p in ps {
        let (la, lo) = (f(p, "lat"), f(p, "lon"));
        assert!(
            la >= lat_range.0 - 2e-7 && la <= lat_range.1 + 2e-7,
            "{p} off the path {lat_range:?}"
        );
        assert!(
            lo >= lon_range.0 - 2e-7 && lo <= lon_range.1 + 2e-7,
            "{p} off the path {lon_range:?}"
        );
        let st = states
            .get(&(f(p, "t_us") as u64 * 1000))
            .unwrap_or_else(|| panic!("no estimate at {p}"));
        let q: Vec<f64> = st["quat_gb"]
            .as_array()
            .expect("q")
            .iter()
            .map(|v| v.as_f64().expect("q"))
            .collect();
        let r = ned_matrix(&q);
        let deg = |a: f64, b: f64, what: &str| {
            assert!(
                (a - b.to_degrees()).abs() < 1e-4,
                "{what}: {a} deg vs {} deg",
                b.to_degrees()
            )
        };
        deg(f(p, "roll"), r[2][1].atan2(r[2][2]), "roll");
        deg(f(p, "pitch"), (-r[2][0]).asin(), "pitch");
        deg(f(p, "yaw"), r[1][0].atan2(r[0][0]), "yaw");
    }
}

/// MAVLink 2 signing, against pymavlink's implementation: a key from a file; a station with
/// it sees the vehicle's signed heartbeat (it takes no other) and arms and disarms it; a
/// station without signing, one with another key, and a replay of the keyed station's arm
/// frame are each refused, counted by their outcome, answered nothing and never arm it;
/// every frame the vehicle sent is signed.
#[test]
fn a_signing_link_takes_only_frames_signed_with_its_key() {
    let id = run_id("mavlink-signed");
    let key = "4f1c4d6bd0a7f43a8c3e2b9e6f2a1d0c9b8a7f6e5d4c3b2a1908f7e6d5c4b3a2";
    let key_file = test_logs().join(format!("{id}.key"));
    std::fs::create_dir_all(test_logs()).expect("the log directory");
    std::fs::write(&key_file, format!("{key}\n")).expect("the key file");
    let key_set = format!(
        "mavlink.signing-key-file={:?}",
        key_file.to_str().expect("utf-8")
    );
    let Some(f) = e2e::fly_station(
        "mavlink_signed.py",
        "pymavlink",
        &[key],
        "mavlink-tilt-quad.toml",
        &id,
        &[
            "--set",
            "mavlink.bind=\"127.0.0.1:0\"",
            "--set",
            &key_set,
            "--set",
            "end.time-limit-s=25.0",
        ],
        WATCHDOG,
    ) else {
        return;
    };
    let (g, s, mcap) = (f.answer, f.summary, f.mcap);
    assert_eq!(g["signed_heartbeat"], true, "{g}");
    // Armed and disarmed by the keyed station only (MAV_RESULT 0), at no other time.
    assert_eq!(
        g["acks"]["keyed"],
        serde_json::json!([[400, 0], [400, 0]]),
        "{g}"
    );
    assert_eq!(g["armed_by"], serde_json::json!(["keyed"]), "{g}");
    for intruder in ["unsigned", "wrong-key"] {
        assert_eq!(
            g["acks"][intruder],
            serde_json::json!([]),
            "{intruder}: {g}"
        );
    }
    assert_eq!(g["replay_signed"], true, "{g}");
    // Counted by outcome: three unsigned, three with the other key and the replay.
    let by = &s["mavlink"]["frames_in"];
    assert_eq!(by["unsigned"].as_u64(), Some(3), "{by}");
    assert_eq!(by["bad-signature"].as_u64(), Some(4), "{by}");
    let rec = frames(&mcap);
    let out: Vec<&Frame> = rec.iter().filter(|f| f.out).collect();
    assert!(!out.is_empty());
    assert!(
        out.iter()
            .all(|f| f.bytes[2] & 1 == 1 && f.bytes.len() >= 12 + 13),
        "every frame sent is signed"
    );
    // The commander decided the keyed arm and disarm, and nothing else of the link.
    let asked: Vec<u64> = recorded(&mcap, "/commander/decision")
        .iter()
        .filter(|d| {
            d["source"] == ipc_types::command_source::MAVLINK as u64
                && d["kind"] != ipc_types::request_kind::LINK_ALIVE as u64
        })
        .map(|d| d["kind"].as_u64().expect("kind"))
        .collect();
    assert_eq!(
        asked,
        [
            ipc_types::request_kind::ARM as u64,
            ipc_types::request_kind::DISARM as u64
        ],
        "the link's decisions"
    );
}
