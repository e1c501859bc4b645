//! The estimator: publishes `estimator/state` (1 kHz), the x of seed 000 eq. (14) with its
//! variance, the quaternion and a health word, in one of two modes (`[estimator] mode`):
//!
//! - `filter`: from the simulated sensors `plant/imu` (1 kHz, its clock), `plant/mocap`
//!   (100 Hz, delayed) and `plant/range` (50 Hz), by the filters of [`filter`]. A silent
//!   motion capture or range sensor degrades the service's health (`DEGRADED` and the
//!   estimate's `MOCAP_STALE` / `RANGE_STALE` bits); rejected samples are counted.
//! - `truth`: from `plant/truth`, for the exact reproduction of the paper. A truth message
//!   that is not finite or not a unit quaternion is rejected and counted; the last valid
//!   estimate is published again for that tick, flagged `INPUT_REJECTED`, so the loop
//!   downstream keeps its pace.

pub mod calibration;
pub mod complementary;
pub mod core;
pub mod filter;
pub mod node;
#[cfg(test)]
mod testbed;

pub use crate::core::{EstimatorCore, Output, Trigger};
pub use node::run;

use ipc_types::{EstimatedState, Truth, estimate_health, estimator_mode};

/// Whether a truth message can be used.
pub fn valid(t: &Truth) -> bool {
    let finite = t
        .pos_g_m
        .iter()
        .chain(&t.euler_rad)
        .chain(&t.vel_g_mps)
        .chain(&t.omega_b_radps)
        .chain(&t.quat_gb)
        .all(|v| v.is_finite());
    let norm: f64 = t.quat_gb.iter().map(|v| v * v).sum::<f64>().sqrt();
    finite && (norm - 1.0).abs() < 1e-6
}

/// The estimate of a valid truth message.
pub fn estimate_from_truth(t: &Truth, out: &mut EstimatedState) {
    out.x = t.x();
    out.quat_gb = t.quat_gb;
    out.health = estimate_health::OK;
    out.mode = estimator_mode::TRUTH;
    out.variance = [0.0; 12];
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_non_finite_and_non_unit_truth() {
        let mut t = Truth {
            quat_gb: [1.0, 0.0, 0.0, 0.0],
            ..Truth::default()
        };
        assert!(valid(&t));
        t.vel_g_mps[1] = f64::NAN;
        assert!(!valid(&t));
        t.vel_g_mps[1] = 0.0;
        t.quat_gb = [0.5, 0.0, 0.0, 0.0];
        assert!(!valid(&t));
    }

    #[test]
    fn estimate_is_x_of_eq_14() {
        let t = Truth {
            pos_g_m: [1.0, 2.0, 3.0],
            euler_rad: [0.1, 0.2, 0.3],
            vel_g_mps: [4.0, 5.0, 6.0],
            omega_b_radps: [0.4, 0.5, 0.6],
            quat_gb: [1.0, 0.0, 0.0, 0.0],
            ..Truth::default()
        };
        let mut e = EstimatedState::default();
        estimate_from_truth(&t, &mut e);
        assert_eq!(
            e.x,
            [1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 4.0, 5.0, 6.0, 0.4, 0.5, 0.6]
        );
    }
}
