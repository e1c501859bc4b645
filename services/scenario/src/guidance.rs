//! `[guidance]`: the NMPC's horizon, budget, weights and waypoints, and the budget changes
//! of a starved-guidance fault.

use crate::{Waypoint, WaypointItem, Wayset, units};
use serde::Deserialize;

/// A change of the guidance's solve budget, `[[guidance.budget-changes]]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct BudgetChange {
    /// Simulated time of the change (`t-s`, read as ns).
    #[serde(rename = "t-s", with = "units::seconds")]
    pub t_ns: u64,
    /// The new budget (ms).
    pub budget_ms: f64,
}

/// `[guidance]`: the NMPC guidance of seed 000 section 3, defaults from its section 4.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct GuidanceConfig {
    /// Sampling time t_s (`sample-time-s`, read as ns), a whole number of ticks. Default
    /// 0.1 s.
    #[serde(rename = "sample-time-s", with = "units::seconds")]
    pub sample_time_ns: u64,
    /// Horizon N. Default 20.
    pub horizon: usize,
    /// Effort weight rho of (23). Default 0.01.
    pub rho: f64,
    /// Wall-clock budget of one solve (ms). Default 80 (80% of t_s).
    pub budget_ms: f64,
    /// Lockstep delay d from the sample to the plan taking effect (`delay-s`, read as ns),
    /// a whole number of ticks. Default 0 (the paper).
    #[serde(rename = "delay-s", with = "units::seconds")]
    pub delay_ns: u64,
    /// RK4 substeps of the prediction model per sample. Default 10.
    pub substeps: usize,
    /// KKT tolerance. Default 1e-6.
    pub kkt_tol: f64,
    /// Largest SQP iterations per solve. Default 30.
    pub max_iterations: usize,
    /// Lockstep only: the nominal wall cost of one SQP iteration (ms); a lockstep solve may
    /// take budget-ms / lockstep-iteration-ms iterations. Default 4 (an SQP iteration of
    /// scenario A costs ~3 ms on 2 cores: `cargo bench -p guidance --bench closed_loop`).
    pub lockstep_iteration_ms: f64,
    /// Changes of the budget during the run, in time order (for deadline tests).
    pub budget_changes: Vec<BudgetChange>,
    /// L1 weight of the terminal set's slacks (per unit of violation): the exact penalty of
    /// (28). Default 30: above scenario A's terminal multipliers (the largest, of the
    /// position's lower bound in x, is 27.6), so scenario A is the paper's problem exactly
    /// (the same plans as at 1000); a wayset whose multipliers exceed it is met with a small
    /// violation, a farther one flown toward with the least weighted violation the horizon
    /// allows. A larger weight makes the solves toward far waysets slower to converge.
    pub terminal_weight: f64,
    /// The fraction of omega^max the plans leave free (`spin-margin`), for the spin the
    /// 1 kHz loop demands between samples. Default 0.05 (716 rad/s of 754).
    pub spin_margin: f64,
    /// The farthest the NLP's target is put from a vehicle at rest (`reach-m`): a wayset
    /// farther away is aimed at through an intermediate target on the straight line, this
    /// far ahead plus `reach-per-speed-s` times the speed. Default 1.25 m (scenario A's
    /// 1 m step is within reach of the 2 s horizon).
    pub reach_m: f64,
    /// How much farther the intermediate target is put per m/s of speed (s). Default 1 s.
    pub reach_per_speed_s: f64,
    /// Time without an accepted plan (converged or degraded) after which the guidance says
    /// why on its health and marks its plans `no plan`, which the controller does not fly
    /// (it goes down its ladder: the last plan flown, shifted by time, then hold)
    /// (`no-plan-timeout-s`, read as ns). Default 1 s.
    #[serde(rename = "no-plan-timeout-s", with = "units::seconds")]
    pub no_plan_timeout_ns: u64,
    /// `[[guidance.waypoints]]`: waysets flown in order before `[wayset]`, which stays the
    /// end condition.
    pub waypoints: Vec<WaypointItem>,
    /// What solves the subproblems (`qp-solver`). Default by the method: `clarabel` for
    /// the SQP (the reference: over the Riccati interior point it ends 1 of
    /// guidance-waypoints' 217 plans degraded, Clarabel none, and a hard cold solve stalls
    /// in its line search), `riccati` for the real-time iteration (its one QP a sample,
    /// 1.3 ms against Clarabel's 5).
    pub qp_solver: Option<QpSolverKind>,
    /// How each sample is solved (`method`). Default `sqp`.
    pub method: MethodKind,
}

/// `[guidance] method`: how a sample's plan is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MethodKind {
    /// The SQP to its KKT tolerance, within the budget, from the previous plan shifted.
    Sqp,
    /// One real-time iteration: a preparation between samples (the shifted plan
    /// linearised), then at the sample one QP from the state.
    Rti,
}

/// `[guidance] qp-solver`: the SQP subproblem's solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpSolverKind {
    /// Clarabel's general sparse interior point.
    Clarabel,
    /// The guidance's own interior point in the subproblem's stage structure, its Newton
    /// systems solved by a Riccati recursion: the same subproblem's solution, about 3x
    /// faster (`cargo bench -p guidance --bench closed_loop`).
    Riccati,
}

impl GuidanceConfig {
    /// The subproblems' solver: `qp-solver`, or the method's default.
    pub fn qp_solver(&self) -> QpSolverKind {
        match (self.qp_solver, self.method) {
            (Some(k), _) => k,
            (None, MethodKind::Sqp) => QpSolverKind::Clarabel,
            (None, MethodKind::Rti) => QpSolverKind::Riccati,
        }
    }

    /// Seed 000 section 4: t_s = 0.1 s, N = 20, rho = 0.01; budget 80 ms, d = 0.
    pub const fn paper() -> Self {
        Self {
            sample_time_ns: 100_000_000,
            horizon: 20,
            rho: 0.01,
            budget_ms: 80.0,
            delay_ns: 0,
            substeps: 10,
            kkt_tol: 1e-6,
            max_iterations: 30,
            lockstep_iteration_ms: 4.0,
            budget_changes: Vec::new(),
            terminal_weight: 30.0,
            spin_margin: 0.05,
            reach_m: 1.25,
            reach_per_speed_s: 1.0,
            no_plan_timeout_ns: 1_000_000_000,
            waypoints: Vec::new(),
            qp_solver: None,
            method: MethodKind::Sqp,
        }
    }

    /// The waysets of `[[guidance.waypoints]]`, with `defaults`' half-widths where an item
    /// leaves them out.
    pub fn waypoints(&self, defaults: &Wayset) -> Vec<Waypoint> {
        let hw = |v: Option<[f64; 3]>, k: usize| {
            v.unwrap_or(std::array::from_fn(|i| defaults.half_width[3 * k + i]))
        };
        self.waypoints
            .iter()
            .map(|w| Waypoint {
                wayset: Wayset {
                    center: crate::route::cat4(
                        w.center_position_m,
                        w.center_euler_rad,
                        [0.0; 3],
                        [0.0; 3],
                    ),
                    half_width: crate::route::cat4(
                        hw(w.half_width_position_m, 0),
                        hw(w.half_width_euler_rad, 1),
                        hw(w.half_width_velocity_mps, 2),
                        hw(w.half_width_body_rates_radps, 3),
                    ),
                },
                hold_ns: w.hold_ns,
                pass: w.pass,
            })
            .collect()
    }

    /// The sampling time t_s (s).
    pub fn sample_time_s(&self) -> f64 {
        units::secs(self.sample_time_ns)
    }

    /// The sampling instant after a sample taken at `t_ns`.
    pub fn next_sample_ns(&self, t_ns: u64) -> u64 {
        (t_ns / self.sample_time_ns + 1) * self.sample_time_ns
    }

    /// The sampling instants from `next_ns` (the one due) up to a sample taken at `t_ns`
    /// that had no solve: deadlines missed, counted the same by the guidance and the
    /// launcher.
    pub fn samples_skipped(&self, next_ns: u64, t_ns: u64) -> u64 {
        t_ns.saturating_sub(next_ns) / self.sample_time_ns
    }

    /// The solve budget in force at simulated time `t_ns` (ms).
    pub fn budget_at(&self, t_ns: u64) -> f64 {
        self.budget_changes
            .iter()
            .rev()
            .find(|b| b.t_ns <= t_ns)
            .map_or(self.budget_ms, |b| b.budget_ms)
    }
}

impl Default for GuidanceConfig {
    fn default() -> Self {
        Self::paper()
    }
}
