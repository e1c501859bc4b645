//! The guidance on another host, through the real binaries on the loopback: `guidance
//! --zenoh ENDPOINT` serves a run that `launcher start --remote guidance=ENDPOINT` offers it.
//! In lockstep the flight is the local one to the bit; in realtime it reaches the wayset, each
//! deadline miss caught by the ladder, and the summary says how long a plan took to come
//! back; a cut of the link for 1 s takes the controller down its ladder (shifted plan, then
//! hold) and back, and every process exits 0; a slower link for 1 s delays that second's
//! plans only. (Hosts in network namespaces: `tests/tests/hosts.rs`.)

use e2e::{ChildGuard, free_port, run_id, wait_child};
use std::process::{Command, Stdio};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(180);

/// `guidance --zenoh tcp/127.0.0.1:<port> --runs <runs>` (on the first core the launcher may
/// use, where its layout puts a local guidance), and its endpoint.
fn remote_guidance(runs: u32) -> (ChildGuard, String) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut cmd = Command::new(e2e::bin("guidance"));
    cmd.args(["--zenoh", &endpoint, "--runs", &runs.to_string()]);
    if let Some(cpu) = first_cpu() {
        cmd.args(["--cpu", &cpu.to_string()]);
    }
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("guidance --zenoh starts");
    (ChildGuard(child), endpoint)
}

/// The lowest core this process may run on.
fn first_cpu() -> Option<usize> {
    // SAFETY: a zeroed cpu_set_t is valid; sched_getaffinity writes at most its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return None;
        }
        (0..libc::CPU_SETSIZE as usize).find(|&c| libc::CPU_ISSET(c, &set))
    }
}

fn flown_remotely(file: &str, name: &str, extra: &[&str]) -> serde_json::Value {
    let (mut g, endpoint) = remote_guidance(1);
    let remote = format!("guidance={endpoint}");
    let mut args = vec!["--remote", remote.as_str()];
    args.extend_from_slice(extra);
    let j = e2e::start_json(file, &run_id(name), &args, WATCHDOG);
    let st = wait_child(&mut g, Duration::from_secs(30), "guidance --zenoh");
    assert!(st.success(), "guidance --zenoh: {st}");
    assert!(
        j["services"]["guidance"]["exit"]
            .as_str()
            .is_some_and(|e| e.starts_with("remote")),
        "{}",
        j["services"]
    );
    assert_eq!(j["remote"]["guidance"], endpoint.as_str());
    j
}

#[test]
fn offboard_guidance_in_lockstep_flies_the_local_flight_to_the_bit() {
    // Not beside the realtime runs of this file.
    let _rt = e2e::realtime_lock();
    let j = flown_remotely("paper-a.toml", "offboard-lockstep", &[]);
    assert_eq!(e2e::digest(&j), e2e::pinned_digest("paper-a"));
    assert_eq!(j["reached_wayset"], true);
    let b = &j["bridge"];
    let carried = |topic: &str| {
        b["topics"]
            .as_array()
            .expect("topics")
            .iter()
            .find(|t| t["topic"] == topic)
            .map_or(0, |t| t["carried"].as_u64().unwrap_or(0))
    };
    // One estimate out per sampling instant, one plan back for each.
    let plans = j["guidance"]["plans"].as_u64().expect("plans");
    assert!(plans >= 40, "{plans} plans");
    assert_eq!(carried("estimator/state"), plans, "{b}");
    assert_eq!(carried("guidance/plan"), plans, "{b}");
}

#[test]
fn offboard_guidance_in_realtime_reaches_the_wayset_with_every_miss_caught() {
    let _rt = e2e::realtime_lock();
    let j = flown_remotely("paper-a.toml", "offboard-realtime", &["--mode", "realtime"]);
    assert_eq!(j["reached_wayset"], true, "{}", j["failures"]);
    // On an idle machine no deadline is missed but, at most, the first sample's: the
    // hardest solve of the flight (5 to 8 SQP iterations from rest, 60 to 80 ms here, where
    // both "hosts" share two cores) meets the 80 ms budget in some runs and not in others.
    // On a loaded one the first few samples' solves miss it too. Whenever one does, its best
    // acceptable iterate flies (degraded), as the ladder says: never no plan.
    let misses: Vec<&serde_json::Value> = j["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter(|e| e["kind"] == "deadline-missed")
        .collect();
    assert!(
        j["guidance_deadline_misses"].as_u64() == Some(misses.len() as u64)
            && misses.iter().all(|e| {
                e["detail"]
                    .as_str()
                    .is_some_and(|d| d.contains("best acceptable iterate"))
            }),
        "{}",
        j["events"]
    );
    assert_eq!(j["guidance"]["no_plan"], 0, "{}", j["guidance"]);
    let d = &j["bridge"]["plan_delay_ms"];
    let link = &j["bridge"]["plan_link_ms"];
    // The delay holds the solve and the link; the link's share is the smaller.
    assert!(d["n"].as_u64().unwrap_or(0) >= 40, "{d}");
    let (p50, link_p50) = (e2e::num(d, "p50"), e2e::num(link, "p50"));
    assert!(p50 > link_p50 && link_p50 > 0.0, "{d} {link}");
}

#[test]
fn a_link_cut_for_1_s_goes_down_the_ladder_and_back() {
    let _rt = e2e::realtime_lock();
    let j = flown_remotely("faults/link-cut.toml", "offboard-cut", &[]);
    assert_eq!(j["reached_wayset"], true, "{}", j["failures"]);
    for (name, s) in j["services"].as_object().expect("services") {
        let exit = s["exit"].as_str().unwrap_or_default();
        assert!(exit == "ok" || exit.starts_with("remote"), "{name}: {exit}");
    }
    let events = j["events"].as_array().expect("events");
    let at = |kind: &str, detail: &str| {
        events
            .iter()
            .find(|e| e["kind"] == kind && e["detail"].as_str().unwrap_or("").contains(detail))
            .map(|e| e["t_s"].as_f64().expect("t_s"))
            .unwrap_or_else(|| panic!("no {kind} '{detail}' in {events:?}"))
    };
    let cut = at("fault-injected", "link-cut");
    let stale = at("control-mode", "-> stale-plan");
    let hold = at("control-mode", "stale-plan -> hold");
    let restored = at("fault-cleared", "link-cut");
    // Back to nominal after the hold: at once when the first plan back is fresh, or through
    // the shifted-plan rung when it is older than the plan timeout (on a loaded machine the
    // first plan back can be one solved from an estimate sent just before the cut came back).
    let nominal = events
        .iter()
        .filter(|e| e["kind"] == "control-mode")
        .filter(|e| {
            e["detail"]
                .as_str()
                .is_some_and(|d| d.ends_with("-> nominal"))
        })
        .filter_map(|e| e["t_s"].as_f64())
        .find(|&t| t > hold)
        .unwrap_or_else(|| panic!("never nominal again after the hold: {events:?}"));
    let between: Vec<&str> = events
        .iter()
        .filter(|e| e["kind"] == "control-mode")
        .filter(|e| e["t_s"].as_f64().is_some_and(|t| t > hold && t < nominal))
        .filter_map(|e| e["detail"].as_str())
        .collect();
    assert!(
        between.is_empty() || between == ["hold -> stale-plan"],
        "{between:?}"
    );
    // The ladder in order, within its timeouts: the plan timeout (0.2 s), then the 0.8 s
    // horizon of the last plan; back to nominal within a second of the link's return (30 ms
    // here on an idle machine, 0.53 s seen in CI on a loaded one: a new session, its
    // declarations, then a solve).
    assert!((cut - 1.0).abs() < 0.01, "cut at {cut}");
    assert!(stale > cut && stale <= cut + 0.25, "stale plan at {stale}");
    assert!(hold > stale && hold <= cut + 0.95, "hold at {hold}");
    assert!(
        (2.0 - 1e-9..2.05).contains(&restored),
        "restored at {restored}"
    );
    assert!(
        nominal > restored && nominal < restored + 1.0,
        "nominal at {nominal}"
    );
    let c = &j["bridge"]["cuts"][0];
    assert!((e2e::num(c, "cut_at_s") - 1.0).abs() < 0.01, "{c}");
    let back = e2e::num(c, "back_at_s");
    assert!(back >= e2e::num(c, "reopened_at_s") && back < 3.5, "{c}");
    assert_eq!(j["bridge"]["cuts"].as_array().map(Vec::len), Some(1));
}

/// `scenarios/faults/link-delay.toml`: 60 ms more each way for 1 s of the flight. The plans
/// of that second come back 120 ms later than the others (what the link adds to a plan,
/// without its solve), the rest as fast as ever; no plan is ever older than the
/// controller's 0.2 s timeout, so the flight stays nominal and reaches the wayset when it
/// would have.
#[test]
fn a_slow_link_delays_the_plans_of_its_window_and_no_others() {
    let _rt = e2e::realtime_lock();
    let j = flown_remotely("faults/link-delay.toml", "offboard-delay", &[]);
    assert_eq!(j["expectations_met"], true, "{}", j["failures"]);
    let events = j["events"].as_array().expect("events");
    assert!(
        events.iter().all(|e| e["kind"] != "control-mode"),
        "the controller left nominal: {events:?}"
    );
    let t = e2e::num(&j, "time_to_wayset_s");
    assert!((t - 4.48).abs() < 0.1, "wayset at {t} s");
    let link = &j["bridge"]["plan_link_ms"];
    let (p50, max) = (e2e::num(link, "p50"), e2e::num(link, "max"));
    // About one plan in five was in the window: the median is a plan outside it.
    assert!(p50 < 30.0, "{link}");
    assert!((120.0..250.0).contains(&max), "{link}");
}

/// `launcher fault-table` flies a link fault's scenario and its clean twin over the link
/// `--remote` names; without one it says it skips them (and exits 0: nothing failed).
#[test]
fn the_fault_table_flies_link_faults_over_a_link_or_says_it_skips_them() {
    let _rt = e2e::realtime_lock();
    let out_dir = e2e::test_logs().join("fault-table-link");
    let out_dir = out_dir.to_str().expect("utf-8");
    let table = |extra: &[&str]| {
        let mut args = vec![
            "fault-table",
            "scenarios/faults/link-cut.toml",
            "--json",
            "--output-dir",
            out_dir,
        ];
        args.extend_from_slice(extra);
        let out = e2e::launcher(&args, WATCHDOG);
        assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
        out
    };
    let out = table(&[]);
    assert!(
        out.stdout.contains("link-cut") && out.stdout.contains("skipped: a link fault needs"),
        "{}",
        out.stdout
    );
    // Both link faults, each with its clean twin: four runs of the remote guidance.
    let (mut g, endpoint) = remote_guidance(4);
    let remote = format!("guidance={endpoint}");
    let out = table(&["scenarios/faults/link-delay.toml", "--remote", &remote]);
    let st = wait_child(&mut g, Duration::from_secs(30), "guidance --zenoh");
    assert!(st.success(), "guidance --zenoh: {st}");
    let rows: Vec<serde_json::Value> = out
        .stdout
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    assert_eq!(rows.len(), 2, "{}", out.stdout);
    for row in &rows {
        assert_eq!(row["exit_faulted"], 0, "{row}");
        assert_eq!(row["exit_clean"], 0, "{row}");
    }
    // The cut sends the controller down its ladder and the flight off its twin's path...
    let cut = &rows[0];
    assert_eq!(cut["fault_response"]["fallback"], "stale-plan", "{cut}");
    assert!(
        e2e::num(&cut["deviation"], "max_position_m") > 0.01,
        "{cut}"
    );
    // ... the slower link does neither: the README's 0.3 mm from the clean twin (a realtime
    // pair, so within a millimetre).
    let delay = &rows[1];
    assert!(delay["fault_response"]["fallback"].is_null(), "{delay}");
    assert!(
        e2e::num(&delay["deviation"], "max_position_m") < 1e-3,
        "{delay}"
    );
}

#[test]
fn bad_remote_requests_are_refused_before_anything_starts() {
    for (args, says) in [
        (vec!["--remote", "guidance"], "SERVICE=ENDPOINT"),
        (
            vec!["--remote", "mixer=tcp/127.0.0.1:7447"],
            "only the guidance",
        ),
        (
            vec!["--remote", "guidance=127.0.0.1:7447"],
            "not a Zenoh endpoint",
        ),
    ] {
        let out = e2e::start_output("paper-a.toml", &run_id("bad-remote"), &args, WATCHDOG);
        assert_eq!(out.code, 2, "{args:?}: {}", out.stderr);
        assert!(out.stderr.contains(says), "{args:?}: {}", out.stderr);
    }
    // A link fault without a link.
    let out = e2e::start_output("faults/link-cut.toml", &run_id("bad-link"), &[], WATCHDOG);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(out.stderr.contains("[bridge]"), "{}", out.stderr);
}
