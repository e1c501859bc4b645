//! The launcher's verdicts and its supervision, end to end over the real processes: a
//! violated expectation exits 1, an unplanned death exits 3, a long stall loses the
//! heartbeat and gets it back, restarts run out at `max-restarts`, and topic faults on the
//! estimate, the plan and the actuator commands are flown through their fallbacks.
//!
//! Every test holds the realtime lock (`e2e::realtime_lock`): the realtime ones are judged on
//! a simulated time that follows the wall clock.

use e2e::{
    count, floats, num, recorded, recording, replace, run_id, sim_ns, start_json, start_output,
};
use ipc_types::{event_kind, failsafe};
use serde_json::Value;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(180);

/// A scenario's text up to its first `[[faults]]` (its faults and expectations cut off).
fn before_faults(text: &str) -> String {
    text[..text.find("[[faults]]").expect("a [[faults]] table")].to_string()
}

/// The recorded events of `kind` about `service`.
fn events(mcap: &[u8], kind: u32, service: &str) -> Vec<Value> {
    recorded(mcap, "/launcher/events")
        .into_iter()
        .filter(|e| e["kind"] == kind && e["service"] == service)
        .collect()
}

#[test]
fn a_violated_expectation_exits_1_and_says_which() {
    let _rt = e2e::realtime_lock();
    // paper-b flies to x = 1 m: an envelope that ends at 0.5 m is violated.
    let file = e2e::variant("paper-b.toml", "paper-b-tight-envelope", |t| {
        replace(
            &t,
            "[expect]\n",
            "[expect]\nenvelope-max-position-m = [0.5, 1.0, 3.0]\n",
        )
    });
    let id = run_id("verdict-expect");
    let out = start_output(&file, &id, &["--no-record"], WATCHDOG);
    assert_eq!(out.code, 1, "{}\n{}", out.stdout, out.stderr);
    let j = out.json();
    assert_eq!(j["expectations_met"], false);
    assert_eq!(j["reached_wayset"], true, "the flight itself went well");
    let failures: Vec<&str> = j["failures"]
        .as_array()
        .expect("failures")
        .iter()
        .map(|f| f.as_str().expect("text"))
        .collect();
    assert_eq!(
        failures.len(),
        1,
        "only the violated expectation: {failures:?}"
    );
    assert!(
        failures[0].contains("x to stay below 0.5 m"),
        "{failures:?}"
    );
    assert!(
        out.stdout.contains("FAILED: expected the true x"),
        "{}",
        out.stdout
    );
    for (svc, f) in j["services"].as_object().expect("services") {
        assert_eq!(f["exit"], "ok", "{svc}");
    }
}

/// A stalled process (the scenario's `stall` of the controller at 1 s, for longer than the
/// launcher waits) stalls a lockstep run, whose plant waits for its commands: after
/// `--stall-timeout-s` without a tick the launcher ends the run, exit 3, the stall named;
/// the stopped process is resumed and stopped with the others, nothing is left in shared
/// memory. (The launcher's watch is the plant's progress, whoever stopped the process.)
#[test]
fn a_stalled_process_exits_3_and_says_so() {
    let _rt = e2e::realtime_lock();
    let id = run_id("verdict-stall");
    let file = e2e::variant("paper-a.toml", "paper-a-stalled", |t| {
        t + "\n[[faults]]\nkind = \"stall\"\nservice = \"controller\"\nat-s = 1.0\n\
             duration-s = 30.0\n"
    });
    let t0 = std::time::Instant::now();
    let out = start_output(
        &file,
        &id,
        &["--no-record", "--stall-timeout-s", "1"],
        WATCHDOG,
    );
    assert_eq!(out.code, 3, "{}\n{}", out.stdout, out.stderr);
    // Ended by the watch, not by the stall's own end 30 s later.
    assert!(t0.elapsed() < Duration::from_secs(20), "{:?}", t0.elapsed());
    let j = out.json();
    let failures = j["failures"].to_string();
    assert!(
        failures.contains("process stall: no plant/truth for 1 s"),
        "{failures}"
    );
    assert!((num(&j, "sim_time_s") - 1.0).abs() < 0.01, "{j}");
}

/// A process that dies outside the scenario (no fault, no restart policy) fails the run:
/// exit 3, the process named with its signal, the others stopped cleanly, nothing left in
/// shared memory, the recording closed.
#[test]
fn an_unplanned_death_exits_3_and_names_the_process() {
    let _rt = e2e::realtime_lock();
    let id = run_id("verdict-death");
    let killer = {
        let id = id.clone();
        std::thread::spawn(move || {
            e2e::wait_flying(&id, Duration::from_millis(1000));
            let pid = e2e::service_pid(&id, "controller").expect("the controller's pid");
            // SAFETY: kill(2) of the run's controller, found by its command line.
            unsafe { libc::kill(pid, libc::SIGKILL) };
        })
    };
    let out = start_output("paper-a.toml", &id, &["--mode", "realtime"], WATCHDOG);
    killer.join().expect("the killer");
    assert_eq!(out.code, 3, "{}\n{}", out.stdout, out.stderr);
    let j = out.json();
    assert_eq!(j["expectations_met"], false);
    let failures = j["failures"].to_string();
    assert!(
        failures.contains("process controller") && failures.contains("SIGKILL"),
        "{failures}"
    );
    assert!(
        j["services"]["controller"]["exit"]
            .as_str()
            .expect("exit")
            .contains("SIGKILL"),
        "{j}"
    );
    for s in ["plant", "estimator", "mixer", "guidance", "recorder"] {
        assert_eq!(j["services"][s]["exit"], "ok", "{s}: {j}");
    }
    assert_eq!(j["recording_complete"], true, "{j}");
    let mcap = recording(&id);
    assert_eq!(
        events(&mcap, event_kind::PROCESS_EXITED, "controller").len(),
        1
    );
    // The run ended at the death, not at its end condition (paper-a reaches the wayset at
    // 4.5 s and holds it 0.5 s): killed after ~1 s of flight.
    assert!(num(&j, "sim_time_s") < 4.0, "{j}");
    assert_eq!(j["reached_wayset"], false);
}

/// A realtime stall of the controller longer than the heartbeat timeout (0.5 s of simulated
/// time): the launcher reports the heartbeat lost within the timeout of the stall's start,
/// and back when the process resumes; the mixer's failsafe engages meanwhile.
#[test]
fn a_long_stall_loses_the_heartbeat_and_gets_it_back() {
    let _rt = e2e::realtime_lock();
    let file = e2e::variant(
        "faults/stall-controller.toml",
        "stall-controller-long",
        |t| {
            before_faults(&t)
                + "[[faults]]\nkind = \"stall\"\nservice = \"controller\"\nat-s = 2.0\nduration-s = 1.0\n\n\
               [expect]\nfallback = \"mixer-failsafe\"\nfallback-within-s = 0.05\n"
        },
    );
    let id = run_id("heartbeat");
    let j = start_json(&file, &id, &[], WATCHDOG);
    assert_eq!(j["expectations_met"], true, "{:#}", j["failures"]);
    let mcap = recording(&id);
    let lost = events(&mcap, event_kind::HEARTBEAT_LOST, "controller");
    let back = events(&mcap, event_kind::HEARTBEAT_BACK, "controller");
    assert_eq!((lost.len(), back.len()), (1, 1), "{lost:?} {back:?}");
    let (t_lost, t_back) = (sim_ns(&lost[0]), sim_ns(&back[0]));
    // Its last heartbeat came before 2.0 s: lost 0.5 s after it. Back once it resumes (the
    // event carries the sim time of the controller's own report, which catches up from the
    // inputs it had queued).
    assert!(
        (2_400_000_000..=2_550_000_000).contains(&t_lost),
        "lost at {t_lost}"
    );
    assert!(
        t_back > t_lost && t_back <= 3_300_000_000,
        "back at {t_back}"
    );
}

/// Restarts run out: the controller may be restarted once; killed twice, it stays dead
/// after the second kill, and the mixer's failsafe takes over.
#[test]
fn restarts_run_out_at_max_restarts() {
    let _rt = e2e::realtime_lock();
    let file = e2e::variant(
        "faults/restart-controller.toml",
        "restart-controller-twice",
        |t| {
            replace(&before_faults(&t), "max-restarts = 2", "max-restarts = 1")
                + "[[faults]]\nkind = \"kill\"\nservice = \"controller\"\nat-s = 1.0\n\n\
                   [[faults]]\nkind = \"kill\"\nservice = \"controller\"\nat-s = 2.0\n\n\
                   [expect]\nrestarts = 1\n"
        },
    );
    let id = run_id("restarts-out");
    let j = start_json(&file, &id, &[], WATCHDOG);
    assert_eq!(j["expectations_met"], true, "{:#}", j["failures"]);
    assert_eq!(j["restarts"], 1);
    let exit = j["services"]["controller"]["exit"].as_str().expect("exit");
    assert!(exit.starts_with("killed by the scenario"), "{exit}");
    let mcap = recording(&id);
    let restarted = events(&mcap, event_kind::PROCESS_RESTARTED, "controller");
    assert_eq!(restarted.len(), 1, "{restarted:?}");
    assert_eq!(sim_ns(&restarted[0]), 1_000_000_000);
    assert_eq!(
        events(&mcap, event_kind::PROCESS_EXITED, "controller").len(),
        2
    );
    // After the second kill the link is lost for good: motors off from 2.03 s to the end.
    let acts = recorded(&mcap, "/mixer/actuators");
    let off = acts
        .iter()
        .find(|a| sim_ns(a) >= 2_000_000_000 && a["failsafe"] == failsafe::MOTORS_OFF)
        .map(sim_ns)
        .expect("motors off");
    assert!(off <= 2_050_000_000, "{off}");
    assert!(
        acts.iter()
            .filter(|a| sim_ns(a) >= off)
            .all(|a| a["failsafe"] == failsafe::MOTORS_OFF)
    );
    // Between the kills the successor flew: nominal wrenches after 1.0 s.
    assert!(recorded(&mcap, "/controller/wrench").iter().any(|w| {
        (1_000_000_000..2_000_000_000).contains(&sim_ns(w))
            && w["mode"] == ipc_types::control_mode::NOMINAL
    }));
}

/// The estimate is dropped for 0.1 s: past its 20 ms timeout the controller dead-reckons
/// (DESCENT), and flies nominal again once estimates come back; the drop shows as a gap.
#[test]
fn a_dropped_estimate_is_dead_reckoned_through() {
    let _rt = e2e::realtime_lock();
    let file = e2e::variant("faults/drop-wrench.toml", "drop-state", |t| {
        before_faults(&t)
            + "[[faults]]\nkind = \"topic-drop\"\ntopic = \"estimator/state\"\nat-s = 2.0\nduration-s = 0.1\n\n\
               [expect]\nfallback = \"controller-descent\"\nfallback-within-s = 0.03\n\
               envelope-min-position-m = [-0.3, -0.3, 1.8]\n"
    });
    let id = run_id("drop-state");
    let j = start_json(&file, &id, &[], WATCHDOG);
    assert_eq!(j["expectations_met"], true, "{:#}", j["failures"]);
    assert!(count(&j, "recording_gaps") > 0, "the drop shows as a gap");
    let mcap = recording(&id);
    let wrenches = recorded(&mcap, "/controller/wrench");
    let descent = wrenches
        .iter()
        .find(|w| w["mode"] == ipc_types::control_mode::DESCENT)
        .map(sim_ns)
        .expect("dead reckoning");
    assert!(
        (2_000_000_000..=2_030_000_000).contains(&descent),
        "{descent}"
    );
    assert!(
        wrenches
            .iter()
            .any(|w| sim_ns(w) > 2_100_000_000 && w["mode"] == ipc_types::control_mode::NOMINAL),
        "nominal again after the drop"
    );
}

/// The plan is dropped for 0.5 s of a guided flight: the controller follows the last plan
/// shifted by time (STALE_PLAN), then fresh plans again; the flight reaches the waypoint.
#[test]
fn a_dropped_plan_is_flown_on_the_shifted_plan() {
    let _rt = e2e::realtime_lock();
    let file = e2e::variant("faults/kill-guidance.toml", "drop-plan", |t| {
        before_faults(&t)
            + "[[faults]]\nkind = \"topic-drop\"\ntopic = \"guidance/plan\"\nat-s = 1.0\nduration-s = 0.5\n\n\
               [expect]\nfallback = \"stale-plan\"\nfallback-within-s = 0.15\n"
    });
    let id = run_id("drop-plan");
    let j = start_json(&file, &id, &[], WATCHDOG);
    assert_eq!(j["expectations_met"], true, "{:#}", j["failures"]);
    let mcap = recording(&id);
    let wrenches = recorded(&mcap, "/controller/wrench");
    let stale = wrenches
        .iter()
        .find(|w| w["mode"] == ipc_types::control_mode::STALE_PLAN)
        .map(sim_ns)
        .expect("the shifted plan");
    assert!((1_000_000_000..=1_150_000_000).contains(&stale), "{stale}");
    assert!(
        !wrenches
            .iter()
            .any(|w| w["mode"] == ipc_types::control_mode::HOLD),
        "the shifted plan lasts 2 s: no hold"
    );
    let nominal_again = wrenches
        .iter()
        .find(|w| sim_ns(w) > stale && w["mode"] == ipc_types::control_mode::NOMINAL)
        .map(sim_ns)
        .expect("fresh plans again");
    assert!(nominal_again <= 1_650_000_000, "{nominal_again}");
    // The five samples of the drop are missing from the recording, the others are there.
    let plans: Vec<u64> = recorded(&mcap, "/guidance/plan")
        .iter()
        .map(sim_ns)
        .collect();
    assert!(
        !plans
            .iter()
            .any(|t| (1_000_000_000..1_500_000_000).contains(t)),
        "{plans:?}"
    );
    assert!(plans.contains(&1_500_000_000), "{plans:?}");
    // On its way at the 4 s time limit (the clean flight is there at ~4.5 s).
    let last = recorded(&mcap, "/plant/truth").pop().expect("truth");
    let p = floats(&last, "pos_g_m");
    assert!(p[0] > 0.8 && (p[2] - 2.0).abs() < 0.05, "{p:?}");
}

/// The actuator commands are dropped for 50 ms in realtime: the plant holds the previous
/// command and counts each tick late; the flight goes on. (In lockstep the scenario is
/// refused: the lockstep plant advances only on each tick's command.)
#[test]
fn dropped_actuator_commands_are_held_by_the_plant() {
    let _rt = e2e::realtime_lock();
    let faults = "[[faults]]\nkind = \"topic-drop\"\ntopic = \"mixer/actuators\"\nat-s = 2.0\nduration-s = 0.05\n";
    let file = e2e::variant("faults/drop-wrench.toml", "drop-actuators", |t| {
        before_faults(&t) + faults + "\n[expect]\nenvelope-min-position-m = [-0.3, -0.3, 1.8]\n"
    });
    let id = run_id("drop-actuators");
    let j = start_json(&file, &id, &[], WATCHDOG);
    assert_eq!(j["expectations_met"], true, "{:#}", j["failures"]);
    assert!(count(&j, "late_commands") >= 50, "{j}");
    assert_eq!(count(&j, "truth_gaps"), 0);
    let lockstep = e2e::variant("faults/drop-wrench.toml", "drop-actuators-lockstep", |t| {
        replace(
            &before_faults(&t),
            "mode = \"realtime\"",
            "mode = \"lockstep\"",
        ) + faults
    });
    let out = e2e::launcher(&["check", &lockstep], Duration::from_secs(30));
    assert_eq!(out.code, 2, "{}", out.stdout);
    assert!(
        out.stderr.contains("faults[0].topic") && out.stderr.contains("realtime"),
        "{}",
        out.stderr
    );
}

/// The guidance's realtime paths, with a wall budget of 12 ms (a warm solve of scenario A
/// takes ~10 ms here, one SQP iteration ~7 ms): solves that hit the budget publish their best
/// acceptable iterate (DEGRADED), or the previous plan shifted; each plan is solved for the
/// sample after the state it comes from and takes effect there (its solve, within 12 ms,
/// always ends before); every miss is counted.
#[test]
fn a_starved_realtime_guidance_publishes_at_its_budget() {
    let _rt = e2e::realtime_lock();
    // And for three samples a budget of 1 us, which no machine meets: misses whatever the
    // machine's speed (12 ms is met by every solve on a fast enough one).
    let file = e2e::variant("paper-a.toml", "paper-a-rt-12ms", |t| {
        replace(&t, "budget-ms = 80.0", "budget-ms = 12.0")
            + "\n[[guidance.budget-changes]]\nt-s = 1.0\nbudget-ms = 0.001\n\n\
               [[guidance.budget-changes]]\nt-s = 1.3\nbudget-ms = 12.0\n"
    });
    let id = run_id("guidance-rt-budget");
    let out = start_output(&file, &id, &["--mode", "realtime"], WATCHDOG);
    // Starved, the flight may miss paper-a's own expectations (exit 1); it must not fail.
    assert!(
        out.code == 0 || out.code == 1,
        "{}\n{}",
        out.stdout,
        out.stderr
    );
    let j = out.json();
    let mcap = recording(&id);
    let end_ns = (num(&j, "sim_time_s") * 1e9).round() as u64;
    // The plans of the flight: those solved from its states.
    let plans: Vec<Value> = recorded(&mcap, "/guidance/plan")
        .into_iter()
        .filter(|p| p["header"]["source_sim_time_ns"].as_u64() <= Some(end_ns))
        .collect();
    // Starved, the flight is not paper-a's: it may reach the wayset at 2.6 s or never (15
    // s); either way a plan for nearly every sampling instant it had.
    let samples = (num(&j, "sim_time_s") / 0.1).floor() as usize;
    assert!(
        plans.len() >= 20 && plans.len() + samples / 10 >= samples,
        "{} plans over {samples} samples",
        plans.len()
    );
    let mut missed = 0;
    let mut starved = 0;
    // The first plan was solved before the clock started, from the scenario's initial
    // state, and is in force from t = 0; the state of t = 0 gives the plan of t = 0.1 s.
    assert_eq!(
        (sim_ns(&plans[0]), plans[0]["start_ns"].as_u64()),
        (0, Some(0))
    );
    for p in &plans[1..] {
        let t_k = sim_ns(p);
        let from = p["header"]["source_sim_time_ns"]
            .as_u64()
            .expect("source time");
        let solve = p["solve_ns"].as_u64().expect("solve_ns");
        let start = p["start_ns"].as_u64().expect("start_ns");
        assert_eq!(t_k, from + 100_000_000, "solved for the next sample");
        assert_eq!(
            start,
            t_k.max(from + solve.div_ceil(1_000_000) * 1_000_000),
            "{t_k}"
        );
        if (1_000_000_000..1_300_000_000).contains(&from) {
            assert_eq!(p["deadline_missed"], 1, "{t_k}: solved within 1 us");
            starved += 1;
        }
        if p["deadline_missed"] == 1 {
            missed += 1;
            // Stopped for the budget (before an iteration that would not fit in it, or at
            // it): never converged.
            assert!(solve > 0, "{t_k}");
            assert_ne!(p["status"], ipc_types::plan_status::CONVERGED);
        }
    }
    // Which of DEGRADED and the shifted plan a missed solve publishes depends on how far
    // the machine got in 12 ms; that choice is the unit test
    // `a_solve_stopped_by_its_budget_is_degraded_or_the_shifted_plan` of the guidance.
    assert_eq!(starved, 3, "the starved samples");
    assert!(missed >= starved);
    // Every plan counted, but the plan of the flight's last state, which may still be in its
    // solve when the launcher drains for the last time (the recorder, stopped after, has it).
    let counted = num(&j["guidance"], "plans") as usize;
    assert!(
        counted == plans.len() || counted + 1 == plans.len(),
        "{counted} plans counted, {} recorded",
        plans.len()
    );
    // And every miss of the plans counted.
    let uncounted = (plans.len() - counted) as u64;
    assert!(
        count(&j, "guidance_deadline_misses") + uncounted >= missed,
        "{missed} missed: {j}"
    );
}

/// Samples the guidance cannot take (it is stalled for 0.345 s of a realtime flight) are
/// counted as deadline misses, and the plans resume after the stall, each still solved for
/// the sample after the state it comes from (the first state after the stall is off the
/// 0.1 s grid).
#[test]
fn skipped_guidance_samples_are_counted_as_misses() {
    let _rt = e2e::realtime_lock();
    let file = e2e::variant("faults/kill-guidance.toml", "stall-guidance", |t| {
        replace(
            &before_faults(&t),
            "mode = \"lockstep\"",
            "mode = \"realtime\"",
        ) + "[[faults]]\nkind = \"stall\"\nservice = \"guidance\"\nat-s = 1.05\nduration-s = 0.345\n"
    });
    let id = run_id("guidance-skip");
    let j = start_json(&file, &id, &[], WATCHDOG);
    let mcap = recording(&id);
    let recorded_plans = recorded(&mcap, "/guidance/plan");
    let plans: Vec<u64> = recorded_plans.iter().map(sim_ns).collect();
    for p in &recorded_plans[1..] {
        let from = p["header"]["source_sim_time_ns"].as_u64();
        assert_eq!(
            Some(sim_ns(p)),
            from.map(|f| f + 100_000_000),
            "solved for the sample after its state: {plans:?}"
        );
    }
    // Stalled from 1.05 to 1.395 s: the states of 1.1 and 1.2 s are never sampled, the one
    // of 1.3 s is sampled late (at 1.395 s).
    let gap = plans.windows(2).map(|w| w[1] - w[0]).max().expect("plans");
    assert!(
        gap >= 300_000_000,
        "largest gap between plans {gap} ns: {plans:?}"
    );
    assert!(count(&j, "guidance_deadline_misses") >= 2, "{j}");
    assert!(
        plans.iter().any(|t| *t >= 1_500_000_000),
        "plans resumed: {plans:?}"
    );
}
