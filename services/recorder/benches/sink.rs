//! Cost of recording a message: `cargo bench -p recorder --bench sink`.
//!
//! Writes the 1 kHz topics of a flight (truth, IMU, estimate, wrench, actuators, ESC: one of
//! each per tick, their values changing as a flight's do) through the recorder's `Sink`
//! with zstd chunks, on one core, in each encoding, five runs each, and prints the wall time
//! per message, the messages per second and the file's size of each run, then the medians.

use ipc_types::{Actuators, Esc, EstimatedState, Imu, Payload, Truth, Wrench};
use recorder::node::Encoding;
use recorder::sink::{Schema, Sink};
use std::collections::BTreeMap;
use std::time::Instant;

/// A channel of `T` in `encoding`.
fn channel<T: Payload>(sink: &mut Sink, topic: &str, encoding: Encoding) -> usize {
    let schema = recorder::schema::schema_of::<T>(T::wire_name());
    let msg = recorder::schema::ros2msg_of::<T>().expect("a message definition");
    let s = match encoding {
        Encoding::Cdr => Schema::Cdr(&msg),
        Encoding::Json => Schema::Json {
            name: T::wire_name(),
            schema: &schema,
        },
    };
    sink.add_channel(topic, s, BTreeMap::new())
        .expect("channel")
}

/// Writes `m` to channel `ch` as the recorder does.
fn write<T: Payload>(sink: &mut Sink, encoding: Encoding, ch: usize, m: &T) {
    let h = *m.header();
    match encoding {
        Encoding::Cdr => sink.write_cdr(ch, h.seq, h.sim_time_ns, m.wire_bytes()),
        Encoding::Json => sink.write(ch, h.seq, h.sim_time_ns, m),
    }
    .expect("write");
}

/// Fills every 8 bytes of `m` past its header with a smooth signal of the tick (every field
/// a changing float: a flight's have many constant ones, so this compresses worse).
fn fill<T: Payload>(m: &mut T, tick: u64) {
    let bytes = bytemuck::bytes_of_mut(m);
    for (k, c) in bytes.chunks_exact_mut(8).enumerate().skip(4) {
        let v = (tick as f64 * 1e-3 * (1.0 + k as f64 * 0.1)).sin() * (k as f64 + 1.0);
        c.copy_from_slice(&v.to_le_bytes());
    }
}

/// Stamps `m`'s header for tick `tick`.
fn stamp<T: Payload>(m: &mut T, tick: u64) {
    let h = m.header_mut();
    h.seq = tick;
    h.sim_time_ns = tick * 1_000_000;
    h.source_sim_time_ns = tick * 1_000_000;
    h.wall_publish_ns = 1_000_000_000 + tick * 1_000_000 + (tick * 7919) % 50_000;
}

/// One run: 60 s of flight in `encoding`; returns the wall time per message (us).
fn run(encoding: Encoding, ticks: u64) -> f64 {
    let path = std::env::temp_dir().join(format!(
        "fs-bench-sink-{}-{}.mcap",
        std::process::id(),
        encoding.name()
    ));
    let mut sink = Sink::create(&path, true, &BTreeMap::new()).expect("create");
    let chs = [
        channel::<Truth>(&mut sink, "/plant/truth", encoding),
        channel::<Imu>(&mut sink, "/plant/imu", encoding),
        channel::<EstimatedState>(&mut sink, "/estimator/state", encoding),
        channel::<Wrench>(&mut sink, "/controller/wrench", encoding),
        channel::<Actuators>(&mut sink, "/mixer/actuators", encoding),
        channel::<Esc>(&mut sink, "/plant/esc", encoding),
    ];
    // The messages of 1000 ticks, made before the clock starts (a chunk holds about 190
    // ticks, so zstd never sees one repeat); the header gives each its own tick.
    const RING: usize = 1000;
    fn made<T: Payload>() -> Vec<T> {
        (0..RING)
            .map(|k| {
                let mut m = T::default();
                fill(&mut m, k as u64);
                m
            })
            .collect()
    }
    let (mut t, mut i, mut e, mut w, mut a, mut s) = (
        made::<Truth>(),
        made::<Imu>(),
        made::<EstimatedState>(),
        made::<Wrench>(),
        made::<Actuators>(),
        made::<Esc>(),
    );
    let raw = (size_of::<Truth>()
        + size_of::<Imu>()
        + size_of::<EstimatedState>()
        + size_of::<Wrench>()
        + size_of::<Actuators>()
        + size_of::<Esc>()) as u64
        * ticks;
    let t0 = Instant::now();
    for k in 0..ticks {
        let r = k as usize % RING;
        stamp(&mut t[r], k);
        stamp(&mut i[r], k);
        stamp(&mut e[r], k);
        stamp(&mut w[r], k);
        stamp(&mut a[r], k);
        stamp(&mut s[r], k);
        write(&mut sink, encoding, chs[0], &t[r]);
        write(&mut sink, encoding, chs[1], &i[r]);
        write(&mut sink, encoding, chs[2], &e[r]);
        write(&mut sink, encoding, chs[3], &w[r]);
        write(&mut sink, encoding, chs[4], &a[r]);
        write(&mut sink, encoding, chs[5], &s[r]);
    }
    sink.finish().expect("finish");
    let dt = t0.elapsed().as_secs_f64();
    let n = ticks * 6;
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "sink {:>4}: {n} messages ({:.0} raw bytes each) in {dt:.3} s: {:.2} us/message, {:.0} messages/s; file {:.1} MB, {:.0} bytes/message, {:.1} MB per hour of the 6 topics at 1 kHz",
        encoding.name(),
        raw as f64 / n as f64,
        dt * 1e6 / n as f64,
        n as f64 / dt,
        bytes as f64 / 1e6,
        bytes as f64 / n as f64,
        bytes as f64 / 1e6 / (ticks as f64 * 1e-3) * 3600.0,
    );
    let _ = std::fs::remove_file(&path);
    dt * 1e6 / n as f64
}

fn main() {
    // 60 s of simulated flight per run, five runs per encoding, alternated.
    let mut us: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for _ in 0..5 {
        for (k, encoding) in [Encoding::Cdr, Encoding::Json].into_iter().enumerate() {
            us[k].push(run(encoding, 60_000));
        }
    }
    for (k, name) in ["cdr", "json"].into_iter().enumerate() {
        us[k].sort_by(f64::total_cmp);
        println!(
            "sink {name:>4}: median of 5 runs {:.2} us/message (min {:.2}, max {:.2})",
            us[k][2], us[k][0], us[k][4]
        );
    }
}
