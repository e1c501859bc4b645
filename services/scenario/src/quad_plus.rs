//! The `quad-plus` vehicle of a scenario (seed 003): `[vehicle] kind = "quad-plus"` and its
//! keys of `[controller]`; what serde reads and how it is validated.

use crate::ScenarioError;
use crate::check::Checker;
use serde::Deserialize;
use vehicle::quad_plus::QuadPlusParams;
use vehicle::quad_plus::pid::{Design, PidGains, place};
use vehicle::quad_plus::tune::{Axis, Margins, margins, tune};

/// `[vehicle] kind = "quad-plus"`: the "+" quadcopter of seed 003.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawQuadPlus {
    /// m (kg).
    pub mass_kg: f64,
    /// diag(I) (kg m^2).
    pub inertia_kgm2: [f64; 3],
    /// L (m).
    pub arm_length_m: f64,
    /// k of (2) (N s^2).
    pub thrust_constant: f64,
    /// b of (5) (N m s^2).
    pub yaw_constant: f64,
    /// k_d of (4) (N s/m).
    pub friction_nspm: f64,
    /// g (m/s^2). Default 9.81.
    #[serde(default = "default_gravity")]
    pub gravity_mps2: f64,
    /// [c2, c1, c0] of omega(u) for the 0-100 throttle (rad/s): the Throttle2AV fit.
    pub throttle_map_radps: [f64; 3],
    /// Motor lag (s).
    pub motor_time_constant_s: f64,
    /// The plant's model of the body. Default `newton-euler`.
    #[serde(default)]
    pub model: PlantModel,
}

/// `[vehicle] model`: which of seed 003's two models the plant flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantModel {
    /// (1)-(14), (24): Newton-Euler on a quaternion (`vehicle::quad_plus::model`).
    #[default]
    NewtonEuler,
    /// (15)-(23) derived again: Euler-Lagrange on the Z-Y-X angles
    /// (`vehicle::quad_plus::lagrange`), singular at theta = +-90 degrees.
    EulerLagrange,
}

fn default_gravity() -> f64 {
    9.81
}

/// The `pid` flight law's options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidControl {
    /// Roll, pitch, yaw and altitude PIDs (torques in N m, the altitude's thrust in N).
    pub axes: [PidGains; 4],
    /// The control period (ns): 10 ms (the paper's Task2) or 1 ms.
    pub period_ns: u64,
    /// How the gains were found.
    pub design: PidDesign,
    /// Each loop's margins (roll, pitch, yaw, altitude), whatever the design.
    pub margins: [Margins; 4],
}

/// The validated `quad-plus`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadPlusConfig {
    /// Its parameters.
    pub params: QuadPlusParams,
    /// The plant's model.
    pub model: PlantModel,
    /// The controller's options.
    pub control: PidControl,
}

/// How the PIDs' gains are found: `[controller] design`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PidDesign {
    /// Seed 003's Tune function: a loop-shaping design for a target phase margin on each
    /// axis's linear model with the motor lag, the sampling and the derivative filter
    /// (`vehicle::quad_plus::tune`).
    Tune,
    /// Pole placement of a pair (`attitude-omega-radps`, `slow-omega-radps`, `damping`)
    /// and the real poles the lag and the filter fix (`vehicle::quad_plus::pid::place`).
    Poles,
}

/// The quad-plus keys of `[controller]`.
#[derive(Debug, Default)]
pub struct RawPidController {
    /// See [`PidDesign`]. Default `tune`.
    pub design: Option<PidDesign>,
    /// The tune's target phase margin (degrees). Default 60.
    pub phase_margin_deg: Option<f64>,
    /// Natural frequency of the attitude loops' dominant pair (rad/s). Default 6.
    pub attitude_omega_radps: Option<f64>,
    /// Natural frequency of the yaw and altitude loops' pair (rad/s). Default 3.
    pub slow_omega_radps: Option<f64>,
    /// Damping of every pair. Default 0.7.
    pub damping: Option<f64>,
    /// Derivative filter coefficient N (rad/s). Default 100.
    pub derivative_filter_radps: Option<f64>,
    /// The control rate (Hz): 100 (the paper's Task2, default) or 1000.
    pub rate_hz: Option<u32>,
}

/// Validates a quad-plus with its controller keys.
pub(crate) fn validate(
    c: &Checker,
    v: &RawQuadPlus,
    ctl: &RawPidController,
) -> Result<QuadPlusConfig, ScenarioError> {
    c.within("vehicle.mass-kg", &[v.mass_kg], 1e-3, 1e3)?;
    c.within("vehicle.inertia-kgm2", &v.inertia_kgm2, 1e-7, 1e3)?;
    c.within("vehicle.arm-length-m", &[v.arm_length_m], 1e-3, 10.0)?;
    c.positive("vehicle.thrust-constant", &[v.thrust_constant], 1.0)?;
    c.positive("vehicle.yaw-constant", &[v.yaw_constant], 1.0)?;
    c.within("vehicle.friction-nspm", &[v.friction_nspm], 0.0, 100.0)?;
    c.within("vehicle.gravity-mps2", &[v.gravity_mps2], 1.0, 50.0)?;
    c.within(
        "vehicle.throttle-map-radps",
        &v.throttle_map_radps,
        -1e4,
        1e4,
    )?;
    c.within(
        "vehicle.motor-time-constant-s",
        &[v.motor_time_constant_s],
        1e-3,
        1.0,
    )?;
    let [c2, c1, c0] = v.throttle_map_radps;
    let slope = |u: f64| 2.0 * c2 * u + c1;
    if slope(0.0) <= 0.0 || slope(100.0) <= 0.0 || c0 < 0.0 {
        return Err(c.fail("vehicle.throttle-map-radps", "must give a speed not negative and rising over the throttle's 0-100 (the mixer inverts it)"));
    }
    let params = QuadPlusParams {
        mass_kg: v.mass_kg,
        inertia_kgm2: v.inertia_kgm2,
        arm_m: v.arm_length_m,
        k: v.thrust_constant,
        b: v.yaw_constant,
        k_d: v.friction_nspm,
        gravity_mps2: v.gravity_mps2,
        throttle_map: v.throttle_map_radps,
        motor_time_constant_s: v.motor_time_constant_s,
    };
    let hover = params.hover_speed_radps();
    if hover >= params.speed_max_radps() {
        return Err(c.fail("vehicle.thrust-constant", format!("the hover speed sqrt(m g / 4 k) = {hover:.1} rad/s is not below the full-throttle speed {:.1} rad/s: the vehicle cannot hover", params.speed_max_radps())));
    }
    let design = ctl.design.unwrap_or(PidDesign::Tune);
    let pm = ctl.phase_margin_deg.unwrap_or(60.0);
    c.within("controller.phase-margin-deg", &[pm], 20.0, 80.0)?;
    // Each design's own keys; the other's are refused by name.
    let (this, other, foreign) = match design {
        PidDesign::Tune => (
            "tune",
            "poles",
            [
                ("attitude-omega-radps", ctl.attitude_omega_radps.is_some()),
                ("slow-omega-radps", ctl.slow_omega_radps.is_some()),
                ("damping", ctl.damping.is_some()),
            ]
            .to_vec(),
        ),
        PidDesign::Poles => (
            "poles",
            "tune",
            vec![("phase-margin-deg", ctl.phase_margin_deg.is_some())],
        ),
    };
    if let Some((k, _)) = foreign.iter().find(|k| k.1) {
        return Err(c.fail(
            &format!("controller.{k}"),
            format!("is a key of design = \"{other}\", not of this design = \"{this}\""),
        ));
    }
    let w_att = ctl.attitude_omega_radps.unwrap_or(6.0);
    let w_slow = ctl.slow_omega_radps.unwrap_or(3.0);
    let zeta = ctl.damping.unwrap_or(0.7);
    let n = ctl.derivative_filter_radps.unwrap_or(100.0);
    c.positive("controller.attitude-omega-radps", &[w_att], 1e3)?;
    c.positive("controller.slow-omega-radps", &[w_slow], 1e3)?;
    c.within("controller.damping", &[zeta], 0.1, 2.0)?;
    c.within("controller.derivative-filter-radps", &[n], 1.0, 1e4)?;
    let rate = ctl.rate_hz.unwrap_or(100);
    if rate != 100 && rate != 1000 {
        return Err(c.fail(
            "controller.rate-hz",
            format!("must be 100 (the paper's Task2) or 1000, got {rate}"),
        ));
    }
    // Torque and thrust limits: what the rotors can make about hover.
    let p = &params;
    let f_max = p.k * p.speed_max_radps().powi(2);
    let tau_rp = p.arm_m * (f_max - p.weight_n() / 4.0);
    let tau_y = 2.0 * p.b / p.k * (f_max - p.weight_n() / 4.0);
    let t = p.motor_time_constant_s;
    let period_s = 1.0 / f64::from(rate);
    let axis = |key: &str,
                j: f64,
                cc: f64,
                w: f64,
                lim: [f64; 2]|
     -> Result<PidGains, ScenarioError> {
        let (kp, ki, kd, b) = match design {
            PidDesign::Poles => {
                let d = Design { omega: w, zeta };
                let g = place(j, cc, t, n, &d).ok_or_else(|| c.fail(key, format!("no PID places a pair at {w} rad/s (damping {zeta}) on this axis with a {t} s motor lag and N = {n}: ask for a slower one")))?;
                (g.kp, g.ki, g.kd, 1.0)
            }
            PidDesign::Tune => {
                let a = Axis {
                    j,
                    c: cc,
                    t_m: t,
                    period_s,
                    n,
                };
                let g = tune(&a, pm).ok_or_else(|| c.fail("controller.phase-margin-deg", format!("no PID gives a {pm} degree phase margin with a settling step on this axis (J = {j}, a {t} s motor lag, N = {n}, {rate} Hz): ask for a smaller one")))?;
                (g.kp, g.ki, g.kd, g.b)
            }
        };
        // Anti-windup tracking time sqrt(T_i T_d) = sqrt(kd / ki) (Astrom and Hagglund).
        Ok(PidGains {
            kp,
            ki,
            kd,
            b,
            n,
            limits: lim,
            kt: (ki / kd.max(1e-12)).sqrt(),
        })
    };
    let axes = [
        axis(
            "controller.attitude-omega-radps",
            p.inertia_kgm2[0],
            0.0,
            w_att,
            [-tau_rp, tau_rp],
        )?,
        axis(
            "controller.attitude-omega-radps",
            p.inertia_kgm2[1],
            0.0,
            w_att,
            [-tau_rp, tau_rp],
        )?,
        axis(
            "controller.slow-omega-radps",
            p.inertia_kgm2[2],
            0.0,
            w_slow,
            [-tau_y, tau_y],
        )?,
        axis(
            "controller.slow-omega-radps",
            p.mass_kg,
            p.k_d,
            w_slow,
            [-p.weight_n(), 4.0 * f_max - p.weight_n()],
        )?,
    ];
    let models = [
        (p.inertia_kgm2[0], 0.0),
        (p.inertia_kgm2[1], 0.0),
        (p.inertia_kgm2[2], 0.0),
        (p.mass_kg, p.k_d),
    ];
    let margins = std::array::from_fn(|k| {
        let a = Axis {
            j: models[k].0,
            c: models[k].1,
            t_m: t,
            period_s,
            n,
        };
        margins(&a, &axes[k])
    });
    Ok(QuadPlusConfig {
        params,
        model: v.model,
        control: PidControl {
            axes,
            period_ns: 1_000_000_000 / u64::from(rate),
            design,
            margins,
        },
    })
}
