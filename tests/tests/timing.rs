//! `launcher timing` runs and reports. Timings belong to the benchmark, so no figure is
//! asserted against a bound in time, only the relations every honest report satisfies.

use e2e::{bin, run_id, test_logs};
use std::process::Command;

#[test]
fn launcher_timing_runs_and_reports() {
    let _rt = e2e::realtime_lock();
    let id = run_id("timing");
    let out_dir = test_logs();
    let out = Command::new(bin("launcher"))
        .args(["timing"])
        .arg(e2e::scenario("paper-b.toml"))
        .args(["--duration", "1", "--load", "1", "--json", "--run-id", &id])
        .arg("--output-dir")
        .arg(&out_dir)
        .output()
        .expect("launcher runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "launcher timing failed: {}\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let last = stdout.lines().last().expect("a JSON line");
    let j: serde_json::Value = serde_json::from_str(last).expect("JSON");
    let t = &j["timing"];
    // Every figure is a distribution of real samples: ordered quantiles, nothing negative
    // but the tick error's (a tick may come early by the spin's resolution).
    for key in [
        "e2e_latency_us",
        "hop_plant_estimator_us",
        "hop_estimator_controller_us",
        "hop_controller_mixer_us",
        "tick_error_us",
        "iceoryx2_hop_us",
        "uds_hop_us",
    ] {
        let q: Vec<f64> = ["p50", "p90", "p99", "p99.9", "max"]
            .iter()
            .map(|p| e2e::num(&t[key], p))
            .collect();
        assert!(q.windows(2).all(|w| w[0] <= w[1]), "{key}: {q:?}");
        if key != "tick_error_us" {
            assert!(q[0] > 0.0, "{key}: {q:?}");
        }
    }
    // The end-to-end latency is the sum of its hops, sample by sample (the same complete
    // chains), so each of its quantiles is at least each hop's and at most their sum's
    // largest: within the histograms' 0.1 % of resolution.
    let hops = [
        "hop_plant_estimator_us",
        "hop_estimator_controller_us",
        "hop_controller_mixer_us",
    ];
    for p in ["p50", "p90", "p99"] {
        let e = e2e::num(&t["e2e_latency_us"], p);
        for k in hops {
            let h = e2e::num(&t[k], p);
            assert!(e >= h * (1.0 - 2e-3), "{p}: end to end {e} us, {k} {h} us");
        }
        let max_sum: f64 = hops.iter().map(|k| e2e::num(&t[k], "max")).sum();
        assert!(
            e <= max_sum * (1.0 + 2e-3),
            "{p}: end to end {e} us above {max_sum}"
        );
    }
    let ticks = e2e::count(t, "ticks");
    let samples = e2e::count(t, "samples");
    let incomplete = e2e::count(t, "incomplete_chains");
    // One second of ticks; every tick's chain complete or counted as incomplete (the
    // observer may join a tick or two late).
    assert!((1000..=1002).contains(&ticks), "{ticks} ticks in 1 s");
    assert!(
        samples + incomplete <= ticks && samples + incomplete + 5 >= ticks,
        "{samples} complete and {incomplete} incomplete chains of {ticks} ticks"
    );
    assert!(samples > 900, "{t}");
    // The chain is on its own core under SCHED_FIFO: a late command is rare.
    let late = e2e::count(t, "late_commands");
    assert!(late * 20 <= ticks, "{late} late commands of {ticks}");
    assert_eq!(
        e2e::count(&j, "late_commands"),
        e2e::count(t, "late_commands")
    );
    // paper-b flies no guidance: no solve, so none missed.
    assert!(j["summary"]["guidance"].is_null(), "{j}");
    assert_eq!(e2e::count(&j, "guidance_deadline_misses"), 0);
    assert_eq!(e2e::count(t, "load"), 1);
    let r = e2e::num(t, "uds_over_iceoryx2_p50");
    let want = e2e::num(&t["uds_hop_us"], "p50") / e2e::num(&t["iceoryx2_hop_us"], "p50");
    assert!((r - want).abs() <= 1e-9 * want, "{r} vs {want}");
    for ext in ["json", "svg", "toml"] {
        let f = out_dir.join(format!("{id}.{ext}"));
        assert!(f.exists(), "{} missing", f.display());
    }
    e2e::assert_no_resources(&id);
}

/// A core the system refuses is reported with the reason, and the run goes on.
#[test]
fn a_refused_realtime_setting_is_reported_and_the_run_goes_on() {
    let _rt = e2e::realtime_lock();
    let text = std::fs::read_to_string(e2e::scenario("paper-b.toml")).expect("paper-b");
    let dir = test_logs();
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("paper-b-bad-cpu.toml");
    std::fs::write(&file, format!("{text}\n[realtime.mixer]\ncpu = 1000\n")).expect("write");
    let j = e2e::start_json(
        file.to_str().expect("utf-8 path"),
        &run_id("rt-refused"),
        &["--no-record", "--mode", "realtime"],
        std::time::Duration::from_secs(120),
    );
    let settings: Vec<String> = j["realtime_settings"]
        .as_array()
        .expect("realtime_settings")
        .iter()
        .map(|v| v.as_str().expect("text").to_string())
        .collect();
    assert!(
        settings
            .iter()
            .any(|s| s.starts_with("mixer:") && s.contains("cpu 1000 refused")),
        "{settings:?}"
    );
    assert_eq!(j["reached_wayset"], true, "{j}");
    // In lockstep the table is not applied: the default lockstep layout is, or its refusal.
    let j = e2e::start_json(
        file.to_str().expect("utf-8 path"),
        &run_id("rt-lockstep"),
        &["--no-record"],
        std::time::Duration::from_secs(120),
    );
    let settings = j["realtime_settings"].to_string();
    assert!(
        settings.contains("(the scenario's [realtime] table is for realtime runs)")
            || settings.contains("the default lockstep layout was not applied"),
        "{settings}"
    );
    assert!(!settings.contains("cpu 1000"), "{settings}");
    assert_eq!(j["reached_wayset"], true, "{j}");
}

/// As root, `[realtime.<service>]` is applied to every thread of each process: SCHED_FIFO at
/// the scenario's priority and the scenario's core (read back from the kernel mid-flight).
#[test]
fn realtime_settings_are_applied_to_every_thread() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        e2e::skip("SCHED_FIFO needs root");
        return;
    }
    let _rt = e2e::realtime_lock();
    let id = run_id("sched");
    let mut run = e2e::spawn_start(
        "timing.toml",
        &["--no-record", "--mode", "realtime", "--run-id", &id],
    );
    // Until every thread of every service has its settings (the launcher applies them once
    // a process is READY), read back from the kernel; what is wrong when the time is up
    // fails the test.
    let check = || -> Result<(), String> {
        for (svc, cpu, priority) in [
            ("plant", 1, Some(80)),
            ("estimator", 1, Some(85)),
            ("controller", 1, Some(85)),
            ("mixer", 1, Some(85)),
            ("guidance", 0, None),
        ] {
            let pid = e2e::service_pid(&id, svc).ok_or(format!("{svc} is not running"))?;
            let tasks: Vec<i32> = std::fs::read_dir(format!("/proc/{pid}/task"))
                .map_err(|e| format!("{svc}: {e}"))?
                .flatten()
                .filter_map(|e| e.file_name().to_string_lossy().parse().ok())
                .collect();
            if tasks.is_empty() {
                return Err(format!("{svc}: no threads"));
            }
            for t in tasks {
                // SAFETY: sched_getscheduler, sched_getparam and sched_getaffinity write
                // only into the values given, which outlive the calls.
                let (policy, param, set) = unsafe {
                    let mut param = libc::sched_param { sched_priority: 0 };
                    let mut set: libc::cpu_set_t = std::mem::zeroed();
                    let policy = libc::sched_getscheduler(t);
                    let ok = libc::sched_getparam(t, &mut param) == 0
                        && libc::sched_getaffinity(
                            t,
                            std::mem::size_of::<libc::cpu_set_t>(),
                            &mut set,
                        ) == 0;
                    if !ok {
                        return Err(format!("{svc} thread {t}: gone"));
                    }
                    (policy, param.sched_priority, set)
                };
                let want = match priority {
                    Some(p) => (libc::SCHED_FIFO, p),
                    None => (libc::SCHED_OTHER, 0),
                };
                if (policy, param) != want {
                    return Err(format!(
                        "{svc} thread {t}: policy {policy} priority {param}, not {want:?}"
                    ));
                }
                for c in 0..2 {
                    // SAFETY: CPU_ISSET reads the set.
                    let on = unsafe { libc::CPU_ISSET(c, &set) };
                    if on != (c == cpu) {
                        return Err(format!("{svc} thread {t}: cpu {c} {on}"));
                    }
                }
            }
        }
        Ok(())
    };
    let t0 = std::time::Instant::now();
    while let Err(e) = check() {
        assert!(t0.elapsed() < std::time::Duration::from_secs(20), "{e}");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    e2e::terminate(&mut run);
    e2e::assert_no_resources(&id);
}
