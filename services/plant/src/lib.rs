//! The plant: the 1 kHz rigid-body simulation of the thrust-vectoring quadrotor.
//!
//! Publishes `plant/truth` at every tick (the true state and the actuator state applied),
//! and integrates one tick with RK4 from the latest `mixer/actuators`. Simulated time is
//! owned here.
//!
//! - lockstep: tick k advances only once the command computed from truth k has arrived.
//! - realtime: ticks fall on absolute wall-clock deadlines; a command not in by the next
//!   tick is counted late and the previous one is held; more than [`node::SLIP_NS`] behind
//!   (a stall), the deadlines slip by the stall (counted in `health/plant`'s `extra`).
//!
//! Where the scenario enforces the actuator limits, values outside them are clamped and
//! counted (`clamp_count` on the truth, `limit_events` on `health/plant`). Optional
//! first-order spin dynamics and a tilt-rate limit ([`actuator`]) are off by default, as in
//! the paper.

pub mod actuator;
pub mod core;
pub mod node;
pub mod quad_plus;
pub mod quad_x;
pub mod sensors;
pub mod tilt_quad;
pub mod world;

pub use node::run;
