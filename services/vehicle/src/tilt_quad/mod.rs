//! The thrust-vectoring quadrotor of seed 000 (`seeds/tilt-quadrotor-nmpc-guidance.txt`):
//! its parameters ([`params`]), the rotor model and control mapping u = Gamma z of Lemma 1
//! ([`rotor`]), and the PD flight control (29)-(30) ([`control`]).

pub mod control;
pub mod params;
pub mod rotor;

pub use params::{Gains, VehicleParams};

impl VehicleParams {
    /// What the rigid-body dynamics need of the vehicle.
    pub const fn inertial(&self) -> crate::dynamics::Inertial {
        crate::dynamics::Inertial {
            mass_kg: self.mass_kg,
            inertia_kgm2: self.inertia_kgm2,
            gravity_mps2: self.gravity_mps2,
        }
    }
}
