//! Scenario A of seed 000 end to end: the NMPC guidance as its own process, over real
//! shared memory, in lockstep; its deadline handling; `guidance solve`.

use e2e::{bin, count, num, run_id, scenario, workspace};
use std::process::Command;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(300);

/// Seed 000's scenario A as this stack flies it, checked against an independent solver of
/// the same problem (IPOPT, the L1-penalised terminal set): the wayset at 4.48 s, a largest
/// spin of 581.6 rad/s. Each within 2 %.
const PAPER_A_TIME_TO_WAYSET_S: f64 = 4.48;
const PAPER_A_MAX_SPIN_RADPS: f64 = 581.6;

#[test]
fn paper_a_reaches_the_wayset_inside_the_actuator_limits() {
    let j = e2e::flown("paper-a.toml", &[]);
    assert_eq!(j["reached_wayset"], true, "{j}");
    let t = num(&j, "time_to_wayset_s");
    assert!(
        (t / PAPER_A_TIME_TO_WAYSET_S - 1.0).abs() < 0.02,
        "wayset at {t} s, expected {PAPER_A_TIME_TO_WAYSET_S} s"
    );
    // The paper's Fig. 3: the spin stays below omega_max = 754 rad/s with margin.
    let spin = num(&j, "max_spin_applied_radps");
    assert!(
        (spin / PAPER_A_MAX_SPIN_RADPS - 1.0).abs() < 0.02,
        "max spin {spin} rad/s, expected {PAPER_A_MAX_SPIN_RADPS}"
    );
    assert!(
        num(&j, "max_tilt_rad") <= std::f64::consts::FRAC_PI_2,
        "{j}"
    );
    // The point of the guidance: the allocation never saturates, the plant never clamps.
    assert_eq!(j["saturated_commands"], 0, "{j}");
    assert_eq!(j["plant_clamps"], 0, "{j}");
    let g = &j["guidance"];
    let plans = count(g, "plans");
    // One plan per 0.1 s sample from t = 0 to the end of the flight.
    let samples = (num(&j, "sim_time_s") / 0.1).floor() as u64 + 1;
    assert!(
        plans >= samples - 1 && plans <= samples,
        "{plans} plans, {samples} samples"
    );
    assert!(
        count(g, "converged") >= plans - 2,
        "warm-started solves converge: {j}"
    );
    assert_eq!(count(g, "previous_shifted"), 0, "{j}");
    // In lockstep the budget is in SQP iterations: paper-a never runs out of it.
    assert_eq!(count(&j, "guidance_deadline_misses"), 0, "{j}");
    let s = &g["solve_ms"];
    let (p50, p90, p99, max) = (num(s, "p50"), num(s, "p90"), num(s, "p99"), num(s, "max"));
    assert!(0.0 < p50 && p50 <= p90 && p90 <= p99 && p99 <= max, "{s}");
    assert!(count(g, "iterations_p50") <= count(g, "iterations_max"));
    // The paper's (27) exactly (`spin-margin = 0`): the plans' rotor sets stay within
    // omega_max, the bound inactive (the peak 582 rad/s).
    assert!(
        num(g, "max_predicted_spin_radps") <= 754.0 * (1.0 + 1e-6),
        "{g}"
    );
    assert_eq!(j["services"]["guidance"]["exit"], "ok", "{j}");
}

/// Seed 000 integrates with Euler at 1 ms; the plant's RK4 is kept and `[plant] integrator =
/// "euler"` reproduces the paper's numerics: scenario A flown so is another flight (another
/// digest) that reaches the wayset 6 ms sooner (4.478 s against 4.484 s), its truth within
/// a millimetre of RK4's at every common tick.
#[test]
fn scenario_a_on_euler_is_within_a_millimetre_of_rk4() {
    let rk4 = e2e::flight("paper-a.toml", &[]);
    let euler = e2e::flight("paper-a.toml", &["--set", "plant.integrator=\"euler\""]);
    let (a, b) = (rk4.json(), euler.json());
    assert_eq!(b["expectations_met"], true, "{b}");
    assert_ne!(e2e::digest(&a), e2e::digest(&b));
    let (ta, tb) = (num(&a, "time_to_wayset_s"), num(&b, "time_to_wayset_s"));
    assert!((ta - tb).abs() < 0.02, "RK4 {ta} s, Euler {tb} s");
    let pos = |f: &e2e::Flight| -> Vec<[f64; 3]> {
        e2e::recorded(&f.mcap(), "/plant/truth")
            .iter()
            .map(|m| std::array::from_fn(|k| m["pos_g_m"][k].as_f64().expect("a number")))
            .collect()
    };
    let (pa, pb) = (pos(&rk4), pos(&euler));
    let worst = pa
        .iter()
        .zip(&pb)
        .map(|(x, y)| (0..3).map(|k| (x[k] - y[k]).powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    eprintln!(
        "scenario A: wayset RK4 {ta:.3} s, Euler {tb:.3} s; largest position difference {:.3} mm",
        worst * 1e3
    );
    assert!(worst > 0.0 && worst < 1e-3, "{worst}");
}

/// The paper's finding: without the guidance (scenario B, the step to the wayset flown by
/// the PD law alone, its demands unconstrained) the wayset is reached much faster than with
/// it (scenario A, which keeps the allocation feasible): 0.464 s against 4.484 s here, B in
/// less than a fifth of A's time.
#[test]
fn scenario_b_reaches_the_wayset_much_faster_than_a() {
    let (a, b) = (
        e2e::flown("paper-a.toml", &[]),
        e2e::flown("paper-b.toml", &[]),
    );
    let (ta, tb) = (num(&a, "time_to_wayset_s"), num(&b, "time_to_wayset_s"));
    eprintln!("wayset: A at {ta:.3} s, B at {tb:.3} s");
    assert!(tb > 0.0 && tb < ta / 5.0, "A {ta} s, B {tb} s");
    // And B's speed is what the rotors cannot give: its demand is almost 3 omega_max.
    assert!(num(&b, "max_spin_demand_radps") > 2.5 * 754.0, "{b}");
}

#[test]
fn a_starved_guidance_falls_back_without_stalling_and_recovers() {
    let j = e2e::flown("paper-a-deadline.toml", &[]);
    let statuses = j["guidance"]["statuses"]
        .as_str()
        .expect("statuses")
        .to_string();
    // Samples 10..20 (t = 1.0 .. 1.9 s) had a budget of 1 us: each still got a plan, the
    // previous one shifted, until the no-plan timeout (1 s after the last accepted plan,
    // of t = 0.9 s) marked the plan of 1.9 s `no plan`, said why on the guidance's health,
    // and the launcher turned that into an event.
    assert!(statuses.len() >= 30, "{statuses}");
    assert_eq!(&statuses[10..20], "PPPPPPPPPN", "{statuses}");
    assert_eq!(j["guidance"]["no_plan"], 1, "{j}");
    let reasons: Vec<(f64, &str)> = j["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter(|e| e["kind"] == "health-reason" && e["service"] == "guidance")
        .map(|e| (num(e, "t_s"), e["detail"].as_str().unwrap_or("")))
        .collect();
    assert_eq!(
        reasons.len(),
        2,
        "the reason, then the recovery: {reasons:?}"
    );
    assert!(
        (reasons[0].0 - 1.9).abs() < 1e-9 && reasons[0].1.contains("ran out of their budget"),
        "{reasons:?}"
    );
    assert!(reasons[1].1.starts_with("recovered"), "{reasons:?}");
    assert!(
        j["guidance_deadline_misses"].as_u64().unwrap_or(0) >= 10,
        "{j}"
    );
    // With the budget restored the solves converge again, and the flight ends in the wayset.
    assert!(
        statuses[20..].chars().filter(|&c| c == 'C').count() >= statuses[20..].len() - 1,
        "{statuses}"
    );
    assert_eq!(j["reached_wayset"], true, "{j}");
    assert!(num(&j, "max_spin_applied_radps") <= 754.0, "{j}");
}

#[test]
fn guidance_solve_reports_a_converged_cold_solve() {
    let out = Command::new(bin("guidance"))
        .args([
            "solve",
            scenario("paper-a.toml").to_str().expect("utf-8"),
            "--json",
        ])
        .current_dir(workspace())
        .output()
        .expect("running guidance solve");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_str(stdout.lines().last().expect("a line")).expect("JSON");
    assert_eq!(j["status"], "converged");
    assert!(j["kkt"].as_f64().unwrap_or(1.0) <= 1e-6, "{j}");
    assert!(j["violation"].as_f64().unwrap_or(1.0) <= 1e-6, "{j}");
    assert!(j["max_spin_radps"].as_f64().unwrap_or(1e9) <= 754.0, "{j}");
    assert!(
        j["cost"].as_f64().unwrap_or(0.0) > 0.0 && j["iterations"].as_u64().unwrap_or(0) > 0,
        "{j}"
    );
    let y0 = j["y0"].as_array().expect("y0");
    let xf = j["x_final"].as_array().expect("x_final");
    assert_eq!((y0.len(), xf.len()), (6, 12));
    // x_N inside the wayset (28): |x - w| <= half-width.
    let w = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let hw = [
        0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
    ];
    for i in 0..12 {
        let x = xf[i].as_f64().expect("number");
        assert!((x - w[i]).abs() <= hw[i] + 1e-6, "x_N[{i}] = {x}");
    }
}

#[test]
fn guidance_solve_refuses_a_bad_state() {
    let out = Command::new(bin("guidance"))
        .args([
            "solve",
            scenario("paper-a.toml").to_str().expect("utf-8"),
            "--state",
            "[1, 2]",
        ])
        .output()
        .expect("running guidance solve");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--state"));
}

/// A delay d > 0 in lockstep: the plan solved from the state at t_k takes effect at
/// t_k + d (each plan says so), the controller flies the plan in force (the flight differs
/// from the paper's d = 0 and still reaches the wayset), and the run is deterministic.
#[test]
fn a_lockstep_delay_shifts_every_plan_by_d() {
    let file = e2e::variant("paper-a.toml", "paper-a-delay-50ms", |t| {
        e2e::replace(&t, "delay-s = 0.0 ", "delay-s = 0.05")
    });
    let id = run_id("delay");
    let a = e2e::start_json(&file, &id, &[], WATCHDOG);
    assert_eq!(a["reached_wayset"], true, "{a}");
    let mcap = e2e::recording(&id);
    let plans = e2e::recorded(&mcap, "/guidance/plan");
    assert!(plans.len() >= 40);
    for p in &plans {
        let t_k = e2e::sim_ns(p);
        assert_eq!(p["start_ns"].as_u64(), Some(t_k + 50_000_000), "{t_k}");
    }
    let b = e2e::start_json(&file, &run_id("delay-b"), &["--no-record"], WATCHDOG);
    assert_eq!(e2e::digest(&a), e2e::digest(&b));
    assert_ne!(
        e2e::digest(&a),
        e2e::pinned_digest("paper-a"),
        "the delay changed nothing"
    );
}

/// Starved for longer (from 0.5 s to 3.5 s) on the way to a wayset beyond the horizon's
/// reach (guidance-far: every plan ends at an intermediate target, so no plan flown to its
/// end lands in the wayset), the controller goes down its ladder, read from the recording's
/// own wrenches, as the README says: the plans shifted from the last solved one (of 0.4 s),
/// then, 0.2 s after the last of them (1.3 s: from 1.4 s the plans are `no plan`), that plan
/// shifted by time (stale), then, once its 2 s horizon has run out (3.3 s: a shifted plan
/// keeps its N samples), hold; and nominal again on the first plan after the budget is back
/// (3.5 s).
#[test]
fn a_guidance_starved_past_the_horizon_takes_the_controller_down_to_hold_and_back() {
    let file = e2e::variant("guidance-far.toml", "guidance-far-starved", |t| {
        let t = e2e::replace(
            &t,
            "name = \"guidance-far\"",
            "name = \"guidance-far-starved\"",
        );
        // Three seconds lost: later than the fed flight's bound.
        e2e::replace(&t, "wayset-within-s = 7.1", "wayset-within-s = 12.0")
            + "\n[[guidance.budget-changes]]\nt-s = 0.5\nbudget-ms = 0.001\n\n\
               [[guidance.budget-changes]]\nt-s = 3.5\nbudget-ms = 80.0\n"
    });
    let f = e2e::flight(&file, &[]);
    let j = f.json();
    let statuses = j["guidance"]["statuses"].as_str().expect("statuses");
    assert_eq!(&statuses[..5], "CCCCC", "{statuses}");
    assert_eq!(&statuses[5..14], "PPPPPPPPP", "{statuses}");
    assert_eq!(&statuses[14..35], &"N".repeat(21), "{statuses}");
    let mut modes: Vec<(u64, u64)> = Vec::new();
    for w in e2e::recorded(&f.mcap(), "/controller/wrench") {
        let m = w["mode"].as_u64().expect("a mode");
        if modes.last().is_none_or(|(_, last)| *last != m) {
            modes.push((e2e::sim_ns(&w), m));
        }
    }
    use ipc_types::control_mode::{HOLD, NOMINAL, STALE_PLAN};
    let seq: Vec<u64> = modes.iter().map(|(_, m)| *m).collect();
    assert_eq!(
        seq,
        [NOMINAL, STALE_PLAN, HOLD, NOMINAL].map(u64::from),
        "{modes:?}"
    );
    let (stale, hold, back) = (modes[1].0, modes[2].0, modes[3].0);
    assert!(
        (1_450_000_000..=1_550_000_000).contains(&stale),
        "{modes:?}"
    );
    assert!((3_250_000_000..=3_350_000_000).contains(&hold), "{modes:?}");
    assert!((3_500_000_000..=3_600_000_000).contains(&back), "{modes:?}");
    assert_eq!(j["reached_wayset"], true, "{j}");
}

/// The real-time iteration (`[guidance] method = "rti"`: one QP a sample from the plan
/// prepared between samples) against the converged SQP, both in lockstep, on scenario A and
/// every `guidance-*` scenario: the wayset reached within 2 % of the SQP's time or one
/// sample (0.1 s), whichever is larger, the largest spin within 1 %, no saturated command and
/// no plant clamp, every plan accepted; and one SQP iteration a plan (a waypoint's switch,
/// where the terminal set jumps, is the SQP's sample).
#[test]
fn the_real_time_iteration_flies_as_the_converged_sqp() {
    let mut files = vec!["paper-a.toml".to_string()];
    let mut more: Vec<String> = std::fs::read_dir(workspace().join("scenarios"))
        .expect("scenarios/")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("guidance-") && n.ends_with(".toml"))
        .collect();
    more.sort();
    assert!(more.len() >= 6, "{more:?}");
    files.extend(more);
    for f in &files {
        let sqp = e2e::flown(f, &[]);
        let rti = e2e::flown(f, &["--set", "guidance.method=\"rti\""]);
        assert_eq!(rti["reached_wayset"], true, "{f}: {rti}");
        let (ts, tr) = (num(&sqp, "time_to_wayset_s"), num(&rti, "time_to_wayset_s"));
        assert!(
            (tr - ts).abs() <= (0.02 * ts).max(0.1),
            "{f}: the wayset at {tr} s with RTI, {ts} s with the SQP"
        );
        let (ss, sr) = (
            num(&sqp, "max_spin_demand_radps"),
            num(&rti, "max_spin_demand_radps"),
        );
        assert!(
            (sr / ss - 1.0).abs() <= 0.01,
            "{f}: largest spin {sr} rad/s with RTI, {ss} with the SQP"
        );
        assert_eq!(rti["saturated_commands"], 0, "{f}: {rti}");
        assert_eq!(rti["plant_clamps"], 0, "{f}: {rti}");
        let g = &rti["guidance"];
        assert_eq!(count(g, "plans"), count(g, "converged"), "{f}: {g}");
        assert_eq!(count(g, "iterations_p50"), 1, "{f}: {g}");
    }
}
