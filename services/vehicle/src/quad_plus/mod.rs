//! The "+" quadcopter of seed 003 (`seeds/quadcopter-modelling-and-control.txt`): its
//! parameters ([`params`]), the rotor forces and torques and the rigid-body model
//! (2)-(13), (24) ([`model`]), and the PID control with its pole-placement design ([`pid`]).

pub mod ident;
pub mod model;
pub mod params;
pub mod pid;

pub use params::QuadPlusParams;
