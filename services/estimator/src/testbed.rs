//! A reproducible flight for the filter's tests and benchmark: the rigid body under seed
//! 000's PD law (29)-(30), computed from the truth, tracking a slow Lissajous figure around
//! (0, 0, 1) m with a turning heading. Bounded, and rich enough to excite every axis.

use nalgebra::Vector3;
use vehicle::OutputCommand;
use vehicle::dynamics::RigidBody;
use vehicle::tilt_quad::control::pd_control;
use vehicle::tilt_quad::{Gains, VehicleParams};

/// The force and torque (body frame) at time `t_s` for the body's true state.
pub fn tracking_wrench(
    p: &VehicleParams,
    t_s: f64,
    body: &RigidBody,
) -> (Vector3<f64>, Vector3<f64>) {
    let cmd = OutputCommand {
        pos_g: Vector3::new(
            0.3 * (0.5 * t_s).sin(),
            0.2 * (0.4 * t_s).sin(),
            1.0 + 0.1 * (0.7 * t_s).sin(),
        ),
        euler: Vector3::new(0.0, 0.0, 0.3 * (0.3 * t_s).sin()),
    };
    pd_control(p, &Gains::paper(), &body.to_x(), &cmd)
}
