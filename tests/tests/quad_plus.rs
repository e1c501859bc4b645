//! The "+" quadcopter of seed 003 end to end, in lockstep: the roll step of its Fig. 8 flown
//! by the PIDs through the real processes meets the step response the linear design
//! predicts.

use e2e::{recorded, run_id, sim_ns, start_json};
use std::time::Duration;
use vehicle::quad_plus::pid::{linear_step, step_figures};

#[test]
fn the_roll_step_meets_the_linear_designs_response() {
    let sc = scenario::Scenario::load(&e2e::scenario("quad-plus-roll-step.toml")).expect("valid");
    let scenario::VehicleConfig::QuadPlus(q) = sc.vehicle else {
        panic!("a quad-plus scenario")
    };
    let j = e2e::flown("quad-plus-roll-step.toml", &[]);
    let r = &j["step_response"];
    assert_eq!(r["axis"], "roll", "{j}");
    let step = r["to_rad"].as_f64().expect("a step");
    assert!((step - 10f64.to_radians()).abs() < 1e-12);
    // The prediction: the single-axis model with the same discrete PID.
    let p = q.params;
    let pred = linear_step(
        &q.control.axes[0],
        p.inertia_kgm2[0],
        0.0,
        p.motor_time_constant_s,
        q.control.period_ns as f64 * 1e-9,
        step,
        4.0,
    );
    let (rise, overshoot, settling, _) = step_figures(&pred, 0.0, step, 0.0);
    let (rise, settling) = (rise.expect("rises"), settling.expect("settles"));
    let got = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
    eprintln!(
        "roll step: rise {:.3} s (linear {rise:.3}), overshoot {:.1} % ({overshoot:.1}), settling {:.3} s ({settling:.3})",
        got("rise_time_s"),
        got("overshoot_pct"),
        got("settling_time_s")
    );
    // Within 10 % of the rise and settling times, 5 points of overshoot: the flight adds the
    // coupling to the other axes, the altitude loop and cos(phi), which the model has not.
    assert!((got("rise_time_s") / rise - 1.0).abs() < 0.1);
    assert!((got("overshoot_pct") - overshoot).abs() < 5.0);
    assert!((got("settling_time_s") / settling - 1.0).abs() < 0.1);
    assert!(got("steady_state_error_rad").abs() < 1e-3);
}

/// Seed 003's Tune, flown: each axis's loop designed for a 60 degree phase margin has it
/// (within 3 degrees, from the discrete loop's frequency response), and its 10 degree step
/// overshoots by at most 15 % and settles (2 %) within 3.5 s. The yaw axis, twice the
/// inertia, has gains twice as large and the same figures.
#[test]
fn each_axis_is_tuned_for_a_sixty_degree_phase_margin() {
    for (file, axis) in [
        ("quad-plus-roll-step.toml", "roll"),
        ("quad-plus-pitch-step.toml", "pitch"),
        ("quad-plus-yaw-step.toml", "yaw"),
    ] {
        let j = e2e::flown(file, &[]);
        assert_eq!(j["expectations_met"], true, "{j}");
        let r = &j["step_response"];
        let got = |k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k} in {r}"));
        let d = &r["design"];
        let pm = d["phase_margin_deg"].as_f64().expect("a margin");
        eprintln!(
            "{axis}: crossover {:.2} rad/s, phase margin {pm:.1} deg, gain margin {} dB; rise {:.3} s, overshoot {:.1} %, settling {:.3} s",
            d["crossover_radps"],
            d["gain_margin_db"],
            got("rise_time_s"),
            got("overshoot_pct"),
            got("settling_time_s")
        );
        assert_eq!(r["axis"], axis);
        assert_eq!(d["method"], "tune");
        assert!((pm - 60.0).abs() < 3.0, "{d}");
        assert!(
            d["gain_margin_db"].as_f64().expect("a gain margin") > 6.0,
            "{d}"
        );
        assert!(got("overshoot_pct") <= 15.0, "{r}");
        assert!(got("settling_time_s") < 3.5, "{r}");
    }
}

/// The "+" quad flies the paper's Z-Y-X angles: a reference of roll 0.2, pitch 0.15 and yaw
/// 0.5 rad, the three at once, is met on those angles of the true attitude (to 10 mrad 8 s
/// after the step: 3 and 4 mrad are still in the soft loops' tails), while the same
/// rotation's stack 1-2-3 angles are other numbers (0.09 rad from the roll reference).
#[test]
fn a_combined_reference_is_flown_on_the_papers_angles() {
    let want = [0.2, 0.15, 0.5];
    let mcap = e2e::flight("quad-plus-combined.toml", &[]).mcap();
    let truth = recorded(&mcap, "/plant/truth");
    let last = truth.last().expect("a truth");
    let zyx = vehicle::quad_plus::paper_angles(&quat(last));
    let e123: Vec<f64> = (0..3)
        .map(|k| last["euler_rad"][k].as_f64().expect("a number"))
        .collect();
    eprintln!("Z-Y-X {zyx:?}, 1-2-3 {e123:?}");
    for k in 0..3 {
        assert!((zyx[k] - want[k]).abs() < 1e-2, "{zyx:?} against {want:?}");
    }
    let apart = (0..3)
        .map(|k| (e123[k] - want[k]).abs())
        .fold(0.0, f64::max);
    assert!(apart > 0.05, "{e123:?}");
}

fn quat(m: &serde_json::Value) -> [f64; 4] {
    std::array::from_fn(|k| m["quat_gb"][k].as_f64().expect("a number"))
}

/// Seed 003's two models, flown: the roll step and the combined manoeuvre on the
/// Newton-Euler plant (a quaternion) and on the Euler-Lagrange one (the Z-Y-X angles, M =
/// W^T I W, C of its Christoffel symbols) are the same flight to the integrators'
/// tolerance: at every tick the positions within 1e-9 m and the attitudes within 1e-9 rad
/// (7.6e-14 m and 4.3e-15 rad on the roll step, 7.2e-13 m and 1.5e-14 rad on the combined
/// one), though not bit for bit (other digests).
#[test]
fn both_models_fly_the_same_steps() {
    for file in ["quad-plus-roll-step.toml", "quad-plus-combined.toml"] {
        let ne = e2e::flight(file, &[]);
        let el = e2e::flight(file, &["--set", "vehicle.model=\"euler-lagrange\""]);
        assert_eq!(el.json()["expectations_met"], true, "{}", el.json());
        assert_ne!(e2e::digest(&ne.json()), e2e::digest(&el.json()), "{file}");
        let (a, b) = (
            recorded(&ne.mcap(), "/plant/truth"),
            recorded(&el.mcap(), "/plant/truth"),
        );
        assert_eq!(a.len(), b.len(), "{file}");
        let (mut pos, mut att) = (0.0f64, 0.0f64);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(sim_ns(x), sim_ns(y));
            let d: f64 = (0..3)
                .map(|k| {
                    let f = |m: &serde_json::Value| m["pos_g_m"][k].as_f64().expect("a number");
                    (f(x) - f(y)).powi(2)
                })
                .sum();
            pos = pos.max(d.sqrt());
            let (qa, qb) = (
                vehicle::rotation::quat_from_array(quat(x)),
                vehicle::rotation::quat_from_array(quat(y)),
            );
            att = att.max(qa.angle_to(&qb));
        }
        eprintln!(
            "{file}: Newton-Euler against Euler-Lagrange: largest position difference {pos:.3e} m, attitude {att:.3e} rad"
        );
        assert!(pos < 1e-9 && att < 1e-9, "{file}: {pos} m, {att} rad");
    }
}

#[test]
fn the_perturbed_roll_step_returns_within_half_a_degree() {
    let j = e2e::flown("quad-plus-roll-step-perturbed.toml", &[]);
    assert_eq!(j["expectations_met"], true, "{j}");
    let r = &j["step_response"];
    let e = r["steady_state_error_rad"].as_f64().expect("an error");
    assert!(e.abs() < 0.5f64.to_radians(), "{r}");
    // The push did throw it: the largest roll is well beyond the clean step's.
    assert!(
        r["overshoot_pct"].as_f64().expect("an overshoot") > 60.0,
        "{r}"
    );
}

#[test]
fn the_report_plots_the_step_and_its_table_equals_the_summary() {
    let f = e2e::flight("quad-plus-roll-step.toml", &[]);
    let j = f.json();
    let id = run_id("qp-report");
    let mcap = f.recording.expect("recorded");
    let out_dir = e2e::test_logs().join(format!("{id}-report"));
    let out = e2e::launcher(
        &[
            "report",
            mcap.to_str().expect("utf-8"),
            "--output",
            out_dir.to_str().expect("utf-8"),
        ],
        Duration::from_secs(60),
    );
    assert_eq!(out.code, 0, "{}", out.stderr);
    let svg = std::fs::read_to_string(out_dir.join("step-response.svg")).expect("the plot");
    assert!(svg.contains("motor 4 command") && svg.contains("roll (deg)"));
    let table = std::fs::read_to_string(out_dir.join("figures.txt")).expect("the table");
    let r = &j["step_response"];
    let want = format!("{:.1}", r["overshoot_pct"].as_f64().expect("an overshoot"));
    assert!(
        table.contains(&want) && table.contains("roll"),
        "{table}\nvs {r}"
    );
}

/// Seed 003's connection check: the commander checks every 50 ms; silent from t = 2 s, its
/// newest check is of 1.95 s, so past the 0.5 s timeout, at 2.451 s, every motor is commanded
/// to 0 and stays there. In lockstep that tick is the same in every run; in realtime the
/// cut comes within a tick of it.
#[test]
fn a_silent_commander_cuts_the_motors_within_its_timeout() {
    let f = e2e::flight("quad-plus-link-loss.toml", &[]);
    let j = f.json();
    assert_eq!(j["expectations_met"], true, "{j}");
    let cut_s = j["fault_response"]["fallback_at_s"]
        .as_f64()
        .expect("a cut");
    assert!((cut_s - 2.451).abs() < 1e-9, "{j}");
    let mcap = f.mcap();
    let checks: Vec<u64> = recorded(&mcap, "/commander/check")
        .iter()
        .filter(|c| c["sent"] == 1)
        .map(sim_ns)
        .collect();
    // Every 50 ms up to the silence, none after (in lockstep, null checks: silence).
    let expected: Vec<u64> = (0..40).map(|k| k * ipc_types::CHECK_PERIOD_NS).collect();
    assert_eq!(checks, expected);
    let cut_ns = 2_451_000_000;
    for a in recorded(&mcap, "/mixer/actuators") {
        let t = sim_ns(&a);
        let inputs: Vec<f64> = a["motor_input"]
            .as_array()
            .expect("motor inputs")
            .iter()
            .map(|v| v.as_f64().expect("a number"))
            .collect();
        if t < cut_ns {
            assert_eq!(a["failsafe"], ipc_types::failsafe::NONE, "{t}");
            assert!(inputs.iter().all(|u| *u > 10.0), "{t}: {inputs:?}");
        } else {
            assert_eq!(a["failsafe"], ipc_types::failsafe::COMMANDER_LOST, "{t}");
            assert!(inputs.iter().all(|u| *u == 0.0), "{t}: {inputs:?}");
        }
    }
    // Realtime: the same cut, within a tick of the check's timeout.
    let _rt = e2e::realtime_lock();
    let j = start_json(
        "quad-plus-link-loss.toml",
        &run_id("qp-link-loss-rt"),
        &["--mode", "realtime", "--no-record"],
        Duration::from_secs(120),
    );
    assert_eq!(j["expectations_met"], true, "{j}");
    let cut_s = j["fault_response"]["fallback_at_s"]
        .as_f64()
        .expect("a cut");
    assert!((2.451..=2.453).contains(&cut_s), "{j}");
}

/// Seed 003's square signal for identification: the roll axis's first-order model fitted
/// to the recorded commanded roll torque (`controller/wrench`, the PIDs' and the square's)
/// and roll rate (`plant/truth`) has the plant's inverse inertia as its gain and the motor
/// lag as its time constant, each within 1 %.
#[test]
fn the_square_signal_identifies_the_roll_axis() {
    let sc = scenario::Scenario::load(&e2e::scenario("quad-plus-identify.toml")).expect("valid");
    let scenario::VehicleConfig::QuadPlus(q) = sc.vehicle else {
        panic!("a quad-plus scenario")
    };
    let f = e2e::flight("quad-plus-identify.toml", &[]);
    let j = f.json();
    assert_eq!(j["expectations_met"], true, "{j}");
    let mcap = f.mcap();
    let from_ns = 1_000_000_000;
    let series = |topic: &str, field: &str| -> std::collections::BTreeMap<u64, f64> {
        recorded(&mcap, topic)
            .iter()
            .filter(|m| sim_ns(m) >= from_ns)
            .map(|m| (sim_ns(m), m[field][0].as_f64().expect("a number")))
            .collect()
    };
    let torque = series("/controller/wrench", "torque_b_nm");
    let rate = series("/plant/truth", "omega_b_radps");
    let ticks: Vec<u64> = rate
        .keys()
        .copied()
        .filter(|t| torque.contains_key(t))
        .collect();
    assert!(ticks.len() > 4000, "{}", ticks.len());
    assert!(ticks.windows(2).all(|w| w[1] - w[0] == ipc_types::TICK_NS));
    let u: Vec<f64> = ticks.iter().map(|t| torque[t]).collect();
    let p: Vec<f64> = ticks.iter().map(|t| rate[t]).collect();
    let fit = vehicle::quad_plus::ident::fit_axis(&u, &p, 1e-3, 0.005, 0.5).expect("a fit");
    let (gain, tau) = (
        1.0 / q.params.inertia_kgm2[0],
        q.params.motor_time_constant_s,
    );
    eprintln!(
        "roll axis: gain {:.3} (1/I_xx {gain:.3}) rad/s^2 per N m, lag {:.5} s (motor {tau:.5} s), residual {:.2e} of {:.2e} rad/s per step",
        fit.gain, fit.time_constant_s, fit.residual_rms, fit.rate_rms
    );
    assert!((fit.gain / gain - 1.0).abs() < 0.01, "{fit:?}");
    assert!((fit.time_constant_s / tau - 1.0).abs() < 0.01, "{fit:?}");
    assert!(fit.residual_rms < 0.05 * fit.rate_rms, "{fit:?}");
    // `launcher identify` on the same recording, from the gyro (its 5 mrad/s of noise): the
    // inertia and the lag within 0.1 % of the plant's (the linear model's own error at this
    // amplitude, 0.04 % and 0.08 %, docs/identification.md), its 95 % half-widths under
    // 0.2 %, and a model file with both.
    let rec = f.recording.as_ref().expect("a recording");
    let out = rec.with_extension("identify");
    let o = e2e::launcher(
        &[
            "identify",
            rec.to_str().expect("utf-8"),
            "--json",
            "--out",
            out.to_str().expect("utf-8"),
        ],
        Duration::from_secs(120),
    );
    assert_eq!(o.code, 0, "{}\n{}", o.stdout, o.stderr);
    let j = o.json();
    assert_eq!(j["experiment"], "roll-axis");
    let (ixx, lag) = (&j["inertia_xx_kgm2"], &j["time_constant_s"]);
    for (e, truth) in [(ixx, q.params.inertia_kgm2[0]), (lag, tau)] {
        let v = e["value"].as_f64().expect("a value");
        let half = e["hi"].as_f64().expect("hi") - v;
        assert!((v / truth - 1.0).abs() < 1e-3, "{e} against {truth}");
        assert!(half > 0.0 && half < 2e-3 * truth, "{e}");
    }
    let model =
        std::fs::read_to_string(j["model_file"].as_str().expect("a path")).expect("the model");
    assert!(
        model.contains("inertia-kgm2") && model.contains("motor-time-constant-s"),
        "{model}"
    );
}

/// Seed 003's manual mode: from each manual item's time, every motor is commanded the
/// item's throttle (through the controller's wrench and the mixer's "+" mixing, to 1e-9),
/// and the vehicle does what the throttles make it: equal ones above hover climb it without
/// turning, unequal ones on motors 2 and 4 roll it.
#[test]
fn manual_items_command_each_motors_throttle() {
    let sc = scenario::Scenario::load(&e2e::scenario("quad-plus-manual.toml")).expect("valid");
    let f = e2e::flight("quad-plus-manual.toml", &[]);
    let j = f.json();
    let mcap = f.mcap();
    let item_at = |t: u64| {
        sc.mission
            .iter()
            .rev()
            .find(|m| m.t_ns <= t)
            .expect("an item")
    };
    let mut manual = 0;
    for a in recorded(&mcap, "/mixer/actuators") {
        let t = sim_ns(&a);
        let Some(want) = item_at(t).manual_throttle else {
            continue;
        };
        manual += 1;
        for (k, u) in a["motor_input"]
            .as_array()
            .expect("inputs")
            .iter()
            .enumerate()
        {
            let u = u.as_f64().expect("a number");
            assert!(
                (u - want[k]).abs() < 1e-9,
                "{t}: motor {} at {u}, not {}",
                k + 1,
                want[k]
            );
        }
    }
    assert!(manual >= 1400, "{manual}");
    let truth = recorded(&mcap, "/plant/truth");
    let at = |s: f64| {
        truth
            .iter()
            .find(|m| sim_ns(m) == (s * 1e9).round() as u64)
            .unwrap_or_else(|| panic!("truth at {s} s"))
    };
    let v = |m: &serde_json::Value, f: &str, k: usize| m[f][k].as_f64().expect("a number");
    // Equal throttles above hover: climbing at 2 s, level.
    assert!(v(at(2.0), "vel_g_mps", 2) > 0.1, "{}", at(2.0));
    assert!(v(at(2.0), "euler_rad", 0).abs() < 1e-6, "{}", at(2.0));
    // Motor 2 above motor 4: a roll, growing.
    let roll = v(at(2.5), "euler_rad", 0);
    assert!(roll.abs() > 0.05, "{roll}");
    assert_eq!(j["saturated_commands"], 0, "{j}");
}

/// The complementary filter's limit flown: under a roll reference that would accelerate the
/// vehicle sideways at 2 m/s^2, the true roll runs away (the accelerometer, measuring the
/// thrust, says "level" and pulls the estimate below the truth; the PIDs roll the vehicle
/// further to lift the estimate to the reference): past 40 degrees by 6 s, more than 15
/// degrees off the estimate.
#[test]
fn the_complementary_filter_in_accelerated_flight_lets_the_roll_run_away() {
    let mcap = e2e::flight("quad-plus-accel-complementary.toml", &[]).mcap();
    let at = |topic: &str, field: &str, k: usize| -> f64 {
        recorded(&mcap, topic)
            .iter()
            .find(|m| sim_ns(m) == 6_000_000_000)
            .map(|m| m[field][k].as_f64().expect("a number"))
            .unwrap_or_else(|| panic!("{topic} at 6 s"))
    };
    let (truth, estimate) = (
        at("/plant/truth", "euler_rad", 0),
        at("/estimator/state", "x", 3),
    );
    eprintln!(
        "at 6 s: true roll {:.1} deg, estimated {:.1} deg",
        truth.to_degrees(),
        estimate.to_degrees()
    );
    assert!(truth > 40f64.to_radians(), "{truth}");
    assert!(
        truth - estimate > 15f64.to_radians(),
        "{truth} against {estimate}"
    );
}

/// Seed 003's calibration on a ground start: on the ground with its motors stopped until the
/// take-off at 3 s (the truth at z = 0, every throttle 0), the IMU averaged for 2 s; then a
/// hover 1 m up for 10 s on the complementary filter. Calibrated, it drifts 0.31 m with an
/// attitude error of 0.28 degree RMS; the same flight without the calibration drifts 7.5 m
/// with 2.7 degrees (the offsets tilt the estimate, and the vehicle without a position loop
/// flies the tilt).
#[test]
fn a_calibrated_ground_start_hovers_without_the_offsets_drift() {
    let drift = |j: &serde_json::Value| {
        let e = &j["envelope"];
        (0..2)
            .map(|k| {
                let f = |s: &str| e[s][k].as_f64().expect("a number").abs();
                f("min_position_m").max(f("max_position_m"))
            })
            .fold(0.0, f64::max)
    };
    let rms = |j: &serde_json::Value| {
        j["estimation_rms"]["attitude_rad"]
            .as_f64()
            .expect("an RMS")
    };
    let f = e2e::flight("quad-plus-hover-calibrated.toml", &[]);
    let with = f.json();
    assert_eq!(with["expectations_met"], true, "{with}");
    // Without it the file's expectations fail (exit 1): that is the point.
    let out = e2e::start_output(
        "quad-plus-hover-calibrated.toml",
        &run_id("qp-uncalibrated"),
        &["--set", "estimator.calibration-s=0.0", "--no-record"],
        Duration::from_secs(120),
    );
    assert_eq!(out.code, 1, "{}", out.stderr);
    let without = out.json();
    eprintln!(
        "calibrated: drift {:.2} m, attitude RMS {:.3} deg; not: {:.2} m, {:.3} deg",
        drift(&with),
        rms(&with).to_degrees(),
        drift(&without),
        rms(&without).to_degrees()
    );
    assert!(
        drift(&with) < 1.0 && rms(&with) < 0.5f64.to_radians(),
        "{with}"
    );
    assert!(
        drift(&without) > 5.0 && rms(&without) > 2f64.to_radians(),
        "{without}"
    );
    // On the ground, motors stopped, until the take-off.
    let mcap = f.mcap();
    for m in recorded(&mcap, "/plant/truth") {
        if sim_ns(&m) < 3_000_000_000 {
            assert_eq!(m["pos_g_m"][2].as_f64(), Some(0.0), "{m}");
        }
    }
    for a in recorded(&mcap, "/mixer/actuators") {
        if sim_ns(&a) < 3_000_000_000 {
            assert!(
                a["motor_input"]
                    .as_array()
                    .expect("inputs")
                    .iter()
                    .all(|u| u.as_f64() == Some(0.0)),
                "{a}"
            );
        }
    }
}

/// Seed 003's safety check for sensors that stop: the estimator killed at 2 s, the
/// controller's state timeout 0.1 s and `state-loss = "motors-off"`: from 2.100 s (the first
/// tick past the timeout, the same in every lockstep run) every motor is commanded to 0, to
/// the end; before, none is.
#[test]
fn stopped_estimates_turn_the_motors_off_within_the_state_timeout() {
    let f = e2e::flight("quad-plus-sensors-stop.toml", &[]);
    let j = f.json();
    assert_eq!(j["expectations_met"], true, "{j}");
    let at = j["fault_response"]["fallback_at_s"]
        .as_f64()
        .expect("a fallback");
    assert!((at - 2.1).abs() < 1e-9, "{j}");
    for a in recorded(&f.mcap(), "/mixer/actuators") {
        let off = a["motor_input"]
            .as_array()
            .expect("motor inputs")
            .iter()
            .all(|u| u.as_f64() == Some(0.0));
        assert_eq!(off, sim_ns(&a) >= 2_100_000_000, "{a}");
    }
}
