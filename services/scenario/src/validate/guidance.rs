//! `[guidance]`: the NMPC's horizon, budget, weights, waypoints and solver settings.

use super::ranges::*;
use super::route::reachable;
use crate::check::Checker;
use crate::units::secs;
use crate::{GuidanceConfig, ScenarioError, VehicleConfig};
use std::f64::consts::PI;

pub(super) fn guidance(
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
