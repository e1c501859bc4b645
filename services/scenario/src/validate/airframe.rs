//! `[vehicle]`: the airframe by its kind, the tilt-quad's parameters and tilt bounds.

use super::ranges::*;
use crate::check::Checker;
use crate::raw::{self, RawVehicle};
use crate::{ScenarioError, TiltQuadConfig, VehicleConfig};
use std::f64::consts::FRAC_PI_2;

pub(super) fn vehicle(
    c: &Checker,
    v: RawVehicle,
    ctl: &raw::RawController,
    mix: &raw::RawMixer,
) -> Result<VehicleConfig, ScenarioError> {
    let (tilt_keys, quad_keys, plus_keys) = raw::controller_keys(ctl);
    let mixer_x_keys: Vec<&str> = [
        ("saturation", mix.saturation.is_some()),
        ("eta-z-assured-nm", mix.eta_z_assured_nm.is_some()),
        ("battery-compensation", mix.battery_compensation.is_some()),
    ]
    .iter()
    .filter(|k| k.1)
    .map(|k| k.0)
    .collect();
    let mixer_rotor_keys: Vec<&str> = [
        (
            "rotor-fault-spin-radps",
            mix.rotor_fault_spin_radps.is_some(),
        ),
        ("rotor-fault-tilt-rad", mix.rotor_fault_tilt_rad.is_some()),
        ("rotor-fault-s", mix.rotor_fault_ns.is_some()),
    ]
    .iter()
    .filter(|k| k.1)
    .map(|k| k.0)
    .collect();
    let foreign = |keys: &[&str], table: &str, kind: &str| match keys.first() {
        Some(k) => Err(c.fail(
            &format!("{table}.{k}"),
            format!("is not a key of a {kind} (see the kind's keys in the scenario reference)"),
        )),
        None => Ok(()),
    };
    match v {
        RawVehicle::TiltQuad(v) => {
            foreign(&quad_keys, "controller", "tilt-quad")?;
            foreign(&plus_keys, "controller", "tilt-quad")?;
            foreign(&mixer_x_keys, "mixer", "tilt-quad")?;
            Ok(VehicleConfig::TiltQuad(tilt_quad(c, &v)?))
        }
        RawVehicle::QuadX(v) => {
            foreign(&tilt_keys, "controller", "quad-x")?;
            foreign(&plus_keys, "controller", "quad-x")?;
            foreign(&mixer_rotor_keys, "mixer", "quad-x")?;
            let ctl = crate::quad_x::RawRpgController {
                k_pos: ctl.k_pos,
                k_vel: ctl.k_vel,
                k_rp: ctl.k_rp,
                k_y: ctl.k_y,
                lqr_q: ctl.lqr_q,
                drag_compensation: ctl.drag_compensation,
                delay_compensation_s: ctl.delay_compensation_s,
                torque_estimate: ctl.torque_estimate,
            };
            let mix = crate::quad_x::RawQuadXMixer {
                saturation: mix.saturation,
                eta_z_assured_nm: mix.eta_z_assured_nm,
                battery_compensation: mix.battery_compensation,
            };
            Ok(VehicleConfig::QuadX(crate::quad_x::validate(
                c, &v, &ctl, &mix,
            )?))
        }
        RawVehicle::QuadPlus(v) => {
            foreign(&tilt_keys, "controller", "quad-plus")?;
            foreign(&quad_keys, "controller", "quad-plus")?;
            foreign(&mixer_x_keys, "mixer", "quad-plus")?;
            foreign(&mixer_rotor_keys, "mixer", "quad-plus")?;
            let ctl = crate::quad_plus::RawPidController {
                design: ctl.design,
                phase_margin_deg: ctl.phase_margin_deg,
                attitude_omega_radps: ctl.attitude_omega_radps,
                slow_omega_radps: ctl.slow_omega_radps,
                damping: ctl.damping,
                derivative_filter_radps: ctl.derivative_filter_radps,
                rate_hz: ctl.rate_hz,
            };
            Ok(VehicleConfig::QuadPlus(crate::quad_plus::validate(
                c, &v, &ctl,
            )?))
        }
    }
}

pub(super) fn tilt_quad(
    c: &Checker,
    v: &raw::RawTiltQuad,
) -> Result<TiltQuadConfig, ScenarioError> {
    let p = &v.params;
    // From a 1 g insect-scale vehicle to a tonne; g from 1 (below the Moon's 1.62) to 50
    // (twice Jupiter's).
    c.positive("vehicle.mass-kg", &[p.mass_kg], 1e3)?;
    c.within("vehicle.mass-kg", &[p.mass_kg], 1e-3, 1e3)?;
    c.positive("vehicle.inertia-kgm2", &p.inertia_kgm2, 1e3)?;
    c.within("vehicle.inertia-kgm2", &p.inertia_kgm2, 1e-7, 1e3)?;
    c.positive("vehicle.arm-length-m", &[p.arm_m], 10.0)?;
    c.within("vehicle.arm-length-m", &[p.arm_m], 1e-3, 10.0)?;
    c.positive("vehicle.kf", &[p.kf], 1.0)?;
    c.non_negative("vehicle.ktau", p.ktau, 1.0)?;
    c.positive("vehicle.gravity-mps2", &[p.gravity_mps2], 50.0)?;
    c.within("vehicle.gravity-mps2", &[p.gravity_mps2], 1.0, 50.0)?;
    c.non_negative("vehicle.spin-min-radps", p.spin_min_radps, ROTOR_RADPS)?;
    c.positive("vehicle.spin-max-radps", &[p.spin_max_radps], ROTOR_RADPS)?;
    if p.spin_min_radps >= p.spin_max_radps {
        return Err(c.fail(
            "vehicle.spin-min-radps",
            format!(
                "must be below spin-max-radps ({}), got {}",
                p.spin_max_radps, p.spin_min_radps
            ),
        ));
    }
    tilt_bounds(c, "eps", p.eps_min_rad, p.eps_max_rad)?;
    tilt_bounds(c, "eta", p.eta_min_rad, p.eta_max_rad)?;
    let params = *p;
    let hover = params.hover_spin_radps();
    if hover > params.spin_max_radps {
        return Err(c.fail(
            "vehicle.spin-max-radps",
            format!("the hover spin rate sqrt(m g / (4 kf)) = {hover:.1} rad/s is above spin-max-radps = {}: the vehicle cannot hover", params.spin_max_radps),
        ));
    }
    if hover < params.spin_min_radps {
        return Err(c.fail(
            "vehicle.spin-min-radps",
            format!(
                "the hover spin rate {hover:.1} rad/s is below spin-min-radps = {}",
                params.spin_min_radps
            ),
        ));
    }
    Ok(TiltQuadConfig {
        params,
        actuator_limits: v.actuator_limits,
    })
}

pub(super) fn tilt_bounds(c: &Checker, name: &str, lo: f64, hi: f64) -> Result<(), ScenarioError> {
    let half_pi = FRAC_PI_2 + 1e-12;
    let lo_key = format!("vehicle.{name}-min-rad");
    let hi_key = format!("vehicle.{name}-max-rad");
    c.finite(&lo_key, &[lo])?;
    c.finite(&hi_key, &[hi])?;
    let why = "(the non-vectored rotor must be admissible)";
    if !(-half_pi..=0.0).contains(&lo) {
        return Err(c.fail(&lo_key, format!("must lie in [-pi/2, 0] {why}, got {lo:?}")));
    }
    if !(0.0..=half_pi).contains(&hi) {
        return Err(c.fail(&hi_key, format!("must lie in [0, pi/2] {why}, got {hi:?}")));
    }
    Ok(())
}
