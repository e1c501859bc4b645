//! The asynchronous NMPC guidance of seed 000 section 3: the receding-horizon problem
//! (23)-(28) solved by SQP over Clarabel (or, `method = "rti"`, one real-time iteration a
//! sample over its own Riccati interior point), beside the 1 kHz loop as its own process.
//!
//! Subscribes to `estimator/state`; publishes `guidance/plan` once per sampling instant
//! (t_s = 0.1 s): y_bar_0..N-1 with the predicted states and rotor states and the solve
//! report (status, iterations, KKT residual, violation, solve time, deadline).
//!
//! - [`model`]: the closed loop g^c of (19), discretised (22), with exact Jacobians.
//! - [`sqp`]: the NLP (23)-(28) in multiple-shooting form and its SQP solver.
//! - [`node`]: the service loop with its wall-clock budget.
//! - [`solve`]: `guidance solve`, one cold solve.
//!
//! The guidance on another host (`guidance --zenoh`) is the `offboard` crate's: this one
//! knows no network.

pub mod cli;
pub mod model;
pub mod node;
pub mod solve;
pub mod sqp;
