//! Sustained write rate of the recording: `cargo bench -p recorder --bench sink`.
//!
//! Writes 200-byte payloads (a struct of 25 f64, JSON-encoded as the recorder does) through
//! the same `Sink` with zstd chunks, on one core, and prints messages per second and MB/s of
//! the file.

use recorder::sink::Sink;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

#[derive(Serialize, Default)]
struct Payload {
    values: [f64; 25],
}

fn main() {
    let path = std::env::temp_dir().join(format!("fs-bench-sink-{}.mcap", std::process::id()));
    let mut sink = Sink::create(&path, true, &BTreeMap::new()).expect("create");
    let ch = sink
        .add_channel(
            "/bench",
            "bench",
            &recorder::schema::schema_of::<Payload>("bench"),
            BTreeMap::new(),
        )
        .expect("channel");
    let n = 300_000u64;
    let mut p = Payload::default();
    let t0 = Instant::now();
    for seq in 0..n {
        // Changing values, as a flight's are, so zstd does not see one repeated message.
        for (k, v) in p.values.iter_mut().enumerate() {
            *v = (seq as f64 * 1e-3 + k as f64).sin();
        }
        sink.write(ch, seq, seq * 1_000_000, &p).expect("write");
    }
    sink.finish().expect("finish");
    let dt = t0.elapsed().as_secs_f64();
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    println!(
        "sink: {n} messages of {} raw bytes in {dt:.3} s: {:.0} messages/s, file {:.1} MB ({:.1} MB/s)",
        size_of::<Payload>(),
        n as f64 / dt,
        bytes as f64 / 1e6,
        bytes as f64 / 1e6 / dt
    );
    let _ = std::fs::remove_file(&path);
}
