//! `controller/wrench` and the controller's modes.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Controller modes, [`Wrench::mode`].
pub mod control_mode {
    /// Following the commanded setpoint, or a fresh plan.
    pub const NOMINAL: u32 = 0;
    /// No setpoint or plan yet, or the plan's horizon ran out: holding a position.
    pub const HOLD: u32 = 1;
    /// Plans stopped coming: following the last one, shifted by time.
    pub const STALE_PLAN: u32 = 2;
    /// No fresh state estimate: dead reckoning from the last one on the IMU, level attitude,
    /// descending at the scenario's rate (the estimator fallback of docs/faults.md).
    pub const DESCENT: u32 = 3;
    /// No fresh state estimate, and `[controller] state-loss = "motors-off"`: no thrust, every
    /// motor to 0 (seed 003's safety check for sensors that stop transmitting).
    pub const MOTORS_OFF: u32 = 4;
}

/// `controller/wrench`, 1 kHz: u = (f_b, tau_b) of seed 000 eq. (6).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.controller.Wrench.v1")]
pub struct Wrench {
    /// Common header.
    pub header: Header,
    /// Control force in the body frame.
    pub force_b_n: [f64; 3],
    /// Control torque in the body frame.
    pub torque_b_nm: [f64; 3],
    /// Index of the mission item in force, or `u32::MAX` when none.
    pub setpoint_index: u32,
    /// One of [`control_mode`].
    pub mode: u32,
}
const _: () = assert!(size_of::<Wrench>() == 88);
