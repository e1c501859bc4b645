//! The mixer: control allocation under actuator limits.
//!
//! Subscribes to `controller/wrench` (1 kHz), publishes `mixer/actuators` (1 kHz, one
//! command per wrench, same simulated time): per rotor spin rate and tilt angles inside the
//! bounds (3), (12), (13) when the scenario enforces them, beside the unconstrained demand,
//! with saturation flags. The math is in [`allocation`]; the loop in [`node`].
//!
//! A wrench that is not finite or beyond any physical size is rejected, counted on
//! `health/mixer`, and the last valid command is published again for that tick.

pub mod allocation;
pub mod core;
pub mod node;
pub mod quad_plus;
pub mod quad_x;

pub use node::run;
