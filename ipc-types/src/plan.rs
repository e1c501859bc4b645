//! `guidance/plan`: the NMPC's predicted trajectory and its status.

use crate::Header;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Largest horizon a [`Plan`] carries.
pub const MAX_HORIZON: usize = 32;

/// Solve outcomes, [`Plan::status`].
pub mod plan_status {
    /// The SQP converged to its KKT tolerance.
    pub const CONVERGED: u32 = 0;
    /// Stopped early (budget or iterations) at an iterate that passed its checks.
    pub const DEGRADED: u32 = 1;
    /// No acceptable iterate in time: the previous plan, shifted by one sample.
    pub const PREVIOUS_SHIFTED: u32 = 2;
    /// No plan accepted for the stated time: the controller must not fly this one (it goes
    /// down its ladder: the last plan it flew, shifted by time, then hold). The message
    /// still carries the previous plan shifted, for inspection.
    pub const NO_PLAN: u32 = 3;
}

/// `guidance/plan`, once per sampling instant t_k: the output commands y_bar_0..N-1 of
/// seed 000 (23), y_bar_j holding over [start + j t_s, start + (j+1) t_s), with the
/// predicted states and rotor states and the solve report.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, Pod, Zeroable,
)]
#[repr(C)]
#[type_name("fs.guidance.Plan.v3")]
pub struct Plan {
    /// Common header: `sim_time_ns` = `source_sim_time_ns` = t_k, the state it was solved from.
    pub header: Header,
    /// Simulated time from which y_bar_0 holds: t_k + d.
    pub start_ns: u64,
    /// Sampling time t_s.
    pub sample_ns: u64,
    /// Wall time of the solve: for a real-time iteration its feedback phase (the state in,
    /// the QP solved).
    pub solve_ns: u64,
    /// Wall time of a real-time iteration's preparation phase, done before the state
    /// arrived (0 for the SQP).
    pub prepare_ns: u64,
    /// The objective (23) as written, SI units, radians.
    pub cost: f64,
    /// KKT residual (max-norm) at the returned iterate.
    pub kkt: f64,
    /// Largest violation of (25)-(28) by the plan.
    pub violation: f64,
    /// The largest spin the flight law demands between the plan's samples (rad/s), flown on
    /// the prediction model (`Nlp::intersample_peak_spin`).
    pub intersample_spin_radps: f64,
    /// Horizon N (entries used of the arrays below).
    pub horizon: u32,
    /// One of [`plan_status`].
    pub status: u32,
    /// SQP iterations (1 for a real-time iteration).
    pub iterations: u32,
    /// Interior-point iterations of the solve's QP subproblems, in all.
    pub qp_iterations: u32,
    /// How the plan was solved: 0 the SQP, 1 a real-time iteration (`[guidance] method`).
    pub method: u32,
    /// 1 when the solve hit its wall-clock budget.
    pub deadline_missed: u32,
    /// The waypoint of the route flown to (0-based; the route's last is `[wayset]`).
    pub target: u32,
    /// Why no plan has been accepted, one of [`crate::health_reason`] (0 while plans are).
    pub reason: u32,
    /// y_bar_j = (r_bar, alpha_bar).
    pub y_bar: [[f64; 6]; MAX_HORIZON],
    /// Predicted x_{j+1}.
    pub x_pred: [[f64; 12]; MAX_HORIZON],
    /// Predicted spin rates of z_j.
    pub spin_radps: [[f64; 4]; MAX_HORIZON],
    /// Predicted tilts epsilon of z_j.
    pub eps_rad: [[f64; 4]; MAX_HORIZON],
    /// Predicted tilts eta of z_j.
    pub eta_rad: [[f64; 4]; MAX_HORIZON],
}
const _: () = assert!(size_of::<Plan>() == 7808);
