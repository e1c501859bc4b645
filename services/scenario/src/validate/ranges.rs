//! The ranges every table shares: the largest position, speed, body rate, angle, rotor spin,
//! cost weight and PD gains a scenario may hold.

use crate::ScenarioError;
use crate::check::Checker;
use std::f64::consts::PI;

/// Largest distance from the origin of any position (m).
pub(crate) const FAR_M: f64 = 1e4;

/// Largest speed (m/s).
pub(crate) const FAST_MPS: f64 = 100.0;

/// Largest body rate (rad/s).
pub(crate) const SPIN_RADPS: f64 = 100.0;

/// Largest angle of an attitude component (rad).
pub(crate) const TURN_RAD: f64 = 2.0 * PI;

/// Largest rotor spin bound (rad/s): 1e5 rad/s is about a million rpm.
pub(crate) const ROTOR_RADPS: f64 = 1e5;

/// Largest weight of a cost.
pub(crate) const WEIGHT: f64 = 1e6;

/// Largest stiffness gain of the PD law (s^-2): a natural frequency of 224 rad/s, omega T =
/// 0.22 at the 1 ms tick, well inside what the sampled loop holds (omega T up to about 2).
pub(crate) const STIFFNESS: f64 = 5e4;

/// Largest damping gain of the PD law (s^-1): k T = 0.5 at the 1 ms tick, where the
/// sampled loop is still well damped (it goes unstable near k T = 2).
pub(crate) const DAMPING: f64 = 500.0;

/// A duration that must be longer than zero.
pub(crate) fn positive_ns(c: &Checker, key: &str, ns: u64) -> Result<u64, ScenarioError> {
    if ns == 0 {
        return Err(c.fail(key, "must be positive, got 0"));
    }
    Ok(ns)
}
