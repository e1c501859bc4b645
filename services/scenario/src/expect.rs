//! `[expect]`: what a run must show for `launcher start` to exit 0.

use crate::{faults, units};
use serde::Deserialize;

/// `[expect]`: what the run must show for `launcher start` to exit 0; nothing expected when
/// left out.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct Expectations {
    /// The wayset is reached and held.
    pub reached_wayset: Option<bool>,
    /// ... within this simulated time (`wayset-within-s`, read as ns).
    #[serde(rename = "wayset-within-s", with = "units::opt_seconds")]
    pub wayset_within_ns: Option<u64>,
    /// At most this many actuator commands whose demand left the rotor bounds.
    pub saturated_commands_at_most: Option<u64>,
    /// At most this many ticks at which the plant clamped a command to its bounds.
    pub plant_clamps_at_most: Option<u64>,
    /// The largest demanded spin exceeds this (rad/s).
    pub max_spin_demand_above_radps: Option<f64>,
    /// The largest applied spin is at most this (rad/s).
    pub max_spin_applied_at_most_radps: Option<f64>,
    /// The largest applied rotor tilt is at most this (rad).
    pub max_tilt_at_most_rad: Option<f64>,
    /// At most this many guidance solves miss their budget.
    pub guidance_deadline_misses_at_most: Option<u64>,
    /// The estimate's RMS position error is at most this (m).
    pub estimation_position_rms_at_most_m: Option<f64>,
    /// The estimate's RMS attitude error is at most this (rad).
    pub estimation_attitude_rms_at_most_rad: Option<f64>,
    /// The estimate's largest position error is at most this (m).
    pub estimation_position_max_at_most_m: Option<f64>,
    /// The fallback the faults must engage: one of `mixer-failsafe`, `controller-descent`,
    /// `controller-hold`, `stale-plan`, `estimator-rejects`, `controller-rejects`,
    /// `mixer-rejects`, `restart`, `rotor-reallocation`.
    pub fallback: Option<faults::ExpectedFallback>,
    /// ... within this time of the first fault's start (`fallback-within-s`, read as ns).
    #[serde(rename = "fallback-within-s", with = "units::opt_seconds")]
    pub fallback_within_ns: Option<u64>,
    /// The true position stays above this corner of a box (m).
    pub envelope_min_position_m: Option<[f64; 3]>,
    /// ... and below this one (m).
    pub envelope_max_position_m: Option<[f64; 3]>,
    /// The true tilt (angle between the body z axis and the vertical) stays below this (rad).
    pub envelope_max_tilt_rad: Option<f64>,
    /// The vehicle comes down on the ground plane z = 0 at most this many times (0: the
    /// flight never touches it).
    pub ground_contacts_at_most: Option<u32>,
    /// The recording closes complete, every topic without a sequence gap but those the
    /// faults made.
    pub recording_complete: Option<bool>,
    /// Exactly this many process restarts happen.
    pub restarts: Option<u32>,
    /// Trajectory tracking: the RMS of the 3D position error over the scoring window is
    /// at most this (m).
    pub tracking_rms_at_most_m: Option<f64>,
    /// ... and its largest value at most this (m).
    pub tracking_max_at_most_m: Option<f64>,
    /// The RMS angle between the true attitude and the reference's (with the drag) over
    /// the scoring window is at most this (rad).
    pub attitude_error_rms_at_most_rad: Option<f64>,
    /// At least this many mixer commands saturate (a scenario made to saturate).
    pub saturated_ticks_at_least: Option<u64>,
    /// The battery's lowest measured voltage is at most this (V): the pack discharged.
    pub battery_min_at_most_v: Option<f64>,
    /// The altitude error at the end of the scoring window is at most this, in magnitude (m).
    pub end_altitude_error_at_most_m: Option<f64>,
    /// The attitude step's steady-state error (over the flight's last 0.5 s) is at most
    /// this, in magnitude (rad).
    pub step_error_at_most_rad: Option<f64>,
    /// Not a key: whether the faults drop messages (a complete recording may then have
    /// sequence gaps), set by validation.
    #[serde(skip)]
    pub gaps_allowed: bool,
}
