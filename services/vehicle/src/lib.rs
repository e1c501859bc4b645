//! The vehicles of the stack, as pure math without transport, one module a kind:
//! [`tilt_quad`], the thrust-vectoring quadrotor of seed 000, [`quad_x`], the X quadrotor
//! of seed 002 with its reference [`trajectory`] library, and [`quad_plus`], the "+"
//! quadcopter of seed 003 (its math; the processes do not fly it yet). What every kind shares: the
//! attitude conversions ([`rotation`]), the rigid-body dynamics (16) integrated on a unit
//! quaternion with RK4 ([`dynamics`]) and the output command y_bar a flight law follows
//! ([`OutputCommand`]). The conventions are those of the `ipc-types` crate documentation.

pub mod dynamics;
pub mod quad_plus;
pub mod quad_x;
pub mod rotation;
pub mod tilt_quad;
pub mod trajectory;

pub use nalgebra::{Matrix3, Vector3};

/// The output command y_bar = (r_bar, alpha_bar) of seed 000 eq. (18): a position and Euler
/// angles 1-2-3 to hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputCommand {
    /// Commanded position r_bar (m).
    pub pos_g: Vector3<f64>,
    /// Commanded Euler angles 1-2-3 alpha_bar (rad).
    pub euler: Vector3<f64>,
}
