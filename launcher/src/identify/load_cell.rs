//! The fits of a load-cell experiment (`[load-cell]`, seed 002's Figs. 3-6) from its
//! recording's `plant/load-cell`:
//!
//! - the tare: the cell's mean over the tare (motor unpowered), taken off every sample;
//! - alpha_mot (6) from every step of the sweep at once: the first-order response
//!   y_k = L + (P - L) g^k of each step (its level L and start P its own, the per-tick factor
//!   g shared), alpha_mot = -h / ln g ([`fit::first_order`]); the same fit gives each
//!   step's settled thrust L with its standard error;
//! - at each voltage, the thrust map (3) f(u) = k2 u^2 + k1 u + k0 through the steps'
//!   levels, and the pure quadratic f(u) = k2 u^2 of Fig. 3 beside it (the RMS residuals of
//!   both); the drag-torque map (4) through the steps' settled torques (the mean after 20
//!   alpha_mot); kappa = tau / f at each step (Fig. 4);
//! - with several voltages (Fig. 6): each voltage's map as a factor s_v of the reference
//!   voltage's (12 V, or the nearest), and the thrust ratio of section 4.4 relative to that
//!   map, 1 / s_v = k1v v + k0v.
//!
//! How each figure maps to the plant's parameters: the plant's rotor makes f(u) / r(v)
//! with r(v) = k1v v + k0v of `[vehicle.battery]` (r = 1 at about 12.35 V), so the map
//! identified at voltage v is the plant's `thrust-map-n` divided by r(v); the drag torque is
//! kappa(f) f at the thrust made, so the torque map is the plant's `torque-map-nm` exactly
//! where r(v) = 1, and near it elsewhere (its residual says how near); the factor
//! s_v = r(v_ref) / r(v), and the relative ratio's line is the plant's (k1v, k0v) / r(v_ref).

use super::fit::{self, Estimate, LinearFit, Step};
use ipc_types::LoadCell;
use scenario::load_cell::LoadCellConfig;

/// One step's settled figures.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Point {
    /// The motor input.
    pub input: f64,
    /// The settled thrust (N), from the first-order fit.
    pub thrust_n: Estimate,
    /// The settled drag torque's magnitude (N m): the mean after 20 alpha_mot.
    pub torque_nm: f64,
    /// tau / f (m); `None` where the thrust is too small to divide by.
    pub kappa_m: Option<f64>,
}

/// The fits at one supply voltage.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AtVoltage {
    /// The supply's voltage (V).
    pub supply_v: f64,
    /// The sweep's steps.
    pub points: Vec<Point>,
    /// [k2, k1, k0] of (3) (N).
    pub thrust_map_n: [Estimate; 3],
    /// RMS residual of the three-coefficient map (N).
    pub thrust_rms_n: f64,
    /// k2 of the pure quadratic f = k2 u^2 (N).
    pub pure_quadratic_n: Estimate,
    /// RMS residual of the pure quadratic (N).
    pub pure_quadratic_rms_n: f64,
    /// [k2, k1, k0] of (4) (N m).
    pub torque_map_nm: [Estimate; 3],
    /// RMS residual of the torque map (N m).
    pub torque_rms_nm: f64,
    /// This map over the reference voltage's, s_v (several voltages only).
    pub factor: Option<Estimate>,
}

/// The thrust ratio relative to the reference map, 1 / s_v = k1v v + k0v.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Ratio {
    /// k1v (1/V).
    pub k1v: Estimate,
    /// k0v.
    pub k0v: Estimate,
}

/// Everything a load-cell recording gives.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LoadCellFit {
    /// The rotor on the cell, 1 to 4.
    pub rotor: u32,
    /// The tare: the cell's mean force (N) and torque (N m) with the motor unpowered.
    pub tare_force_n: [f64; 3],
    /// ... and torque (N m).
    pub tare_torque_nm: [f64; 3],
    /// alpha_mot (s).
    pub motor_time_constant_s: Estimate,
    /// RMS residual of the first-order fit (N).
    pub step_rms_n: f64,
    /// The voltage the others are compared with (V).
    pub reference_v: f64,
    /// The fits at each voltage, in the experiment's order.
    pub voltages: Vec<AtVoltage>,
    /// The thrust ratio's line (three voltages or more).
    pub ratio: Option<Ratio>,
    /// For the plots: each step's samples of thrust (N), the tare taken off.
    #[serde(skip)]
    pub steps: Vec<Vec<f64>>,
    /// The sample period (s).
    #[serde(skip)]
    pub tick_s: f64,
}

/// A sweep's samples: the tare, and every complete step of whole voltages.
pub struct Sweep<'a> {
    /// The tare's samples.
    pub tare: Vec<&'a LoadCell>,
    /// The cell's mean force (N) and torque (N m) over the tare.
    pub tare_force_n: [f64; 3],
    /// ... and torque (N m).
    pub tare_torque_nm: [f64; 3],
    /// The rotor on the cell, 1 to 4.
    pub rotor: u32,
    /// Samples a step.
    pub per: usize,
    /// The voltages swept whole.
    pub voltages: usize,
    /// Each step's samples, a tick apart from the step's start.
    pub cells: Vec<Vec<&'a LoadCell>>,
}

impl Sweep<'_> {
    /// The variance of the tare's mean of `f` (whose mean is `m`).
    pub fn tare_var(&self, f: &dyn Fn(&LoadCell) -> f64, m: f64) -> f64 {
        let n = self.tare.len() as f64;
        self.tare.iter().map(|s| (f(s) - m).powi(2)).sum::<f64>() / (n * (n - 1.0))
    }
}

/// The tare and the steps of experiment `cfg` in its recorded cell samples (sorted by
/// time); Err names why the recording cannot be fitted (too short, saturated).
pub fn sweep<'a>(cfg: &LoadCellConfig, samples: &'a [LoadCell]) -> Result<Sweep<'a>, String> {
    let tick = ipc_types::TICK_NS;
    let at = |ns: u64| -> Option<&LoadCell> {
        let i = samples
            .binary_search_by_key(&ns, |s| s.header.sim_time_ns)
            .ok()?;
        samples.get(i)
    };
    let tare: Vec<&LoadCell> = (0..cfg.tare_ns / tick)
        .filter_map(|k| at(k * tick))
        .collect();
    if tare.len() < 100 {
        return Err(format!(
            "too short: the tare has {} samples of the cell (at least 100, the first 0.1 s)",
            tare.len()
        ));
    }
    let mean =
        |f: &dyn Fn(&LoadCell) -> f64| tare.iter().map(|s| f(s)).sum::<f64>() / tare.len() as f64;
    let tare_force_n: [f64; 3] = std::array::from_fn(|i| mean(&|s| s.force_n[i]));
    let tare_torque_nm: [f64; 3] = std::array::from_fn(|i| mean(&|s| s.torque_nm[i]));
    let rotor = tare[0].rotor;
    // Complete steps only, whole voltages only.
    let per = (cfg.step_ns / tick) as usize;
    let step_samples = |j: usize| -> Option<Vec<&LoadCell>> {
        let from = cfg.step_start_ns(j) / tick;
        (from..from + per as u64).map(|k| at(k * tick)).collect()
    };
    let n_in = cfg.inputs.len();
    let mut cells: Vec<Vec<&LoadCell>> = Vec::new();
    for j in 0..cfg.steps() {
        match step_samples(j) {
            Some(s) => cells.push(s),
            None => break,
        }
    }
    let voltages = cells.len() / n_in;
    if voltages == 0 {
        let end = samples
            .last()
            .map_or(0.0, |s| s.header.sim_time_ns as f64 * 1e-9);
        return Err(format!(
            "too short: the recording's cell ends at t = {end:.3} s, before its first sweep ends at {:.3} s",
            (cfg.step_start_ns(n_in)) as f64 * 1e-9
        ));
    }
    cells.truncate(voltages * n_in);
    // Saturated readings.
    for (j, s) in cells.iter().enumerate() {
        if let Some(c) = s.iter().find(|c| {
            c.force_n.iter().any(|f| f.abs() >= cfg.force_range_n)
                || c.torque_nm.iter().any(|t| t.abs() >= cfg.torque_range_nm)
        }) {
            let (v, u) = cfg.step(j);
            return Err(format!(
                "saturated: the cell reads its range (load-cell.force-range-n {} N, torque-range-nm {} N m) at t = {:.3} s (input {u} at {v} V)",
                cfg.force_range_n,
                cfg.torque_range_nm,
                c.header.sim_time_ns as f64 * 1e-9
            ));
        }
    }
    Ok(Sweep {
        tare,
        tare_force_n,
        tare_torque_nm,
        rotor,
        per,
        voltages,
        cells,
    })
}

/// Fits the experiment `cfg` to its recorded cell samples (sorted by time); Err names why
/// the recording cannot be fitted.
pub fn fit(cfg: &LoadCellConfig, samples: &[LoadCell]) -> Result<LoadCellFit, String> {
    let tick_s = ipc_types::TICK_NS as f64 * 1e-9;
    let sw = sweep(cfg, samples)?;
    let Sweep {
        tare_force_n,
        tare_torque_nm,
        rotor,
        per,
        voltages,
        ..
    } = sw;
    let cells = &sw.cells;
    let n_in = cfg.inputs.len();
    let sign = if rotor % 2 == 1 { 1.0 } else { -1.0 };
    // alpha_mot and the settled thrusts, every step at once.
    let thrust: Vec<Vec<f64>> = cells
        .iter()
        .map(|s| s.iter().map(|c| c.force_n[2] - tare_force_n[2]).collect())
        .collect();
    let steps: Vec<Step> = thrust.iter().map(|y| Step { y }).collect();
    let lag = fit::first_order(&steps).ok_or("the step responses cannot be fitted")?;
    let g = lag.g;
    let alpha = |g: f64| -tick_s / g.ln();
    let alpha_value = alpha(g.value);
    // d alpha / d g = h / (g ln(g)^2).
    let alpha_se = tick_s / (g.value * g.value.ln().powi(2)) * g.se;
    let dof = thrust.iter().map(Vec::len).sum::<usize>() - (1 + 2 * steps.len());
    let motor_time_constant_s = Estimate::new(alpha_value, alpha_se, dof);
    let settle = (20.0 * alpha_value / tick_s).ceil() as usize;
    if settle * 10 > per * 9 {
        return Err(format!(
            "steps too short: alpha_mot = {alpha_value:.4} s settles in 20 alpha_mot = {:.3} s, and a step holds {:.3} s (load-cell.step-s: at least 25 alpha_mot)",
            20.0 * alpha_value,
            per as f64 * tick_s
        ));
    }
    let tare_var = sw.tare_var(&|s| s.force_n[2], tare_force_n[2]);
    let tare_torque_var = sw.tare_var(&|s| s.torque_nm[2], tare_torque_nm[2]);
    let quad = |fit: &LinearFit, tare_var: f64| -> [Estimate; 3] {
        let c = &fit.coef;
        // The tare's error shifts every level alike: k0's alone.
        let k0 = Estimate::new(c[2].value, (c[2].se.powi(2) + tare_var).sqrt(), fit.dof);
        [c[0], c[1], k0]
    };
    let mut at_v: Vec<AtVoltage> = Vec::new();
    for v in 0..voltages {
        let range = v * n_in..(v + 1) * n_in;
        let points: Vec<Point> = range
            .clone()
            .map(|j| {
                let (_, u) = cfg.step(j);
                let torque = cells[j][settle..]
                    .iter()
                    .map(|c| sign * (c.torque_nm[2] - tare_torque_nm[2]))
                    .sum::<f64>()
                    / (per - settle) as f64;
                Point {
                    input: u,
                    thrust_n: lag.levels[j],
                    torque_nm: torque,
                    kappa_m: None,
                }
            })
            .collect();
        let rows: Vec<Vec<f64>> = points
            .iter()
            .map(|p| vec![p.input * p.input, p.input, 1.0])
            .collect();
        let f: Vec<f64> = points.iter().map(|p| p.thrust_n.value).collect();
        let tq: Vec<f64> = points.iter().map(|p| p.torque_nm).collect();
        let thrust = fit::least_squares(&rows, &f)
            .ok_or("the thrust map cannot be fitted (the inputs must differ)")?;
        let torque = fit::least_squares(&rows, &tq).ok_or("the torque map cannot be fitted")?;
        let pure_rows: Vec<Vec<f64>> = points.iter().map(|p| vec![p.input * p.input]).collect();
        let pure =
            fit::least_squares(&pure_rows, &f).ok_or("the pure quadratic cannot be fitted")?;
        let fmax = f.iter().cloned().fold(0.0, f64::max);
        let points = points
            .into_iter()
            .map(|p| Point {
                kappa_m: (p.thrust_n.value > 0.05 * fmax).then(|| p.torque_nm / p.thrust_n.value),
                ..p
            })
            .collect();
        at_v.push(AtVoltage {
            supply_v: cfg.supply_v[v],
            points,
            thrust_map_n: quad(&thrust, tare_var),
            thrust_rms_n: thrust.rms,
            pure_quadratic_n: pure.coef[0],
            pure_quadratic_rms_n: pure.rms,
            torque_map_nm: quad(&torque, tare_torque_var),
            torque_rms_nm: torque.rms,
            factor: None,
        });
    }
    // The reference voltage: 12 V, or the nearest of the experiment's.
    let r = (0..at_v.len())
        .min_by(|&a, &b| {
            (at_v[a].supply_v - 12.0)
                .abs()
                .total_cmp(&(at_v[b].supply_v - 12.0).abs())
        })
        .expect("a voltage");
    let reference_v = at_v[r].supply_v;
    let mut ratio = None;
    if at_v.len() >= 2 {
        let k = at_v[r].thrust_map_n.map(|e| e.value);
        for a in at_v.iter_mut() {
            let rows: Vec<Vec<f64>> = a
                .points
                .iter()
                .map(|p| vec![fit::poly(&k, p.input)])
                .collect();
            let y: Vec<f64> = a.points.iter().map(|p| p.thrust_n.value).collect();
            a.factor = fit::least_squares(&rows, &y).map(|f| f.coef[0]);
        }
        if at_v.len() >= 3 {
            let rows: Vec<Vec<f64>> = at_v.iter().map(|a| vec![a.supply_v, 1.0]).collect();
            let y: Vec<f64> = at_v
                .iter()
                .map(|a| 1.0 / a.factor.map_or(f64::NAN, |f| f.value))
                .collect();
            if let Some(line) = fit::least_squares(&rows, &y) {
                ratio = Some(Ratio {
                    k1v: line.coef[0],
                    k0v: line.coef[1],
                });
            }
        }
    }
    Ok(LoadCellFit {
        rotor,
        tare_force_n,
        tare_torque_nm,
        motor_time_constant_s,
        step_rms_n: lag.rms,
        reference_v,
        voltages: at_v,
        ratio,
        steps: thrust,
        tick_s,
    })
}

impl LoadCellFit {
    /// The fits at the reference voltage.
    pub fn reference(&self) -> &AtVoltage {
        self.voltages
            .iter()
            .find(|a| a.supply_v == self.reference_v)
            .expect("the reference is one of the voltages")
    }

    /// The `[model]` table a scenario extends to fly on what was identified: the reference
    /// voltage's maps, alpha_mot, and the thrust ratio relative to that map when identified.
    pub fn model_toml(&self, recording: &str) -> String {
        let a = self.reference();
        let k =
            |e: &[Estimate; 3]| format!("[{:e}, {:e}, {:e}]", e[0].value, e[1].value, e[2].value);
        let mut s = format!(
            "# Identified by `launcher identify` from {recording} (a load-cell experiment of rotor {}):\n\
             # the services' model of the vehicle, over the scenario's [vehicle] (the plant's truth).\n\
             # Extend this file from a scenario to fly on it.\n\n[model]\n\
             thrust-map-n = {}   # at {} V\ntorque-map-nm = {}\nmotor-time-constant-s = {:e}\n",
            self.rotor,
            k(&a.thrust_map_n),
            self.reference_v,
            k(&a.torque_map_nm),
            self.motor_time_constant_s.value
        );
        match &self.ratio {
            Some(r) => {
                s += &format!(
                    "\n[model.battery]                         # the thrust ratio relative to the {} V map\nk1v = {:e}\nk0v = {:e}\n",
                    self.reference_v, r.k1v.value, r.k0v.value
                )
            }
            None => {
                s += &format!(
                    "# The thrust ratio over the voltage is not identified (one voltage): the maps hold at\n# {} V; a sweep at three voltages or more gives it.\n",
                    self.reference_v
                )
            }
        }
        s
    }
}
