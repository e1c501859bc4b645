//! The X quadrotor of seed 002 end to end, in lockstep: every quad-x scenario meets its
//! expectations, and the comparisons of docs/quad-x.md hold between them (drag
//! compensation, Algorithm 1 against clipping, battery compensation, the delay predictor);
//! the recording holds the reference and the battery; a trajectory or a key the vehicle
//! cannot take is refused before anything starts.

use e2e::{count, launcher, num, recorded, recording, run_id, start_json, variant};
use std::collections::BTreeMap;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(300);

const SCENARIOS: [&str; 11] = [
    "quadx-hover",
    "quadx-circle",
    "quadx-circle-nocomp",
    "quadx-lemniscate",
    "quadx-lemniscate-nocomp",
    "quadx-lemniscate-pred",
    "quadx-saturation",
    "quadx-saturation-clip",
    "quadx-battery",
    "quadx-battery-nocomp",
    "quadx-sensors",
];

fn tracking(j: &serde_json::Value, key: &str) -> f64 {
    j["tracking"][key]
        .as_f64()
        .unwrap_or_else(|| panic!("tracking.{key} missing in {j}"))
}

#[test]
fn quadx_scenarios_meet_their_expectations_and_compare_as_documented() {
    let mut runs = BTreeMap::new();
    for name in &SCENARIOS {
        // `launcher start` exits non-zero when an expectation fails: `flown` asserts 0.
        let j = e2e::flown(&format!("{name}.toml"), &[]);
        assert_eq!(j["expectations_met"], true, "{name}: {j}");
        runs.insert(*name, j);
    }
    let rms = |n: &str| tracking(&runs[n], "position_rms_m");
    // The README's table, to the figures it prints (deterministic flights: only a change
    // of behaviour moves them, and it moves the digests too): RMS and largest position
    // error (mm), attitude error RMS (rad).
    let table: [(&str, f64, f64, f64); 8] = [
        ("quadx-circle", 0.64, 1.07, 0.0015),
        ("quadx-circle-nocomp", 172.0, 199.0, 0.0784),
        ("quadx-lemniscate", 5.18, 8.35, 0.0048),
        ("quadx-lemniscate-nocomp", 120.0, 166.1, 0.0539),
        ("quadx-lemniscate-pred", 0.51, 0.77, 0.0007),
        ("quadx-sensors", 6.82, 10.81, 0.0034),
        ("quadx-saturation", 11.5, 17.2, 0.792),
        ("quadx-saturation-clip", 1176.9, 3389.3, 0.846),
    ];
    // Half a unit of the last digit printed, and 1 % besides.
    let near = |got: f64, printed: f64| {
        let digits = format!("{printed}");
        let decimals = digits.split_once('.').map_or(0, |(_, d)| d.len());
        let half = 0.5 * 10f64.powi(-(decimals as i32));
        (got - printed).abs() <= half + 0.01 * printed
    };
    for (n, rms_mm, max_mm, att) in table {
        let j = &runs[n];
        let got = [
            1e3 * tracking(j, "position_rms_m"),
            1e3 * tracking(j, "position_max_m"),
            num(j, "attitude_error_rms_rad"),
        ];
        for (g, want) in got.iter().zip([rms_mm, max_mm, att]) {
            assert!(
                near(*g, want),
                "{n}: {got:?}, the README says {rms_mm} mm, {max_mm} mm, {att} rad"
            );
        }
    }
    // The battery table: the altitude error at the end (mm) and the lowest voltage.
    for (n, alt_mm, low_v) in [
        ("quadx-battery", 0.19, 10.831),
        ("quadx-battery-nocomp", -150.9, 10.814),
    ] {
        let j = &runs[n];
        let got = 1e3 * tracking(j, "end_altitude_error_m");
        assert!(
            near(got.abs(), f64::abs(alt_mm)) && got * alt_mm > 0.0,
            "{n}: {got} mm"
        );
        assert!(
            near(num(j, "battery_min_v"), low_v),
            "{n}: {}",
            num(j, "battery_min_v")
        );
    }
    // Drag compensation: at most a tenth of the error without, on the
    // circle and the lemniscate.
    assert!(
        rms("quadx-circle") <= 0.1 * rms("quadx-circle-nocomp"),
        "circle: {} vs {}",
        rms("quadx-circle"),
        rms("quadx-circle-nocomp")
    );
    assert!(rms("quadx-lemniscate") <= 0.1 * rms("quadx-lemniscate-nocomp"));
    // The uncompensated flights are off by about what an independent simulation
    // finds (17 cm and 12.5 cm): within 30 %.
    assert!(
        (rms("quadx-circle-nocomp") / 0.17 - 1.0).abs() < 0.3,
        "{}",
        rms("quadx-circle-nocomp")
    );
    assert!((rms("quadx-lemniscate-nocomp") / 0.125 - 1.0).abs() < 0.3);
    // The predictor removes most of what the 20 ms motor lag leaves.
    assert!(rms("quadx-lemniscate-pred") < 0.5 * rms("quadx-lemniscate"));
    // Algorithm 1 keeps the vehicle where clipping loses it; both saturate.
    let sat = &runs["quadx-saturation"];
    let clip = &runs["quadx-saturation-clip"];
    assert!(count(sat, "saturated_ticks") >= 100 && count(clip, "saturated_ticks") >= 100);
    assert!(tracking(sat, "position_max_m") < 0.25 * tracking(clip, "position_max_m"));
    assert!(num(sat, "attitude_error_rms_rad") < num(clip, "attitude_error_rms_rad"));
    assert_eq!(sat["reached_wayset"], true);
    // Battery compensation: the altitude at the end of the discharge.
    let alt = |n: &str| tracking(&runs[n], "end_altitude_error_m").abs();
    assert!(
        alt("quadx-battery") < 0.05 * alt("quadx-battery-nocomp"),
        "{} vs {}",
        alt("quadx-battery"),
        alt("quadx-battery-nocomp")
    );
    for n in ["quadx-battery", "quadx-battery-nocomp"] {
        let v = num(&runs[n], "battery_min_v");
        assert!((10.7..11.0).contains(&v), "{n}: the pack ends at {v} V");
    }
    // On the filter: at most 1 cm.
    assert!(rms("quadx-sensors") <= 0.01);
    // Lockstep is deterministic: the hover again flies the same truth.
    let again = start_json(
        "quadx-hover.toml",
        &run_id("qx-hover-again"),
        &["--no-record"],
        WATCHDOG,
    );
    assert_eq!(again["truth_digest"], runs["quadx-hover"]["truth_digest"]);
}

#[test]
fn the_recording_holds_the_reference_the_battery_and_the_motor_inputs() {
    let f = e2e::flight("quadx-circle.toml", &[]);
    let j = f.json();
    assert_eq!(j["recording_complete"], true, "{j}");
    let bytes = f.mcap();
    let reference = recorded(&bytes, "/commander/reference");
    let truth = recorded(&bytes, "/plant/truth");
    assert!(
        reference.len() + 5 >= truth.len(),
        "{} references for {} truths",
        reference.len(),
        truth.len()
    );
    // At cruise the reference is on the circle at 4 m/s.
    let at = |t_ns: u64| {
        reference
            .iter()
            .find(|m| e2e::sim_ns(m) == t_ns)
            .unwrap_or_else(|| panic!("no reference at {t_ns}"))
    };
    let r = at(10_000_000_000);
    let p = e2e::floats(r, "pos_g_m");
    let v = e2e::floats(r, "vel_g_mps");
    assert!(((p[0] * p[0] + p[1] * p[1]).sqrt() - 1.8).abs() < 1e-9 && (p[2] - 1.0).abs() < 1e-12);
    assert!(((v[0] * v[0] + v[1] * v[1]).sqrt() - 4.0).abs() < 1e-9);
    // The battery at 100 Hz, falling.
    let battery = recorded(&bytes, "/plant/battery");
    let n = truth.len() as f64 / 10.0;
    assert!(
        (battery.len() as f64 - n).abs() <= 2.0,
        "{} battery samples",
        battery.len()
    );
    let v0 = battery[0]["voltage_v"].as_f64().expect("a voltage");
    let v1 = battery.last().expect("samples")["voltage_v"]
        .as_f64()
        .expect("a voltage");
    assert!(v0 > 12.2 && v1 < v0, "{v0} -> {v1}");
    // Motor inputs in range, the rotor thrusts in the truth.
    for a in recorded(&bytes, "/mixer/actuators").iter().step_by(97) {
        for u in e2e::floats(a, "motor_input") {
            assert!((-1.0..=1.0).contains(&u), "{a}");
        }
    }
    let f = e2e::floats(&truth[20_000], "rotor_thrust_n");
    let total: f64 = f.iter().sum();
    assert!(total > 0.73 * 9.81 && total < 0.73 * 15.0, "{f:?}");
}

#[test]
fn a_new_circle_still_tracks() {
    // A user's change: a wider, faster circle, 5 loops, higher up.
    let file = variant("quadx-circle.toml", "qx-circle-wide", |t| {
        let t = e2e::replace(&t, "name = \"quadx-circle\"", "name = \"qx-circle-wide\"");
        let t = e2e::replace(
            &t,
            "position-m = [1.8, 0.0, 1.0]",
            "position-m = [2.5, 0.0, 2.0]",
        );
        let t = e2e::replace(
            &t,
            "center-m = [0.0, 0.0, 1.0]",
            "center-m = [0.0, 0.0, 2.0]",
        );
        let t = e2e::replace(&t, "radius-m = 1.8", "radius-m = 2.5");
        let t = e2e::replace(&t, "speed-mps = 4.0", "speed-mps = 5.0");
        let t = e2e::replace(&t, "loops = 10.0", "loops = 5.0");
        e2e::replace(
            &t,
            "scoring-loops = [2.0, 10.0]",
            "scoring-loops = [2.0, 5.0]",
        )
    });
    let j = start_json(&file, &run_id("qx-wide"), &["--no-record"], WATCHDOG);
    assert_eq!(j["reached_wayset"], true, "{j}");
    assert!(tracking(&j, "position_rms_m") < 0.003, "{j}");
}

/// `[model]` apart from `[vehicle]`: a hover whose services believe the vehicle 0.8 kg where
/// the plant's is 0.73 kg. The controller, with no integral term, then holds its altitude
/// where the thrust it commands for 0.8 kg balances 0.73 kg's weight: by hand, the offset
/// e of the law's z axis, (m_model / m) (g - k_z e) = g, so e = g (1 - m / m_model) / k_z
/// = 9.81 (1 - 0.73 / 0.8) / 15 = +57.2 mm. The same mass in `[vehicle]` alone (plant and
/// model one) holds the hover to a fraction of a millimetre.
#[test]
fn the_services_fly_the_model_and_the_plant_the_truth() {
    let with = |sets: &[&str]| {
        let mut args = vec!["--no-record"];
        args.extend(sets);
        start_json("quadx-hover.toml", &run_id("qx-model"), &args, WATCHDOG)
    };
    // Expected to miss its 1 mm wayset: a run that meets its expectations exits 0.
    let wrong = with(&[
        "--set",
        "model.mass-kg=0.8",
        "--set",
        "expect.reached-wayset=false",
        "--set",
        "expect.tracking-max-at-most-m=1.0",
    ]);
    assert_eq!(
        wrong["model_keys"],
        serde_json::json!(["mass-kg"]),
        "{wrong}"
    );
    let by_hand = 9.81 * (1.0 - 0.73 / 0.8) / 15.0;
    let got = tracking(&wrong, "end_altitude_error_m");
    assert!(
        (got - by_hand).abs() < 0.01 * by_hand,
        "end altitude error {got} m, by hand {by_hand} m"
    );
    let one = with(&["--set", "vehicle.mass-kg=0.8"]);
    assert!(one.get("model_keys").is_none(), "{one}");
    assert!(tracking(&one, "position_max_m") < 1e-3, "{one}");
}

/// The torque estimate of (63) from the speed controllers' telemetry (`plant/esc`)
/// instead of the model of (6) and (11): the controller takes it (the flight is not the
/// model's to the bit) and it flies the circle to the same 2 mm.
#[test]
fn the_torque_estimate_from_esc_telemetry_flies_the_circle() {
    let model = e2e::flown("quadx-circle.toml", &[]);
    let file = variant("quadx-circle.toml", "qx-circle-esc", |t| {
        let t = e2e::replace(&t, "name = \"quadx-circle\"", "name = \"qx-circle-esc\"");
        format!("{t}\n[controller]\ntorque-estimate = \"esc\"\n")
    });
    let esc = start_json(&file, &run_id("qx-torque-esc"), &["--no-record"], WATCHDOG);
    assert_eq!(esc["expectations_met"], true, "{esc}");
    assert_ne!(
        e2e::digest(&esc),
        e2e::digest(&model),
        "the telemetry was not used"
    );
    let (a, b) = (
        tracking(&model, "position_rms_m"),
        tracking(&esc, "position_rms_m"),
    );
    assert!(b <= 0.002 && (b / a - 1.0).abs() < 0.05, "{b} vs {a}");
}

/// The circle on the filter in real time (3 loops): the plant on the wall clock, every
/// process in its own shared memory as in lockstep, the reference, the battery (100 Hz) and
/// the ESC telemetry (1 kHz) recorded at their rates, and the vehicle within the filter's 1 cm.
#[test]
fn the_circle_on_the_filter_flies_in_real_time() {
    let file = variant("quadx-sensors.toml", "qx-sensors-rt", |t| {
        let t = e2e::replace(&t, "name = \"quadx-sensors\"", "name = \"qx-sensors-rt\"");
        format!(
            "{t}\n[trajectory]\nloops = 3.0\nscoring-loops = [2.0, 3.0]\n\n[end]\ntime-limit-s = 16.0\n"
        )
    });
    let _rt = e2e::realtime_lock();
    let id = run_id("qx-sensors-rt");
    let j = start_json(&file, &id, &["--mode", "realtime"], WATCHDOG);
    assert_eq!(j["mode"], "realtime");
    assert_eq!(j["expectations_met"], true, "{j}");
    assert_eq!(j["recording_complete"], true, "{j}");
    assert!(tracking(&j, "position_rms_m") <= 0.01, "{j}");
    assert!(num(&j, "realtime_factor") <= 1.002, "{j}");
    let bytes = recording(&id);
    let truth = recorded(&bytes, "/plant/truth").len();
    let reference = recorded(&bytes, "/commander/reference").len();
    let battery = recorded(&bytes, "/plant/battery").len();
    let esc = recorded(&bytes, "/plant/esc").len();
    assert!(truth > 12_000, "{truth} truths");
    // The controller runs on every estimate: a reference a tick, but for a few at the ends.
    assert!(
        reference + 20 >= truth,
        "{reference} references for {truth} truths"
    );
    assert!(
        (battery as f64 - truth as f64 / 10.0).abs() <= 3.0,
        "{battery} battery samples for {truth} truths"
    );
    assert!(esc + 20 >= truth, "{esc} ESC samples for {truth} truths");
}

/// A refused scenario: the launcher exits 2 before starting anything, naming the key.
fn refused(name: &str, edit: impl FnOnce(String) -> String, key: &str, why: &str) {
    let file = variant("quadx-circle.toml", name, edit);
    let out = launcher(&["check", &file], Duration::from_secs(30));
    assert_ne!(out.code, 0, "{name} was accepted");
    assert!(
        out.stderr.contains(key) && out.stderr.contains(why),
        "{name}: {}",
        out.stderr
    );
}

#[test]
fn what_a_quadx_cannot_fly_is_refused_with_its_key() {
    // Section 5.1: a 1 m circle at 9 m/s needs 81 m/s^2 of centripetal acceleration.
    refused(
        "qx-too-fast",
        |t| {
            e2e::replace(
                &e2e::replace(&t, "radius-m = 1.8", "radius-m = 1.0"),
                "speed-mps = 4.0",
                "speed-mps = 9.0",
            )
            .replace(
                "position-m = [1.8, 0.0, 1.0]",
                "position-m = [1.0, 0.0, 1.0]",
            )
        },
        "trajectory",
        "collective thrust",
    );
    refused(
        "qx-speed",
        |t| format!("{t}\n[vehicle]\nmax-speed-mps = 3.0\n"),
        "trajectory",
        "m/s at t = ",
    );
    // (84): at 4 m/s on 1.8 m the thrust turns at |j| / c = 19.75 / 13.24 = 1.492 rad/s.
    // With a 10 s ramp (whose own jerk adds less) that is the flight's largest: a limit of
    // 1.48 refuses it, one of 1.50 takes it.
    let rate_limit = |limit: f64| {
        move |t: String| {
            let t = e2e::replace(&t, "ramp-s = 2.0", "ramp-s = 10.0");
            let t = e2e::replace(&t, "time-limit-s = 40.0", "time-limit-s = 60.0");
            format!("{t}\n[vehicle]\nmax-roll-pitch-rate-radps = {limit}\n")
        }
    };
    refused(
        "qx-rate",
        rate_limit(1.48),
        "trajectory",
        "roll-pitch rate of 1.48 rad/s",
    );
    let file = variant("quadx-circle.toml", "qx-rate-ok", rate_limit(1.50));
    let out = launcher(&["check", &file], Duration::from_secs(30));
    assert_eq!(out.code, 0, "{}", out.stderr);
    refused(
        "qx-off-start",
        |t| {
            e2e::replace(
                &t,
                "position-m = [1.8, 0.0, 1.0]",
                "position-m = [0.0, 0.0, 1.0]",
            )
        },
        "trajectory.center-m",
        "initial.position-m",
    );
    refused(
        "qx-guided",
        |t| format!("{t}\n[guidance]\n"),
        "guidance",
        "no prediction model of a quad-x",
    );
    refused(
        "qx-tilt-key",
        |t| format!("{t}\n[controller]\nk1 = 225.0\n"),
        "controller.k1",
        "not a key of a quad-x",
    );
}

/// A quad-x's ground start: on the ground (z = 0) with every motor at its lowest input
/// (u = -1, no thrust) until its trajectory starts at 1 s; the trajectory takes it off and
/// it reaches the wayset 1 m up, tracking the climb within 7 mm.
#[test]
fn a_quadx_takes_off_from_the_ground_on_its_trajectory() {
    let f = e2e::flight("quadx-takeoff.toml", &[]);
    let j = f.json();
    assert_eq!(j["expectations_met"], true, "{j}");
    assert!(tracking(&j, "position_max_m") < 0.007, "{j}");
    let mcap = f.mcap();
    for m in recorded(&mcap, "/plant/truth") {
        if e2e::sim_ns(&m) < 1_000_000_000 {
            assert_eq!(m["pos_g_m"][2].as_f64(), Some(0.0), "{m}");
        }
    }
    for a in recorded(&mcap, "/mixer/actuators") {
        let idle = e2e::floats(&a, "motor_input").iter().all(|u| *u == -1.0);
        assert_eq!(idle, e2e::sim_ns(&a) < 1_000_000_000, "{a}");
    }
}
