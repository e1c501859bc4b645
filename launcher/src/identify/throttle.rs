//! The fits of seed 003's throttle-to-thrust measurements (a quad-plus `[load-cell]`) from
//! its recording's `plant/load-cell` and `plant/esc`:
//!
//! - the motor lag from the rotor's speed (the speed controller's report) over every step
//!   at once, the first-order response of [`fit::first_order`]; the same fit gives each
//!   step's settled speed omega_j;
//! - each step's settled thrust and drag torque: the cell's mean after 20 lags, the tare
//!   taken off, the torque's sign (6) taken off;
//! - k of (2), T = k omega^2, and b of (5), tau = b omega^2, through the origin (the tare's
//!   error enters their standard errors: it shifts every point alike);
//! - Throttle2AV, omega(u) = c2 u^2 + c1 u + c0 through the settled speeds;
//! - the seed's own relation, "the correlation between PWM and thrust ... by polynomial
//!   approximation (in a least-squares sense)": T(u) of fourth degree, the degree (2) and a
//!   quadratic Throttle2AV give, through the settled thrusts.
//!
//! How each figure maps to the plant's parameters: the plant's rotor turns at omega(u) of
//! `[vehicle] throttle-map-radps` through the lag `motor-time-constant-s` and makes
//! `thrust-constant` omega^2 and `yaw-constant` omega^2; each fit estimates its key
//! directly (the quad-plus motor model has no voltage). The quartic's coefficients are
//! those of k omega(u)^2: k c2^2, 2 k c1 c2, k (c1^2 + 2 c0 c2), 2 k c0 c1, k c0^2.

use super::fit::{self, Estimate, Step};
use super::load_cell::{Sweep, sweep};
use ipc_types::{Esc, LoadCell};
use scenario::load_cell::LoadCellConfig;

/// One step's settled figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Point {
    /// The throttle (0-100).
    pub throttle: f64,
    /// The settled speed (rad/s), from the first-order fit.
    pub speed_radps: Estimate,
    /// The settled thrust (N): the cell's mean after 20 lags.
    pub thrust_n: f64,
    /// The settled drag torque's magnitude (N m).
    pub torque_nm: f64,
}

/// Everything a throttle-map recording gives.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ThrottleFit {
    /// The rotor on the cell, 1 to 4.
    pub rotor: u32,
    /// The supply's voltage (V), recorded.
    pub supply_v: f64,
    /// The tare: the cell's mean force (N) with the motor unpowered.
    pub tare_force_n: [f64; 3],
    /// ... and torque (N m).
    pub tare_torque_nm: [f64; 3],
    /// The motor lag (s), from the speed's steps.
    pub motor_time_constant_s: Estimate,
    /// RMS residual of the speed's first-order fit (rad/s).
    pub speed_rms_radps: f64,
    /// The sweep's steps.
    pub points: Vec<Point>,
    /// k of (2) (N s^2).
    pub thrust_constant: Estimate,
    /// RMS residual of T = k omega^2 (N).
    pub thrust_rms_n: f64,
    /// b of (5) (N m s^2).
    pub yaw_constant: Estimate,
    /// RMS residual of tau = b omega^2 (N m).
    pub torque_rms_nm: f64,
    /// Throttle2AV [c2, c1, c0] (rad/s).
    pub throttle_map_radps: [Estimate; 3],
    /// RMS residual of Throttle2AV (rad/s).
    pub throttle_rms_radps: f64,
    /// The seed's polynomial T(u) = p4 u^4 + ... + p0, [p4, p3, p2, p1, p0] (N).
    pub thrust_polynomial_n: [Estimate; 5],
    /// RMS residual of the polynomial (N).
    pub polynomial_rms_n: f64,
    /// For the plots: each step's speeds (rad/s), a tick apart.
    #[serde(skip)]
    pub speeds: Vec<Vec<f64>>,
    /// The sample period (s).
    #[serde(skip)]
    pub tick_s: f64,
}

/// Fits the experiment `cfg` to its recorded cell samples and speed reports (each sorted by
/// time); Err names why the recording cannot be fitted.
pub fn fit(cfg: &LoadCellConfig, cells: &[LoadCell], esc: &[Esc]) -> Result<ThrottleFit, String> {
    let tick_s = ipc_types::TICK_NS as f64 * 1e-9;
    let sw: Sweep = sweep(cfg, cells)?;
    let k_rotor = sw.rotor as usize - 1;
    // The speed controller's report at each of the cell's samples.
    let speed_at = |c: &LoadCell| -> Result<f64, String> {
        let t = c.header.sim_time_ns;
        esc.binary_search_by_key(&t, |e| e.header.sim_time_ns)
            .map(|i| esc[i].spin_radps[k_rotor])
            .map_err(|_| {
                format!(
                    "plant/esc has no report at t = {:.3} s: the lag and Throttle2AV need the rotor's speed every tick",
                    t as f64 * 1e-9
                )
            })
    };
    let speeds: Vec<Vec<f64>> = sw
        .cells
        .iter()
        .map(|s| s.iter().map(|c| speed_at(c)).collect())
        .collect::<Result<_, _>>()?;
    let steps: Vec<Step> = speeds.iter().map(|y| Step { y }).collect();
    let lag = fit::first_order(&steps).ok_or("the speed's step responses cannot be fitted")?;
    let g = lag.g;
    let alpha = -tick_s / g.value.ln();
    // d alpha / d g = h / (g ln(g)^2).
    let alpha_se = tick_s / (g.value * g.value.ln().powi(2)) * g.se;
    let dof = speeds.iter().map(Vec::len).sum::<usize>() - (1 + 2 * steps.len());
    let motor_time_constant_s = Estimate::new(alpha, alpha_se, dof);
    let settle = (20.0 * alpha / tick_s).ceil() as usize;
    if settle * 10 > sw.per * 9 {
        return Err(format!(
            "steps too short: the motor lag {alpha:.4} s settles in 20 lags = {:.3} s, and a step holds {:.3} s (load-cell.step-s: at least 25 lags)",
            20.0 * alpha,
            sw.per as f64 * tick_s
        ));
    }
    let sign = vehicle::quad_plus::model::YAW_SIGN[k_rotor];
    let settled = |s: &[&LoadCell], f: &dyn Fn(&LoadCell) -> f64| {
        s[settle..].iter().map(|c| f(c)).sum::<f64>() / (s.len() - settle) as f64
    };
    let points: Vec<Point> = sw
        .cells
        .iter()
        .enumerate()
        .map(|(j, s)| Point {
            throttle: cfg.step(j).1,
            speed_radps: lag.levels[j],
            thrust_n: settled(s, &|c| c.force_n[2] - sw.tare_force_n[2]),
            torque_nm: settled(s, &|c| sign * (c.torque_nm[2] - sw.tare_torque_nm[2])),
        })
        .collect();
    // k and b through the origin; the tare's error d moves each by -d sum(w^2) / sum(w^4).
    let w2: Vec<Vec<f64>> = points
        .iter()
        .map(|p| vec![p.speed_radps.value.powi(2)])
        .collect();
    let (s2, s4) = w2
        .iter()
        .fold((0.0, 0.0), |(a, b), r| (a + r[0], b + r[0] * r[0]));
    let through_origin = |y: &[f64], tare_var: f64, what: &str| {
        let f = fit::least_squares(&w2, y)
            .ok_or(format!("{what} cannot be fitted (the motor never turned)"))?;
        let c = f.coef[0];
        let se = (c.se.powi(2) + tare_var * (s2 / s4).powi(2)).sqrt();
        Ok::<_, String>((Estimate::new(c.value, se, f.dof), f.rms))
    };
    let thrust: Vec<f64> = points.iter().map(|p| p.thrust_n).collect();
    let torque: Vec<f64> = points.iter().map(|p| p.torque_nm).collect();
    let (thrust_constant, thrust_rms_n) = through_origin(
        &thrust,
        sw.tare_var(&|s| s.force_n[2], sw.tare_force_n[2]),
        "k of T = k omega^2",
    )?;
    let (yaw_constant, torque_rms_nm) = through_origin(
        &torque,
        sw.tare_var(&|s| s.torque_nm[2], sw.tare_torque_nm[2]),
        "b of tau = b omega^2",
    )?;
    // The polynomials in x = u / 100 (the normal equations well scaled), then in u.
    let powers = |n: usize| -> Vec<Vec<f64>> {
        points
            .iter()
            .map(|p| {
                (0..=n)
                    .rev()
                    .map(|i| (p.throttle / 100.0).powi(i as i32))
                    .collect()
            })
            .collect()
    };
    let in_u = |f: &fit::LinearFit, n: usize| -> Vec<Estimate> {
        f.coef
            .iter()
            .enumerate()
            .map(|(j, e)| {
                let s = 100f64.powi((n - j) as i32);
                Estimate {
                    value: e.value / s,
                    se: e.se / s,
                    lo: e.lo / s,
                    hi: e.hi / s,
                }
            })
            .collect()
    };
    let omega: Vec<f64> = points.iter().map(|p| p.speed_radps.value).collect();
    let map = fit::least_squares(&powers(2), &omega)
        .ok_or("Throttle2AV cannot be fitted (at least three different throttles)")?;
    let poly = fit::least_squares(&powers(4), &thrust)
        .ok_or("the thrust polynomial cannot be fitted (at least five different throttles)")?;
    let map_u = in_u(&map, 2);
    let poly_u = in_u(&poly, 4);
    Ok(ThrottleFit {
        rotor: sw.rotor,
        supply_v: cfg.supply_v[0],
        tare_force_n: sw.tare_force_n,
        tare_torque_nm: sw.tare_torque_nm,
        motor_time_constant_s,
        speed_rms_radps: lag.rms,
        points,
        thrust_constant,
        thrust_rms_n,
        yaw_constant,
        torque_rms_nm,
        throttle_map_radps: [map_u[0], map_u[1], map_u[2]],
        throttle_rms_radps: map.rms,
        thrust_polynomial_n: std::array::from_fn(|i| poly_u[i]),
        polynomial_rms_n: poly.rms,
        speeds,
        tick_s,
    })
}

impl ThrottleFit {
    /// The `[model]` table a scenario extends to fly on what was identified.
    pub fn model_toml(&self, recording: &str) -> String {
        let m = &self.throttle_map_radps;
        // A scenario's map must not give a negative speed at zero throttle: a c0 below zero
        // whose interval holds zero (a noise-free fit's -1e-12) is written as zero.
        let c0 = if m[2].value < 0.0 && m[2].hi >= 0.0 {
            0.0
        } else {
            m[2].value
        };
        format!(
            "# Identified by `launcher identify` from {recording} (seed 003's throttle-to-thrust\n\
             # measurements, rotor {}): the services' model of the vehicle, over the scenario's\n\
             # [vehicle] (the plant's truth). Extend this file from a scenario to fly on it.\n\n[model]\n\
             thrust-constant = {:e}\nyaw-constant = {:e}\nthrottle-map-radps = [{:e}, {:e}, {:e}]\nmotor-time-constant-s = {:e}\n",
            self.rotor,
            self.thrust_constant.value,
            self.yaw_constant.value,
            m[0].value,
            m[1].value,
            c0,
            self.motor_time_constant_s.value
        )
    }
}
