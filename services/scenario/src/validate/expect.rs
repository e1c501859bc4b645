//! `[expect]`: what a run must show, each bound within its physical range and consistent
//! with the scenario's faults.

use super::ranges::*;
use crate::check::Checker;
use crate::faults::{Fault, FaultKind};
use crate::{Expectations, ScenarioError};
use std::f64::consts::PI;

pub(super) fn expect(
    c: &Checker,
    e: &Expectations,
    faults: &[Fault],
) -> Result<Expectations, ScenarioError> {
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
        // A dropped topic loses messages, and so does a cut link: a plan or an estimate on
        // the wire when it is cut never arrives (the imported topic's sequence then skips).
        gaps_allowed: faults
            .iter()
            .any(|f| matches!(f.kind, FaultKind::TopicDrop { .. } | FaultKind::LinkCut)),
        ..*e
    })
}
