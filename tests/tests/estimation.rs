//! Sensors and state estimation end to end: scenario A flown on the filter's estimate, its
//! errors and their consistency with the published covariance read back from the
//! recording, and a motion-capture dropout.

use e2e::{floats, recorded};
use std::collections::BTreeMap;

/// Per tick (sim time ns): the estimate and the truth of a recording.
struct Pairs {
    est: BTreeMap<u64, serde_json::Value>,
    truth: BTreeMap<u64, serde_json::Value>,
}

fn pairs(file: &str) -> Pairs {
    let bytes = std::fs::read(file).expect("the recording");
    let by_time = |topic: &str| -> BTreeMap<u64, serde_json::Value> {
        recorded(&bytes, topic)
            .into_iter()
            .map(|v| (v["header"]["sim_time_ns"].as_u64().expect("sim time"), v))
            .collect()
    };
    Pairs {
        est: by_time("/estimator/state"),
        truth: by_time("/plant/truth"),
    }
}

/// Estimate minus truth: position, velocity, attitude (the error rotation in the body frame,
/// as the variance is), and the variance.
fn errors(
    e: &serde_json::Value,
    t: &serde_json::Value,
) -> ([f64; 3], [f64; 3], [f64; 3], Vec<f64>) {
    let x = floats(e, "x");
    let p = floats(t, "pos_g_m");
    let v = floats(t, "vel_g_mps");
    let qt = floats(t, "quat_gb");
    let qe = floats(e, "quat_gb");
    // q_t^-1 q_e, its vector part times 2: the small error rotation.
    let (w1, x1, y1, z1) = (qt[0], -qt[1], -qt[2], -qt[3]);
    let (w2, x2, y2, z2) = (qe[0], qe[1], qe[2], qe[3]);
    let w = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2;
    let s = if w < 0.0 { -2.0 } else { 2.0 };
    let att = [
        s * (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2),
        s * (w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2),
        s * (w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2),
    ];
    (
        std::array::from_fn(|i| x[i] - p[i]),
        std::array::from_fn(|i| x[6 + i] - v[i]),
        att,
        floats(e, "variance"),
    )
}

/// Scenario A on the filter: reaches the wayset; RMS errors within the README's figures
/// (0.8 mm, 1.7 mrad: below 1 mm and 2 mrad); and the errors consistent with the published
/// variances: the mean NEES of position, velocity and attitude over samples 250 ms apart
/// (after the first second) within a band of a factor 2 around 3, the number of degrees of
/// freedom (the samples of one 5 s flight are too few and too correlated for the 99% band of
/// independent ones, which the filter's own 60 s test checks).
#[test]
fn paper_a_flies_on_the_estimate_with_consistent_errors() {
    let j = e2e::flown("paper-a-sensors.toml", &[]);
    assert_eq!(j["reached_wayset"], true, "{j}");
    assert_eq!(j["expectations_met"], true, "{j}");
    let e = &j["estimation_rms"];
    assert_eq!(e["mode"], "filter");
    // The README's figures (0.8 mm, 0.1 deg) of this deterministic flight: within 1 mm and
    // 2 mrad.
    assert!(e["position_m"].as_f64().expect("rms") < 0.001, "{e}");
    assert!(e["attitude_rad"].as_f64().expect("rms") < 0.002, "{e}");
    let p = pairs(j["recording"].as_str().expect("recording"));
    assert!(p.est.len() > 4000, "{}", p.est.len());
    let mut nees = [0.0f64; 3];
    let mut n = 0.0;
    for (t, est) in p
        .est
        .iter()
        .filter(|(t, _)| **t >= 1_000_000_000 && **t % 250_000_000 == 0)
    {
        let truth = &p.truth[t];
        let (dp, dv, da, var) = errors(est, truth);
        nees[0] += (0..3).map(|i| dp[i] * dp[i] / var[i]).sum::<f64>();
        nees[1] += (0..3).map(|i| dv[i] * dv[i] / var[6 + i]).sum::<f64>();
        nees[2] += (0..3).map(|i| da[i] * da[i] / var[3 + i]).sum::<f64>();
        n += 1.0;
    }
    let nees = nees.map(|v| v / n);
    eprintln!(
        "n {n} mean NEES position {:.2} velocity {:.2} attitude {:.2}; rms {e}",
        nees[0], nees[1], nees[2]
    );
    for (name, v) in ["position", "velocity", "attitude"].iter().zip(nees) {
        assert!((1.5..=6.0).contains(&v), "{name}: mean NEES {v:.2}");
    }
}

/// One second without motion capture mid-flight: the estimate's health says so within
/// 50 ms and the estimator degrades; the vehicle's true path stays within the wayset's size
/// (5 cm) of the clean run's; after the return the filter is back within millimetres.
#[test]
fn a_mocap_dropout_degrades_health_and_the_flight_holds_its_path() {
    let clean = e2e::flown("paper-a-sensors.toml", &[]);
    let faulted = e2e::flown("paper-a-mocap-dropout.toml", &[]);
    assert_eq!(faulted["reached_wayset"], true, "{faulted}");
    let a = pairs(clean["recording"].as_str().expect("recording"));
    let b = pairs(faulted["recording"].as_str().expect("recording"));
    // The clean flight's largest estimate error in the same window, for comparison.
    let clean_worst = a
        .est
        .iter()
        .filter(|(t, _)| (1_500_000_000..2_600_000_000).contains(*t))
        .map(|(t, est)| {
            let (dp, ..) = errors(est, &a.truth[t]);
            dp.iter().map(|v| v * v).sum::<f64>().sqrt()
        })
        .fold(0.0f64, f64::max);
    let mut worst_path = 0.0f64;
    let mut worst_est = 0.0f64;
    let mut first_stale = None;
    let mut stale_after_return = 0;
    let mut err_after = 0.0f64;
    for (t, est) in &b.est {
        let ts = *t as f64 * 1e-9;
        let health = est["health"].as_u64().expect("health");
        let stale = health & u64::from(ipc_types::estimate_health::MOCAP_STALE) != 0;
        if stale && first_stale.is_none() {
            first_stale = Some(ts);
        }
        if stale && ts > 2.56 {
            stale_after_return += 1;
        }
        let (dp, ..) = errors(est, &b.truth[t]);
        let d = dp.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (1.5..2.6).contains(&ts) {
            worst_est = worst_est.max(d);
        }
        if ts > 3.5 {
            err_after = err_after.max(d);
        }
        if let Some(ta) = a.truth.get(t) {
            let pa = floats(ta, "pos_g_m");
            let pb = floats(&b.truth[t], "pos_g_m");
            let dist = (0..3).map(|i| (pa[i] - pb[i]).powi(2)).sum::<f64>().sqrt();
            worst_path = worst_path.max(dist);
        }
    }
    eprintln!(
        "first stale {first_stale:?}, worst estimate error {worst_est:.4} m, worst path deviation {worst_path:.4} m, error after {err_after:.4} m"
    );
    let first = first_stale.expect("MOCAP_STALE flagged");
    // The last sample before the dropout was taken at 1.49 s.
    assert!(
        first > 1.49 + 0.05 - 1e-9 && first < 1.49 + 0.052,
        "{first}"
    );
    assert_eq!(stale_after_return, 0);
    assert!(worst_path < 0.05, "path deviation {worst_path}");
    assert!(err_after < 0.005, "error after {err_after}");
    // Without the motion capture the estimate drifts on the IMU: further off than the clean
    // flight's at any time of the same window, and still within the wayset's 5 cm.
    eprintln!("clean worst {clean_worst:.5} m");
    assert!(
        worst_est > 2.0 * clean_worst && worst_est < 0.05,
        "worst estimate error {worst_est} m (clean {clean_worst} m)"
    );
    // The estimator says it degraded (its health, from the recording) while the motion
    // capture was stale, and runs again once it is back; the summary counts the ticks.
    let health = recorded(
        &std::fs::read(faulted["recording"].as_str().expect("recording")).expect("read"),
        "/health/estimator",
    );
    let state_at = |t: u64| {
        health
            .iter()
            .rfind(|h| h["header"]["sim_time_ns"].as_u64().is_some_and(|s| s <= t))
            .map(|h| h["state"].as_u64().expect("a state"))
    };
    let degraded = u64::from(ipc_types::service_state::DEGRADED);
    let running = u64::from(ipc_types::service_state::RUNNING);
    assert_eq!(state_at(1_400_000_000), Some(running));
    assert_eq!(state_at(2_000_000_000), Some(degraded));
    assert_eq!(state_at(3_500_000_000), Some(running));
    let ticks = faulted["estimation_rms"]["degraded_ticks"]
        .as_u64()
        .expect("a count");
    assert!((900..=1100).contains(&ticks), "{ticks} degraded ticks");
    // The clean flight: a few samples gated out (its rejected inputs), nothing more.
    let clean_ticks = clean["estimation_rms"]["degraded_ticks"]
        .as_u64()
        .expect("a count");
    assert!(
        clean_ticks <= 10,
        "{clean_ticks} degraded ticks without the dropout"
    );
    let est = &faulted["services"]["estimator"];
    assert_eq!(est["exit"], "ok", "{faulted}");
}
