//! The commander's topics: the mission's setpoints, a trajectory's reference, the connection
//! check.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// `commander/setpoint`, on change: the output command y_bar = (r_bar, alpha_bar) of seed 000
/// eq. (18), effective from a simulated time.
///
/// The launcher publishes the whole mission before the plant starts; the controller applies
/// each item from `valid_from_ns` on, so a lockstep run is deterministic.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Setpoint.v1")]
pub struct Setpoint {
    /// Common header.
    pub header: Header,
    /// Simulated time from which this setpoint holds.
    pub valid_from_ns: u64,
    /// Commanded position r_bar, ground frame.
    pub pos_g_m: [f64; 3],
    /// Commanded attitude alpha_bar, Euler 1-2-3.
    pub euler_rad: [f64; 3],
    /// Index of this item in the mission.
    pub index: u32,
    /// Number of items in the mission.
    pub count: u32,
}
const _: () = assert!(size_of::<Setpoint>() == 96);

/// `commander/reference`, 1 kHz (trajectory-tracking vehicles): the reference in force at
/// the tick and the reference inputs the controller computed from it (seed 002 section
/// 4.1.1, with or without the drag terms as the scenario says).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Reference.v1")]
pub struct Reference {
    /// Common header; `sim_time_ns` is the tick the reference is for.
    pub header: Header,
    /// Position (m).
    pub pos_g_m: [f64; 3],
    /// Velocity (m/s).
    pub vel_g_mps: [f64; 3],
    /// Acceleration (m/s^2).
    pub acc_g_mps2: [f64; 3],
    /// Jerk (m/s^3).
    pub jerk_g_mps3: [f64; 3],
    /// Snap (m/s^4).
    pub snap_g_mps4: [f64; 3],
    /// Heading psi (rad), its rate (rad/s) and acceleration (rad/s^2).
    pub heading: [f64; 3],
    /// Reference orientation, unit quaternion `[w, x, y, z]`, body to ground.
    pub quat_gb: [f64; 4],
    /// Reference body rates (rad/s).
    pub omega_b_radps: [f64; 3],
    /// Reference angular accelerations (rad/s^2).
    pub omega_dot_b_radps2: [f64; 3],
    /// Mass-normalised collective thrust c (m/s^2).
    pub thrust_mps2: f64,
    /// The thrust command the controller sent, c_cmd of (54) (m/s^2).
    pub thrust_cmd_mps2: f64,
}
const _: () = assert!(size_of::<Reference>() == 272);

/// `commander/check`, every [`crate::CHECK_PERIOD_NS`]: the commander (the launcher, as seed 003's
/// GUI) is there. A mixer with a `commander-check-timeout-s` commands every motor to 0 once
/// the newest check is older than that at the vehicle's clock.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.commander.Check.v1")]
pub struct Check {
    /// Common header; `sim_time_ns` is the check's instant, k [`crate::CHECK_PERIOD_NS`].
    pub header: Header,
    /// Checks sent before this one.
    pub count: u64,
    /// 1 for a check; 0, in lockstep only, for the commander's silence at this instant (a
    /// `commander-silence` fault): a null message that tells a lockstep consumer the instant
    /// has passed without a check, so it waits for none and counts none. In realtime a
    /// silent commander sends nothing.
    pub sent: u32,
    /// Zero.
    pub reserved: u32,
}
const _: () = assert!(size_of::<Check>() == 48);
