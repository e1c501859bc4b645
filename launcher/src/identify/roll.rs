//! Seed 003's square signal for identification (a quad-plus mission item's
//! `identify-roll-torque-nm`): the roll axis's first-order model fitted to the recorded
//! commanded roll torque (`controller/wrench`, the PIDs' and the square's) and the gyro's
//! roll rate (`plant/imu`, what the vehicle's own log holds), from the item's time on
//! ([`vehicle::quad_plus::ident::fit_axis`]: tau v' + v = u, p' = G v, the rates as levels,
//! so the gyro's noise is white on them and its bias goes into the intercept).
//!
//! How the figures map to the plant's parameters: G is 1 / I_xx of `[vehicle]
//! inertia-kgm2`, tau its `motor-time-constant-s` (the torque lags the command by the
//! motors' speed lag).

use super::fit::Estimate;
use ipc_types::{Imu, Wrench};

/// What a square-signal recording gives.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RollFit {
    /// The square's amplitude (N m).
    pub amplitude_nm: f64,
    /// From when the fit reads (s): the identification item's time.
    pub from_s: f64,
    /// Ticks fitted.
    pub samples: usize,
    /// G (rad/s^2 per N m).
    pub gain: Estimate,
    /// I_xx = 1 / G (kg m^2).
    pub inertia_xx_kgm2: Estimate,
    /// tau (s).
    pub time_constant_s: Estimate,
    /// RMS of the rates the model leaves unexplained (rad/s).
    pub residual_rms_radps: f64,
    /// RMS of the rates about their mean (rad/s).
    pub rate_rms_radps: f64,
}

/// Fits the axis to the recording's wrenches and IMU samples (each sorted by time) from
/// `from_ns`; Err names why it cannot.
pub fn fit(
    amplitude_nm: f64,
    from_ns: u64,
    wrench: &[Wrench],
    imu: &[Imu],
) -> Result<RollFit, String> {
    let tick = ipc_types::TICK_NS;
    let mut u = Vec::new();
    let mut p = Vec::new();
    let mut want = from_ns;
    for s in imu.iter().filter(|s| s.header.sim_time_ns >= from_ns) {
        let t = s.header.sim_time_ns;
        if t != want {
            return Err(format!(
                "plant/imu has a gap at t = {:.3} s: the fit needs the rate every tick",
                want as f64 * 1e-9
            ));
        }
        let Ok(i) = wrench.binary_search_by_key(&t, |w| w.header.sim_time_ns) else {
            return Err(format!(
                "controller/wrench has no command at t = {:.3} s: the fit needs the command every tick",
                t as f64 * 1e-9
            ));
        };
        u.push(wrench[i].torque_b_nm[0]);
        p.push(s.gyro_radps[0]);
        want = t + tick;
    }
    if u.len() < 1000 {
        return Err(format!(
            "too short: {} ticks from the square's start at {:.3} s (at least 1000, one period)",
            u.len(),
            from_ns as f64 * 1e-9
        ));
    }
    let dt = tick as f64 * 1e-9;
    let f = vehicle::quad_plus::ident::fit_axis(&u, &p, dt, 0.005, 0.5)
        .ok_or("the roll axis cannot be fitted (no torque commanded)")?;
    let gain = Estimate::new(f.gain, f.gain_se, f.dof);
    // d(1/G) = -dG / G^2.
    let inertia = Estimate::new(1.0 / f.gain, f.gain_se / (f.gain * f.gain), f.dof);
    Ok(RollFit {
        amplitude_nm,
        from_s: from_ns as f64 * 1e-9,
        samples: u.len(),
        gain,
        inertia_xx_kgm2: inertia,
        time_constant_s: Estimate::new(f.time_constant_s, f.time_constant_se, f.dof),
        residual_rms_radps: f.residual_rms,
        rate_rms_radps: f.rate_rms,
    })
}

impl RollFit {
    /// The `[model]` table a scenario extends to fly on what was identified: I_xx (and I_yy,
    /// equal by the airframe's symmetry), the model's I_zz kept, and the lag.
    pub fn model_toml(&self, recording: &str, izz: f64) -> String {
        let i = self.inertia_xx_kgm2.value;
        format!(
            "# Identified by `launcher identify` from {recording} (seed 003's square signal on roll):\n\
             # the services' model of the vehicle, over the scenario's [vehicle] (the plant's truth).\n\
             # I_yy = I_xx by the \"+\" airframe's symmetry; I_zz is the recorded model's, which the\n\
             # roll axis does not see. Extend this file from a scenario to fly on it.\n\n[model]\n\
             inertia-kgm2 = [{i:e}, {i:e}, {izz:e}]\nmotor-time-constant-s = {:e}\n",
            self.time_constant_s.value
        )
    }
}
