//! Identification end to end (docs/identification.md): seed 002's load-cell, hover-discharge
//! and drag experiments and seed 003's throttle map (its square signal in quad_plus.rs),
//! flown in real processes and recorded, `launcher identify` fitting the recording.
//! Noise-free sweeps give the plant's parameters back to 1e-6 as the seed defines them; with
//! the cell's default noise every true value lies inside its 95 % interval, and a longer
//! experiment narrows every interval; a recording the fit cannot use is refused, naming why.

use e2e::{flight, launcher};
use serde_json::Value;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(120);

/// The plant's truth (scenarios/common/quad-x.toml).
const THRUST: [f64; 3] = [1.375, 3.6, 2.225];
const TORQUE: [f64; 3] = [0.0239, 0.06085, 0.03695];
const ALPHA: f64 = 0.02;
const K1V: f64 = -0.1704;
const K0V: f64 = 3.105;

/// The thrust ratio r(v) = k1v v + k0v of section 4.4: commanded over produced thrust.
fn ratio(v: f64) -> f64 {
    K1V * v + K0V
}

/// The fits of the experiment flown with `sets`.
fn identified(sets: &[&str]) -> Value {
    identified_from("quadx-loadcell.toml", sets)
}

/// The fits of experiment `file` flown with `sets`.
fn identified_from(file: &str, sets: &[&str]) -> Value {
    let mut args = vec![];
    for s in sets {
        args.extend(["--set", s]);
    }
    fit_of(file, &args)
}

/// `launcher identify --json` on the recording of `flight(file, args)`: its fits.
fn fit_of(file: &str, args: &[&str]) -> Value {
    let f = flight(file, args);
    assert_eq!(f.out.code, 0, "{}\n{}", f.out.stdout, f.out.stderr);
    let rec = f.recording.expect("a recording");
    let out = rec.with_extension("identify");
    let o = launcher(
        &[
            "identify",
            rec.to_str().expect("utf-8"),
            "--json",
            "--out",
            out.to_str().expect("utf-8"),
        ],
        WATCHDOG,
    );
    assert_eq!(o.code, 0, "{}\n{}", o.stdout, o.stderr);
    o.json()
}

fn value(e: &Value) -> f64 {
    e["value"]
        .as_f64()
        .unwrap_or_else(|| panic!("no value in {e}"))
}

fn near(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-6 * want.abs().max(1e-3),
        "{what}: identified {got:e}, the plant's {want:e}"
    );
}

fn map(j: &Value) -> [f64; 3] {
    std::array::from_fn(|i| value(&j[i]))
}

/// Noise-free sweeps. Where r(v) = 1 (v* = (1 - k0v) / k1v = 12.3533 V) the maps are the
/// plant's own; at 12 V the thrust map is the plant's over r(12) = 1.0602; over four voltages
/// each map is the 12 V map times s_v = r(12) / r(v), and the ratio's line relative to the
/// 12 V map is (k1v, k0v) / r(12). alpha_mot is the plant's at every voltage.
#[test]
fn noise_free_sweeps_give_the_plant_s_parameters_back() {
    let quiet = [
        "load-cell.force-noise-n=0.0",
        "load-cell.torque-noise-nm=0.0",
    ];
    let v_star = (1.0 - K0V) / K1V;
    let at_star = format!("load-cell.supply-v=[{v_star:?}]");
    let j = identified(&[quiet[0], quiet[1], &at_star]);
    let a = &j["voltages"][0];
    for (i, (got, want)) in map(&a["thrust_map_n"]).iter().zip(THRUST).enumerate() {
        near(*got, want, &format!("thrust k{} at r = 1", 2 - i));
    }
    for (i, (got, want)) in map(&a["torque_map_nm"]).iter().zip(TORQUE).enumerate() {
        near(*got, want, &format!("torque k{} at r = 1", 2 - i));
    }
    near(value(&j["motor_time_constant_s"]), ALPHA, "alpha_mot");
    // At 12 V: the plant's map over 1.0602.
    let j = identified(&[quiet[0], quiet[1]]);
    let a = &j["voltages"][0];
    assert!((ratio(12.0) - 1.0602).abs() < 1e-12);
    for (i, (got, want)) in map(&a["thrust_map_n"]).iter().zip(THRUST).enumerate() {
        near(
            *got,
            want / ratio(12.0),
            &format!("thrust k{} at 12 V", 2 - i),
        );
    }
    // The pure quadratic misses the map by far more than the three coefficients (Fig. 3).
    let (three, pure) = (
        a["thrust_rms_n"].as_f64().expect("rms"),
        a["pure_quadratic_rms_n"].as_f64().expect("rms"),
    );
    assert!(three < 1e-9 && pure > 0.1, "{three} {pure}");
    // Four voltages (Fig. 6).
    let j = identified(&[
        quiet[0],
        quiet[1],
        "load-cell.supply-v=[10.8, 11.4, 12.0, 12.6]",
        "end.time-limit-s=23.0",
    ]);
    assert_eq!(j["reference_v"], 12.0);
    for a in j["voltages"].as_array().expect("voltages") {
        let v = a["supply_v"].as_f64().expect("v");
        near(
            value(&a["factor"]),
            ratio(12.0) / ratio(v),
            &format!("s_v at {v} V"),
        );
    }
    near(
        value(&j["ratio"]["k1v"]),
        K1V / ratio(12.0),
        "k1v relative to the 12 V map",
    );
    near(
        value(&j["ratio"]["k0v"]),
        K0V / ratio(12.0),
        "k0v relative to the 12 V map",
    );
    near(
        value(&j["motor_time_constant_s"]),
        ALPHA,
        "alpha_mot over four voltages",
    );
}

/// The cell's default noise (10 mN, 0.25 mN m, one sigma) and bias, at r = 1: the true maps
/// and alpha_mot inside their 95 % intervals; the sweep twice over (22 steps, twice the
/// data) narrows every interval.
#[test]
fn with_noise_the_truth_lies_inside_intervals_that_shrink_with_the_experiment() {
    let v_star = (1.0 - K0V) / K1V;
    let at_star = format!("load-cell.supply-v=[{v_star:?}]");
    let inside = |e: &Value, truth: f64, what: &str| {
        let (lo, hi) = (e["lo"].as_f64().expect("lo"), e["hi"].as_f64().expect("hi"));
        assert!(
            lo <= truth && truth <= hi,
            "{what}: {truth} outside [{lo}, {hi}]"
        );
        hi - lo
    };
    let widths = |j: &Value| -> Vec<f64> {
        let a = &j["voltages"][0];
        let mut w = Vec::new();
        for i in 0..3 {
            w.push(inside(
                &a["thrust_map_n"][i],
                THRUST[i],
                &format!("thrust k{}", 2 - i),
            ));
            w.push(inside(
                &a["torque_map_nm"][i],
                TORQUE[i],
                &format!("torque k{}", 2 - i),
            ));
        }
        w.push(inside(&j["motor_time_constant_s"], ALPHA, "alpha_mot"));
        w
    };
    let short = widths(&identified(&[&at_star]));
    let long = widths(&identified(&[
        &at_star,
        "load-cell.inputs=[-1.0, 1.0, -0.6, 0.6, -0.2, 0.2, -0.8, 0.8, -0.4, 0.4, 0.0, -1.0, 1.0, -0.6, 0.6, -0.2, 0.2, -0.8, 0.8, -0.4, 0.4, 0.0]",
        "end.time-limit-s=12.0",
    ]));
    for (k, (s, l)) in short.iter().zip(&long).enumerate() {
        assert!(
            l < s,
            "interval {k}: {l} with twice the sweep, {s} with one"
        );
    }
}

/// What the fit cannot use is refused (exit 2) with the reason: a recording of another
/// scenario (a tilt-quad's), a hover too short for a discharge, a takeoff for the drag, a
/// sweep cut before its first sweep ends (the plant killed at 3 s), a cell that saturates
/// (its range set below the rotor's 7 N), and each experiment's recording without a topic
/// its fit needs.
#[test]
fn a_recording_the_fit_cannot_use_is_refused_with_the_reason() {
    let refused = |rec: &std::path::Path, why: &str| {
        let o = launcher(&["identify", rec.to_str().expect("utf-8")], WATCHDOG);
        assert_eq!(o.code, 2, "{}\n{}", o.stdout, o.stderr);
        assert!(o.stderr.contains(why), "expected '{why}' in: {}", o.stderr);
    };
    let tilt = flight("paper-a.toml", &[]);
    refused(
        &tilt.recording.expect("a recording"),
        "is no identification experiment",
    );
    // A 5 s hover is taken for a discharge, and refused: the pack hardly drains.
    let hover = flight("quadx-hover.toml", &[]);
    refused(
        hover.recording.as_ref().expect("a recording"),
        "the battery discharges by",
    );
    // A quad-x trajectory that hardly moves sideways: no drag to see.
    let takeoff = flight("quadx-takeoff.toml", &[]);
    refused(
        takeoff.recording.as_ref().expect("a recording"),
        "does not excite the rotor drag",
    );
    let cut = flight(
        "quadx-loadcell.toml",
        &[
            "--set",
            "faults=[{ kind = \"kill\", service = \"plant\", at-s = 3.0 }]",
        ],
    );
    refused(&cut.recording.expect("a recording"), "too short");
    let saturated = flight(
        "quadx-loadcell.toml",
        &["--set", "load-cell.force-range-n=5.0"],
    );
    let saturated = saturated.recording.expect("a recording");
    refused(&saturated, "saturated");
    // Each experiment's recording without a topic its fit needs.
    let throttle = flight("quad-plus-throttle-map.toml", &[])
        .recording
        .expect("a recording");
    let square = flight("quad-plus-identify.toml", &[])
        .recording
        .expect("a recording");
    for (rec, topic) in [
        (&saturated, "plant/load-cell"),
        (&square, "controller/wrench"),
        (&throttle, "plant/esc"),
        (&hover.recording.expect("a recording"), "plant/battery"),
        (&takeoff.recording.expect("a recording"), "plant/imu"),
    ] {
        let bytes = std::fs::read(rec).expect("the recording");
        let copy = rec.with_extension(format!("without-{}.mcap", topic.replace('/', "-")));
        e2e::without_topic(&bytes, &format!("/{topic}"), &copy);
        refused(&copy, &format!("no {topic} messages"));
    }
}

/// Seed 002's hover through a discharge (Fig. 7), on a map exactly the plant's over r(12):
/// noise-free, the factor's line is (k1v, k0v) / r(12) to 1e-6; with the voltage sensor's
/// default noise both lie inside their 95 % intervals, which a hover of half the length
/// widens.
#[test]
fn a_hover_through_a_discharge_gives_the_thrust_ratio_back() {
    let r12 = ratio(12.0);
    let at_12 = format!(
        "model.thrust-map-n=[{:?}, {:?}, {:?}]",
        THRUST[0] / r12,
        THRUST[1] / r12,
        THRUST[2] / r12
    );
    let alpha = format!("model.motor-time-constant-s={ALPHA:?}");
    let quiet = identified_from(
        "quadx-hover-discharge.toml",
        &[&at_12, &alpha, "sensors.battery.noise-v=0.0"],
    );
    assert_eq!(quiet["experiment"], "discharge");
    near(
        value(&quiet["k1v"]),
        K1V / r12,
        "k1v relative to the 12 V map",
    );
    near(
        value(&quiet["k0v"]),
        K0V / r12,
        "k0v relative to the 12 V map",
    );
    assert_eq!(quiet["saturated"], 0);
    let span = |j: &Value| -> f64 {
        let v = &j["voltage_v"];
        v[1].as_f64().expect("v") - v[0].as_f64().expect("v")
    };
    assert!(span(&quiet) > 1.5, "a whole charge: {}", quiet["voltage_v"]);
    let noisy = identified_from("quadx-hover-discharge.toml", &[&at_12, &alpha]);
    let short = identified_from(
        "quadx-hover-discharge.toml",
        &[
            &at_12,
            &alpha,
            "end.time-limit-s=30.0",
            "expect.battery-min-at-most-v=12.6",
        ],
    );
    for (key, truth) in [("k1v", K1V / r12), ("k0v", K0V / r12)] {
        let (e, s) = (&noisy[key], &short[key]);
        let lo = e["lo"].as_f64().expect("lo");
        let hi = e["hi"].as_f64().expect("hi");
        assert!(lo <= truth && truth <= hi, "{key}: {truth} outside {e}");
        assert!(
            s["hi"].as_f64().expect("hi") - s["lo"].as_f64().expect("lo") > hi - lo,
            "{key}: half the hover should widen the interval: {s} against {e}"
        );
    }
}

/// Flying what was identified: the shipped scenarios/quadx-circle-identified.toml holds, to
/// the bit, the `[model]` that `launcher identify` writes for the four-voltage sweep (its
/// default noise), and the circle flown on it tracks within 20 % of the circle flown on the
/// truth.
#[test]
fn the_circle_flies_on_what_the_load_cell_identified() {
    let j = identified_from("quadx-loadcell-voltages.toml", &[]);
    let written =
        std::fs::read_to_string(j["model_file"].as_str().expect("model_file")).expect("model.toml");
    let written: toml::Table = written.parse().expect("TOML");
    let shipped: toml::Table =
        std::fs::read_to_string(e2e::scenario("quadx-circle-identified.toml"))
            .expect("the scenario")
            .parse()
            .expect("TOML");
    assert_eq!(
        written["model"], shipped["model"],
        "refit and copy the model"
    );
    let rms = |file: &str| {
        let j = e2e::flown(file, &["--no-record"]);
        j["tracking"]["position_rms_m"].as_f64().expect("tracking")
    };
    let (truth, identified) = (
        rms("quadx-circle.toml"),
        rms("quadx-circle-identified.toml"),
    );
    assert!(
        (identified - truth).abs() <= 0.2 * truth,
        "identified {identified} m against the truth's {truth} m"
    );
}

/// The drag fit of the recording of `flight("quadx-circle.toml", sets)`.
fn drag_of(sets: &[&str]) -> Value {
    let j = identified_from("quadx-circle.toml", sets);
    assert_eq!(j["experiment"], "drag", "{j}");
    j
}

/// The rotor drag from the circle (eqs. (8), (13)). With a noise-free accelerometer, D and
/// k_h of the plant to 1e-6. With the default IMU noise and bias, flown on a model that
/// knows no drag (D = 0, k_h = 0: 172 mm RMS), the fit's intervals hold the plant's D and
/// k_h, and the circle flown on the fitted drag tracks within 20 % of the circle on the truth
/// (0.64 mm).
#[test]
fn the_rotor_drag_from_a_flight_and_the_circle_flown_on_it() {
    const D: [f64; 3] = [0.544, 0.386, 0.0];
    const KH: f64 = 0.009;
    let j = drag_of(&[
        "sensors.imu.accel-noise-mps2=0.0",
        "sensors.imu.accel-bias-mps2=[0.0, 0.0, 0.0]",
        "sensors.imu.accel-bias-walk=0.0",
    ]);
    for (i, d) in D.iter().enumerate() {
        near(value(&j["rotor_drag_per_s"][i]), *d, &format!("D[{i}]"));
    }
    near(value(&j["thrust_kh_per_m"]), KH, "k_h");
    let wrong = [
        "model.rotor-drag-per-s=[0.0, 0.0, 0.0]",
        "model.thrust-kh-per-m=0.0",
        "expect={ saturated-commands-at-most = 0 }",
    ];
    let j = drag_of(&wrong);
    let inside = |e: &Value, truth: f64, what: &str| {
        let (lo, hi) = (e["lo"].as_f64().expect("lo"), e["hi"].as_f64().expect("hi"));
        assert!(
            lo <= truth && truth <= hi,
            "{what}: {truth} outside [{lo}, {hi}]"
        );
    };
    for (i, d) in D.iter().enumerate() {
        inside(&j["rotor_drag_per_s"][i], *d, &format!("D[{i}]"));
    }
    inside(&j["thrust_kh_per_m"], KH, "k_h");
    let rms = |sets: &[String]| {
        let mut args = vec!["--no-record".to_string()];
        for s in sets {
            args.extend(["--set".to_string(), s.clone()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let j = e2e::flown("quadx-circle.toml", &args);
        j["tracking"]["position_rms_m"].as_f64().expect("tracking")
    };
    let d: Vec<f64> = (0..3)
        .map(|i| value(&j["rotor_drag_per_s"][i]).max(0.0))
        .collect();
    let fitted = [
        format!(
            "model.rotor-drag-per-s=[{:?}, {:?}, {:?}]",
            d[0], d[1], d[2]
        ),
        format!(
            "model.thrust-kh-per-m={:?}",
            value(&j["thrust_kh_per_m"]).max(0.0)
        ),
    ];
    let no_drag = rms(&wrong.map(String::from));
    let (truth, identified) = (rms(&[]), rms(&fitted));
    eprintln!("circle RMS: no drag model {no_drag} m, identified {identified} m, truth {truth} m");
    assert!(no_drag > 0.1, "{no_drag}");
    assert!(
        (identified - truth).abs() <= 0.2 * truth,
        "identified {identified} m against the truth's {truth} m"
    );
}

/// Seed 003's throttle-to-thrust measurements on the "+" quad (scenarios/common/quad-plus.toml):
/// noise-free, k of (2), b of (5), Throttle2AV, the lag and the seed's polynomial T(u) (the
/// coefficients of k omega(u)^2) are the plant's to 1e-6; with the cell's default noise the
/// cell's figures lie inside their 95 % intervals, which the sweep twice over narrows.
#[test]
fn the_plus_quad_s_throttle_map_gives_its_parameters_back() {
    const K: f64 = 1.9e-5;
    const B: f64 = 3.0e-7;
    const MAP: [f64; 3] = [-0.03, 10.95, 0.0];
    const LAG: f64 = 0.05;
    let [c2, c1, c0] = MAP;
    let quartic = [
        K * c2 * c2,
        2.0 * K * c1 * c2,
        K * (c1 * c1 + 2.0 * c0 * c2),
        2.0 * K * c0 * c1,
        K * c0 * c0,
    ];
    let file = "quad-plus-throttle-map.toml";
    let quiet = identified_from(
        file,
        &[
            "load-cell.force-noise-n=0.0",
            "load-cell.torque-noise-nm=0.0",
        ],
    );
    assert_eq!(quiet["experiment"], "throttle-map");
    assert_eq!(quiet["points"].as_array().expect("points").len(), 11);
    near(value(&quiet["thrust_constant"]), K, "k of (2)");
    near(value(&quiet["yaw_constant"]), B, "b of (5)");
    for (i, (got, want)) in map(&quiet["throttle_map_radps"])
        .iter()
        .zip(MAP)
        .enumerate()
    {
        near(*got, want, &format!("Throttle2AV c{}", 2 - i));
    }
    near(value(&quiet["motor_time_constant_s"]), LAG, "the lag");
    for (i, want) in quartic.iter().enumerate() {
        let got = value(&quiet["thrust_polynomial_n"][i]);
        // p1 and p0 are zero: within 1e-6 of the thrust at full throttle.
        let tol = 1e-6
            * if *want == 0.0 {
                K * 795f64.powi(2)
            } else {
                want.abs()
            };
        assert!(
            (got - want).abs() <= tol,
            "T(u) p{}: {got:e} against {want:e}",
            4 - i
        );
    }
    // The model file holds what was fitted, for a scenario to extend.
    let model = std::fs::read_to_string(quiet["model_file"].as_str().expect("a path"))
        .expect("the model file");
    let table: toml::Table = model.parse().expect("TOML");
    let m = &table["model"];
    assert_eq!(
        m["thrust-constant"].as_float(),
        quiet["thrust_constant"]["value"].as_f64()
    );
    assert_eq!(
        m["throttle-map-radps"][0].as_float(),
        quiet["throttle_map_radps"][0]["value"].as_f64()
    );
    // With noise: the cell's k, b and the polynomial's leading three inside their intervals.
    let inside = |j: &Value, key: &str, truth: f64| {
        let e = &j[key];
        let (lo, hi) = (e["lo"].as_f64().expect("lo"), e["hi"].as_f64().expect("hi"));
        assert!(lo <= truth && truth <= hi, "{key}: {truth} outside {e}");
        hi - lo
    };
    let widths = |j: &Value| -> Vec<f64> {
        let mut w = vec![
            inside(j, "thrust_constant", K),
            inside(j, "yaw_constant", B),
        ];
        for (i, truth) in quartic.iter().take(3).enumerate() {
            let e = &j["thrust_polynomial_n"][i];
            let (lo, hi) = (e["lo"].as_f64().expect("lo"), e["hi"].as_f64().expect("hi"));
            assert!(
                lo <= *truth && *truth <= hi,
                "T(u) p{}: {truth} outside {e}",
                4 - i
            );
            w.push(hi - lo);
        }
        w
    };
    let short = widths(&identified_from(file, &[]));
    let long = widths(&identified_from(
        file,
        &[
            "load-cell.inputs=[100.0, 0.0, 80.0, 20.0, 60.0, 40.0, 90.0, 10.0, 70.0, 30.0, 50.0, 100.0, 0.0, 80.0, 20.0, 60.0, 40.0, 90.0, 10.0, 70.0, 30.0, 50.0]",
            "end.time-limit-s=34.0",
        ],
    ));
    for (k, (s, l)) in short.iter().zip(&long).enumerate() {
        assert!(
            l < s,
            "interval {k}: {l} with twice the sweep, {s} with one"
        );
    }
}
