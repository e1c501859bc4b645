//! A service written in Python in the loop (`[external.controller]`, a
//! `flightstack.Service` over the stack's own runtime): seed 000's PD control in Python
//! flies paper-b and paper-a as the Rust controller does, to the bit and on every run; a
//! Python controller that raises, hangs or publishes NaN is restarted, detected or refused
//! as a Rust one is, and the recording stays complete.

use e2e::{num, run_id, start_output, workspace};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(300);

/// A Python with the flightstack package, or None (said; a failure under CI).
fn python() -> Option<String> {
    e2e::python_with(&["flightstack._native", "numpy"])
}

/// `launcher compare <a> <b> --json`: the largest position and attitude apart, tick by tick.
fn compare(a: &std::path::Path, b: &std::path::Path) -> serde_json::Value {
    let out = e2e::launcher(
        &[
            "compare",
            a.to_str().expect("utf-8"),
            b.to_str().expect("utf-8"),
            "--json",
        ],
        WATCHDOG,
    );
    assert_eq!(out.code, 0, "compare: {}\n{}", out.stdout, out.stderr);
    out.json()
}

#[test]
fn the_python_pd_controller_flies_paper_b_as_the_rust_one_and_the_same_twice() {
    if python().is_none() {
        return;
    }
    let rust = e2e::flight("paper-b.toml", &[]);
    let py = e2e::flight("paper-b-python.toml", &[]);
    let (jr, jp) = (rust.json(), py.json());
    assert_eq!(jp["services"]["controller"]["exit"], "ok", "{jp}");
    assert!(num(&jp["services"]["controller"], "steps") >= 900.0, "{jp}");
    // Within 1e-9 m on every truth sample (and the same number of ticks).
    let c = compare(&rust.mcap_path(), &py.mcap_path());
    assert_eq!(c["ticks"], jr["truth_messages"], "{c}");
    assert!(num(&c, "max_position_m") <= 1e-9, "{c}");
    assert!(num(&c, "max_attitude_rad") <= 1e-9, "{c}");
    // A second run of it: the same truth, to the bit.
    let id = run_id("py-pd-again");
    let out = start_output("paper-b-python.toml", &id, &[], WATCHDOG);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    assert_eq!(out.json()["truth_digest"], jp["truth_digest"]);
    assert_eq!(jp["truth_digest"], jr["truth_digest"]);
}

#[test]
fn the_python_pd_controller_flies_the_guidance_s_plans_of_paper_a() {
    if python().is_none() {
        return;
    }
    let rust = e2e::flight("paper-a.toml", &[]);
    let py = e2e::flight("paper-a-python.toml", &[]);
    let jp = py.json();
    assert_eq!(jp["expectations_met"], true, "{:#}", jp["failures"]);
    assert_eq!(
        jp["guidance"]["plans"],
        rust.json()["guidance"]["plans"],
        "{jp}"
    );
    let c = compare(&rust.mcap_path(), &py.mcap_path());
    assert!(num(&c, "max_position_m") <= 1e-9, "{c}");
}

#[test]
fn the_python_complementary_filter_flies_the_plus_quad_as_the_rust_estimator() {
    if python().is_none() {
        return;
    }
    let rust = e2e::flight("quad-plus-hover-complementary.toml", &[]);
    let py = e2e::flight("quad-plus-complementary-python.toml", &[]);
    let jp = py.json();
    assert_eq!(jp["expectations_met"], true, "{:#}", jp["failures"]);
    assert_eq!(jp["services"]["estimator"]["exit"], "ok", "{jp}");
    assert_eq!(jp["estimation_rms"]["mode"], "complementary", "{jp}");
    let c = compare(&rust.mcap_path(), &py.mcap_path());
    assert_eq!(c["ticks"], rust.json()["truth_messages"], "{c}");
    assert!(num(&c, "max_position_m") <= 1e-9, "{c}");
    // The attitude to within the comparison's own resolution (an angle from a cosine).
    assert!(num(&c, "max_attitude_rad") <= 1e-7, "{c}");
}

/// A variant of `faults/<base>.toml` whose controller is `tests/python/faulty_controller.py`
/// with the bug `kind` from `at_s` on, its own faults and fallback expectations taken out
/// (the bug is the fault), edited further by `edit`.
fn faulty(
    base: &str,
    name: &str,
    kind: &str,
    at_s: f64,
    edit: impl FnOnce(String) -> String,
) -> String {
    let script = workspace().join("tests/python/faulty_controller.py");
    e2e::variant(&format!("faults/{base}.toml"), name, |t| {
        let mut out = String::new();
        let mut skipping = false;
        for line in t.lines() {
            if line.starts_with("[[faults]]") {
                skipping = true;
                continue;
            }
            if skipping && line.starts_with('[') {
                skipping = false;
            }
            if skipping || line.starts_with("fallback") {
                continue;
            }
            out.push_str(line);
            out.push('\n');
        }
        out.push_str(&format!(
            "\n[external.controller]\ncommand = [\"python3\", \"{}\", \"{kind}\", \"{at_s}\"]\n",
            script.display()
        ));
        edit(out)
    })
}

fn events(j: &serde_json::Value) -> Vec<(String, String, f64)> {
    j["events"]
        .as_array()
        .expect("events")
        .iter()
        .map(|e| {
            (
                e["kind"].as_str().unwrap_or("").to_string(),
                e["service"].as_str().unwrap_or("").to_string(),
                e["t_s"].as_f64().unwrap_or(-1.0),
            )
        })
        .collect()
}

#[test]
fn a_python_controller_that_raises_is_restarted_and_its_successor_flies() {
    if python().is_none() {
        return;
    }
    let _rt = e2e::realtime_lock();
    // Real time: a Python successor takes a few hundred ms of wall time to start (the
    // interpreter, numpy), which is that much flight; the mixer descends meanwhile.
    let file = faulty("restart-controller", "py-raise", "raise", 2.0, |t| {
        let t = e2e::replace(&t, "mode = \"lockstep\"", "mode = \"realtime\"");
        // Its envelope was for a Rust successor, up in milliseconds; how far the vehicle
        // descends meanwhile depends on the machine's load here.
        let t: String = t
            .lines()
            .filter(|l| !l.starts_with("envelope-"))
            .map(|l| format!("{l}\n"))
            .collect();
        t + "\n[mixer]\nfailsafe = \"descend\"\n"
    });
    let id = run_id("py-raise");
    let out = start_output(&file, &id, &[], WATCHDOG);
    let j = out.json();
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stderr.contains("RuntimeError: a bug in the controller"),
        "{}",
        out.stderr
    );
    assert_eq!(j["restarts"], 1, "{j}");
    assert_eq!(j["recording_complete"], true, "{j}");
    let ev = events(&j);
    let exited = ev
        .iter()
        .find(|(k, s, _)| k == "process-exited" && s == "controller")
        .expect("the exit is an event");
    assert!((2.0..2.2).contains(&exited.2), "{ev:?}");
    assert!(
        ev.iter()
            .any(|(k, s, _)| k == "process-restarted" && s == "controller")
    );
    // The successor flew: the mixer's failsafe ended, the wrenches came again, the vehicle
    // reached the mission's waypoint, and the successor stopped cleanly at the end.
    let failsafe: Vec<(f64, String)> = j["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter(|e| e["kind"] == "mixer-failsafe")
        .map(|e| {
            let t = e["t_s"].as_f64().unwrap_or(-1.0);
            (t, e["detail"].as_str().unwrap_or("").to_string())
        })
        .collect();
    let ended = failsafe
        .last()
        .filter(|(t, d)| *t > exited.2 && d.ends_with("-> none"))
        .unwrap_or_else(|| panic!("the failsafe did not end: {failsafe:?}"));
    let back = [exited.2, ended.0];
    let mcap = e2e::recording(&id);
    let after = e2e::recorded(&mcap, "/controller/wrench")
        .iter()
        .filter(|w| e2e::sim_ns(w) as f64 * 1e-9 > back[1])
        .count();
    assert!(after > 1000, "{after} wrenches after the failsafe ended");
    let truth = e2e::recorded(&mcap, "/plant/truth");
    let end = &truth.last().expect("truth")["pos_g_m"];
    let p: Vec<f64> = (0..3).map(|k| end[k].as_f64().expect("a number")).collect();
    let off = ((p[0] - 1.0).powi(2) + p[1].powi(2) + (p[2] - 2.0).powi(2)).sqrt();
    assert!(
        off < 0.1,
        "the successor flew the mission to [1, 0, 2]: at {p:?}"
    );
    assert_eq!(j["services"]["controller"]["exit"], "ok", "{j}");
}

#[test]
fn a_python_controller_that_hangs_is_detected_and_killed_at_the_end() {
    if python().is_none() {
        return;
    }
    let _rt = e2e::realtime_lock();
    let file = faulty("stall-controller", "py-hang", "hang", 1.0, |t| {
        // Its envelope was for a 0.3 s stall; this one lasts.
        let t = e2e::replace(&t, "time-limit-s = 4.0", "time-limit-s = 2.5");
        t.lines()
            .filter(|l| !l.starts_with("envelope-"))
            .collect::<Vec<_>>()
            .join("\n")
    });
    let id = run_id("py-hang");
    let out = start_output(&file, &id, &[], WATCHDOG);
    let j = out.json();
    let ev = events(&j);
    // The mixer's failsafe within its link timeout, the heartbeat lost within 0.5 s of the
    // last health report.
    let failsafe = ev
        .iter()
        .find(|(k, s, _)| k == "mixer-failsafe" && s == "mixer")
        .unwrap_or_else(|| panic!("no failsafe: {ev:?}"));
    assert!((1.0..1.1).contains(&failsafe.2), "{ev:?}");
    let lost = ev
        .iter()
        .find(|(k, s, _)| k == "heartbeat-lost" && s == "controller")
        .unwrap_or_else(|| panic!("no heartbeat lost: {ev:?}"));
    assert!((1.0..1.7).contains(&lost.2), "{ev:?}");
    // Deaf to SIGTERM: killed once the run ends, which says so and fails.
    assert_eq!(out.code, 3, "{}", out.stdout);
    let failures = j["failures"].to_string();
    assert!(failures.contains("did not stop on SIGTERM"), "{failures}");
    assert_eq!(j["recording_complete"], true, "{j}");
}

#[test]
fn a_python_controller_s_nan_wrench_is_refused_by_the_mixer() {
    if python().is_none() {
        return;
    }
    let file = faulty("corrupt-wrench", "py-nan", "nan", 2.0, |t| t);
    let id = run_id("py-nan");
    let out = start_output(&file, &id, &[], WATCHDOG);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    let j = out.json();
    assert_eq!(j["expectations_met"], true, "{:#}", j["failures"]);
    // Each of the 20 NaN wrenches refused, the last allocation held meanwhile.
    assert_eq!(j["services"]["mixer"]["rejected_inputs"], 20, "{j}");
    let ev = events(&j);
    let held: Vec<f64> = ev
        .iter()
        .filter(|(k, s, _)| k == "mixer-failsafe" && s == "mixer")
        .map(|e| e.2)
        .collect();
    assert_eq!(held, vec![2.0, 2.02], "{ev:?}");
    assert_eq!(j["recording_complete"], true, "{j}");
}
