//! The thrust-vectoring quadrotor of seed 000 (`seeds/tilt-quadrotor-nmpc-guidance.txt`).
//!
//! Pure math, no transport: the parameters ([`params`]), attitude conversions
//! ([`rotation`]), the rotor model and control mapping u = Gamma z of Lemma 1 ([`rotor`]),
//! the rigid-body dynamics (16) integrated on a unit quaternion with RK4 ([`dynamics`]),
//! and the PD flight control (29)-(30) ([`control`]). The conventions are those of the
//! `ipc-types` crate documentation.

pub mod control;
pub mod dynamics;
pub mod params;
pub mod rotation;
pub mod rotor;

pub use nalgebra::{Matrix3, Vector3};
pub use params::{Gains, VehicleParams};
