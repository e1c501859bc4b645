//! The guidance beyond scenario A's 1 m step, end to end in lockstep: far and 3D waysets
//! with a yaw, a waypoint route, a start in motion; progress of every plan toward a far
//! wayset; waysets the vehicle can never reach refused before start.

use e2e::{count, launcher, num, run_id, start_json, variant};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(300);

/// The shipped guidance scenarios, each with the time to its wayset that an independent
/// solver of the same problem needs (IPOPT, the L1-penalised terminal set, the plant equal
/// to the model, re-solved every 0.1 s), where there is
/// one.
const SCENARIOS: [(&str, Option<f64>); 7] = [
    ("paper-a", Some(4.50)),
    ("guidance-far", Some(5.7)),
    ("guidance-3d-yaw", Some(6.0)),
    ("guidance-long", Some(10.4)),
    ("guidance-moving-start", None),
    ("guidance-tilted", None),
    ("guidance-waypoints", None),
];

#[test]
fn every_guidance_scenario_reaches_its_wayset_inside_the_rotor_limits() {
    for (name, reference) in SCENARIOS {
        let j = start_json(
            &format!("{name}.toml"),
            &run_id(&format!("reach-{name}")),
            &["--no-record"],
            WATCHDOG,
        );
        assert_eq!(j["reached_wayset"], true, "{name}: {j}");
        let t = num(&j, "time_to_wayset_s");
        if let Some(r) = reference {
            assert!(
                t <= 1.25 * r,
                "{name}: the wayset at {t} s, reference {r} s"
            );
        }
        // Between samples too: no command demanded a spin or tilt beyond the bounds.
        assert_eq!(count(&j, "saturated_commands"), 0, "{name}: {j}");
        assert_eq!(count(&j, "plant_clamps"), 0, "{name}: {j}");
        assert!(num(&j, "max_spin_demand_radps") <= 754.0, "{name}: {j}");
        // After the first second every sample has a plan of its own: no previous plan
        // shifted, no sample without a plan.
        let statuses = j["guidance"]["statuses"].as_str().expect("statuses");
        assert!(
            !statuses[10.min(statuses.len())..].contains(['P', 'N']),
            "{name}: {statuses}"
        );
        assert_eq!(j["guidance"]["previous_shifted"], 0, "{name}: {j}");
    }
}

#[test]
fn a_route_reaches_its_waypoints_in_order_and_the_events_say_when() {
    let j = start_json(
        "guidance-waypoints.toml",
        &run_id("waypoints"),
        &["--no-record"],
        WATCHDOG,
    );
    let wps = j["waypoints"].as_array().expect("waypoints");
    assert_eq!(wps.len(), 3, "{j}");
    let times: Vec<f64> = wps
        .iter()
        .map(|w| w["reached_s"].as_f64().expect("every waypoint reached"))
        .collect();
    assert!(times.windows(2).all(|w| w[0] < w[1]), "in order: {times:?}");
    assert!(times[2] < num(&j, "time_to_wayset_s"), "{j}");
    let events: Vec<&serde_json::Value> = j["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter(|e| e["kind"] == "waypoint-reached")
        .collect();
    assert_eq!(events.len(), 3, "{j}");
    for (e, t) in events.iter().zip(&times) {
        assert!(
            e["detail"]
                .as_str()
                .is_some_and(|d| d.contains(&format!("t = {t:.3} s"))),
            "{e}"
        );
    }
}

/// A plan's predicted terminal position.
fn terminal(plan: &serde_json::Value) -> [f64; 3] {
    let n = plan["horizon"].as_u64().expect("horizon") as usize;
    let x = &plan["x_pred"][n - 1];
    std::array::from_fn(|k| x[k].as_f64().expect("a number"))
}

#[test]
fn every_plan_to_a_far_wayset_ends_nearer_to_it_until_it_is_reached() {
    let id = run_id("far-progress");
    let j = start_json("guidance-far.toml", &id, &[], WATCHDOG);
    assert_eq!(j["reached_wayset"], true, "{j}");
    let plans = e2e::recorded(&e2e::recording(&id), "/guidance/plan");
    let c = [3.0, 0.0, 1.0];
    // The start, [0, 0, 1], is 3 m away.
    let mut last = 3.0;
    let mut checked = 0;
    for p in &plans {
        let x = terminal(p);
        let d = (0..3).map(|k| (x[k] - c[k]).powi(2)).sum::<f64>().sqrt();
        assert!(
            d < last,
            "the plan of t = {} s ends {d:.4} m from the wayset, the one before {last:.4} m",
            e2e::sim_ns(p) as f64 * 1e-9
        );
        checked += 1;
        last = d;
        // Within the wayset's half-widths (0.05 m): the plan reaches it, (27) holds again
        // and nothing is left to gain.
        if (0..3).all(|k| (x[k] - c[k]).abs() <= 0.05 + 1e-6) {
            break;
        }
    }
    assert!(
        checked >= 10 && last <= 0.09,
        "{checked} plans, last {last}"
    );
}

#[test]
fn a_wayset_the_vehicle_can_never_reach_is_refused_by_key() {
    let cases = [
        (
            "below-ground",
            "center-position-m = [1.0, 0.0, 1.0]",
            "center-position-m = [1.0, 0.0, -0.5]",
            "wayset.center-position-m",
        ),
        (
            "no-hover",
            "center-euler-rad = [0.0, 0.0, 0.0]\nhalf-width-position-m",
            "center-euler-rad = [1.2, 0.0, 0.0]\nhalf-width-position-m",
            "wayset.center-euler-rad",
        ),
    ];
    for (name, from, to, key) in cases {
        let file = variant("paper-a.toml", &format!("unreachable-{name}"), |t| {
            // Rotors that tilt at most 0.3 rad cannot hold a hover rolled by 1.2 rad.
            let t = e2e::replace(
                &t,
                "eps-min-rad = -1.5707963267948966",
                "eps-min-rad = -0.3",
            );
            let t = e2e::replace(&t, "eps-max-rad = 1.5707963267948966", "eps-max-rad = 0.3");
            e2e::replace(&t, from, to)
        });
        let out = launcher(&["start", &file, "--no-record"], WATCHDOG);
        assert_eq!(out.code, 2, "{name}");
        let err = &out.stderr;
        assert!(err.contains(&format!("key `{key}`")), "{name}: {err}");
    }
    let file = variant("guidance-waypoints.toml", "unreachable-waypoint", |t| {
        e2e::replace(
            &t,
            "center-position-m = [2.0, 2.0, 1.5]",
            "center-position-m = [2.0, 2.0, -1.0]",
        )
    });
    let out = launcher(&["check", &file], WATCHDOG);
    assert_eq!(out.code, 2);
    let err = &out.stderr;
    assert!(
        err.contains("key `guidance.waypoints[1].center-position-m`") && err.contains("ground"),
        "{err}"
    );
}
