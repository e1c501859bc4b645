//! `estimator/state`: the estimate with its variance, and its health and mode flags.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Health of an estimate, bit flags of [`EstimatedState::health`].
pub mod estimate_health {
    /// Every input fresh and valid.
    pub const OK: u32 = 0;
    /// An input was rejected on this step; the last valid one is held.
    pub const INPUT_REJECTED: u32 = 1;
    /// No motion-capture sample accepted for more than 50 ms: position and attitude run on
    /// the IMU alone (and the range sensor for altitude).
    pub const MOCAP_STALE: u32 = 2;
    /// No range sample accepted for more than 100 ms.
    pub const RANGE_STALE: u32 = 4;
    /// An IMU sample was missing: the estimate was propagated without it.
    pub const IMU_GAP: u32 = 8;
}

/// Estimator modes, [`EstimatedState::mode`].
pub mod estimator_mode {
    /// Passed through from `plant/truth`.
    pub const TRUTH: u32 = 0;
    /// Filtered from the simulated sensors.
    pub const FILTER: u32 = 1;
    /// Seed 003's complementary filter: attitude and altitude only.
    pub const COMPLEMENTARY: u32 = 2;
}

/// `estimator/state`, 1 kHz: the state estimate x of seed 000 eq. (14).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.estimator.State.v2")]
pub struct EstimatedState {
    /// Common header.
    pub header: Header,
    /// `x = (r_g, alpha, v_g, omega_b)`, seed 000 eq. (14): position (m), Euler 1-2-3 (rad),
    /// velocity (m/s), body rates (rad/s).
    pub x: [f64; 12],
    /// Unit quaternion `[w, x, y, z]`, body to ground.
    pub quat_gb: [f64; 4],
    /// Variance of each component of `x` (the covariance's diagonal; its units squared).
    /// The attitude's three entries are the variances of the attitude error as a small
    /// rotation about the body axes. Zero in mode `truth`.
    pub variance: [f64; 12],
    /// Bit flags of [`estimate_health`].
    pub health: u32,
    /// One of [`estimator_mode`].
    pub mode: u32,
}
const _: () = assert!(size_of::<EstimatedState>() == 264);
