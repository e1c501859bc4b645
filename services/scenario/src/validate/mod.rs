//! Validation of what serde read ([`crate::raw`]) into the typed [`Scenario`], one function
//! a table. Every number has a physical range, not only a sign: a value outside it is
//! refused with its key, so no run starts from a state or a parameter it cannot fly.
//!
//! This file holds the entry ([`validate`]), the run's own tables and the ranges every table
//! shares; each other table is checked in the file named after it.

use crate::check::Checker;
use crate::faults::FaultKind;
use crate::raw::{self, RawScenario};
use crate::units::secs;
use crate::{Scenario, ScenarioError, VehicleConfig, Wayset};
use std::path::Path;

mod airframe;
mod bridge;
mod expect;
mod faults;
mod guidance;
mod model;
mod route;
mod sensors;
mod services;

use airframe::*;
pub use bridge::is_zenoh_endpoint;
use bridge::*;
pub(crate) mod ranges;
use crate::route::cat4;
use expect::*;
use faults::*;
use guidance::*;
use ranges::*;
use route::*;
use sensors::*;
use services::*;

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
    let (model, model_keys) = model::model(&c, &r, &vehicle)?;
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
    let on_ground = ground_start(&c, &r.initial, &r.mission, &vehicle)?;
    let guidance_present = r.guidance.is_some();
    let calibration_ns = calibration(&c, &r.estimator, &r.initial, &r.mission)?;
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
    let mavlink = r
        .mavlink
        .map(|m| crate::mavlink::validate(&c, m))
        .transpose()?;
    let ros2_goals = bridge
        .as_ref()
        .and_then(|b| b.ros2.as_ref())
        .is_some_and(|r| r.goals);
    let commander = crate::commander::validate(
        &c,
        r.commander.unwrap_or_default(),
        mavlink.is_some(),
        ros2_goals,
    )?;
    let load_cell = match (r.load_cell, &vehicle) {
        (None, _) => None,
        (Some(l), VehicleConfig::QuadX(q)) => Some(crate::load_cell::validate(
            &c,
            l,
            q.params.input_range,
            true,
            time_limit_ns,
        )?),
        (Some(l), VehicleConfig::QuadPlus(_)) => Some(crate::load_cell::validate(
            &c,
            l,
            [0.0, 100.0],
            false,
            time_limit_ns,
        )?),
        (Some(_), v) => {
            return Err(c.fail(
                "load-cell",
                format!(
                    "a {} has no load-cell experiment (a quad-x's or a quad-plus's rotor goes on the stand)",
                    v.kind().name()
                ),
            ));
        }
    };
    Ok(Scenario {
        load_cell,
        bridge,
        mavlink,
        commander,
        guidance: r.guidance.map(|g| guidance(&c, g, &vehicle)).transpose()?,
        file: path.into(),
        name: r.run.name,
        mode,
        seed: r.run.seed,
        vehicle,
        model,
        model_keys,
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
        on_ground,
        calibration_ns,
        plant: plant(&c, r.plant, vehicle.kind())?,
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
        external: external(&c, &r.external, guidance_present)?,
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

/// A ground start: on the plane, level, still; its mission begins idle (a quad-x's idle
/// time is before its trajectory starts). With the guidance, its plans hold the vehicle
/// where it is while the motors idle.
fn ground_start(
    c: &Checker,
    i: &raw::RawInitial,
    mission: &[raw::RawMissionItem],
    vehicle: &VehicleConfig,
) -> Result<bool, ScenarioError> {
    let idle_at = mission.iter().position(|m| m.idle);
    if !i.on_ground {
        if let Some(k) = idle_at {
            return Err(c.fail(
                &format!("mission[{k}].idle"),
                "idle motors are for a vehicle on the ground: set [initial] on-ground = true",
            ));
        }
        return Ok(false);
    }
    let still = i.euler_rad[..2]
        .iter()
        .chain(&i.velocity_mps)
        .chain(&i.body_rates_radps)
        .all(|v| *v == 0.0);
    if i.position_m[2] != 0.0 || !still {
        return Err(c.fail(
            "initial.on-ground",
            "a ground start is at rest on the ground: position-m z = 0, euler-rad roll and pitch 0, velocity-mps and body-rates-radps 0",
        ));
    }
    match mission.first() {
        Some(m) if m.idle && m.t_ns == 0 => {}
        // A quad-x idles until its trajectory starts: its take-off.
        None if matches!(vehicle, VehicleConfig::QuadX(_)) => {}
        _ => {
            return Err(c.fail(
                "mission[0].idle",
                "a ground start begins with its motors idle: the first [[mission]] item at t-s = 0 with idle = true, the take-off after it",
            ));
        }
    }
    Ok(true)
}

/// Seed 003's calibration: the complementary filter's, on a ground start, inside the idle
/// time before the take-off.
fn calibration(
    c: &Checker,
    e: &raw::RawEstimator,
    initial: &raw::RawInitial,
    mission: &[raw::RawMissionItem],
) -> Result<u64, ScenarioError> {
    let Some(s) = e.calibration_s else {
        return Ok(0);
    };
    c.within("estimator.calibration-s", &[s], 0.0, 60.0)?;
    if s == 0.0 {
        return Ok(0);
    }
    if e.mode != crate::EstimatorMode::Complementary {
        return Err(c.fail(
            "estimator.calibration-s",
            "is the complementary filter's (seed 003's); the filter estimates its gyro bias as it flies",
        ));
    }
    let ns = (s * 1e9).round() as u64;
    let takeoff = mission.iter().find(|m| !m.idle).map(|m| m.t_ns);
    if !initial.on_ground || takeoff.is_some_and(|t| t < ns) {
        return Err(c.fail(
            "estimator.calibration-s",
            format!("the IMU is averaged at rest: it needs a ground start ([initial] on-ground) whose idle items last at least {s} s"),
        ));
    }
    Ok(ns)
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
