//! Seed 002's hover through a whole battery charge (its Fig. 7): the vehicle hovers on the
//! thrust map identified at one voltage, without the voltage compensation, and the ratio of
//! the thrust it commands to the thrust it produces is fitted as a line in the battery's
//! voltage, k1v v + k0v, the factor that (65) scales the commands by.
//!
//! Per battery sample (`plant/battery`, 100 Hz) at tick t:
//! - commanded: sum_i f(u_i), the flown map f (the scenario's model: the map identified at
//!   the reference voltage) at the motor inputs sent at t (`mixer/actuators`);
//! - produced: the rotors' thrust the inputs of t drive toward, from the speed controllers'
//!   reports (`plant/esc`, thrust from the measured rotor speed, which the voltage does not
//!   change: the voltage scales the input-to-speed map). A rotor's thrust lags its target by
//!   the motor's first order (6), so over the tick from t to t + h the target is
//!   (f(t + h) - p f(t)) / (1 - p), p = exp(-h / alpha_mot), with the model's alpha_mot.
//!
//! The factor is their ratio; ticks whose command saturated are left out. Because the fit
//! is relative to the flown map, a map identified at 12 V on a plant whose ratio is 1 at
//! 12.35 V gives k1v / r(12) and k0v / r(12), r(12) = 12 k1v + k0v of the plant.

use super::fit::{self, Estimate, poly};
use ipc_types::{Actuators, Battery, Esc};

/// What a hover-discharge gives.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DischargeFit {
    /// k1v of the factor (1/V).
    pub k1v: Estimate,
    /// k0v of the factor.
    pub k0v: Estimate,
    /// The thrust map flown, which the factor is relative to: [k2, k1, k0] (N).
    pub thrust_map_n: [f64; 3],
    /// The battery samples fitted.
    pub samples: usize,
    /// Those left out for a saturated command.
    pub saturated: usize,
    /// The measured voltage's range over the samples fitted (V).
    pub voltage_v: [f64; 2],
    /// RMS residual of the factor.
    pub rms: f64,
    /// (voltage, factor) of every sample fitted, for the plot.
    #[serde(skip)]
    pub points: Vec<(f64, f64)>,
}

/// The least discharge the fit takes (V): the line needs a span of voltages.
const MIN_SPAN_V: f64 = 0.5;

/// Fits the factor to a hover's samples (each sorted by time); Err says why not.
pub fn fit(
    battery: &[Battery],
    actuators: &[Actuators],
    esc: &[Esc],
    map: [f64; 3],
    alpha_s: f64,
) -> Result<DischargeFit, String> {
    let at = |t: u64| {
        esc.binary_search_by_key(&t, |m| m.header.sim_time_ns)
            .ok()
            .map(|i| &esc[i])
    };
    let (mut rows, mut y, mut points) = (Vec::new(), Vec::new(), Vec::new());
    let mut saturated = 0;
    for b in battery {
        let t = b.header.sim_time_ns;
        let Ok(i) = actuators.binary_search_by_key(&t, |m| m.header.sim_time_ns) else {
            continue;
        };
        let a = &actuators[i];
        let Some(now) = at(t) else { continue };
        let Some(next) = esc.get(esc.partition_point(|m| m.header.sim_time_ns <= t)) else {
            continue;
        };
        if a.saturation != 0 {
            saturated += 1;
            continue;
        }
        let h = (next.header.sim_time_ns - t) as f64 * 1e-9;
        let p = (-h / alpha_s).exp();
        let produced: f64 = (0..4)
            .map(|k| (next.thrust_n[k] - p * now.thrust_n[k]) / (1.0 - p))
            .sum();
        let commanded: f64 = a.motor_input.iter().map(|&u| poly(&map, u)).sum();
        if produced <= 0.0 || !commanded.is_finite() {
            continue;
        }
        let factor = commanded / produced;
        rows.push(vec![b.voltage_v, 1.0]);
        y.push(factor);
        points.push((b.voltage_v, factor));
    }
    if rows.len() < 100 {
        return Err(format!(
            "too short: {} battery samples with the command and the speed controllers' thrust beside them{} (at least 100, a second)",
            rows.len(),
            if saturated > 0 {
                format!(", {saturated} more with a saturated command")
            } else {
                String::new()
            }
        ));
    }
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.0), h.max(p.0))
        });
    if hi - lo < MIN_SPAN_V {
        return Err(format!(
            "the battery discharges by {:.2} V only ({lo:.2} to {hi:.2} V): the line needs at least {MIN_SPAN_V} V (scenarios/quadx-hover-discharge.toml hovers from full toward empty)",
            hi - lo
        ));
    }
    let f = fit::least_squares(&rows, &y)
        .ok_or("the factor cannot be fitted (the voltage does not vary)")?;
    Ok(DischargeFit {
        k1v: f.coef[0],
        k0v: f.coef[1],
        thrust_map_n: map,
        samples: rows.len(),
        saturated,
        voltage_v: [lo, hi],
        rms: f.rms,
        points,
    })
}

impl DischargeFit {
    /// The `[model.battery]` table of the fit, with the map it is relative to.
    pub fn model_toml(&self, recording: &str) -> String {
        let m = self.thrust_map_n;
        format!(
            "# Identified by `launcher identify` from {recording} (a hover through a discharge):\n\
             # the services' model of the vehicle, over the scenario's [vehicle] (the plant's truth).\n\
             # The factor is relative to the thrust map the hover flew, written beside it.\n\
             # Extend this file from a scenario to fly on it.\n\n[model]\n\
             thrust-map-n = [{:e}, {:e}, {:e}]\n\n[model.battery]\nk1v = {:e}\nk0v = {:e}\n",
            m[0], m[1], m[2], self.k1v.value, self.k0v.value
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made hover: four rotors at one input, the target thrust f(u) / r(v) reached
    /// through the first-order lag, the voltage falling; the fit gives the line back.
    #[test]
    fn a_lagged_hover_gives_the_factor_s_line_back() {
        let map = [1.3, 3.4, 2.1];
        let (k1v, k0v, alpha) = (-0.16, 2.93, 0.02);
        let h: f64 = 1e-3;
        let p = (-h / alpha).exp();
        let mut thrust = 1.8;
        let (mut bat, mut act, mut esc) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..20_000u64 {
            let t = k * 1_000_000;
            let v = 12.6 - 1.5 * k as f64 / 20_000.0 + 0.01 * (k as f64 * 0.37).sin();
            let u = 0.1 + 0.05 * (k as f64 * 0.011).sin();
            let target = poly(&map, u) / (k1v * v + k0v);
            let mut e = Esc::default();
            e.header.sim_time_ns = t;
            e.thrust_n = [thrust; 4];
            esc.push(e);
            let mut a = Actuators::default();
            a.header.sim_time_ns = t;
            a.motor_input = [u; 4];
            act.push(a);
            if k % 10 == 0 {
                let mut b = Battery::default();
                b.header.sim_time_ns = t;
                b.voltage_v = v;
                bat.push(b);
            }
            thrust = target + (thrust - target) * p;
        }
        let f = fit(&bat, &act, &esc, map, alpha).expect("a fit");
        assert!((f.k1v.value / k1v - 1.0).abs() < 1e-9, "{:?}", f.k1v);
        assert!((f.k0v.value / k0v - 1.0).abs() < 1e-9, "{:?}", f.k0v);
        assert_eq!((f.samples, f.saturated), (2000, 0));
        // The same hover with the battery held: refused, naming the span.
        let flat: Vec<Battery> = bat
            .iter()
            .map(|b| Battery {
                voltage_v: 12.0,
                ..*b
            })
            .collect();
        let Err(e) = fit(&flat, &act, &esc, map, alpha) else {
            panic!("a flat voltage is refused")
        };
        assert!(e.contains("discharges by 0.00 V"), "{e}");
    }
}
