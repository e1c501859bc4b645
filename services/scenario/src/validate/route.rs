//! Where the flight goes: the wayset, the mission's setpoints, and whether the vehicle can
//! hover at a wayset's attitude.

use super::ranges::*;
use crate::check::Checker;
use crate::raw::{self};
use crate::route::cat4;
use crate::units::secs;
use crate::{MissionItem, ScenarioError, VehicleConfig, Wayset};
use std::f64::consts::PI;

pub(super) fn wayset(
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

pub(super) fn mission(
    c: &Checker,
    items: &[raw::RawMissionItem],
) -> Result<Vec<MissionItem>, ScenarioError> {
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
            idle: m.idle,
        });
    }
    Ok(mission)
}

/// A wayset's centre (of `table`) the vehicle can be at: above the ground plane z = 0, and
/// at an attitude the rotor limits can hover at.
pub(super) fn reachable(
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
