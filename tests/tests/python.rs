//! The Python package (`python/flightstack`): its generated wire module is the one the Rust
//! types give, with their sizes and every field's offset; attached to a live run it reads
//! what the run records; `read()` of a recording has `launcher inspect`'s counts.

use e2e::{ChildGuard, run_id, test_logs, workspace};
use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(180);

fn python_out(py: &str, args: &[&str]) -> String {
    let out = Command::new(py).args(args).output().expect("python runs");
    assert!(
        out.status.success(),
        "python {args:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

#[test]
fn the_checked_in_wire_module_is_the_generated_one() {
    let generated = recorder::pytypes::python_module().expect("the module");
    let path = workspace().join("python/flightstack/wire.py");
    let checked_in = std::fs::read_to_string(&path).expect("python/flightstack/wire.py");
    assert!(
        generated == checked_in,
        "{} is out of date: ./target/release/launcher python-types > python/flightstack/wire.py",
        path.display()
    );
}

#[test]
fn the_generated_structures_have_every_wire_types_size_and_field_offsets() {
    let Some(py) = e2e::python_with(&["ctypes"]) else {
        return;
    };
    let script = workspace().join("tests/python/layout.py");
    let wire = workspace().join("python/flightstack/wire.py");
    let text = python_out(
        &py,
        &[
            script.to_str().expect("utf-8"),
            wire.to_str().expect("utf-8"),
        ],
    );
    let layout: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let rust = recorder::pytypes::all_leaf_offsets().expect("offsets");
    assert_eq!(
        layout.as_object().map(|o| o.len()),
        Some(rust.len()),
        "{layout}"
    );
    for (name, size, leaves) in rust {
        let py = &layout[name];
        assert_eq!(py["size"].as_u64(), Some(size as u64), "{name}");
        assert_eq!(py["declared"].as_u64(), Some(size as u64), "{name}");
        let py_leaves: Vec<(String, usize)> = py["leaves"]
            .as_array()
            .expect("leaves")
            .iter()
            .map(|l| {
                (
                    l[0].as_str().expect("path").to_string(),
                    l[1].as_u64().expect("offset") as usize,
                )
            })
            .collect();
        assert_eq!(py_leaves, leaves, "{name}");
    }
}

fn package_python() -> Option<String> {
    e2e::python_with(&["flightstack._native", "numpy", "mcap"])
}

#[test]
fn python_attached_to_a_live_run_reads_what_the_run_records() {
    let Some(py) = package_python() else { return };
    let _rt = e2e::realtime_lock();
    let id = run_id("py-attach");
    std::fs::create_dir_all(test_logs()).expect("logs");
    let out = test_logs().join(format!("{id}-truth.txt"));
    let reader = ChildGuard(
        Command::new(&py)
            .arg(workspace().join("tests/python/attach_read.py"))
            .args([&id, "plant/truth", "1500"])
            .arg(&out)
            .stdin(Stdio::null())
            .spawn()
            .expect("python starts"),
    );
    let mut run = e2e::spawn_realtime_paper_a(&id);
    let mut reader = reader;
    let st = e2e::wait_child(&mut reader, WATCHDOG, "the Python reader");
    assert!(st.success(), "the Python reader: {st}");
    e2e::wait_child(&mut run, WATCHDOG, "the run");
    // The recording's truth, by sequence number, as bytes after the CDR header.
    let bytes = e2e::recording(&id);
    let recorded: BTreeMap<u64, Vec<u8>> = mcap::MessageStream::new(&bytes)
        .expect("MCAP")
        .map(|m| m.expect("a message"))
        .filter(|m| m.channel.topic == "/plant/truth")
        .map(|m| (u64::from(m.sequence), m.data[4..].to_vec()))
        .collect();
    let text = std::fs::read_to_string(&out).expect("the reader's output");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1500, "{}", lines.len());
    let mut last = None;
    for l in lines {
        let (seq, hex) = l.split_once(' ').expect("seq hex");
        let seq: u64 = seq.parse().expect("seq");
        if let Some(prev) = last {
            assert_eq!(seq, prev + 1, "a message lost between {prev} and {seq}");
        }
        last = Some(seq);
        let got: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|k| u8::from_str_radix(&hex[k..k + 2], 16).expect("hex"))
            .collect();
        assert_eq!(
            recorded.get(&seq),
            Some(&got),
            "truth {seq}: not the recorded bytes"
        );
    }
    e2e::assert_no_resources(&id);
}

#[test]
fn read_of_a_recording_gives_arrays_of_inspects_counts() {
    let Some(py) = package_python() else { return };
    let id = run_id("py-read");
    e2e::start_json("paper-a-sensors.toml", &id, &[], WATCHDOG);
    let rec = test_logs().join(format!("{id}.mcap"));
    let rec = rec.to_str().expect("utf-8");
    let out = e2e::launcher(&["inspect", rec, "--json"], WATCHDOG);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let inspect = out.json();
    let script = workspace().join("tests/python/read_counts.py");
    let text = python_out(&py, &[script.to_str().expect("utf-8"), rec]);
    let read: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let topics = inspect["topics"].as_array().expect("topics");
    assert_eq!(
        read["lengths"].as_object().map(|o| o.len()),
        Some(topics.len()),
        "{read}"
    );
    for t in topics {
        let topic = t["topic"].as_str().expect("topic");
        let name = topic.trim_start_matches('/');
        assert_eq!(read["lengths"][name], t["messages"], "{topic}: {read}");
    }
    // The values: the last truth position is the one Rust decodes.
    let truth = e2e::recorded(&e2e::recording(&id), "/plant/truth");
    let last = truth.last().expect("truth");
    assert_eq!(read["truth_pos_last"], last["pos_g_m"], "{read}");
    assert_eq!(read["truth_seq"], serde_json::json!([0, 1, 2]));
}
