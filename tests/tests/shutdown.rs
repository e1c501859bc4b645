//! Shutdown: SIGTERM or SIGINT to the launcher stops the run in order, closes the recording
//! and leaves no shared memory; after a SIGKILL of the launcher its children stop
//! (parent-death signal), the recorder closes its file, and the next start removes the dead
//! run's files.

use e2e::{ChildGuard, bin, run_id, scenario, test_logs};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn spawn_run(id: &str) -> ChildGuard {
    ChildGuard(
        Command::new(bin("launcher"))
            .arg("start")
            .arg(scenario("paper-a.toml"))
            .args(["--mode", "realtime", "--run-id", id, "--output-dir"])
            .arg(test_logs())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("launcher starts"),
    )
}

/// Waits for the launcher to exit by itself (20 s at most); its exit code and stdout.
fn wait_exit(run: &mut ChildGuard) -> (Option<i32>, String) {
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = run.0.try_wait().expect("wait") {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the launcher did not stop"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stdout = String::new();
    if let Some(mut o) = run.0.stdout.take() {
        use std::io::Read;
        o.read_to_string(&mut stdout).expect("stdout");
    }
    (status.code(), stdout)
}

/// A signal to the launcher stops the run in order: the recording, closed, holds every
/// other service's last health (`STOPPING`) in the launcher's stop order, upstream first,
/// so the recorder stopped last; no shared memory is left.
fn signal_stops_the_run_in_order(sig: libc::c_int, name: &str) {
    let _rt = e2e::realtime_lock();
    let id = run_id(name);
    let mut run = spawn_run(&id);
    e2e::wait_flying(&id, Duration::from_millis(1500));
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(run.0.id() as libc::pid_t, sig) };
    let (code, stdout) = wait_exit(&mut run);
    // An interrupted run is a failed run (exit 3), stopped cleanly: every process exited ok.
    assert_eq!(code, Some(3), "{stdout}");
    assert!(stdout.contains("interrupted"), "{stdout}");
    assert!(!stdout.contains("did not stop"), "{stdout}");
    e2e::assert_no_resources(&id);
    let file = test_logs().join(format!("{id}.mcap"));
    let bytes = std::fs::read(&file).expect("the recording");
    assert!(
        mcap::Summary::read(&bytes).expect("valid").is_some(),
        "the recording was not closed"
    );
    let mut stops: Vec<(u64, String)> = Vec::new();
    // Every service of the run (it has no bridge and no MAVLink endpoint).
    for svc in ipc_types::ServiceId::ALL {
        if matches!(
            svc,
            ipc_types::ServiceId::Recorder
                | ipc_types::ServiceId::Bridge
                | ipc_types::ServiceId::Mavlink
        ) {
            continue;
        }
        let health = e2e::recorded(&bytes, &format!("/health/{}", svc.name()));
        let last = health
            .last()
            .unwrap_or_else(|| panic!("no health of {}", svc.name()));
        assert_eq!(
            last["state"],
            ipc_types::service_state::STOPPING,
            "{}: its last health is not STOPPING: {last}",
            svc.name()
        );
        let wall = last["header"]["wall_publish_ns"].as_u64().expect("a stamp");
        stops.push((wall, svc.name().to_string()));
    }
    stops.sort();
    let order: Vec<&str> = stops.iter().map(|(_, n)| n.as_str()).collect();
    let want: Vec<&str> = ipc_types::ServiceId::ALL
        .iter()
        .map(|s| s.name())
        .filter(|n| !matches!(*n, "recorder" | "bridge" | "mavlink"))
        .collect();
    assert_eq!(order, want, "the stop order");
    let _ = std::fs::remove_file(&file);
}

#[test]
fn sigterm_to_the_launcher_stops_the_run_in_order_and_leaves_nothing() {
    signal_stops_the_run_in_order(libc::SIGTERM, "sigterm");
}

#[test]
fn sigint_to_the_launcher_stops_the_run_in_order_and_leaves_nothing() {
    signal_stops_the_run_in_order(libc::SIGINT, "sigint");
}

#[test]
fn a_killed_launchers_run_stops_and_the_next_start_removes_it() {
    let _rt = e2e::realtime_lock();
    let id = run_id("killed");
    let mut run = spawn_run(&id);
    // 2.5 s after the run's files appear: its setup (spawning, READY, the first plan) took
    // up to 0.55 s on a loaded CI machine, and a second of flight must be recorded.
    e2e::wait_flying(&id, Duration::from_millis(2500));
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(run.0.id() as libc::pid_t, libc::SIGKILL) };
    let _ = run.0.wait();
    // The children get SIGTERM from the parent-death signal and stop by themselves.
    let t0 = Instant::now();
    while !runtime::run_is_dead(&id) {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the run's processes did not stop after their launcher was killed"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        !runtime::run_resources(&id).is_empty(),
        "nothing stale to clean"
    );
    // The recorder got its SIGTERM from the kernel like the others and closed its file:
    // the recording of a run whose launcher was killed is finished and holds the flight.
    let file = test_logs().join(format!("{id}.mcap"));
    let bytes = std::fs::read(&file).expect("the recording");
    assert!(
        mcap::Summary::read(&bytes).expect("valid").is_some(),
        "the recorder did not finish its file"
    );
    let truth = e2e::recorded(&bytes, "/plant/truth");
    assert!(truth.len() > 1000, "{} truth messages", truth.len());
    let _ = std::fs::remove_file(&file);
    let out = e2e::launcher(
        &[
            "start",
            scenario("paper-b.toml").to_str().expect("utf-8"),
            "--no-record",
            "--run-id",
            &run_id("after-kill"),
        ],
        Duration::from_secs(120),
    );
    assert_eq!(out.code, 0, "{}\n{}", out.stdout, out.stderr);
    assert!(
        out.stderr.contains(&format!("dead run {id}")),
        "{}",
        out.stderr
    );
    e2e::assert_no_resources(&id);
}
