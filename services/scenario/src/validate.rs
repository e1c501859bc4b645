//! Validation of what serde read ([`crate::raw`]) into the typed [`Scenario`], one function
//! a table. Every number has a physical range, not only a sign: a value outside it is
//! refused with its key, so no run starts from a state or a parameter it cannot fly.

use crate::check::Checker;
use crate::faults::{FAULT_TOPICS, FallbackConfig, Fault, FaultKind, RESTARTABLE};
use crate::raw::{self, CorruptValue, FaultName, RawFault, RawRestart, RawScenario, RawVehicle};
use crate::sensors::{FilterConfig, SensorConfig, SensorFaultKind, SensorKind};
use crate::units::secs;
use crate::{
    Expectations, GuidanceConfig, MissionItem, PlantConfig, RealtimeSetting, Scenario,
    ScenarioError, ServiceId, TiltQuadConfig, TimeMode, VehicleConfig, Wayset,
};
use std::collections::BTreeMap;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;
use vehicle::tilt_quad::{Gains, VehicleParams};

/// Largest distance from the origin of any position (m).
const FAR_M: f64 = 1e4;
/// Largest speed (m/s).
const FAST_MPS: f64 = 100.0;
/// Largest body rate (rad/s).
const SPIN_RADPS: f64 = 100.0;
/// Largest angle of an attitude component (rad).
const TURN_RAD: f64 = 2.0 * PI;
/// Largest rotor spin bound (rad/s): 1e5 rad/s is about a million rpm.
const ROTOR_RADPS: f64 = 1e5;
/// Largest weight of a cost.
const WEIGHT: f64 = 1e6;
/// Largest stiffness gain of the PD law (s^-2): a natural frequency of 224 rad/s, omega T =
/// 0.22 at the 1 ms tick, well inside what the sampled loop holds (omega T up to about 2).
const STIFFNESS: f64 = 5e4;
/// Largest damping gain of the PD law (s^-1): k T = 0.5 at the 1 ms tick, where the
/// sampled loop is still well damped (it goes unstable near k T = 2).
const DAMPING: f64 = 500.0;

/// Checks every value and builds the typed scenario.
pub fn validate(path: &Path, r: RawScenario) -> Result<Scenario, ScenarioError> {
    let c = Checker { file: path };
    let mode = r.run.mode;
    let fallbacks = fallbacks(&c, &r)?;
    run_name(&c, &r.run.name)?;
    let vehicle = vehicle(
        &c,
        raw::vehicle(path, r.vehicle.clone())?,
        &r.controller,
        &r.mixer,
    )?;
    let faults = r
        .faults
        .into_iter()
        .enumerate()
        .map(|(i, t)| fault(&c, i, raw::fault(path, i, t)?))
        .collect::<Result<Vec<_>, _>>()?;
    lockstep_faults(&c, mode, &faults)?;
    if let Some(i) = faults
        .iter()
        .position(|f| f.kind == FaultKind::CommanderSilence)
        && fallbacks.commander_check_timeout_ns.is_none()
    {
        return Err(c.fail(
            &format!("faults[{i}].kind"),
            "a \"commander-silence\" needs mixer.commander-check-timeout-s: without it nothing watches the commander's checks",
        ));
    }
    let sensors = sensors(&c, r.sensors)?;
    let filter = filter(&c, &r.estimator, &sensors)?;
    let expect = expect(&c, &r.expect, &faults)?;
    if expect.max_tilt_at_most_rad.is_some() && vehicle.rotor_limits().tilts_rad.is_none() {
        return Err(c.fail(
            "expect.max-tilt-at-most-rad",
            format!("a {} has no rotor tilts", vehicle.kind().name()),
        ));
    }
    let restart = r
        .restart
        .into_iter()
        .map(|(name, t)| {
            let policy = raw::restart(path, &name, t)?;
            restart(&c, &name, policy)
        })
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .flatten()
        .collect();
    let initial = initial(&c, &r.initial)?;
    let (_, time_limit_ns) = end(&c, &r.end)?;
    let trajectory = match (&vehicle, r.trajectory.clone()) {
        (VehicleConfig::QuadX(q), Some(t)) => Some(crate::quad_x::trajectory(
            &c,
            &crate::quad_x::raw(path, t)?,
            [initial[0], initial[1], initial[2]],
            q,
            time_limit_ns,
        )?),
        (VehicleConfig::QuadX(_), None) => {
            return Err(c.fail(
                "trajectory",
                "a quad-x tracks a reference trajectory: the scenario needs a [trajectory] table",
            ));
        }
        (v, Some(_)) => {
            return Err(c.fail(
                "trajectory",
                format!(
                    "a {} flies [[mission]] setpoints or the guidance, not a trajectory",
                    v.kind().name()
                ),
            ));
        }
        (_, None) => None,
    };
    if let VehicleConfig::QuadX(_) = vehicle {
        if !r.mission.is_empty() {
            return Err(c.fail(
                "mission",
                "a quad-x flies its [trajectory]; [[mission]] setpoints are for a tilt-quad",
            ));
        }
        if initial[3..5]
            .iter()
            .chain(&initial[6..])
            .any(|v| v.abs() > 0.0)
        {
            return Err(c.fail(
                "initial",
                "a quad-x starts at rest and level on its trajectory (euler-rad roll and pitch, velocity-mps and body-rates-radps zero)",
            ));
        }
    } else if r.mission.is_empty() && r.guidance.is_none() {
        return Err(c.fail(
            "mission",
            "needs at least one [[mission]] item (or a [guidance] table)",
        ));
    }
    let tracking_keys = [
        (
            "tracking-rms-at-most-m",
            expect.tracking_rms_at_most_m.is_some(),
        ),
        (
            "tracking-max-at-most-m",
            expect.tracking_max_at_most_m.is_some(),
        ),
        (
            "attitude-error-rms-at-most-rad",
            expect.attitude_error_rms_at_most_rad.is_some(),
        ),
        (
            "end-altitude-error-at-most-m",
            expect.end_altitude_error_at_most_m.is_some(),
        ),
    ];
    if trajectory.is_none()
        && let Some((k, _)) = tracking_keys.iter().find(|k| k.1)
    {
        return Err(c.fail(
            &format!("expect.{k}"),
            "needs a [trajectory] to score tracking on",
        ));
    }
    if expect.battery_min_at_most_v.is_some() && !vehicle.has_topic(ipc_types::Topic::PlantBattery)
    {
        return Err(c.fail(
            "expect.battery-min-at-most-v",
            "needs a vehicle with a battery",
        ));
    }
    let (hold_ns, time_limit_ns) = end(&c, &r.end)?;
    let bridge = r
        .bridge
        .map(|b| bridge(&c, b, &vehicle, r.guidance.is_some()))
        .transpose()?;
    Ok(Scenario {
        bridge,
        guidance: r.guidance.map(|g| guidance(&c, g, &vehicle)).transpose()?,
        file: path.into(),
        name: r.run.name,
        mode,
        seed: r.run.seed,
        vehicle,
        initial,
        wayset: match (&r.wayset, &trajectory) {
            (Some(w), _) => wayset(&c, w, &vehicle)?,
            (None, Some(t)) => {
                let end = t.trajectory.sample(t.trajectory.duration_s());
                Wayset {
                    center: cat4(end.pos.into(), [0.0, 0.0, end.heading], [0.0; 3], [0.0; 3]),
                    half_width: cat4([0.05; 3], [0.05; 3], [0.1; 3], [0.1; 3]),
                }
            }
            (None, None) => {
                return Err(c.fail("wayset", "missing: the scenario needs its [wayset]"));
            }
        },
        trajectory,
        hold_ns,
        time_limit_ns,
        mission: mission(&c, &r.mission)?,
        plant: plant(&c, r.plant)?,
        estimator: r.estimator.mode,
        complementary_tau_s: {
            let tau = r.estimator.complementary_time_constant_s.unwrap_or(0.5);
            c.within(
                "estimator.complementary-time-constant-s",
                &[tau],
                0.01,
                100.0,
            )?;
            for (k, m) in r.mission.iter().enumerate() {
                let key = match (m.identify_roll_torque_nm, m.manual_throttle) {
                    (Some(_), _) => "identify-roll-torque-nm",
                    (_, Some(_)) => "manual-throttle",
                    _ => continue,
                };
                if !matches!(vehicle, VehicleConfig::QuadPlus(_)) {
                    return Err(c.fail(
                        &format!("mission[{k}].{key}"),
                        format!(
                            "seed 003's modes are for a quad-plus's motors and PIDs, not a {}",
                            vehicle.kind().name()
                        ),
                    ));
                }
            }
            if r.estimator.mode == crate::EstimatorMode::Complementary
                && !matches!(vehicle, VehicleConfig::QuadPlus(_))
            {
                return Err(c.fail(
                    "estimator.mode",
                    format!(
                        "\"complementary\" estimates attitude and altitude only, for a vehicle flown on them (a quad-plus), not a {}",
                        vehicle.kind().name()
                    ),
                ));
            }
            tau
        },
        filter,
        sensors,
        faults,
        restart,
        fallbacks,
        realtime: realtime(&c, &r.realtime)?,
        gains: gains(&c, &r.controller)?,
        expect,
    })
}

fn run_name(c: &Checker, name: &str) -> Result<(), ScenarioError> {
    let ok = |b: u8| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-';
    if name.is_empty() || name.len() > 24 || !name.bytes().all(ok) {
        return Err(c.fail(
            "run.name",
            format!("must be 1 to 24 characters of a-z, 0-9 and '-', got '{name}'"),
        ));
    }
    Ok(())
}

fn vehicle(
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

fn tilt_quad(c: &Checker, v: &raw::RawTiltQuad) -> Result<TiltQuadConfig, ScenarioError> {
    // From a 1 g insect-scale vehicle to a tonne; g from 1 (below the Moon's 1.62) to 50
    // (twice Jupiter's).
    c.positive("vehicle.mass-kg", &[v.mass_kg], 1e3)?;
    c.within("vehicle.mass-kg", &[v.mass_kg], 1e-3, 1e3)?;
    c.positive("vehicle.inertia-kgm2", &v.inertia_kgm2, 1e3)?;
    c.within("vehicle.inertia-kgm2", &v.inertia_kgm2, 1e-7, 1e3)?;
    c.positive("vehicle.arm-length-m", &[v.arm_length_m], 10.0)?;
    c.within("vehicle.arm-length-m", &[v.arm_length_m], 1e-3, 10.0)?;
    c.positive("vehicle.kf", &[v.kf], 1.0)?;
    c.non_negative("vehicle.ktau", v.ktau, 1.0)?;
    c.positive("vehicle.gravity-mps2", &[v.gravity_mps2], 50.0)?;
    c.within("vehicle.gravity-mps2", &[v.gravity_mps2], 1.0, 50.0)?;
    c.non_negative("vehicle.spin-min-radps", v.spin_min_radps, ROTOR_RADPS)?;
    c.positive("vehicle.spin-max-radps", &[v.spin_max_radps], ROTOR_RADPS)?;
    if v.spin_min_radps >= v.spin_max_radps {
        return Err(c.fail(
            "vehicle.spin-min-radps",
            format!(
                "must be below spin-max-radps ({}), got {}",
                v.spin_max_radps, v.spin_min_radps
            ),
        ));
    }
    tilt_bounds(c, "eps", v.eps_min_rad, v.eps_max_rad)?;
    tilt_bounds(c, "eta", v.eta_min_rad, v.eta_max_rad)?;
    let params = VehicleParams {
        mass_kg: v.mass_kg,
        inertia_kgm2: v.inertia_kgm2,
        arm_m: v.arm_length_m,
        kf: v.kf,
        ktau: v.ktau,
        gravity_mps2: v.gravity_mps2,
        spin_min_radps: v.spin_min_radps,
        spin_max_radps: v.spin_max_radps,
        eps_min_rad: v.eps_min_rad,
        eps_max_rad: v.eps_max_rad,
        eta_min_rad: v.eta_min_rad,
        eta_max_rad: v.eta_max_rad,
    };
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

fn tilt_bounds(c: &Checker, name: &str, lo: f64, hi: f64) -> Result<(), ScenarioError> {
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

fn initial(c: &Checker, i: &raw::RawInitial) -> Result<[f64; 12], ScenarioError> {
    c.within("initial.position-m", &i.position_m, -FAR_M, FAR_M)?;
    c.within("initial.euler-rad", &i.euler_rad, -TURN_RAD, TURN_RAD)?;
    c.within("initial.velocity-mps", &i.velocity_mps, -FAST_MPS, FAST_MPS)?;
    c.within(
        "initial.body-rates-radps",
        &i.body_rates_radps,
        -SPIN_RADPS,
        SPIN_RADPS,
    )?;
    if i.position_m[2] < 0.0 {
        return Err(c.fail(
            "initial.position-m",
            format!(
                "is below the ground plane z = 0 (z = {}): the vehicle starts on or above it",
                i.position_m[2]
            ),
        ));
    }
    if i.euler_rad[1].abs() >= 1.5 {
        return Err(c.fail(
            "initial.euler-rad",
            format!(
                "theta must be within +-1.5 rad (Euler 1-2-3 is singular at +-pi/2), got {}",
                i.euler_rad[1]
            ),
        ));
    }
    Ok(cat4(
        i.position_m,
        i.euler_rad,
        i.velocity_mps,
        i.body_rates_radps,
    ))
}

fn wayset(
    c: &Checker,
    w: &raw::RawWayset,
    vehicle: &VehicleConfig,
) -> Result<Wayset, ScenarioError> {
    reachable(
        c,
        "wayset",
        w.center_position_m,
        w.center_euler_rad,
        vehicle,
    )?;
    c.positive(
        "wayset.half-width-position-m",
        &w.half_width_position_m,
        FAR_M,
    )?;
    c.positive("wayset.half-width-euler-rad", &w.half_width_euler_rad, PI)?;
    c.positive(
        "wayset.half-width-velocity-mps",
        &w.half_width_velocity_mps,
        FAST_MPS,
    )?;
    c.positive(
        "wayset.half-width-body-rates-radps",
        &w.half_width_body_rates_radps,
        SPIN_RADPS,
    )?;
    Ok(Wayset {
        center: cat4(w.center_position_m, w.center_euler_rad, [0.0; 3], [0.0; 3]),
        half_width: cat4(
            w.half_width_position_m,
            w.half_width_euler_rad,
            w.half_width_velocity_mps,
            w.half_width_body_rates_radps,
        ),
    })
}

fn mission(c: &Checker, items: &[raw::RawMissionItem]) -> Result<Vec<MissionItem>, ScenarioError> {
    if items.len() > 64 {
        return Err(c.fail("mission", format!("at most 64 items, got {}", items.len())));
    }
    let mut last = None;
    let mut mission = Vec::with_capacity(items.len());
    for (k, m) in items.iter().enumerate() {
        let key = |f: &str| format!("mission[{k}].{f}");
        if let Some(last) = last
            && m.t_ns <= last
        {
            return Err(c.fail(
                &key("t-s"),
                format!(
                    "mission items must be in increasing time, got {} after {}",
                    secs(m.t_ns),
                    secs(last)
                ),
            ));
        }
        last = Some(m.t_ns);
        c.within(&key("position-m"), &m.position_m, -FAR_M, FAR_M)?;
        c.within(&key("euler-rad"), &m.euler_rad, -TURN_RAD, TURN_RAD)?;
        if let Some(a) = m.identify_roll_torque_nm {
            c.positive(&key("identify-roll-torque-nm"), &[a], 1.0)?;
        }
        if let Some(u) = m.manual_throttle {
            c.within(&key("manual-throttle"), &u, 0.0, 100.0)?;
            if m.identify_roll_torque_nm.is_some() {
                return Err(c.fail(
                    &key("manual-throttle"),
                    "a manual item has no PIDs for the square signal to add to: give identify-roll-torque-nm on an item without manual-throttle",
                ));
            }
        }
        mission.push(MissionItem {
            t_ns: m.t_ns,
            position_m: m.position_m,
            euler_rad: m.euler_rad,
            identify_roll_torque_nm: m.identify_roll_torque_nm,
            manual_throttle: m.manual_throttle,
        });
    }
    Ok(mission)
}

fn end(c: &Checker, e: &raw::RawEnd) -> Result<(u64, u64), ScenarioError> {
    const HOUR_NS: u64 = 3_600_000_000_000;
    if e.time_limit_ns == 0 || e.time_limit_ns > HOUR_NS {
        return Err(c.fail(
            "end.time-limit-s",
            format!(
                "must be positive, at most 3600 s, got {}",
                secs(e.time_limit_ns)
            ),
        ));
    }
    if e.hold_ns > HOUR_NS {
        return Err(c.fail(
            "end.hold-s",
            format!("at most 3600 s, got {}", secs(e.hold_ns)),
        ));
    }
    Ok((e.hold_ns, e.time_limit_ns))
}

fn plant(c: &Checker, p: PlantConfig) -> Result<PlantConfig, ScenarioError> {
    if let Some(t) = p.spin_time_constant_s {
        c.positive("plant.spin-time-constant-s", &[t], 10.0)?;
    }
    if p.deadline_spin_us >= 1000 {
        return Err(c.fail(
            "plant.deadline-spin-us",
            format!("must be below the 1000 us tick, got {}", p.deadline_spin_us),
        ));
    }
    if let Some(t) = p.tilt_rate_max_radps {
        c.positive("plant.tilt-rate-max-radps", &[t], 1e4)?;
    }
    Ok(p)
}

fn filter(
    c: &Checker,
    e: &raw::RawEstimator,
    sensors: &SensorConfig,
) -> Result<FilterConfig, ScenarioError> {
    let d = FilterConfig::default();
    let f = FilterConfig {
        attitude_gain_per_s: e.attitude_gain_per_s.unwrap_or(d.attitude_gain_per_s),
        bias_gain_per_s2: e.bias_gain_per_s2.unwrap_or(d.bias_gain_per_s2),
        gate_chi2: e.gate_chi2.unwrap_or(d.gate_chi2),
    };
    c.positive(
        "estimator.attitude-gain-per-s",
        &[f.attitude_gain_per_s],
        1e3,
    )?;
    c.non_negative("estimator.bias-gain-per-s2", f.bias_gain_per_s2, 1e3)?;
    c.positive("estimator.gate-chi2", &[f.gate_chi2], 1e6)?;
    if f.attitude_gain_per_s / f64::from(sensors.mocap.rate_hz) >= 1.0 {
        return Err(c.fail(
            "estimator.attitude-gain-per-s",
            format!(
                "times the motion-capture period must stay below 1 (a stable correction), got {} at {} Hz",
                f.attitude_gain_per_s, sensors.mocap.rate_hz
            ),
        ));
    }
    Ok(f)
}

/// A rate that divides the 1 kHz tick.
fn rate(c: &Checker, key: &str, hz: u32) -> Result<(), ScenarioError> {
    if hz == 0 || 1000 % hz != 0 {
        return Err(c.fail(
            key,
            format!("must divide 1000 (a whole number of ticks), got {hz}"),
        ));
    }
    Ok(())
}

fn sensors(c: &Checker, s: SensorConfig) -> Result<SensorConfig, ScenarioError> {
    let (imu, mocap, range) = (&s.imu, &s.mocap, &s.range);
    c.non_negative("sensors.imu.gyro-noise-radps", imu.gyro_noise_radps, 10.0)?;
    c.within(
        "sensors.imu.gyro-bias-radps",
        &imu.gyro_bias_radps,
        -10.0,
        10.0,
    )?;
    c.non_negative("sensors.imu.gyro-bias-walk", imu.gyro_bias_walk, 10.0)?;
    c.non_negative("sensors.imu.accel-noise-mps2", imu.accel_noise_mps2, 100.0)?;
    c.within(
        "sensors.imu.accel-bias-mps2",
        &imu.accel_bias_mps2,
        -100.0,
        100.0,
    )?;
    c.non_negative("sensors.imu.accel-bias-walk", imu.accel_bias_walk, 100.0)?;
    rate(c, "sensors.mocap.rate-hz", mocap.rate_hz)?;
    c.ticks(
        "sensors.mocap.latency-s",
        mocap.latency_ns,
        0,
        49_000_000,
        " (the filter keeps 50 ms of history)",
    )?;
    c.non_negative(
        "sensors.mocap.position-noise-m",
        mocap.position_noise_m,
        10.0,
    )?;
    c.non_negative(
        "sensors.mocap.attitude-noise-rad",
        mocap.attitude_noise_rad,
        PI,
    )?;
    rate(c, "sensors.range.rate-hz", range.rate_hz)?;
    c.non_negative("sensors.range.noise-m", range.noise_m, 10.0)?;
    c.non_negative("sensors.range.min-m", range.min_m, 100.0)?;
    c.positive("sensors.range.max-m", &[range.max_m], 1e3)?;
    if range.max_m <= range.min_m {
        return Err(c.fail(
            "sensors.range.max-m",
            format!("must exceed min-m ({}), got {}", range.min_m, range.max_m),
        ));
    }
    if !(0.0..1.0).contains(&range.dropout_probability) {
        return Err(c.fail(
            "sensors.range.dropout-probability",
            format!("must lie in [0, 1), got {}", range.dropout_probability),
        ));
    }
    Ok(s)
}

fn service(
    c: &Checker,
    key: &str,
    name: &str,
    allowed: &[ServiceId],
) -> Result<ServiceId, ScenarioError> {
    match ServiceId::from_name(name) {
        Some(s) if allowed.contains(&s) => Ok(s),
        _ => Err(c.fail(
            key,
            format!(
                "must name a service, one of {:?}",
                allowed.iter().map(|s| s.name()).collect::<Vec<_>>()
            ),
        )),
    }
}

fn realtime(
    c: &Checker,
    r: &BTreeMap<String, raw::RawRealtime>,
) -> Result<Vec<RealtimeSetting>, ScenarioError> {
    let mut out = Vec::new();
    for (name, rt) in r {
        let service = service(c, &format!("realtime.{name}"), name, &ServiceId::ALL)?;
        if let Some(p) = rt.priority
            && !(1..=99).contains(&p)
        {
            return Err(c.fail(
                &format!("realtime.{name}.priority"),
                format!("a SCHED_FIFO priority lies in 1..=99, got {p}"),
            ));
        }
        if let Some(cpu) = rt.cpu
            && cpu >= 1024
        {
            return Err(c.fail(
                &format!("realtime.{name}.cpu"),
                format!("must be below 1024, got {cpu}"),
            ));
        }
        out.push(RealtimeSetting {
            service,
            cpu: rt.cpu,
            priority: rt.priority,
        });
    }
    Ok(out)
}

fn fault_topic(
    c: &Checker,
    i: usize,
    topic: ipc_types::Topic,
) -> Result<ipc_types::Topic, ScenarioError> {
    if !FAULT_TOPICS.contains(&topic) {
        return Err(c.fail(
            &format!("faults[{i}].topic"),
            format!(
                "must be one of {:?} (sensors have the sensor-* kinds), got \"{}\"",
                FAULT_TOPICS.map(|t| t.path()),
                topic.path()
            ),
        ));
    }
    Ok(topic)
}

fn positive_ns(c: &Checker, key: &str, ns: u64) -> Result<u64, ScenarioError> {
    if ns == 0 {
        return Err(c.fail(key, "must be positive, got 0"));
    }
    Ok(ns)
}

fn fault(c: &Checker, i: usize, f: RawFault) -> Result<Fault, ScenarioError> {
    let key = |k: &str| format!("faults[{i}].{k}");
    let window = |at_ns, duration_ns: Option<u64>, kind| -> Result<Fault, ScenarioError> {
        if let Some(d) = duration_ns {
            positive_ns(c, &key("duration-s"), d)?;
        }
        Ok(Fault {
            start_ns: at_ns,
            duration_ns,
            kind,
        })
    };
    match f {
        RawFault::Kill(k) => window(
            k.at_ns,
            None,
            FaultKind::Kill {
                service: k.service,
                mid_tick: k.mid_tick,
            },
        ),
        RawFault::Stall(s) => window(
            s.at_ns,
            s.duration_ns,
            FaultKind::Stall {
                service: s.service,
                mid_tick: s.mid_tick,
            },
        ),
        RawFault::Sensor(name, s) => {
            let kind = match name {
                FaultName::SensorDropout => SensorFaultKind::Dropout,
                FaultName::SensorCorrupt => SensorFaultKind::Corrupt,
                _ => SensorFaultKind::Freeze,
            };
            if s.sensor == SensorKind::Imu && kind == SensorFaultKind::Dropout {
                return Err(c.fail(
                    &key("kind"),
                    "an IMU dropout is not supported: the IMU is the vehicle's clock (use \"sensor-corrupt\" or \"sensor-freeze\", which the estimator rejects or propagates through)",
                ));
            }
            window(
                s.at_ns,
                Some(s.duration_ns),
                FaultKind::Sensor {
                    sensor: s.sensor,
                    kind,
                },
            )
        }
        RawFault::TopicDrop(t) => window(
            t.at_ns,
            Some(t.duration_ns),
            FaultKind::TopicDrop {
                topic: fault_topic(c, i, t.topic)?,
            },
        ),
        RawFault::TopicDelay(t) => {
            c.ticks(&key("delay-s"), t.delay_ns, 1_000_000, 1_000_000_000, "")?;
            window(
                t.at_ns,
                Some(t.duration_ns),
                FaultKind::TopicDelay {
                    topic: fault_topic(c, i, t.topic)?,
                    delay_ns: t.delay_ns,
                },
            )
        }
        RawFault::TopicPause(t) => {
            c.positive(&key("pause-s"), &[t.pause_s], 0.1)?;
            window(
                t.at_ns,
                Some(t.duration_ns),
                FaultKind::TopicPause {
                    topic: fault_topic(c, i, t.topic)?,
                    pause: std::time::Duration::from_secs_f64(t.pause_s),
                },
            )
        }
        RawFault::CommanderSilence(s) => {
            window(s.at_ns, s.duration_ns, FaultKind::CommanderSilence)
        }
        RawFault::TopicCorrupt(t) => window(
            t.at_ns,
            Some(t.duration_ns),
            FaultKind::TopicCorrupt {
                topic: fault_topic(c, i, t.topic)?,
                nan: t.value == CorruptValue::Nan,
            },
        ),
        RawFault::Perturbation(name, p) => {
            c.within(&key("force-n"), &p.force_n, -1e4, 1e4)?;
            c.within(&key("torque-nm"), &p.torque_nm, -1e4, 1e4)?;
            window(
                p.at_ns,
                Some(p.duration_ns),
                FaultKind::Perturbation {
                    force_g_n: p.force_n,
                    torque_b_nm: p.torque_nm,
                    gust: name == FaultName::WindGust,
                },
            )
        }
        RawFault::LinkCut(l) => window(l.at_ns, Some(l.duration_ns), FaultKind::LinkCut),
        RawFault::LinkDelay(l) => {
            c.positive(&key("delay-s"), &[l.delay_s], 1.0)?;
            window(
                l.at_ns,
                Some(l.duration_ns),
                FaultKind::LinkDelay {
                    delay: std::time::Duration::from_secs_f64(l.delay_s),
                },
            )
        }
        RawFault::Rotor(name, r) => {
            if !(1..=4).contains(&r.rotor) {
                return Err(c.fail(&key("rotor"), format!("must be 1 to 4, got {}", r.rotor)));
            }
            window(
                r.at_ns,
                r.duration_ns,
                FaultKind::Rotor {
                    rotor: r.rotor,
                    lost: name == FaultName::RotorLost,
                },
            )
        }
    }
}

/// Whether `ep` has the form of a Zenoh endpoint, `<protocol>/<address>`
/// (`tcp/192.168.1.2:7447`). Zenoh itself says whether it can open it.
pub fn is_zenoh_endpoint(ep: &str) -> bool {
    ep.split_once('/')
        .is_some_and(|(proto, addr)| !proto.is_empty() && !addr.is_empty())
}

/// `[bridge]`: topics of the table (`all`: every topic the run has, but the recorder's and
/// the bridge's own health), each carried one way, on endpoints of Zenoh's
/// `<protocol>/<address>` form.
fn bridge(
    c: &Checker,
    b: raw::RawBridge,
    vehicle: &VehicleConfig,
    guidance: bool,
) -> Result<crate::BridgeConfig, ScenarioError> {
    use ipc_types::Topic;
    let topics = |key: &str, list: &[String]| -> Result<Vec<Topic>, ScenarioError> {
        let mut out = Vec::new();
        for (i, name) in list.iter().enumerate() {
            if name == "all" {
                out.extend(
                    Topic::ALL
                        .into_iter()
                        .chain(ServiceId::ALL.map(Topic::Health))
                        .filter(|&t| {
                            vehicle.has_topic(t)
                                && (guidance
                                    || !matches!(
                                        t,
                                        Topic::GuidancePlan | Topic::Health(ServiceId::Guidance)
                                    ))
                                && !matches!(
                                    t,
                                    Topic::Health(ServiceId::Recorder | ServiceId::Bridge)
                                )
                        }),
                );
                continue;
            }
            let t = Topic::from_path(name).ok_or_else(|| {
                c.fail(
                    &format!("bridge.{key}[{i}]"),
                    format!(
                        "'{name}' is no topic of the stack (\"all\", or one of: {})",
                        Topic::paths_list()
                    ),
                )
            })?;
            if !vehicle.has_topic(t) {
                return Err(c.fail(
                    &format!("bridge.{key}[{i}]"),
                    format!("a {} has no {name}", vehicle.kind().name()),
                ));
            }
            out.push(t);
        }
        let mut once = Vec::new();
        for t in out {
            if !once.contains(&t) {
                once.push(t);
            }
        }
        Ok(once)
    };
    // `export = ["all"]` leaves out what is imported; a topic named in both is refused.
    let import = topics("import", &b.import)?;
    let export: Vec<Topic> = topics("export", &b.export)?
        .into_iter()
        .filter(|t| !import.contains(t))
        .collect();
    if let Some(t) = import.iter().find(|t| b.export.contains(&t.path())) {
        return Err(c.fail(
            "bridge.import",
            format!("{} is exported too: a topic goes one way", t.path()),
        ));
    }
    for (key, list) in [("listen", &b.listen), ("connect", &b.connect)] {
        for (i, ep) in list.iter().enumerate() {
            if !is_zenoh_endpoint(ep) {
                return Err(c.fail(
                    &format!("bridge.{key}[{i}]"),
                    format!("'{ep}' is not a Zenoh endpoint (<protocol>/<address>, \"tcp/192.168.1.2:7447\")"),
                ));
            }
        }
    }
    if b.wait_for_subscribers && export.is_empty() {
        return Err(c.fail(
            "bridge.wait-for-subscribers",
            "waits for subscribers of exported topics, and the bridge exports none",
        ));
    }
    Ok(crate::BridgeConfig {
        export,
        import,
        listen: b.listen,
        connect: b.connect,
        wait_for_subscribers: b.wait_for_subscribers,
    })
}

/// Faults whose outcome in lockstep would depend on process speed, or stop time.
fn lockstep_faults(c: &Checker, mode: TimeMode, faults: &[Fault]) -> Result<(), ScenarioError> {
    if mode != TimeMode::Lockstep {
        return Ok(());
    }
    if let Some(i) = faults
        .iter()
        .position(|f| matches!(f.kind, FaultKind::TopicDelay { .. }))
    {
        return Err(c.fail(
            &format!("faults[{i}].kind"),
            "a \"topic-delay\" needs run.mode = \"realtime\": in lockstep the consumer waits out its wall-clock grace for the held message, then serves the ticks on the clock while the delayed producer falls behind, so the outcome depends on process speed",
        ));
    }
    if let Some(i) = faults
        .iter()
        .position(|f| matches!(f.kind, FaultKind::LinkCut | FaultKind::LinkDelay { .. }))
    {
        return Err(c.fail(
            &format!("faults[{i}].kind"),
            format!("a \"{}\" needs run.mode = \"realtime\": a link's outage and delay are wall time, and in lockstep the consumers wait out their wall-clock grace for what it holds, so the outcome would depend on process speed", faults[i].name()),
        ));
    }
    if let Some(i) = faults.iter().position(|f| {
        matches!(f.kind, FaultKind::TopicDrop { topic } if topic == ipc_types::Topic::MixerActuators)
    }) {
        return Err(c.fail(
            &format!("faults[{i}].topic"),
            "a \"topic-drop\" of mixer/actuators needs run.mode = \"realtime\": the lockstep plant advances a tick only on that tick's command, so a dropped one would stop simulated time (in realtime the plant holds the previous command and counts it late)",
        ));
    }
    Ok(())
}

fn restart(
    c: &Checker,
    name: &str,
    policy: RawRestart,
) -> Result<Option<(ServiceId, u32)>, ScenarioError> {
    let id = match ServiceId::from_name(name) {
        Some(id) if RESTARTABLE.contains(&id) => id,
        found => {
            let names = RESTARTABLE.map(|s| s.name());
            return Err(c.fail(
                &format!("restart.{name}"),
                match found {
                    Some(_) => format!("the {name} cannot be restarted (only {names:?}): it owns the run's simulated time or its recording"),
                    None => format!("must name a service, one of {names:?}"),
                },
            ));
        }
    };
    match policy {
        RawRestart::Never => Ok(None),
        RawRestart::OnFailure(p) => {
            c.count(
                &format!("restart.{name}.max-restarts"),
                p.max_restarts,
                1,
                100,
            )?;
            Ok(Some((id, p.max_restarts)))
        }
    }
}

fn fallbacks(c: &Checker, r: &RawScenario) -> Result<FallbackConfig, ScenarioError> {
    let d = FallbackConfig::default();
    let grace_s = r.run.lockstep_grace_s.unwrap_or(1.0);
    c.positive("run.lockstep-grace-s", &[grace_s], 60.0)?;
    let f = FallbackConfig {
        lockstep_grace: std::time::Duration::from_secs_f64(grace_s),
        link_timeout_ns: r.mixer.link_timeout_ns.unwrap_or(d.link_timeout_ns),
        mixer_failsafe: r.mixer.failsafe,
        descend_thrust_ratio: r
            .mixer
            .descend_thrust_ratio
            .unwrap_or(d.descend_thrust_ratio),
        state_timeout_ns: r.controller.state_timeout_ns.unwrap_or(d.state_timeout_ns),
        descent_rate_mps: r.controller.descent_rate_mps.unwrap_or(d.descent_rate_mps),
        rotor_fault_spin_radps: r
            .mixer
            .rotor_fault_spin_radps
            .unwrap_or(d.rotor_fault_spin_radps),
        rotor_fault_tilt_rad: r
            .mixer
            .rotor_fault_tilt_rad
            .unwrap_or(d.rotor_fault_tilt_rad),
        rotor_fault_ns: r.mixer.rotor_fault_ns.unwrap_or(d.rotor_fault_ns),
        commander_check_timeout_ns: r.mixer.commander_check_timeout_ns,
    };
    if let Some(ns) = f.commander_check_timeout_ns
        && !(2 * ipc_types::CHECK_PERIOD_NS..=10_000_000_000).contains(&ns)
    {
        return Err(c.fail(
            "mixer.commander-check-timeout-s",
            format!(
                "must lie in [{}, 10] s (at least two of the commander's check periods of {} s), got {}",
                secs(2 * ipc_types::CHECK_PERIOD_NS),
                secs(ipc_types::CHECK_PERIOD_NS),
                secs(ns)
            ),
        ));
    }
    for (key, ns) in [
        ("mixer.link-timeout-s", f.link_timeout_ns),
        ("controller.state-timeout-s", f.state_timeout_ns),
        ("mixer.rotor-fault-s", f.rotor_fault_ns),
    ] {
        if !(2_000_000..=1_000_000_000).contains(&ns) {
            return Err(c.fail(
                key,
                format!(
                    "must lie in [0.002, 1] s (at least two ticks), got {}",
                    secs(ns)
                ),
            ));
        }
    }
    c.positive(
        "mixer.descend-thrust-ratio",
        &[f.descend_thrust_ratio],
        f64::MAX,
    )?;
    if f.descend_thrust_ratio >= 1.0 {
        return Err(c.fail(
            "mixer.descend-thrust-ratio",
            format!(
                "must be below 1 (a descent), got {}",
                f.descend_thrust_ratio
            ),
        ));
    }
    c.positive("controller.descent-rate-mps", &[f.descent_rate_mps], 10.0)?;
    c.positive(
        "mixer.rotor-fault-spin-radps",
        &[f.rotor_fault_spin_radps],
        ROTOR_RADPS,
    )?;
    c.positive("mixer.rotor-fault-tilt-rad", &[f.rotor_fault_tilt_rad], PI)?;
    Ok(f)
}

fn gains(c: &Checker, r: &raw::RawController) -> Result<Gains, ScenarioError> {
    let p = Gains::paper();
    let gains = Gains {
        k1: r.k1.unwrap_or(p.k1),
        k2: r.k2.unwrap_or(p.k2),
        k3: r.k3.unwrap_or(p.k3),
        k4: r.k4.unwrap_or(p.k4),
    };
    for (key, g, hi) in [
        ("controller.k1", gains.k1, STIFFNESS),
        ("controller.k2", gains.k2, DAMPING),
        ("controller.k3", gains.k3, STIFFNESS),
        ("controller.k4", gains.k4, DAMPING),
    ] {
        c.positive(key, &[g], hi)?;
    }
    Ok(gains)
}

fn expect(c: &Checker, e: &Expectations, faults: &[Fault]) -> Result<Expectations, ScenarioError> {
    if let Some(w) = e.fallback_within_ns {
        positive_ns(c, "expect.fallback-within-s", w)?;
        if e.fallback.is_none() || faults.is_empty() {
            return Err(c.fail(
                "expect.fallback-within-s",
                "needs expect.fallback and at least one [[faults]] item (the time runs from the first fault)",
            ));
        }
    }
    if let Some(p) = e.envelope_min_position_m {
        c.within("expect.envelope-min-position-m", &p, -FAR_M, FAR_M)?;
    }
    if let Some(p) = e.envelope_max_position_m {
        c.within("expect.envelope-max-position-m", &p, -FAR_M, FAR_M)?;
        if let Some(lo) = e.envelope_min_position_m
            && (0..3).any(|k| lo[k] >= p[k])
        {
            return Err(c.fail(
                "expect.envelope-max-position-m",
                format!("must lie above envelope-min-position-m {lo:?} on every axis, got {p:?}"),
            ));
        }
    }
    let optional = [
        ("expect.envelope-max-tilt-rad", e.envelope_max_tilt_rad, PI),
        (
            "expect.max-spin-applied-at-most-radps",
            e.max_spin_applied_at_most_radps,
            ROTOR_RADPS,
        ),
        ("expect.max-tilt-at-most-rad", e.max_tilt_at_most_rad, PI),
        (
            "expect.estimation-position-rms-at-most-m",
            e.estimation_position_rms_at_most_m,
            FAR_M,
        ),
        (
            "expect.estimation-attitude-rms-at-most-rad",
            e.estimation_attitude_rms_at_most_rad,
            PI,
        ),
        (
            "expect.estimation-position-max-at-most-m",
            e.estimation_position_max_at_most_m,
            FAR_M,
        ),
    ];
    for (key, v, hi) in optional {
        if let Some(v) = v {
            c.positive(key, &[v], hi)?;
        }
    }
    if let Some(s) = e.max_spin_demand_above_radps {
        c.non_negative("expect.max-spin-demand-above-radps", s, ROTOR_RADPS)?;
    }
    if let Some(w) = e.wayset_within_ns {
        positive_ns(c, "expect.wayset-within-s", w)?;
    }
    for (key, v) in [
        ("expect.tracking-rms-at-most-m", e.tracking_rms_at_most_m),
        ("expect.tracking-max-at-most-m", e.tracking_max_at_most_m),
        (
            "expect.end-altitude-error-at-most-m",
            e.end_altitude_error_at_most_m,
        ),
    ] {
        if let Some(v) = v {
            c.positive(key, &[v], FAR_M)?;
        }
    }
    if let Some(v) = e.attitude_error_rms_at_most_rad {
        c.positive("expect.attitude-error-rms-at-most-rad", &[v], PI)?;
    }
    if let Some(v) = e.step_error_at_most_rad {
        c.positive("expect.step-error-at-most-rad", &[v], PI)?;
    }
    if let Some(v) = e.battery_min_at_most_v {
        c.positive("expect.battery-min-at-most-v", &[v], 100.0)?;
    }
    // Counts of a run: at most one per tick of the longest run, an hour.
    let counts = [
        (
            "expect.saturated-commands-at-most",
            e.saturated_commands_at_most,
        ),
        ("expect.plant-clamps-at-most", e.plant_clamps_at_most),
        (
            "expect.saturated-ticks-at-least",
            e.saturated_ticks_at_least,
        ),
        (
            "expect.guidance-deadline-misses-at-most",
            e.guidance_deadline_misses_at_most,
        ),
    ];
    for (key, v) in counts {
        if let Some(v) = v {
            c.count(key, v, 0, 3_600_000)?;
        }
    }
    Ok(Expectations {
        gaps_allowed: faults
            .iter()
            .any(|f| matches!(f.kind, FaultKind::TopicDrop { .. })),
        ..*e
    })
}

fn guidance(
    c: &Checker,
    g: GuidanceConfig,
    vehicle: &VehicleConfig,
) -> Result<GuidanceConfig, ScenarioError> {
    // The guidance predicts with a closed-loop model of the vehicle and its flight law; a
    // kind it has no model for is refused here, before anything starts.
    match vehicle {
        VehicleConfig::TiltQuad(_) => {}
        VehicleConfig::QuadX(_) => {
            return Err(c.fail(
                "guidance",
                "the guidance has no prediction model of a quad-x yet: it flies its [trajectory]",
            ));
        }
        VehicleConfig::QuadPlus(_) => {
            return Err(c.fail(
                "guidance",
                "the guidance has no prediction model of a quad-plus: it flies its [[mission]] attitude and altitude references",
            ));
        }
    }
    let mut last = None;
    for (k, b) in g.budget_changes.iter().enumerate() {
        let key = format!("guidance.budget-changes[{k}]");
        if let Some(last) = last
            && b.t_ns <= last
        {
            return Err(c.fail(
                &format!("{key}.t-s"),
                format!("must increase, got {} after {}", secs(b.t_ns), secs(last)),
            ));
        }
        last = Some(b.t_ns);
        c.positive(&format!("{key}.budget-ms"), &[b.budget_ms], 1e5)?;
    }
    c.ticks(
        "guidance.sample-time-s",
        g.sample_time_ns,
        1_000_000,
        10_000_000_000,
        "",
    )?;
    c.count("guidance.horizon", g.horizon as u64, 1, 32)?;
    c.non_negative("guidance.rho", g.rho, WEIGHT)?;
    c.positive("guidance.budget-ms", &[g.budget_ms], 1e5)?;
    if !g.delay_ns.is_multiple_of(ipc_types::TICK_NS) || g.delay_ns >= g.sample_time_ns {
        return Err(c.fail(
            "guidance.delay-s",
            format!(
                "must be a whole number of 1 ms ticks below the sample time, got {}",
                secs(g.delay_ns)
            ),
        ));
    }
    c.count("guidance.substeps", g.substeps as u64, 1, 1000)?;
    c.positive("guidance.kkt-tol", &[g.kkt_tol], 1.0)?;
    c.within(
        "guidance.lockstep-iteration-ms",
        &[g.lockstep_iteration_ms],
        1e-3,
        1e4,
    )?;
    c.count("guidance.max-iterations", g.max_iterations as u64, 1, 1000)?;
    c.positive("guidance.terminal-weight", &[g.terminal_weight], 1e6)?;
    c.within("guidance.spin-margin", &[g.spin_margin], 0.0, 0.5)?;
    c.within("guidance.reach-m", &[g.reach_m], 0.1, FAR_M)?;
    c.within(
        "guidance.reach-per-speed-s",
        &[g.reach_per_speed_s],
        0.0,
        100.0,
    )?;
    c.ticks(
        "guidance.no-plan-timeout-s",
        g.no_plan_timeout_ns,
        g.sample_time_ns,
        3_600_000_000_000,
        " (at least one sample time)",
    )?;
    for (k, w) in g.waypoints.iter().enumerate() {
        let table = format!("guidance.waypoints[{k}]");
        reachable(c, &table, w.center_position_m, w.center_euler_rad, vehicle)?;
        let widths = [
            ("half-width-position-m", w.half_width_position_m, FAR_M),
            ("half-width-euler-rad", w.half_width_euler_rad, PI),
            (
                "half-width-velocity-mps",
                w.half_width_velocity_mps,
                FAST_MPS,
            ),
            (
                "half-width-body-rates-radps",
                w.half_width_body_rates_radps,
                SPIN_RADPS,
            ),
        ];
        for (key, v, hi) in widths {
            if let Some(v) = v {
                c.positive(&format!("{table}.{key}"), &v, hi)?;
            }
        }
        c.ticks(
            &format!("{table}.hold-s"),
            w.hold_ns,
            0,
            3_600_000_000_000,
            "",
        )?;
    }
    Ok(g)
}

/// A wayset's centre (of `table`) the vehicle can be at: above the ground plane z = 0, and
/// at an attitude the rotor limits can hover at.
fn reachable(
    c: &Checker,
    table: &str,
    position: [f64; 3],
    euler: [f64; 3],
    vehicle: &VehicleConfig,
) -> Result<(), ScenarioError> {
    let key = format!("{table}.center-position-m");
    c.within(&key, &position, -FAR_M, FAR_M)?;
    if position[2] < 0.0 {
        return Err(c.fail(
            &key,
            format!(
                "is below the ground plane z = 0 (z = {}): the vehicle can never be there",
                position[2]
            ),
        ));
    }
    let key = format!("{table}.center-euler-rad");
    c.within(&key, &euler, -TURN_RAD, TURN_RAD)?;
    if let Some(why) = vehicle.hover_refusal(euler) {
        return Err(c.fail(&key, why));
    }
    Ok(())
}

pub(crate) fn cat4(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> [f64; 12] {
    [
        a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2], d[0], d[1], d[2],
    ]
}
