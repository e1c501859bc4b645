//! The asynchronous NMPC guidance of seed 000 section 3: the receding-horizon problem
//! (23)-(28) solved by SQP over Clarabel.
//!
//! - [`model`]: the closed loop g^c of (19), discretised (22), with exact Jacobians.
//! - [`sqp`]: the NLP (23)-(28) in multiple-shooting form and its SQP solver.

pub mod model;
pub mod sqp;
