//! The layouts: a realtime run of a scenario without a `[realtime]` table gets the default
//! layout where the machine allows it, says why not where it does not, and a `[realtime]`
//! table overrides it; a lockstep run gets the lockstep layout (blocking waits), a restarted
//! process its predecessor's place, and the flight is the same to the bit as the polling one
//! of a one-core launcher.

use e2e::{launcher_on, run_id, variant};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(120);

/// The summary's `realtime_settings` of a short realtime run of `file`.
fn settings(cpus: Option<&[usize]>, file: &str, tag: &str) -> Vec<String> {
    let id = run_id(tag);
    let out = launcher_on(
        cpus,
        &[
            "start",
            file,
            "--mode",
            "realtime",
            "--no-record",
            "--run-id",
            &id,
            "--json",
        ],
        WATCHDOG,
    );
    let j = out.json();
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    assert_eq!(j["reached_wayset"], true, "{j}");
    e2e::assert_no_resources(&id);
    strings(&j)
}

fn has(settings: &[String], text: &str) -> bool {
    settings.iter().any(|s| s.contains(text))
}

/// Whether this process may use SCHED_FIFO (root, CAP_SYS_NICE or an rtprio limit).
fn fifo_permitted() -> bool {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes `lim`, which outlives the call; geteuid only reads.
    unsafe { libc::getrlimit(libc::RLIMIT_RTPRIO, &mut lim) };
    lim.rlim_cur > 0 || unsafe { libc::geteuid() } == 0
}

#[test]
fn a_scenario_without_a_realtime_table_gets_the_default_layout_where_permitted() {
    let _rt = e2e::realtime_lock();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let s = settings(None, "scenarios/paper-b.toml", "layout-default");
    if cores >= 2 && fifo_permitted() {
        assert!(has(&s, "layout: default"), "{s:?}");
        for service in ["estimator", "controller", "mixer"] {
            assert!(
                has(&s, &format!("{service}: cpu ")) && has(&s, "SCHED_FIFO 85"),
                "{s:?}"
            );
        }
        assert!(has(&s, "plant: deadline spin 300 us"), "{s:?}");
        assert!(!s.iter().any(|x| x.contains("refused")), "{s:?}");
    } else {
        e2e::skip("the default layout needs two cores and SCHED_FIFO");
        assert!(has(&s, "default realtime layout was not applied"), "{s:?}");
    }
}

#[test]
fn the_default_layout_is_refused_with_its_reason_on_one_core() {
    let _rt = e2e::realtime_lock();
    let s = settings(Some(&[0]), "scenarios/paper-b.toml", "layout-one");
    assert!(
        has(
            &s,
            "default realtime layout was not applied (only cpu 0 is available"
        ),
        "{s:?}"
    );
    assert!(
        !has(&s, "SCHED_FIFO 85") && !has(&s, "deadline spin"),
        "{s:?}"
    );
}

#[test]
fn a_realtime_table_overrides_the_default_and_a_missing_core_is_refused() {
    let _rt = e2e::realtime_lock();
    let file = variant("paper-b.toml", "layout-table", |t| {
        t + "\n[realtime.plant]\ncpu = 0\n\n[realtime.mixer]\ncpu = 97\n"
    });
    let s = settings(None, &file, "layout-table");
    assert!(has(&s, "layout: the scenario's [realtime] table"), "{s:?}");
    assert!(
        !has(&s, "layout: default") && !has(&s, "deadline spin"),
        "{s:?}"
    );
    assert!(has(&s, "plant: cpu 0"), "{s:?}");
    assert!(
        has(&s, "mixer: pinning to cpu 97 refused: no such core here"),
        "{s:?}"
    );
    // Only the table's services are placed.
    assert!(!has(&s, "estimator:") && !has(&s, "controller:"), "{s:?}");
}

/// A lockstep run of `file` on `cpus`, with `extra` arguments: its summary.
fn lockstep(cpus: Option<&[usize]>, file: &str, tag: &str, extra: &[&str]) -> serde_json::Value {
    let id = run_id(tag);
    let mut args = vec!["start", file, "--no-record", "--run-id", &id, "--json"];
    args.extend_from_slice(extra);
    let out = launcher_on(cpus, &args, WATCHDOG);
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    e2e::assert_no_resources(&id);
    out.json()
}

/// The summary's `realtime_settings`.
fn strings(j: &serde_json::Value) -> Vec<String> {
    j["realtime_settings"]
        .as_array()
        .expect("realtime_settings")
        .iter()
        .map(|s| s.as_str().expect("text").to_string())
        .collect()
}

/// The estimator killed at 2 s and restarted, in lockstep: on the lockstep layout (blocking
/// waits, the chain under SCHED_FIFO) the successor is put where its predecessor was, and
/// the flight's digest is the pinned one and the same as on one core, where the waits poll.
#[test]
fn lockstep_blocks_on_its_layout_and_flies_the_flight_of_polling_waits() {
    let _rt = e2e::realtime_lock();
    let file = "scenarios/faults/restart-estimator.toml";
    let laid = lockstep(None, file, "layout-lockstep", &[]);
    let s = strings(&laid);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cores >= 2 && fifo_permitted() {
        assert!(has(&s, "layout: default lockstep"), "{s:?}");
        assert!(has(&s, "blocking waits"), "{s:?}");
        assert!(has(&s, "estimator: cpu 1, SCHED_FIFO 85"), "{s:?}");
        assert!(
            has(&s, "restarted estimator: cpu 1, SCHED_FIFO 85"),
            "{s:?}"
        );
        assert!(!has(&s, "refused") && !has(&s, "deadline spin"), "{s:?}");
    } else {
        e2e::skip("the default lockstep layout needs two cores and SCHED_FIFO");
        assert!(has(&s, "default lockstep layout was not applied"), "{s:?}");
    }
    assert_eq!(laid["restarts"], 1, "{laid}");
    let polled = lockstep(Some(&[0]), file, "layout-lockstep-one", &[]);
    let p = strings(&polled);
    assert!(
        has(
            &p,
            "default lockstep layout was not applied (only cpu 0 is available"
        ) && has(&p, "the waits poll"),
        "{p:?}"
    );
    let pinned = e2e::DIGESTS
        .iter()
        .find(|(n, _)| *n == "restart-estimator")
        .map(|(_, d)| *d);
    assert_eq!(laid["truth_digest"].as_str(), pinned, "{laid}");
    assert_eq!(polled["truth_digest"], laid["truth_digest"], "{polled}");
    // `--one-core`: every process on one core, blocking waits, the restarted successor
    // there too; the same flight.
    let one = lockstep(None, file, "layout-one-core", &["--one-core", "0"]);
    let o = strings(&one);
    assert!(
        has(
            &o,
            "layout: one-core lockstep: every process on cpu 0, blocking waits"
        ) && has(&o, "restarted estimator: cpu 0")
            && !has(&o, "SCHED_FIFO"),
        "{o:?}"
    );
    assert_eq!(one["truth_digest"], laid["truth_digest"], "{one}");
}
