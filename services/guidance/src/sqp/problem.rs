//! The NLP (23)-(28): its parameters, the layout of its variables, the solution a solve
//! returns, and [`Nlp`] with what a plan reads of an iterate.

use super::socp::*;
use crate::model::{ClosedLoop, Command, State};
use clarabel::algebra::CscMatrix;
use nalgebra::SMatrix;
use std::time::Duration;
use vehicle::tilt_quad::VehicleParams;
use vehicle::tilt_quad::rotor::{
    RotorSet, RotorState, Thrusts12, hover_thrusts, rotor_of, rotor_state_from_thrust,
};

/// Parameters of the guidance problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Horizon N.
    pub horizon: usize,
    /// Weight rho of the actuation effort in (23).
    pub rho: f64,
    /// KKT tolerance (max-norm).
    pub kkt_tol: f64,
    /// Largest number of SQP iterations.
    pub max_iterations: usize,
    /// L1 penalty of a terminal-set slack (per unit of violation).
    pub terminal_slack_weight: f64,
    /// The fraction of omega^max the plan leaves free: its rotor sets (27) bound the spin by
    /// (1 - margin) omega^max, for what the 1 kHz loop demands between samples.
    pub spin_margin: f64,
    /// Whether the subproblems add the translation's curvature to the Gauss-Newton Hessian.
    pub exact_curvature: bool,
    /// What solves the subproblems.
    pub qp_solver: QpSolver,
}

/// The subproblem's solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpSolver {
    /// The interior point of `riccati.rs`, in the subproblem's stage structure.
    Riccati,
    /// Clarabel's general sparse interior point.
    Clarabel,
}

impl Config {
    /// The paper's N = 20, rho = 0.01, with a 1e-6 KKT tolerance.
    pub const fn paper() -> Self {
        Self {
            horizon: 20,
            rho: 0.01,
            kkt_tol: 1e-6,
            max_iterations: 30,
            terminal_slack_weight: 30.0,
            spin_margin: 0.05,
            exact_curvature: true,
            qp_solver: QpSolver::Clarabel,
        }
    }
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// KKT residual below tolerance.
    Converged,
    /// Out of iterations; the iterate is the best found.
    MaxIterations,
    /// Out of wall-clock budget; the iterate is the best found.
    Deadline,
    /// The line search could not decrease the merit function.
    Stalled,
    /// A subproblem could not be solved.
    SubproblemFailed,
    /// One real-time iteration taken (its QP solved; the KKT residual not evaluated).
    Iterated,
}

impl Status {
    /// Name for reports.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::MaxIterations => "max-iterations",
            Self::Deadline => "deadline",
            Self::Stalled => "stalled",
            Self::SubproblemFailed => "subproblem-failed",
            Self::Iterated => "iterated",
        }
    }
}

/// What a solve may spend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Budget {
    /// Until convergence or the iteration limit.
    Unlimited,
    /// Wall-clock time (realtime mode): no iteration starts that would end past it.
    Wall(Duration),
    /// SQP iterations (lockstep mode, where a wall-clock budget would make the run depend on
    /// the machine's speed and load).
    Iterations(usize),
}

/// A point of the NLP: the flat decision vector and the fixed initial state.
#[derive(Debug, Clone)]
pub struct Iterate {
    /// x_0 (fixed, eq. 24).
    pub x0: State,
    /// The decision vector, laid out as in [`Layout`].
    pub w: Vec<f64>,
}

/// Where each variable sits in the decision vector.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    /// Horizon.
    pub n: usize,
}

impl Layout {
    /// Variables in all.
    pub fn len(&self) -> usize {
        STAGE * self.n + 12
    }
    /// Whether the layout is empty (never, for N >= 1).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    /// First index of z_j.
    pub fn z(&self, j: usize) -> usize {
        STAGE * j
    }
    /// First index of x_j, j >= 1.
    pub fn x(&self, j: usize) -> usize {
        STAGE * (j - 1) + 12
    }
    /// First index of the terminal slacks.
    pub fn st(&self) -> usize {
        STAGE * self.n
    }
}

pub(super) const STAGE: usize = 12 + 12;

/// The result of one solve.
#[derive(Debug, Clone)]
pub struct Solution {
    /// How it ended.
    pub status: Status,
    /// SQP iterations (subproblems solved).
    pub iterations: usize,
    /// KKT residual at the returned iterate (max-norm); infinite when never evaluated.
    pub kkt: f64,
    /// Largest violation of (25), (26) and of the slackened sets (27), (28).
    pub violation: f64,
    /// The objective (23) as written, without the slack penalties.
    pub cost: f64,
    /// Wall time of the solve.
    pub solve_time: Duration,
    /// Interior-point iterations of its subproblems, in all.
    pub qp_iterations: usize,
    /// The iterate returned.
    pub iterate: Iterate,
}

/// The guidance NLP of one vehicle and wayset, with its persistent subproblem solver.
pub struct Nlp {
    /// The prediction model.
    pub model: ClosedLoop,
    /// Problem parameters.
    pub cfg: Config,
    /// Variable layout.
    pub layout: Layout,
    pub(super) set: RotorSet,
    /// Hover with non-vectored rotors: the mixer's reference, nearest which it allocates.
    pub(super) z_ref: Thrusts12,
    /// The effort reference of (23): the hover allocation at the wayset's attitude (z_ref
    /// itself for a level wayset, as in the paper), so that holding the wayset costs no
    /// effort and the receding horizon does not settle short of a tilted wayset.
    pub(super) z_cost: Thrusts12,
    /// Gamma^T (Gamma Gamma^T)^-1: Gamma has full row rank.
    pub(super) gamma_pinv: SMatrix<f64, 12, 6>,
    pub(super) center: State,
    pub(super) half_width: State,
    /// The subproblem's P (diagonal) and q: (23) and the slack penalties, fixed.
    pub(super) objective: (CscMatrix<f64>, Vec<f64>),
    /// d (r, v)_{j+1} / d r_bar_j: constant, as the closed loop's translation is linear.
    pub(super) psi: SMatrix<f64, 6, 3>,
    /// Per stage j >= 1, the curvature of the Lagrangian in (alpha_j, z_j) that the
    /// subproblem's Hessian adds to (23)'s, convexified; zero until a subproblem has given
    /// multipliers.
    pub(super) curvature: Vec<SMatrix<f64, 15, 15>>,
    /// The pattern of the subproblem's P: (23)'s diagonal and a dense upper triangle per
    /// stage block (alpha_j, z_j): the position of each emitted entry in the CSC values,
    /// the column pointers and row indices.
    pub(super) p_pattern: (Vec<usize>, Vec<usize>, Vec<usize>),
    pub(super) qp: Option<Subproblem>,
    /// Interior-point iterations of the subproblems since the count was last taken.
    pub(super) qp_iterations: usize,
    /// The multipliers of the last real-time iteration's QP, for the next preparation's
    /// curvature.
    pub(super) rti_duals: Option<Vec<f64>>,
}

impl Nlp {
    /// The problem of a model, parameters and wayset (centre and half-widths of x).
    pub fn new(model: ClosedLoop, cfg: Config, center: [f64; 12], half_width: [f64; 12]) -> Self {
        let set = RotorSet::new(&VehicleParams {
            spin_max_radps: model.params.spin_max_radps * (1.0 - cfg.spin_margin),
            ..model.params
        });
        let z_ref = hover_thrusts(&model.params);
        let params = model.params;
        let gamma_pinv = vehicle::tilt_quad::rotor::gamma_pinv(&params);
        let mut nlp = Self {
            gamma_pinv,
            layout: Layout { n: cfg.horizon },
            model,
            cfg,
            set,
            z_ref,
            z_cost: effort_reference(&params, &center),
            center: State::from_column_slice(&center),
            half_width: State::from_column_slice(&half_width),
            objective: (CscMatrix::zeros((0, 0)), Vec::new()),
            psi: SMatrix::zeros(),
            curvature: vec![SMatrix::zeros(); cfg.horizon],
            p_pattern: (Vec::new(), Vec::new(), Vec::new()),
            qp: None,
            qp_iterations: 0,
            rti_duals: None,
        };
        nlp.objective = nlp.objective_data();
        let (_, _, dy) = nlp
            .model
            .step_with_jacobians(&State::zeros(), &Command::zeros());
        for (i, &row) in [0, 1, 2, 6, 7, 8].iter().enumerate() {
            for c in 0..3 {
                nlp.psi[(i, c)] = dy[(row, c)];
            }
        }
        let mut entries = Vec::new();
        nlp.emit_p(&mut entries, &mut Vec::new());
        nlp.p_pattern = csc_pattern(&entries, nlp.layout.len());
        nlp
    }

    /// Moves the terminal set (28) and the cost's centre (23) to another wayset: the
    /// subproblem keeps its structure, only q and b change.
    pub fn retarget(&mut self, center: &[f64; 12], half_width: &[f64; 12]) {
        self.center = State::from_column_slice(center);
        self.half_width = State::from_column_slice(half_width);
        self.z_cost = effort_reference(&self.model.params, center);
        self.objective = self.objective_data();
        if let Some(solver) = self.qp.as_mut().and_then(|q| q.solver.as_mut())
            && solver.update_q(&self.objective.1).is_err()
        {
            // A solver that refuses the update is rebuilt at the next solve.
            self.qp = None;
        }
    }

    /// The centre of the terminal set.
    pub fn center(&self) -> [f64; 12] {
        self.center.into()
    }

    /// The half-widths of the terminal set.
    pub fn half_width(&self) -> [f64; 12] {
        self.half_width.into()
    }

    pub(super) fn state(&self, it: &Iterate, j: usize) -> State {
        if j == 0 {
            it.x0
        } else {
            State::from_column_slice(&it.w[self.layout.x(j)..self.layout.x(j) + 12])
        }
    }

    /// y_bar_j: the command (26) assigns to z_j at x_j.
    pub(super) fn command(&self, it: &Iterate, j: usize) -> Command {
        self.model.command_for(
            &self.state(it, j),
            &(self.model.gamma * self.thrusts(&it.w, j)),
        )
    }

    pub(super) fn thrusts(&self, w: &[f64], j: usize) -> Thrusts12 {
        Thrusts12::from_column_slice(&w[self.layout.z(j)..self.layout.z(j) + 12])
    }

    /// y_bar_j of an iterate.
    pub fn plan_command(&self, it: &Iterate, j: usize) -> Command {
        self.command(it, j)
    }

    /// x_j of an iterate.
    pub fn plan_state(&self, it: &Iterate, j: usize) -> State {
        self.state(it, j)
    }

    /// The largest spin the flight law demands along the plan between its samples: each
    /// stage flown from x_j under y_bar_j in `substeps` steps of the model (10 ms for
    /// scenario A), the wrench of (29)-(30) at each allocated as the mixer's first step does
    /// (nearest z_ref, z = z_ref + Gamma^+ (u - Gamma z_ref)). What the spin margin is for:
    /// the rotor sets bound z_j at the samples only.
    pub fn intersample_peak_spin(&self, it: &Iterate) -> f64 {
        let m = &self.model;
        let fine = ClosedLoop::new(m.params, m.gains, m.ts / m.substeps as f64, 1);
        let mut peak = 0.0f64;
        for j in 0..self.layout.n {
            let y = self.command(it, j);
            let mut x = self.state(it, j);
            // From the stage's start (where the command steps) to the step before its end
            // (the next stage's start, under the next command).
            for _ in 0..m.substeps {
                let u = fine.control(&x, &y);
                let z = self.z_ref + self.gamma_pinv * (u - m.gamma * self.z_ref);
                for r in 0..4 {
                    peak = peak.max((rotor_of(&z, r).norm() / m.params.kf).sqrt());
                }
                x = fine.step(&x, &y);
            }
        }
        peak
    }

    /// The rotor states of z_j of an iterate.
    pub fn plan_rotors(&self, it: &Iterate, j: usize) -> [RotorState; 4] {
        let z = self.thrusts(&it.w, j);
        std::array::from_fn(|r| {
            rotor_state_from_thrust(&self.model.params, &rotor_of(&z, r), &RotorState::default())
        })
    }
}

/// The effort reference of a wayset centred on `center`: the hover at its attitude,
/// allocated nearest the non-vectored hover ([`vehicle::tilt_quad::rotor::hover_at`]), or
/// the non-vectored hover where the rotor limits forbid that (validation refuses such a
/// wayset; an intermediate target keeps the wayset's attitude).
pub(super) fn effort_reference(p: &VehicleParams, center: &[f64; 12]) -> Thrusts12 {
    // Level (any heading): the paper's z_ref itself, exactly.
    if center[3] == 0.0 && center[4] == 0.0 {
        return hover_thrusts(p);
    }
    vehicle::tilt_quad::rotor::hover_at(p, [center[3], center[4], center[5]])
        .unwrap_or_else(|_| hover_thrusts(p))
}
