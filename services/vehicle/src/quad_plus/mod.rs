//! The "+" quadcopter of seed 003 (`seeds/quadcopter-modelling-and-control.txt`): its
//! parameters ([`params`]), the rotor forces and torques and the rigid-body model
//! (2)-(13), (24) ([`model`]), and the PID control with its pole-placement design ([`pid`]).

pub mod ident;
pub mod lagrange;
pub mod model;
pub mod params;
pub mod pid;
pub mod tune;

pub use params::QuadPlusParams;

/// The paper's roll, pitch and yaw (its (1), Z-Y-X) of a body-to-ground quaternion
/// `[w, x, y, z]`: the angles the "+" quad's references, PIDs, filter and step figures are
/// on. The wire's `euler_rad` stays the stack's 1-2-3.
pub fn paper_angles(quat_gb: &[f64; 4]) -> [f64; 3] {
    let e = crate::rotation::euler_zyx_from_quat(&crate::rotation::quat_from_array(*quat_gb));
    [e[0], e[1], e[2]]
}
