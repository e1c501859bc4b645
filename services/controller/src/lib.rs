//! The controller: the PD flight control (29)-(30) of seed 000.
//!
//! Subscribes to `estimator/state` (1 kHz) and `commander/setpoint` (on change), publishes
//! `controller/wrench` (1 kHz, one per state, same simulated time): u = h(x, y_bar), the
//! force of (30) turned into the body frame and the torque of (29).
//!
//! The mission arrives as timed setpoints ([`mission::Mission`]); the one in force at the
//! state's simulated time is used. With guidance, the commands come from `guidance/plan`
//! instead, followed by time ([`plan::PlanFollower`]); in lockstep the controller waits, at
//! each sampling instant t_k + d, for the plan of t_k, so a run is deterministic. Before any setpoint holds, the controller holds the
//! first estimated position, level (mode HOLD). A state that is not finite, or whose pitch
//! is too near the Euler 1-2-3 singularity, is rejected and counted, and the last valid
//! wrench is published again for that tick.

pub mod core;
pub mod dead_reckoning;
pub mod mission;
pub mod node;
pub mod pid_law;
pub mod plan;
pub mod rpg;
pub mod target;

pub use node::run;
