//! Shutdown: SIGTERM to the launcher stops the run in order, closes the recording and leaves
//! no shared memory; after a SIGKILL of the launcher its children stop (parent-death signal)
//! and the next start removes the dead run's files.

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

/// Waits until the run's plant is ticking (its files exist and a second has passed).
fn wait_flying(id: &str) {
    let t0 = Instant::now();
    while runtime::run_resources(id).is_empty() && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(1500));
}

#[test]
fn sigterm_to_the_launcher_stops_the_run_and_leaves_nothing() {
    let id = run_id("sigterm");
    let mut run = spawn_run(&id);
    wait_flying(&id);
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(run.0.id() as libc::pid_t, libc::SIGTERM) };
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
    // An interrupted run is a failed run (exit 3), stopped cleanly: every process exited ok.
    assert_eq!(status.code(), Some(3), "{stdout}");
    assert!(stdout.contains("interrupted"), "{stdout}");
    assert!(!stdout.contains("did not stop"), "{stdout}");
    e2e::assert_no_resources(&id);
    let file = test_logs().join(format!("{id}.mcap"));
    let bytes = std::fs::read(&file).expect("the recording");
    assert!(
        mcap::Summary::read(&bytes).expect("valid").is_some(),
        "the recording was not closed"
    );
}

#[test]
fn a_killed_launchers_run_stops_and_the_next_start_removes_it() {
    let id = run_id("killed");
    let mut run = spawn_run(&id);
    wait_flying(&id);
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
