//! Reading scenarios end to end: every shipped file valid, each error naming its key, the
//! route's progress and the end condition by hand, mutated files refused or finite.

use super::*;
use std::path::{Path, PathBuf};

/// A route worked by hand: a waypoint held for 0.2 s, one flown through (`pass`), then
/// the wayset. State x = (position, attitude, velocity, body rates).
#[test]
fn a_route_holds_where_it_must_and_flies_through_where_it_may() {
    let at = |p: [f64; 3], v: f64| {
        let mut x = [0.0; 12];
        x[..3].copy_from_slice(&p);
        x[6] = v;
        x
    };
    let box_at = |p: [f64; 3]| Wayset {
        center: at(p, 0.0),
        half_width: [
            0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
        ],
    };
    let ms = 1_000_000u64;
    let mut r = RouteProgress::new(vec![
        Waypoint {
            wayset: box_at([1.0, 0.0, 1.0]),
            hold_ns: 200 * ms,
            pass: false,
        },
        Waypoint {
            wayset: box_at([2.0, 0.0, 1.0]),
            hold_ns: 0,
            pass: true,
        },
        Waypoint {
            wayset: box_at([3.0, 0.0, 1.0]),
            hold_ns: 0,
            pass: false,
        },
    ]);
    // At the first waypoint's position, too fast for its velocity half-width: not there.
    assert!(r.advance(0, &at([1.0, 0.0, 1.0], 0.5)).is_empty());
    // Inside from 1 s: held until 1.2 s, then passed, reached at 1 s.
    assert!(r.advance(1000 * ms, &at([1.0, 0.0, 1.0], 0.0)).is_empty());
    assert!(r.advance(1150 * ms, &at([1.02, 0.0, 1.0], 0.0)).is_empty());
    // Out for a tick: the hold starts again.
    assert!(r.advance(1160 * ms, &at([1.2, 0.0, 1.0], 0.0)).is_empty());
    assert!(r.advance(1170 * ms, &at([1.0, 0.0, 1.0], 0.0)).is_empty());
    assert!(r.advance(1369 * ms, &at([1.0, 0.0, 1.0], 0.0)).is_empty());
    assert_eq!(
        r.advance(1370 * ms, &at([1.0, 0.0, 1.0], 0.0)),
        vec![(0, 1170 * ms)]
    );
    assert_eq!(r.index(), 1);
    // The second is flown through: its position at 2 m/s reaches it, without a hold.
    assert_eq!(
        r.advance(2000 * ms, &at([2.0, 0.0, 1.0], 2.0)),
        vec![(1, 2000 * ms)]
    );
    // The wayset is the end condition's: the route stops before it.
    assert!(r.at_last());
    assert!(r.advance(3000 * ms, &at([3.0, 0.0, 1.0], 0.0)).is_empty());
    assert_eq!(r.index(), 2);
    // Without `pass`, the same fly-through does not reach the second.
    let mut strict = RouteProgress::new(vec![
        Waypoint {
            wayset: box_at([2.0, 0.0, 1.0]),
            hold_ns: 0,
            pass: false,
        },
        Waypoint {
            wayset: box_at([3.0, 0.0, 1.0]),
            hold_ns: 0,
            pass: false,
        },
    ]);
    assert!(strict.advance(0, &at([2.0, 0.0, 1.0], 2.0)).is_empty());
}

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

#[test]
fn every_shipped_scenario_is_valid() {
    let mut n = 0;
    for dir in [scenarios_dir(), scenarios_dir().join("faults")] {
        for entry in std::fs::read_dir(&dir).expect("scenarios/ exists") {
            let path = entry.expect("entry").path();
            if path.extension().is_some_and(|e| e == "toml") {
                Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
    }
    assert!(n >= 20, "expected the shipped scenarios, found {n}");
}

fn base() -> String {
    std::fs::read_to_string(scenarios_dir().join("paper-b.toml")).expect("paper-b.toml")
}

/// paper-b's end: the wayset (x = 1, z = 1 m, +-5 cm) held 0.5 s, or 10 s. By hand, ticks
/// of 1 ms: in at 1.000 s, out at 1.200 s (the hold starts over), in again at 1.300 s,
/// held from then: the flight ends at 1.800 s exactly; a flight that never gets there ends
/// at the time limit.
#[test]
fn the_end_condition_is_the_wayset_held_or_the_time_limit() {
    let sc = Scenario::load(&scenarios_dir().join("paper-b.toml")).expect("paper-b");
    let (inside, outside) = (
        [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [1.2, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let mut end = sc.end_condition();
    let mut done_at = None;
    for ms in 0..3000u64 {
        let x = match ms {
            1000..1200 | 1300.. => &inside,
            _ => &outside,
        };
        let tick = end.tick(ms * 1_000_000, x);
        assert_eq!(tick.in_wayset, Some(std::ptr::eq(x, &inside)));
        if tick.done {
            done_at = Some(ms);
            break;
        }
    }
    assert_eq!(done_at, Some(1800));
    assert!(end.reached);
    assert_eq!(end.entered_ns, Some(1_300_000_000));
    let mut never = sc.end_condition();
    assert!(!never.tick(9_999_000_000, &outside).done);
    let last = never.tick(10_000_000_000, &outside);
    assert!(last.done && !never.reached);
}

fn err(text: &str) -> ScenarioError {
    Scenario::parse(Path::new("test.toml"), text).expect_err("must be refused")
}

#[test]
fn the_bridge_table_is_checked_and_all_expands_to_the_run_s_topics() {
    use ipc_types::Topic;
    let with = |table: &str| format!("{}\n[bridge]\n{table}\n", base());
    let sc = Scenario::parse(
        Path::new("test.toml"),
        &with(
            "export = [\"all\"]\nimport = [\"guidance/plan\"]\nlisten = [\"tcp/127.0.0.1:7447\"]",
        ),
    )
    .expect("valid");
    let b = sc.bridge.expect("a bridge");
    assert_eq!(b.import, vec![Topic::GuidancePlan]);
    // Every topic of paper-b's run (a tilt-quad without guidance), but what is imported,
    // the bridge's own health and the recorder's, the guidance's and what a tilt-quad has
    // not (a battery, a reference).
    assert_eq!(b.export[0], Topic::PlantTruth);
    assert!(!b.export.contains(&Topic::GuidancePlan));
    assert!(!b.export.contains(&Topic::PlantBattery));
    assert!(!b.export.contains(&Topic::Health(ServiceId::Bridge)));
    assert!(!b.export.contains(&Topic::Health(ServiceId::Guidance)));
    assert!(b.export.contains(&Topic::Health(ServiceId::Mixer)));
    assert_eq!(b.export.len(), 13 + 4, "{:?}", b.export);
    for (table, key, says) in [
        (
            "export = [\"plant/lidar\"]",
            "bridge.export[0]",
            "no topic of the stack",
        ),
        (
            "import = [\"plant/battery\"]",
            "bridge.import[0]",
            "has no plant/battery",
        ),
        (
            "export = [\"plant/truth\"]\nimport = [\"plant/truth\"]",
            "bridge.import",
            "one way",
        ),
        (
            "connect = [\"10.0.0.2:7447\"]",
            "bridge.connect[0]",
            "not a Zenoh endpoint",
        ),
        (
            "wait-for-subscribers = true",
            "bridge.wait-for-subscribers",
            "exports none",
        ),
        ("exports = []", "bridge.exports", "unknown field"),
    ] {
        let e = err(&with(table));
        assert_eq!(e.key(), Some(key), "{table}: {e}");
        assert!(e.to_string().contains(says), "{table}: {e}");
    }
    // Link faults are wall time: realtime only.
    let e = err(&format!(
        "{}\n[[faults]]\nkind = \"link-cut\"\nat-s = 1.0\nduration-s = 1.0\n",
        base()
    ));
    assert_eq!(e.key(), Some("faults[0].kind"), "{e}");
    assert!(e.to_string().contains("realtime"), "{e}");
}

#[test]
fn unknown_key_is_refused_with_its_path() {
    let e = err(&base().replace("[vehicle]", "[vehicle]\nwingspan-m = 3.0"));
    assert_eq!(e.key(), Some("vehicle.wingspan-m"), "{e}");
    assert!(
        e.to_string().contains("test.toml") && e.to_string().contains("unknown field"),
        "{e}"
    );
}

/// `[vehicle]` of a tilt-quad is read straight into `VehicleParams`: its keys, gravity's
/// default, and `actuator-limits` apart, each error with its key.
#[test]
fn the_tilt_quad_table_is_read_into_its_parameters() {
    let sc = Scenario::parse(Path::new("test.toml"), &base()).expect("paper-b");
    let VehicleConfig::TiltQuad(t) = sc.vehicle else {
        panic!("a tilt-quad")
    };
    assert_eq!(t.params, vehicle::tilt_quad::VehicleParams::paper());
    assert!(!t.actuator_limits, "paper-b applies the demand");
    let e = err(&base().replace("actuator-limits = false", ""));
    assert_eq!(e.key(), Some("vehicle.actuator-limits"), "{e}");
    let e = err(&base().replace("actuator-limits = false", "actuator-limits = 1"));
    assert_eq!(e.key(), Some("vehicle.actuator-limits"), "{e}");
    let e = err(&base().replace("arm-length-m = 0.36", ""));
    assert_eq!(e.key(), Some("vehicle.arm-length-m"), "{e}");
    let e = err(&base().replace("arm-length-m = 0.36", "arm-m = 0.36"));
    assert_eq!(e.key(), Some("vehicle.arm-m"), "{e}");
}

#[test]
fn wrong_type_is_refused_with_its_path() {
    let e = err(&base().replace("mass-kg = 2.132", "mass-kg = \"heavy\""));
    assert_eq!(e.key(), Some("vehicle.mass-kg"), "{e}");
    assert!(e.to_string().contains("invalid type"), "{e}");
}

#[test]
fn negative_mass_is_refused() {
    let e = err(&base().replace("mass-kg = 2.132", "mass-kg = -2.132"));
    assert_eq!(e.key(), Some("vehicle.mass-kg"), "{e}");
    assert!(e.to_string().contains("positive"), "{e}");
}

#[test]
fn negative_wayset_width_is_refused() {
    let e = err(&base().replace(
        "half-width-velocity-mps = [0.1, 0.1, 0.1]",
        "half-width-velocity-mps = [0.1, -0.1, 0.1]",
    ));
    assert_eq!(e.key(), Some("wayset.half-width-velocity-mps"), "{e}");
}

#[test]
fn hover_above_the_spin_bound_is_refused() {
    let e = err(&base().replace("spin-max-radps = 754.0", "spin-max-radps = 400.0"));
    assert_eq!(e.key(), Some("vehicle.spin-max-radps"), "{e}");
    assert!(e.to_string().contains("hover"), "{e}");
}

#[test]
fn missing_key_is_refused() {
    let e = err(&base().replace("mass-kg = 2.132\n", ""));
    assert!(e.to_string().contains("mass-kg"), "{e}");
}

#[test]
fn sensor_and_estimator_errors_name_their_key() {
    let cases = [
        (
            "[estimator]\nmode = \"kalman\"\n",
            "estimator.mode",
            "filter",
        ),
        (
            "[sensors.mocap]\nrate-hz = 300\n",
            "sensors.mocap.rate-hz",
            "divide 1000",
        ),
        (
            "[sensors.mocap]\nlatency-s = 0.0105\n",
            "sensors.mocap.latency-s",
            "whole number of 1 ms ticks",
        ),
        (
            "[sensors.range]\nmin-m = 5.0\n",
            "sensors.range.max-m",
            "exceed",
        ),
        (
            "[sensors.range]\ndropout-probability = 1.5\n",
            "sensors.range.dropout-probability",
            "[0, 1)",
        ),
        (
            "[sensors.imu]\ngyro-noise-radps = -1.0\n",
            "sensors.imu.gyro-noise-radps",
            "negative",
        ),
        (
            "[estimator]\nattitude-gain-per-s = 150.0\n",
            "estimator.attitude-gain-per-s",
            "stable",
        ),
        (
            "[plant]\ndeadline-spin-us = 1000\n",
            "plant.deadline-spin-us",
            "below",
        ),
        (
            "[[faults]]\nkind = \"sensor-melt\"\nsensor = \"mocap\"\nat-s = 1.0\nduration-s = 1.0\n",
            "faults[0].kind",
            "sensor-dropout",
        ),
        (
            "[[faults]]\nkind = \"sensor-dropout\"\nsensor = \"imu\"\nat-s = 1.0\nduration-s = 1.0\n",
            "faults[0].kind",
            "clock",
        ),
        (
            "[[faults]]\nkind = \"sensor-dropout\"\nsensor = \"lidar\"\nat-s = 1.0\nduration-s = 1.0\n",
            "faults[0].sensor",
            "mocap",
        ),
    ];
    // paper-b states its estimator mode; these cases bring their own table.
    let base = base().replace("[estimator]\nmode = \"truth\"", "");
    for (table, key, reason) in cases {
        let e = err(&format!("{base}\n{table}"));
        assert_eq!(e.key(), Some(key), "{e}");
        assert!(e.to_string().contains(reason), "{e}");
    }
    let ok = Scenario::parse(
        Path::new("t.toml"),
        &format!("{base}\n[estimator]\nmode = \"filter\"\n"),
    )
    .expect("valid");
    assert_eq!(ok.estimator, EstimatorMode::Filter);
    // Filter is the default; paper-b asks for the truth.
    let default = Scenario::parse(Path::new("t.toml"), &base).expect("valid");
    assert_eq!(default.estimator, EstimatorMode::Filter);
    let paper = Scenario::parse(Path::new("t.toml"), &super::tests::base()).expect("valid");
    assert_eq!(paper.estimator, EstimatorMode::Truth);
}

#[test]
fn fault_restart_and_failsafe_errors_name_their_key() {
    let cases = [
        (
            "[[faults]]\nkind = \"kill\"\nservice = \"autopilot\"\nat-s = 1.0\n",
            "faults[0].service",
            "controller",
        ),
        (
            "[[faults]]\nkind = \"kill\"\nservice = \"mixer\"\nat-s = 1.0\nduration-s = 1.0\n",
            "faults[0].duration-s",
            "unknown field",
        ),
        (
            "[[faults]]\nkind = \"topic-drop\"\ntopic = \"plant/imu\"\nat-s = 1.0\nduration-s = 1.0\n",
            "faults[0].topic",
            "sensor-*",
        ),
        (
            "[[faults]]\nkind = \"topic-drop\"\ntopic = \"controller/wrench\"\nat-s = 1.0\n",
            "faults[0].duration-s",
            "missing field",
        ),
        (
            "[[faults]]\nkind = \"topic-delay\"\ntopic = \"controller/wrench\"\nat-s = 1.0\nduration-s = 1.0\ndelay-s = 0.01\n",
            "faults[0].kind",
            "realtime",
        ),
        (
            "[[faults]]\nkind = \"topic-drop\"\ntopic = \"mixer/actuators\"\nat-s = 1.0\nduration-s = 0.1\n",
            "faults[0].topic",
            "realtime",
        ),
        (
            "[[faults]]\nkind = \"topic-corrupt\"\ntopic = \"controller/wrench\"\nat-s = 1.0\nduration-s = 1.0\nvalue = \"huge\"\n",
            "faults[0].value",
            "out-of-range",
        ),
        (
            "[[faults]]\nkind = \"topic-pause\"\ntopic = \"mixer/actuators\"\nat-s = 1.0\nduration-s = 1.0\npause-s = 0.5\n",
            "faults[0].pause-s",
            "[0, 0.1]",
        ),
        (
            "[[faults]]\nkind = \"topic-pause\"\ntopic = \"plant/truth\"\nat-s = 1.0\nduration-s = 1.0\npause-s = 0.01\n",
            "faults[0].topic",
            "sensor-*",
        ),
        (
            "[[mission]]\nt-s = 50.0\nposition-m = [0.0, 0.0, 1.0]\nmanual-throttle = [50.0, 50.0, 50.0, 120.0]\n",
            "mission[1].manual-throttle",
            "[0, 100]",
        ),
        (
            "[[mission]]\nt-s = 50.0\nposition-m = [0.0, 0.0, 1.0]\nmanual-throttle = [50.0, 50.0, 50.0, 50.0]\n",
            "mission[1].manual-throttle",
            "quad-plus",
        ),
        (
            "[[mission]]\nt-s = 50.0\nposition-m = [0.0, 0.0, 1.0]\nidentify-roll-torque-nm = 0.05\n",
            "mission[1].identify-roll-torque-nm",
            "quad-plus",
        ),
        (
            "[[faults]]\nkind = \"commander-silence\"\nat-s = 1.0\n",
            "faults[0].kind",
            "commander-check-timeout-s",
        ),
        (
            "[mixer]\ncommander-check-timeout-s = 0.05\n",
            "mixer.commander-check-timeout-s",
            "two of the commander's check periods",
        ),
        (
            "[[faults]]\nkind = \"rotor-lost\"\nrotor = 5\nat-s = 1.0\n",
            "faults[0].rotor",
            "1 to 4",
        ),
        (
            "[[faults]]\nkind = \"wind-gust\"\nat-s = -1.0\nduration-s = 1.0\n",
            "faults[0].at-s",
            "negative",
        ),
        (
            "[[faults]]\nkind = \"wind-gust\"\nat-s = 1.0\nduration-s = 1.0\nmid-tick = true\n",
            "faults[0].mid-tick",
            "unknown field",
        ),
        (
            "[restart.plant]\npolicy = \"on-failure\"\n",
            "restart.plant",
            "cannot be restarted",
        ),
        (
            "[restart.mixer]\npolicy = \"always\"\n",
            "restart.mixer.policy",
            "on-failure",
        ),
        (
            "[restart.mixer]\npolicy = \"on-failure\"\nmax-restarts = 0\n",
            "restart.mixer.max-restarts",
            "1 to 100",
        ),
        (
            "[mixer]\nfailsafe = \"glide\"\n",
            "mixer.failsafe",
            "descend",
        ),
        (
            "[mixer]\ndescend-thrust-ratio = 1.2\n",
            "mixer.descend-thrust-ratio",
            "below 1",
        ),
        (
            "[mixer]\nlink-timeout-s = 0.0005\n",
            "mixer.link-timeout-s",
            "two ticks",
        ),
        (
            "[mixer]\nrotor-fault-s = 0.0005\n",
            "mixer.rotor-fault-s",
            "two ticks",
        ),
        (
            "[mixer]\nrotor-fault-spin-radps = -1.0\n",
            "mixer.rotor-fault-spin-radps",
            "positive",
        ),
    ];
    for (table, key, reason) in cases {
        let e = err(&format!("{}\n{table}", base()));
        assert_eq!(e.key(), Some(key), "{e}");
        assert!(e.to_string().contains(reason), "{e}");
    }
    let s = Scenario::parse(
        Path::new("t.toml"),
        &format!(
            "{}\n[restart.controller]\npolicy = \"on-failure\"\n[mixer]\nfailsafe = \"descend\"\n",
            base()
        ),
    )
    .expect("valid");
    assert_eq!(s.restart.get(&ServiceId::Controller), Some(&3));
    assert_eq!(s.fallbacks.mixer_failsafe, faults::MixerFailsafe::Descend);
    assert_eq!(s.fallbacks.link_timeout_ns, 30_000_000);
    assert_eq!(s.fallbacks.rotor_fault_spin_radps, 30.0);
    assert_eq!(s.fallbacks.rotor_fault_ns, 20_000_000);
}

/// A kill or stall holds the lockstep plant at the first tick at or after its start,
/// unless it is to land mid-tick; other faults have no breakpoint.
#[test]
fn breakpoints_are_the_first_tick_at_or_after_the_start() {
    let s = Scenario::parse(
        Path::new("t.toml"),
        &format!(
            "{}\n[[faults]]\nkind = \"kill\"\nservice = \"mixer\"\nat-s = 2.0\n\
             [[faults]]\nkind = \"stall\"\nservice = \"controller\"\nat-s = 0.0005\n\
             [[faults]]\nkind = \"kill\"\nservice = \"estimator\"\nat-s = 1.0\nmid-tick = true\n\
             [[faults]]\nkind = \"rotor-lost\"\nrotor = 1\nat-s = 1.0\n",
            base()
        ),
    )
    .expect("valid");
    let b: Vec<_> = s
        .faults
        .iter()
        .map(|f| f.breakpoint_ns(1_000_000))
        .collect();
    assert_eq!(b, [Some(2_000_000_000), Some(1_000_000), None, None]);
    // On at its start, off at its end, in whole nanoseconds.
    let f = faults::Fault {
        start_ns: 300_000_000,
        duration_ns: Some(100_000_000),
        kind: faults::FaultKind::TopicDrop {
            topic: ipc_types::Topic::ControllerWrench,
        },
    };
    assert!(!f.active(299_999_999) && f.active(300_000_000));
    assert!(f.active(399_999_999) && !f.active(400_000_000));
}

/// The gust's 1 - cos profile: zero at both ends, the peak at the middle, and half the
/// peak on average (the integral of (1 - cos 2 pi s) / 2 over [0, 1] is 1/2); a step is
/// the peak throughout; nothing outside the window.
#[test]
fn gust_profile_by_hand() {
    let f = |gust| faults::Fault {
        start_ns: 1_000_000_000,
        duration_ns: Some(2_000_000_000),
        kind: faults::FaultKind::Perturbation {
            force_g_n: [0.0, 10.0, 0.0],
            torque_b_nm: [0.0, 0.0, 1.0],
            gust,
        },
    };
    let g = f(true);
    let at = |t_ms: u64| g.perturbation_at(t_ms * 1_000_000).expect("a perturbation");
    assert_eq!(at(999).0, [0.0; 3]);
    assert!(at(1000).0[1].abs() < 1e-12);
    assert!((at(2000).0[1] - 10.0).abs() < 1e-12 && (at(2000).1[2] - 1.0).abs() < 1e-12);
    assert!((at(1500).0[1] - 5.0).abs() < 1e-12);
    assert_eq!(at(3000).0, [0.0; 3]);
    let mean: f64 = (1000..3000).map(|t| at(t).0[1]).sum::<f64>() / 2000.0;
    assert!((mean - 5.0).abs() < 1e-9, "{mean}");
    let step = f(false);
    assert_eq!(
        step.perturbation_at(1_500_000_000).expect("step").0[1],
        10.0
    );
}

#[test]
fn wayset_contains_its_centre_and_not_beyond() {
    let s = Scenario::parse(Path::new("paper-b.toml"), &base()).expect("valid");
    let mut x = s.wayset.center;
    assert!(s.wayset.contains(&x));
    x[0] += 0.049;
    assert!(s.wayset.contains(&x));
    x[0] += 0.002;
    assert!(!s.wayset.contains(&x));
}

/// Every value of every shipped scenario, replaced in turn by NaN, infinities, huge,
/// tiny, zero and negative numbers and a value of the wrong type: each mutant is
/// refused naming the key (or a key of the same table, or the one it is checked
/// against), or it validates into a scenario whose every number is finite.
#[test]
fn mutated_scenarios_are_refused_by_key_or_stay_finite() {
    use toml::Value;
    fn leaves(v: &Value, key: String, out: &mut Vec<(String, Vec<Leaf>)>, path: Vec<Leaf>) {
        match v {
            Value::Table(t) => {
                for (k, v) in t {
                    let mut p = path.clone();
                    p.push(Leaf::Key(k.clone()));
                    let key = if key.is_empty() {
                        k.clone()
                    } else {
                        format!("{key}.{k}")
                    };
                    leaves(v, key, out, p);
                }
            }
            Value::Array(a) if a.iter().all(Value::is_table) => {
                for (i, v) in a.iter().enumerate() {
                    let mut p = path.clone();
                    p.push(Leaf::Index(i));
                    leaves(v, format!("{key}[{i}]"), out, p);
                }
            }
            Value::Array(a) => {
                for i in 0..a.len() {
                    let mut p = path.clone();
                    p.push(Leaf::Index(i));
                    out.push((key.clone(), p));
                }
            }
            _ => out.push((key, path)),
        }
    }
    #[derive(Clone)]
    enum Leaf {
        Key(String),
        Index(usize),
    }
    fn at<'a>(v: &'a mut Value, path: &[Leaf]) -> &'a mut Value {
        path.iter().fold(v, |v, l| match (l, v) {
            (Leaf::Key(k), Value::Table(t)) => t.get_mut(k).expect("key"),
            (Leaf::Index(i), Value::Array(a)) => &mut a[*i],
            _ => panic!("path"),
        })
    }
    // Checks against another table's value.
    const CROSS: [(&str, &str); 3] = [
        ("sensors.mocap.rate-hz", "estimator.attitude-gain-per-s"),
        (
            "estimator.attitude-gain-per-s",
            "estimator.attitude-gain-per-s",
        ),
        ("guidance.sample-time-s", "guidance.delay-s"),
    ];
    let table_of = |k: &str| -> String {
        match k.rfind('.') {
            Some(i) => k[..i].to_string(),
            None => k.to_string(),
        }
    };
    let mut files = Vec::new();
    for dir in [scenarios_dir(), scenarios_dir().join("faults")] {
        for e in std::fs::read_dir(&dir).expect("scenarios/") {
            let p = e.expect("entry").path();
            if p.extension().is_some_and(|x| x == "toml") {
                files.push(p);
            }
        }
    }
    files.sort();
    let values = [
        Value::Float(f64::NAN),
        Value::Float(f64::INFINITY),
        Value::Float(f64::NEG_INFINITY),
        Value::Float(1e308),
        Value::Float(-1e308),
        Value::Float(1e-320),
        Value::Float(0.0),
        Value::Float(-1.0),
        Value::Integer(i64::MAX),
        Value::Integer(-1),
        Value::String("x".into()),
        Value::Boolean(true),
    ];
    let (mut refused, mut finite) = (0, 0);
    for path in &files {
        let base = Value::Table(file::read(path).expect("readable"));
        let mut found = Vec::new();
        leaves(&base, String::new(), &mut found, Vec::new());
        for (key, leaf) in &found {
            for value in &values {
                let mut m = base.clone();
                let slot = at(&mut m, leaf);
                if std::mem::discriminant(slot) == std::mem::discriminant(value)
                    && !matches!(value, Value::Float(_) | Value::Integer(_))
                {
                    continue;
                }
                *slot = value.clone();
                let Value::Table(t) = m else { unreachable!() };
                let case = format!("{}: {key} = {value}", path.display());
                match Scenario::from_table(path, t) {
                    Err(e) => {
                        let k = e.key().expect("a key").to_string();
                        let related = k == *key
                            || table_of(&k) == table_of(key)
                            || k.starts_with(&format!("{key}."))
                            || CROSS.iter().any(|(a, b)| a == key && *b == k)
                            // The vehicle decides which wayset attitudes it can hover at.
                            || (key.starts_with("vehicle.") && k.ends_with("center-euler-rad"))
                            // A quad-x's trajectory is checked against the vehicle (section
                            // 5.1) and starts at the initial position; its LQR and its hover
                            // at the empty battery's voltage depend on the vehicle's numbers.
                            || (key.starts_with("vehicle.")
                                && ["trajectory", "vehicle.", "controller."].iter().any(|t| k.starts_with(t)))
                            || (key.starts_with("initial.") && k.starts_with("trajectory"))
                            // A ground start ties the initial state, the mission's idle
                            // items and the calibration inside them together.
                            || (["initial.", "mission", "estimator."].iter().any(|t| key.starts_with(t))
                                && (k == "estimator.calibration-s"
                                    || k == "initial.on-ground"
                                    || k.starts_with("mission")))
                            || (key.starts_with("trajectory") && k.starts_with("trajectory"));
                        assert!(related, "{case}: refused on {k}: {e}");
                        refused += 1;
                    }
                    Ok(sc) => {
                        let text = format!("{sc:?}");
                        assert!(
                            !text.contains("NaN") && !text.contains("inf"),
                            "{case}: accepted with a non-finite value"
                        );
                        let extreme = matches!(value, Value::Float(v) if !v.is_finite() || v.abs() > 1e300)
                            || matches!(value, Value::Integer(i64::MAX));
                        assert!(!extreme || key == "run.seed", "{case}: accepted");
                        finite += 1;
                    }
                }
            }
        }
    }
    eprintln!("{refused} refused, {finite} finite");
    // Today's shipped files and values give 38,306 refusals and 4,822 finite values: far
    // fewer means keys or files went untried.
    assert!(
        refused > 30_000 && finite > 4_000,
        "{refused} refused, {finite} finite"
    );
}

/// A ground start and its calibration, refused by key: idle items without a ground start, a
/// ground start in the air or without an idle start, a calibration longer than the time on
/// the ground or for another estimator.
#[test]
fn ground_start_errors_name_their_key() {
    let path = scenarios_dir().join("quad-plus-hover-calibrated.toml");
    let text = std::fs::read_to_string(&path).expect("the scenario");
    let ok = Scenario::parse(&path, &text).expect("valid");
    assert!(ok.on_ground && ok.mission[0].idle && !ok.mission[1].idle);
    assert_eq!(ok.calibration_ns, 2_000_000_000);
    let cases = [
        ("on-ground = true", "", "mission[0].idle", "on the ground"),
        (
            "position-m = [0.0, 0.0, 0.0]\non-ground",
            "position-m = [0.0, 0.0, 0.5]\non-ground",
            "initial.on-ground",
            "z = 0",
        ),
        (
            "idle = true",
            "idle = false",
            "mission[0].idle",
            "take-off after it",
        ),
        (
            "calibration-s = 2.0",
            "calibration-s = 4.0",
            "estimator.calibration-s",
            "at least 4 s",
        ),
        (
            "mode = \"complementary\"",
            "mode = \"truth\"",
            "estimator.calibration-s",
            "complementary",
        ),
    ];
    for (from, to, key, reason) in cases {
        assert!(text.contains(from), "{from}");
        let e = Scenario::parse(&path, &text.replacen(from, to, 1)).expect_err(from);
        assert_eq!(e.key(), Some(key), "{e}");
        assert!(e.to_string().contains(reason), "{e}");
    }
}

/// The quad-plus's two designs: the tune's margin and the pole placement's pair are each
/// refused under the other design, by key; both designs give loops whose margins are
/// computed, the tune's at its target.
#[test]
fn each_pid_design_takes_its_own_keys() {
    let path = scenarios_dir().join("quad-plus-roll-step.toml");
    let text = std::fs::read_to_string(&path).expect("the scenario");
    let with = |extra: &str| Scenario::parse(&path, &format!("{text}\n[controller]\n{extra}\n"));
    let VehicleConfig::QuadPlus(tuned) = with("phase-margin-deg = 50.0").expect("valid").vehicle
    else {
        panic!("a quad-plus")
    };
    assert!((tuned.control.margins[0].phase_margin_deg - 50.0).abs() < 0.5);
    let VehicleConfig::QuadPlus(placed) = with("design = \"poles\"\nattitude-omega-radps = 5.0")
        .expect("valid")
        .vehicle
    else {
        panic!("a quad-plus")
    };
    assert_eq!(placed.control.design, crate::quad_plus::PidDesign::Poles);
    assert!(placed.control.margins[0].phase_margin_deg.is_finite());
    let e = with("attitude-omega-radps = 5.0").expect_err("a poles key under tune");
    assert_eq!(e.key(), Some("controller.attitude-omega-radps"), "{e}");
    assert!(e.to_string().contains("design = \"poles\""), "{e}");
    let e =
        with("design = \"poles\"\nphase-margin-deg = 50.0").expect_err("a tune key under poles");
    assert_eq!(e.key(), Some("controller.phase-margin-deg"), "{e}");
}

#[test]
fn the_mavlink_table_is_checked_key_by_key() {
    let with = |table: &str| format!("{}\n[mavlink]\n{table}\n", base());
    let sc = Scenario::parse(
        Path::new("test.toml"),
        &with("bind = \"127.0.0.1:0\"\nsystem-id = 7\nrates-hz = { ATTITUDE = 50.0, HOME_POSITION = 0.0 }"),
    )
    .expect("valid");
    let m = sc.mavlink.expect("an endpoint");
    assert_eq!((m.bind.port(), m.system_id, m.component_id), (0, 7, 1));
    let at = |name: &str| {
        crate::mavlink::STREAMS
            .iter()
            .position(|s| s.0 == name)
            .expect("a stream")
    };
    assert_eq!(
        (m.rates_hz[at("ATTITUDE")], m.rates_hz[at("HOME_POSITION")]),
        (50.0, 0.0)
    );
    assert_eq!(m.rates_hz[at("HEARTBEAT")], 1.0);
    assert!(m.is_loopback());
    for (table, key, why) in [
        (
            "bind = \"localhost:14580\"",
            "mavlink.bind",
            "no UDP address",
        ),
        ("gcs = [\"127.0.0.1:0\"]", "mavlink.gcs[0]", "port 0"),
        ("system-id = 0", "mavlink.system-id", "1 to 255"),
        ("component-id = 256", "mavlink.component-id", "1 to 255"),
        (
            "origin = [95.0, 8.0, 400.0]",
            "mavlink.origin[0]",
            "[-90, 90]",
        ),
        (
            "rates-hz = { ATTITUDES = 5.0 }",
            "mavlink.rates-hz.ATTITUDES",
            "no stream",
        ),
        (
            "rates-hz = { ATTITUDE = -5.0 }",
            "mavlink.rates-hz.ATTITUDE",
            "negative",
        ),
        (
            "rates-hz = { ATTITUDE = 5000.0 }",
            "mavlink.rates-hz.ATTITUDE",
            "[0, 1000]",
        ),
    ] {
        let e = err(&with(table)).to_string();
        assert!(e.contains(key) && e.contains(why), "{table}: {e}");
    }
}

/// `[mavlink] signing-key-file`: 64 hexadecimal digits (any case, whitespace around),
/// relative to the scenario file; a file that is not there or holds no key is refused,
/// naming the key and the file.
#[test]
fn the_signing_key_is_read_from_its_file_next_to_the_scenario() {
    let dir = std::env::temp_dir().join(format!("fs-signing-key-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a directory");
    let hex = "00112233445566778899AABBCCDDEEFF00112233445566778899aabbccddeeff";
    std::fs::write(dir.join("link.key"), format!("  {hex}\n")).expect("written");
    std::fs::write(dir.join("short.key"), "0011").expect("written");
    let file = dir.join("s.toml");
    let text = base().replace(
        "extends = \"",
        &format!("extends = \"{}/", scenarios_dir().display()),
    );
    std::fs::write(
        &file,
        format!("{text}\n[mavlink]\nsigning-key-file = \"link.key\"\n"),
    )
    .expect("written");
    let sc = Scenario::load(&file).expect("valid");
    let key = sc.mavlink.and_then(|m| m.signing_key).expect("a key");
    let want: Vec<u8> = (0..2).flat_map(|_| (0..16u8).map(|i| i * 0x11)).collect();
    assert_eq!(key.to_vec(), want);
    let with = |table: &str| format!("{}\n[mavlink]\n{table}\n", base());
    for (f, why) in [
        ("short.key", "holds no key"),
        ("none.key", "cannot be read"),
    ] {
        let path = dir.join(f);
        let e = err(&with(&format!(
            "signing-key-file = {:?}",
            path.to_str().expect("utf-8")
        )))
        .to_string();
        assert!(
            e.contains("mavlink.signing-key-file") && e.contains(why) && e.contains(f),
            "{f}: {e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_commander_table_is_checked_key_by_key() {
    use crate::commander::{CommandSource, FailsafeAction};
    let with = |table: &str| format!("{}\n[mavlink]\n[commander]\n{table}\n", base());
    let sc = Scenario::parse(
        Path::new("test.toml"),
        &with("link-lost = \"return\"\ngeofence-min-m = [-5.0, -5.0, -1.0]\ngeofence-max-m = [5.0, 5.0, 3.0]"),
    )
    .expect("valid");
    let c = &sc.commander;
    assert_eq!(
        c.accept,
        vec![CommandSource::Mavlink],
        "the ground link by default"
    );
    assert_eq!(c.link_lost, FailsafeAction::Return);
    assert_eq!(
        c.geofence,
        Some(([-5.0, -5.0, -1.0], [5.0, 5.0, 3.0], FailsafeAction::Hold))
    );
    // Without a ground link nobody commands.
    let alone = Scenario::parse(Path::new("test.toml"), &base()).expect("valid");
    assert!(alone.commander.accept.is_empty());
    for (table, key, why) in [
        (
            "accept = [\"ros3\"]",
            "commander.accept[0]",
            "no command source",
        ),
        (
            "takeoff-altitude-m = 0.0",
            "commander.takeoff-altitude-m",
            "",
        ),
        ("climb-speed-mps = -1.0", "commander.climb-speed-mps", ""),
        ("link-timeout-s = 0.0", "commander.link-timeout-s", ""),
        (
            "link-lost = \"panic\"",
            "commander.link-lost",
            "no failsafe action",
        ),
        (
            "geofence-min-m = [0.0, 0.0, 0.0]",
            "commander.geofence-max-m",
            "both corners",
        ),
        (
            "geofence-min-m = [0.0, 0.0, 0.0]\ngeofence-max-m = [1.0, 0.0, 1.0]",
            "commander.geofence-max-m[1]",
            "not above",
        ),
        (
            "geofence-action = \"hold\"",
            "commander.geofence-action",
            "no geofence",
        ),
    ] {
        let e = err(&with(table)).to_string();
        assert!(e.contains(key) && e.contains(why), "{table}: {e}");
    }
    let e = err(&format!(
        "{}\n[commander]\naccept = [\"mavlink\"]\n",
        base()
    ))
    .to_string();
    assert!(
        e.contains("commander.accept[0]") && e.contains("no MAVLink endpoint"),
        "{e}"
    );
}

/// A fault that loses messages on their way (a dropped topic, a cut link: what was on the
/// wire when it was cut never arrives) lets the recording have gaps; one that only delays
/// them (a slow link) or none does not.
#[test]
fn only_faults_that_lose_messages_allow_recording_gaps() {
    let dir = scenarios_dir().join("faults");
    let allowed = |name: &str| {
        Scenario::load(&dir.join(name))
            .unwrap_or_else(|e| panic!("{e}"))
            .expect
            .gaps_allowed
    };
    assert!(allowed("drop-wrench.toml"));
    assert!(allowed("link-cut.toml"));
    assert!(!allowed("link-delay.toml"));
    assert!(!allowed("delay-wrench.toml"));
    assert!(!allowed("kill-controller.toml"));
}

/// `[model]` over `[vehicle]`: the services' vehicle takes the model's keys (a sub-table's
/// key by key), the plant's keeps the file's; bad model keys are refused as `model.<key>`.
#[test]
fn the_model_lays_its_keys_over_the_vehicle_and_leaves_the_plant_s_alone() {
    let path = scenarios_dir().join("quadx-circle.toml");
    let text = std::fs::read_to_string(&path).expect("the scenario");
    let with = |extra: &str| Scenario::parse(&path, &format!("{text}\n{extra}\n"));
    let plain = with("").expect("valid");
    assert_eq!(plain.model, plain.vehicle);
    assert!(plain.model_keys.is_empty());
    let sc = with(
        "[model]\nmass-kg = 0.8\nrotor-drag-per-s = [0.0, 0.0, 0.0]\n[model.battery]\nk1v = -0.2",
    )
    .expect("valid");
    let (VehicleConfig::QuadX(truth), VehicleConfig::QuadX(model)) = (&sc.vehicle, &sc.model)
    else {
        panic!("a quad-x")
    };
    assert_eq!(truth.params.mass_kg, 0.73);
    assert_eq!(model.params.mass_kg, 0.8);
    assert_eq!(truth.params.drag.d, [0.544, 0.386, 0.0]);
    assert_eq!(model.params.drag.d, [0.0; 3]);
    let (tb, mb) = (
        truth.params.battery.expect("a battery"),
        model.params.battery.expect("a battery"),
    );
    assert_eq!((tb.k1v, mb.k1v), (-0.1704, -0.2));
    // The battery's other keys are the vehicle's.
    assert_eq!((tb.k0v, tb.capacity_ah), (mb.k0v, mb.capacity_ah));
    // Only the model's numbers differ: the same thrust map, the same control.
    assert_eq!(truth.params.thrust_map, model.params.thrust_map);
    assert_eq!(truth.control, model.control);
    assert_eq!(
        sc.model_keys,
        ["battery.k1v", "mass-kg", "rotor-drag-per-s"]
    );
    for (extra, key) in [
        ("[model]\nkind = \"tilt-quad\"", "model.kind"),
        ("[model]\nmass-kg = -0.8", "model.mass-kg"),
        ("[model]\nwingspan-m = 1.0", "model.wingspan-m"),
        ("[model]\nmass-kg = \"heavy\"", "model.mass-kg"),
    ] {
        let e = with(extra).expect_err(extra);
        assert_eq!(e.key(), Some(key), "{extra}: {e}");
    }
    // A tilt-quad's model: its mass the model's, the plant's the file's.
    let path = scenarios_dir().join("paper-a.toml");
    let text = std::fs::read_to_string(&path).expect("paper-a");
    let sc = Scenario::parse(&path, &format!("{text}\n[model]\nmass-kg = 2.0\n")).expect("valid");
    assert_eq!(sc.model.mass_kg(), 2.0);
    assert_ne!(sc.vehicle.mass_kg(), 2.0);
}

/// A quad-plus's stand: its motor model has no voltage, so the supply is one value (seed
/// 003's 3S pack's 11.1 V when left out) and a second is refused by name; its inputs are
/// the 0-100 throttle.
#[test]
fn a_quad_plus_stand_has_one_supply_and_the_throttle_s_range() {
    let path = scenarios_dir().join("quad-plus-throttle-map.toml");
    let text = std::fs::read_to_string(&path).expect("the scenario");
    let with = |sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::parse(&path, &set::apply_to_text(&text, &sets).expect("sets"))
    };
    let sc = with(&[]).expect("valid");
    let cfg = sc.load_cell.expect("a stand");
    assert_eq!((cfg.rotor, cfg.supply_v.clone()), (0, vec![11.1]));
    assert_eq!(cfg.inputs.len(), 11);
    let sc = with(&["load-cell.supply-v=[12.0]"]).expect("one voltage");
    assert_eq!(sc.load_cell.expect("a stand").supply_v, vec![12.0]);
    for (set, says) in [
        ("load-cell.supply-v=[11.1, 12.0]", "no voltage"),
        ("load-cell.inputs=[0.0, 101.0]", "load-cell.inputs"),
    ] {
        let e = with(&[set]).expect_err(set);
        assert!(e.to_string().contains(says), "{set}: {e}");
    }
}
