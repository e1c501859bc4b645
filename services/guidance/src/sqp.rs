//! The receding-horizon problem (23)-(28) of seed 000 and its SQP solution.
//!
//! Multiple shooting: the decision variables of stage j are z_j and x_{j+1}; a slack per state
//! component softens the terminal wayset (28). The commands y_bar_j are eliminated with the
//! equality (26): the control law (29)-(30) is invertible in y_bar (its Jacobian there,
//! m k3 D(alpha) and k1 J, is), so (26) gives y_bar_j = y_bar(x_j, Gamma z_j) explicitly
//! (`ClosedLoop::command_for`), and (25) becomes x_{j+1} = g^d(x_j, y_bar(x_j, Gamma z_j)).
//! The problem is the same; (26) holds by construction, and each subproblem is smaller by
//! 6 variables and 6 equality rows per stage (its KKT factorisation, the bulk of a solve,
//! about a third cheaper). The cost (23) is quadratic in the variables, so each SQP
//! subproblem keeps it exactly; its Hessian adds, per stage, the curvature of the
//! translation rows of (25) weighted by their multipliers (the position command (26) is
//! bilinear in the attitude and the thrusts: `ClosedLoop::position_command_curvature`),
//! projected onto eigenvalues of at least 2 rho so the subproblem stays convex (the
//! curvature is indefinite). The attitude rows' curvature is left out. Against the
//! Gauss-Newton Hessian alone this halves the SQP iterations of the hard solves (a wayset
//! 2.7 m away in 3D: at most 11 instead of 20 per sample; scenario A's cold solve 8
//! instead of 13), whose convergence the multipliers of an out-of-reach terminal set had
//! made slow and linear. A warm solve starts from the previous solve's curvature, shifted
//! with the plan. The dynamics are linearised
//! with the exact Jacobians of [`crate::model`]; the rotor sets (27) are convex and enter
//! exactly, each as a norm cone
//! (omega^max) and half-spaces (tilts; `vehicle::tilt_quad::rotor::RotorSet`) rather than a polytope:
//! Clarabel solves second-order cones natively, so there is no approximation error to
//! report (the paper's polytope (20) would cut the half ball by 1 - cos of its facet
//! spacing). The terminal slacks are penalised linearly (an exact L1 penalty, of a weight
//! above scenario A's terminal multipliers, the largest 27.6), so a wayset out of reach yields
//! the plan of least weighted violation, and the SQP still converges to it. The rotor sets need no slack: they
//! constrain the decision variables z_j themselves, and for any z_j in them the linearised
//! (25) fixes x_{j+1}; so they can never make a subproblem infeasible, and every iterate, a
//! convex combination of points inside them, stays inside.
//!
//! Each iteration solves one sparse SOCP with Clarabel. Its structure is fixed (the pattern
//! of A, the cones, P and q never change), so the solver is built once and every iteration
//! and every sample only updates A's values and b in place. Steps are globalised by a
//! backtracking line search on the L1 merit function; convergence is declared on the KKT
//! residual of the NLP, evaluated with the subproblem's multipliers.

use crate::model::{ClosedLoop, Command, State};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{SMatrix, SVector};
use std::time::{Duration, Instant};
use vehicle::tilt_quad::VehicleParams;
use vehicle::tilt_quad::rotor::Wrench6;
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

const STAGE: usize = 12 + 12;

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
    set: RotorSet,
    /// Hover with non-vectored rotors: the mixer's reference, nearest which it allocates.
    z_ref: Thrusts12,
    /// The effort reference of (23): the hover allocation at the wayset's attitude (z_ref
    /// itself for a level wayset, as in the paper), so that holding the wayset costs no
    /// effort and the receding horizon does not settle short of a tilted wayset.
    z_cost: Thrusts12,
    /// Gamma^T (Gamma Gamma^T)^-1: Gamma has full row rank.
    gamma_pinv: SMatrix<f64, 12, 6>,
    center: State,
    half_width: State,
    /// The subproblem's P (diagonal) and q: (23) and the slack penalties, fixed.
    objective: (CscMatrix<f64>, Vec<f64>),
    /// d (r, v)_{j+1} / d r_bar_j: constant, as the closed loop's translation is linear.
    psi: SMatrix<f64, 6, 3>,
    /// Per stage j >= 1, the curvature of the Lagrangian in (alpha_j, z_j) that the
    /// subproblem's Hessian adds to (23)'s, convexified; zero until a subproblem has given
    /// multipliers.
    curvature: Vec<SMatrix<f64, 15, 15>>,
    /// The pattern of the subproblem's P: (23)'s diagonal and a dense upper triangle per
    /// stage block (alpha_j, z_j): the position of each emitted entry in the CSC values,
    /// the column pointers and row indices.
    p_pattern: (Vec<usize>, Vec<usize>, Vec<usize>),
    qp: Option<Subproblem>,
}

struct Subproblem {
    solver: DefaultSolver<f64>,
    /// (row, column) of each emitted A entry, in emission order.
    entries: Vec<(usize, usize)>,

    /// Position of each emitted A entry in the CSC value array.
    perm: Vec<usize>,
    nzval: Vec<f64>,
    rows: usize,
    eq_rows: usize,
}

/// Emits A's entries in one fixed order: first to record the pattern, then every iteration
/// to fill the values, so the two can never disagree.
struct Emitter<'a> {
    entries: Option<&'a mut Vec<(usize, usize)>>,
    values: &'a mut Vec<f64>,
}

impl Emitter<'_> {
    fn put(&mut self, row: usize, col: usize, v: f64) {
        if let Some(e) = self.entries.as_deref_mut() {
            e.push((row, col));
        }
        self.values.push(v);
    }
}

/// Structural non-zeros of the Jacobians of x_{j+1} = g^d(x_j, y_bar(x_j, Gamma z_j)): the
/// closed loop's translation is linear and decoupled per axis, and y_bar's position part
/// depends on r, v of its axis and on alpha (through D^T), so a translation row of axis a
/// depends on r_a, v_a and alpha; the attitude (alpha, omega) on itself only. Entries outside
/// are exactly zero, so they are left out of A, which keeps the subproblem's KKT system
/// sparse.
fn group_of(state_index: usize) -> usize {
    // 0, 1, 2: the translation axes; 3: the attitude.
    match state_index {
        0..=2 => state_index,
        6..=8 => state_index - 6,
        _ => 3,
    }
}

fn dyn_state_nz(i: usize, c: usize) -> bool {
    group_of(i) == group_of(c) || (group_of(i) < 3 && (3..6).contains(&c))
}

/// Whether thrust column c reaches state row i: translation rows through the force rows of
/// Gamma, attitude rows through its torque rows.
fn dyn_thrust_nz(gamma: &vehicle::tilt_quad::rotor::Gamma, i: usize, c: usize) -> bool {
    let rows = if group_of(i) < 3 { 0..3 } else { 3..6 };
    rows.into_iter().any(|k| gamma[(k, c)] != 0.0)
}

/// Linearisation of the constraints at one iterate: per stage x_{j+1} predicted from
/// (x_j, z_j), d/dx_j and d/dz_j; and |c|_1, |c|_inf of (25) there.
struct Linearisation {
    dyn_: Vec<(State, SMatrix<f64, 12, 12>, SMatrix<f64, 12, 12>)>,
    violation: (f64, f64),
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
        if let Some(qp) = self.qp.as_mut()
            && qp.solver.update_q(&self.objective.1).is_err()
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

    /// The gradient of the subproblem's objective, P w + q, at `w`.
    fn objective_gradient(&self, w: &[f64]) -> Vec<f64> {
        let (p, q) = &self.objective;
        w.iter()
            .zip(&p.nzval)
            .zip(q)
            .map(|((w, p), q)| p * w + q)
            .collect()
    }

    fn state(&self, it: &Iterate, j: usize) -> State {
        if j == 0 {
            it.x0
        } else {
            State::from_column_slice(&it.w[self.layout.x(j)..self.layout.x(j) + 12])
        }
    }

    /// y_bar_j: the command (26) assigns to z_j at x_j.
    fn command(&self, it: &Iterate, j: usize) -> Command {
        self.model.command_for(
            &self.state(it, j),
            &(self.model.gamma * self.thrusts(&it.w, j)),
        )
    }

    fn thrusts(&self, w: &[f64], j: usize) -> Thrusts12 {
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

    /// A cold start from x_0: a feasible rollout that brakes to a hold of the current
    /// position and heading, level: at each stage the thrusts that command gives by (26)
    /// (the allocation nearest z_ref), or where those leave the rotor sets (a start in
    /// motion, far from the hold), the farthest point from z_ref toward them that stays
    /// inside (the sets are convex and hold z_ref); states simulated forward; the terminal
    /// slacks take what the wayset misses. Every stage meets (25) and (27) exactly.
    pub fn cold_start(&self, x0: &State) -> Iterate {
        let l = self.layout;
        let mut w = vec![0.0; l.len()];
        let hold = Command::from_column_slice(&[x0[0], x0[1], x0[2], 0.0, 0.0, x0[5]]);
        let mut x = *x0;
        for j in 0..l.n {
            let z = self.toward_inside(&x, &hold);
            w[l.z(j)..l.z(j) + 12].copy_from_slice(z.as_slice());
            x = self.model.thrust_step(&x, &z);
            w[l.x(j + 1)..l.x(j + 1) + 12].copy_from_slice(x.as_slice());
        }
        let mut it = Iterate { x0: *x0, w };
        self.fit_slacks(&mut it);
        it
    }

    /// The allocation nearest z_ref of command `y` at state `x` when it lies inside the
    /// rotor sets; otherwise the point z_ref + s (z - z_ref) with the largest s in [0, 1]
    /// inside them (bisection, to 2^-30).
    fn toward_inside(&self, x: &State, y: &Command) -> Thrusts12 {
        let u = self.model.control(x, y);
        let z = self.z_ref + self.gamma_pinv * (u - self.model.gamma * self.z_ref);
        let inside = |z: &Thrusts12| (0..4).all(|r| self.set.violation(&rotor_of(z, r)) == 0.0);
        if inside(&z) || !z.iter().all(|v| v.is_finite()) {
            return if inside(&z) { z } else { self.z_ref };
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..30 {
            let mid = 0.5 * (lo + hi);
            if inside(&(self.z_ref + (z - self.z_ref) * mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        self.z_ref + (z - self.z_ref) * lo
    }

    /// The thrusts nearest the effort reference that meet (26) for command `y` at state `x`,
    /// z = z_cost + Gamma^+ (h(x, y) - Gamma z_cost) (the minimiser of their cost term), when
    /// they lie inside the rotor sets (z carries no slack).
    fn allocation_nearest_ref(&self, x: &State, y: &Command) -> Option<Thrusts12> {
        let u = self.model.control(x, y);
        let z = self.z_cost + self.gamma_pinv * (u - self.model.gamma * self.z_cost);
        (0..4)
            .all(|r| self.set.violation(&rotor_of(&z, r)) == 0.0)
            .then_some(z)
    }

    /// The previous solution shifted by one sample, from the new x_0: stage j takes stage
    /// j + 1; the last stage repeats its command y_bar, its state simulated forward.
    pub fn shifted(&self, prev: &Iterate, x0: &State) -> Iterate {
        let l = self.layout;
        let last = l.n - 1;
        let y = self.command(prev, last);
        let mut w = prev.w.clone();
        w.copy_within(STAGE..STAGE * l.n, 0);
        let mut it = Iterate { x0: *x0, w };
        let x_last = self.state(&it, last);
        // The last stage's thrusts give that command at its new state by (26), or else it
        // keeps its thrusts.
        if let Some(z) = self.allocation_nearest_ref(&x_last, &y) {
            it.w[l.z(last)..l.z(last) + 12].copy_from_slice(z.as_slice());
        }
        let x_next = self.model.thrust_step(&x_last, &self.thrusts(&it.w, last));
        it.w[l.x(l.n)..l.x(l.n) + 12].copy_from_slice(x_next.as_slice());
        self.fit_slacks(&mut it);
        it
    }

    /// A plan of the same instant from a new x_0 (a plan solved before the start from the
    /// scenario's initial state, used at the first sample): the thrusts kept, the states
    /// rolled out from the new x_0, so (25) holds and the rotor sets are untouched.
    pub fn rebased(&self, prev: &Iterate, x0: &State) -> Iterate {
        self.rolled_out(&Iterate {
            x0: *x0,
            w: prev.w.clone(),
        })
    }

    /// The states rolled out from x_0 under the thrusts of `it`: (25) met exactly, the
    /// rotor sets untouched. Used as the second-order correction of a full step, whose move
    /// is of the order of the linearisation error, so a step near a solution keeps its fast
    /// convergence.
    fn rolled_out(&self, it: &Iterate) -> Iterate {
        let l = self.layout;
        let mut it = it.clone();
        let mut x = it.x0;
        for j in 0..l.n {
            x = self.model.thrust_step(&x, &self.thrusts(&it.w, j));
            it.w[l.x(j + 1)..l.x(j + 1) + 12].copy_from_slice(x.as_slice());
        }
        self.fit_slacks(&mut it);
        it
    }

    /// Sets the terminal slacks to the smallest values that make the iterate feasible for the
    /// slackened wayset.
    fn fit_slacks(&self, it: &mut Iterate) {
        let l = self.layout;
        let xn = self.state(it, l.n);
        for i in 0..12 {
            it.w[l.st() + i] = ((xn[i] - self.center[i]).abs() - self.half_width[i]).max(0.0);
        }
    }

    /// The objective (23) as written.
    pub fn objective(&self, it: &Iterate) -> f64 {
        let l = self.layout;
        (0..l.n)
            .map(|j| {
                (self.state(it, j + 1) - self.center).norm_squared()
                    + self.cfg.rho * (self.thrusts(&it.w, j) - self.z_cost).norm_squared()
            })
            .sum()
    }

    /// (23) plus the slack penalties: the subproblem's objective.
    fn penalised(&self, it: &Iterate) -> f64 {
        let l = self.layout;
        let terminal: f64 = it.w[l.st()..l.st() + 12].iter().sum();
        self.objective(it) + self.cfg.terminal_slack_weight * terminal
    }

    /// |c|_1 and |c|_inf of the nonlinear equalities (25).
    fn equality_violation(&self, it: &Iterate) -> (f64, f64) {
        let (mut l1, mut linf) = (0.0f64, 0.0f64);
        for j in 0..self.layout.n {
            let x = self.state(it, j);
            let d = self.state(it, j + 1) - self.model.thrust_step(&x, &self.thrusts(&it.w, j));
            for v in d.iter() {
                l1 += v.abs();
                linf = linf.max(v.abs());
            }
        }
        (l1, linf)
    }

    /// |h(x_j, y_bar_j) - Gamma z_j|_inf over the stages: (26), which holds by construction
    /// (y_bar_j is solved from it) unless an attitude command lies more than pi from the
    /// attitude, where `wrap_angle` in (29) folds it. Reported, never assumed.
    fn allocation_violation(&self, it: &Iterate) -> f64 {
        (0..self.layout.n)
            .map(|j| {
                let (x, u): (State, Wrench6) =
                    (self.state(it, j), self.model.gamma * self.thrusts(&it.w, j));
                (self.model.control(&x, &self.model.command_for(&x, &u)) - u).amax()
            })
            .fold(0.0, f64::max)
    }

    /// Whether an iterate may be flown: finite, (25)-(26) met to 1e-3 and every rotor set
    /// (27) to 1e-3 N. The terminal set (28) is not required: a plan that cannot reach the
    /// wayset within the horizon still steers toward it.
    pub fn acceptable(&self, it: &Iterate) -> bool {
        let l = self.layout;
        if !it.w.iter().all(|v| v.is_finite()) {
            return false;
        }
        let rotors_ok = (0..l.n).all(|j| {
            let z = self.thrusts(&it.w, j);
            (0..4).all(|r| self.set.violation(&rotor_of(&z, r)) <= 1e-3)
        });
        rotors_ok && self.equality_violation(it).1 <= 1e-3 && self.allocation_violation(it) <= 1e-3
    }

    /// Largest violation of every constraint of (24)-(28), the slacks not counted: what the
    /// plan misses of the paper's problem.
    pub fn violation(&self, it: &Iterate) -> f64 {
        let l = self.layout;
        let mut v = self
            .equality_violation(it)
            .1
            .max(self.allocation_violation(it));
        for j in 0..l.n {
            let z = self.thrusts(&it.w, j);
            for r in 0..4 {
                v = v.max(self.set.violation(&rotor_of(&z, r)));
            }
        }
        let xn = self.state(it, l.n);
        for i in 0..12 {
            v = v.max((xn[i] - self.center[i]).abs() - self.half_width[i]);
        }
        v
    }

    fn linearise(&self, it: &Iterate) -> Linearisation {
        let dyn_: Vec<_> = (0..self.layout.n)
            .map(|j| {
                self.model
                    .thrust_step_with_jacobians(&self.state(it, j), &self.thrusts(&it.w, j))
            })
            .collect();
        let (mut l1, mut linf) = (0.0f64, 0.0f64);
        for (j, d) in dyn_.iter().enumerate() {
            for v in (self.state(it, j + 1) - d.0).iter() {
                l1 += v.abs();
                linf = linf.max(v.abs());
            }
        }
        Linearisation {
            dyn_,
            violation: (l1, linf),
        }
    }

    /// Emits A (in `Ax + s = b`) and fills b, for the linearisation at `it`.
    fn emit(
        &self,
        it: &Iterate,
        lin: &Linearisation,
        e: &mut Emitter,
        b: &mut Vec<f64>,
    ) -> (usize, Vec<SupportedConeT<f64>>) {
        let l = self.layout;
        let g = &self.model.gamma;
        b.clear();
        let mut row = 0;
        // (25) with (26) eliminated, linearised: ZeroCone.
        for j in 0..l.n {
            let (xd, a, bm) = &lin.dyn_[j];
            let x = self.state(it, j);
            let z = self.thrusts(&it.w, j);
            let rhs = xd - a * x - bm * z;
            for i in 0..12 {
                e.put(row + i, l.x(j + 1) + i, 1.0);
                if j > 0 {
                    for c in (0..12).filter(|&c| dyn_state_nz(i, c)) {
                        e.put(row + i, l.x(j) + c, -a[(i, c)]);
                    }
                }
                for c in (0..12).filter(|&c| dyn_thrust_nz(g, i, c)) {
                    e.put(row + i, l.z(j) + c, -bm[(i, c)]);
                }
                b.push(rhs[i] + if j == 0 { (a * x)[i] } else { 0.0 });
            }
            row += 12;
        }
        let eq_rows = row;
        // Rotor half-spaces, terminal box with its slacks.
        for j in 0..l.n {
            for r in 0..4 {
                for h in &self.set.half_spaces {
                    for d in 0..3 {
                        e.put(row, l.z(j) + 3 * r + d, h.a[d]);
                    }
                    b.push(h.b);
                    row += 1;
                }
            }
        }
        for i in 0..12 {
            e.put(row, l.x(l.n) + i, 1.0);
            e.put(row, l.st() + i, -1.0);
            b.push(self.center[i] + self.half_width[i]);
            row += 1;
            e.put(row, l.x(l.n) + i, -1.0);
            e.put(row, l.st() + i, -1.0);
            b.push(-self.center[i] + self.half_width[i]);
            row += 1;
            e.put(row, l.st() + i, -1.0);
            b.push(0.0);
            row += 1;
        }
        let nonneg = row - eq_rows;
        // |z_jr| <= f_max: (f_max, z) in the second-order cone.
        for j in 0..l.n {
            for r in 0..4 {
                b.push(self.set.thrust_max_n);
                for d in 0..3 {
                    e.put(row + 1 + d, l.z(j) + 3 * r + d, -1.0);
                    b.push(0.0);
                }
                row += 4;
            }
        }
        let mut cones = vec![
            SupportedConeT::ZeroConeT(eq_rows),
            SupportedConeT::NonnegativeConeT(nonneg),
        ];
        cones.extend(std::iter::repeat_n(
            SupportedConeT::SecondOrderConeT(4),
            4 * l.n,
        ));
        (row, cones)
    }

    /// The variables of stage block j >= 1: alpha_j, then z_j (in increasing order).
    fn block(&self, j: usize) -> [usize; 15] {
        let l = self.layout;
        std::array::from_fn(|k| {
            if k < 3 {
                l.x(j) + 3 + k
            } else {
                l.z(j) + k - 3
            }
        })
    }

    /// Emits the subproblem's P in one fixed order (its pattern, and its values with the
    /// current curvature): every diagonal entry, then each stage block's upper triangle.
    fn emit_p(&self, entries: &mut Vec<(usize, usize)>, values: &mut Vec<f64>) {
        let n = self.layout.len();
        let gn = &self.objective.0.nzval;
        let mut diag = gn.clone();
        for j in 1..self.layout.n {
            for (a, &v) in self.block(j).iter().enumerate() {
                diag[v] += self.curvature[j][(a, a)];
            }
        }
        for (c, d) in diag.iter().enumerate().take(n) {
            entries.push((c, c));
            values.push(*d);
        }
        for j in 1..self.layout.n {
            let idx = self.block(j);
            for a in 0..15 {
                for b in a + 1..15 {
                    entries.push((idx[a], idx[b]));
                    values.push(self.curvature[j][(a, b)]);
                }
            }
        }
    }

    /// The subproblem's P values (CSC order) and q at iterate `w`: (23) plus
    /// 1/2 (w - w_k)^T C (w - w_k), C the convexified curvature.
    fn qp_objective(&self, w: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (perm, _, _) = &self.p_pattern;
        let mut values = Vec::new();
        self.emit_p(&mut Vec::new(), &mut values);
        let mut nzval = vec![0.0; values.len()];
        for (k, v) in values.iter().enumerate() {
            nzval[perm[k]] = *v;
        }
        let mut q = self.objective.1.clone();
        for j in 1..self.layout.n {
            let idx = self.block(j);
            let wk = SVector::<f64, 15>::from_fn(|a, _| w[idx[a]]);
            let cw = self.curvature[j] * wk;
            for a in 0..15 {
                q[idx[a]] -= cw[a];
            }
        }
        (nzval, q)
    }

    /// The curvature of the Lagrangian at `it` with the multipliers `duals` of the
    /// dynamics rows: per stage, minus that of mu . r_bar_j (mu = Psi^T lambda of the
    /// translation rows; [`ClosedLoop::position_command_curvature`]), added to (23)'s
    /// Hessian block and projected onto matrices with eigenvalues of at least 2 rho, so the
    /// subproblem stays strictly convex. The attitude rows' curvature (through M(alpha)) is
    /// left out.
    fn update_curvature(&mut self, it: &Iterate, duals: &[f64]) {
        let f = self.model.gamma.fixed_rows::<3>(0).into_owned();
        let gn = SVector::<f64, 15>::from_fn(|a, _| if a < 3 { 2.0 } else { 2.0 * self.cfg.rho });
        let floor = 2.0 * self.cfg.rho;
        for j in 1..self.layout.n {
            let lam = SVector::<f64, 6>::from_fn(|i, _| duals[12 * j + [0, 1, 2, 6, 7, 8][i]]);
            let mu = self.psi.transpose() * lam;
            let x = self.state(it, j);
            let alpha = nalgebra::Vector3::new(x[3], x[4], x[5]);
            let b = f * self.thrusts(&it.w, j);
            let (aa, ab) = self.model.position_command_curvature(&alpha, &b, &mu);
            let az = ab * f;
            let mut m = SMatrix::<f64, 15, 15>::from_diagonal(&gn);
            for a in 0..3 {
                for c in 0..3 {
                    m[(a, c)] -= aa[(a, c)];
                }
                for k in 0..12 {
                    m[(a, 3 + k)] -= az[(a, k)];
                    m[(3 + k, a)] -= az[(a, k)];
                }
            }
            let mut e = m.symmetric_eigen();
            e.eigenvalues.apply(|v| *v = v.max(floor));
            let clipped = e.recompose();
            self.curvature[j] = clipped - SMatrix::<f64, 15, 15>::from_diagonal(&gn);
        }
    }

    /// Forgets the curvature: the next subproblem is Gauss-Newton's (a cold start).
    pub fn reset_curvature(&mut self) {
        for c in &mut self.curvature {
            *c = SMatrix::zeros();
        }
    }

    /// Shifts the curvature by one stage with the plan ([`Self::shifted`]): stage j takes
    /// stage j + 1's, the last keeps its own. The first subproblem of a warm solve then has
    /// the Hessian the last one of the previous solve had, where the two plans overlap.
    pub fn shift_curvature(&mut self) {
        let n = self.layout.n;
        for j in 1..n.saturating_sub(1) {
            self.curvature[j] = self.curvature[j + 1];
        }
    }

    /// P (diagonal) and q of the subproblem: (23) and the slack penalties, exactly.
    fn objective_data(&self) -> (CscMatrix<f64>, Vec<f64>) {
        let l = self.layout;
        let n = l.len();
        let mut diag = vec![0.0; n];
        let mut q = vec![0.0; n];
        for j in 0..l.n {
            for i in 0..12 {
                diag[l.x(j + 1) + i] = 2.0;
                q[l.x(j + 1) + i] = -2.0 * self.center[i];
                diag[l.z(j) + i] = 2.0 * self.cfg.rho;
                q[l.z(j) + i] = -2.0 * self.cfg.rho * self.z_cost[i];
            }
        }
        for i in 0..12 {
            q[l.st() + i] = self.cfg.terminal_slack_weight;
        }
        let colptr: Vec<usize> = (0..=n).collect();
        (CscMatrix::new(n, n, colptr, (0..n).collect(), diag), q)
    }

    /// A's values (in emission order) and b at the linearisation of `it`.
    fn subproblem_data(&self, it: &Iterate, lin: &Linearisation) -> (Vec<f64>, Vec<f64>) {
        let mut values = Vec::new();
        let mut b = Vec::new();
        let mut e = Emitter {
            entries: None,
            values: &mut values,
        };
        self.emit(it, lin, &mut e, &mut b);
        (values, b)
    }

    /// Builds (first call) or updates the subproblem at `it` and solves it: the new point
    /// and the multipliers. `data` is [`Self::subproblem_data`] at `it`.
    fn solve_subproblem(
        &mut self,
        it: &Iterate,
        lin: &Linearisation,
        data: (Vec<f64>, Vec<f64>),
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let (values, b) = data;
        if self.qp.is_none() {
            let mut entries = Vec::new();
            let mut values = Vec::new();
            let mut b = Vec::new();
            let (rows, cones) = {
                let mut e = Emitter {
                    entries: Some(&mut entries),
                    values: &mut values,
                };
                self.emit(it, lin, &mut e, &mut b)
            };
            let n = self.layout.len();
            let (perm, colptr, rowval) = csc_pattern(&entries, n);
            let mut nzval = vec![0.0; values.len()];
            for (k, v) in values.iter().enumerate() {
                nzval[perm[k]] = *v;
            }
            let a = CscMatrix::new(rows, n, colptr, rowval, nzval.clone());
            let (p_values, q) = self.qp_objective(&it.w);
            let (_, p_colptr, p_rowval) = &self.p_pattern;
            let p = &CscMatrix::new(n, n, p_colptr.clone(), p_rowval.clone(), p_values);
            let q = &q;
            // Iterative refinement off: it doubled the cost of each interior-point iteration
            // (a residual product and a second triangular solve per right-hand side) and
            // changed neither the subproblem iterations nor the SQP's convergence, which is
            // judged on the NLP's own KKT residual, computed apart from the subproblem.
            let settings = DefaultSettings::<f64> {
                verbose: false,
                max_iter: 100,
                presolve_enable: false,
                input_sparse_dropzeros: false,
                iterative_refinement_enable: false,
                ..DefaultSettings::default()
            };
            let eq_rows = match cones[0] {
                SupportedConeT::ZeroConeT(m) => m,
                _ => 0,
            };
            let solver = DefaultSolver::new(p, q, &a, &b, &cones, settings).ok()?;
            self.qp = Some(Subproblem {
                solver,
                entries,
                perm,
                nzval,
                rows,
                eq_rows,
            });
        } else {
            let qp = self.qp.as_mut()?;
            for (k, v) in values.iter().enumerate() {
                qp.nzval[qp.perm[k]] = *v;
            }
            qp.solver.update_A(&qp.nzval).ok()?;
            qp.solver.update_b(&b).ok()?;
            let (p_values, q) = self.qp_objective(&it.w);
            let qp = self.qp.as_mut()?;
            qp.solver.update_P(&p_values).ok()?;
            qp.solver.update_q(&q).ok()?;
        }
        let qp = self.qp.as_mut()?;
        debug_assert_eq!(b.len(), qp.rows);
        qp.solver.solve();
        match qp.solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let x = qp.solver.solution.x.clone();
                let z = qp.solver.solution.z.clone();
                (x.iter().chain(z.iter()).all(|v| v.is_finite())).then_some((x, z))
            }
            _ => None,
        }
    }

    /// The KKT residual (max-norm) of the NLP at `it` with multipliers `duals`: stationarity
    /// of the Lagrangian, with the constraints linearised at `it` itself, and the violation
    /// of (25)-(26). (The sets (27)-(28) hold by construction: each iterate is a convex
    /// combination of points inside them, and the subproblem's complementarity is Clarabel's.)
    fn kkt_residual(
        &self,
        it: &Iterate,
        lin: &Linearisation,
        values: &[f64],
        duals: &[f64],
    ) -> f64 {
        let Some(qp) = self.qp.as_ref() else {
            return f64::INFINITY;
        };
        let mut grad = self.objective_gradient(&it.w);
        for (k, &(r, c)) in qp.entries.iter().enumerate() {
            grad[c] += values[k] * duals[r];
        }
        let stat = grad.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        stat.max(lin.violation.1)
    }

    /// Solves from `start` within `budget`.
    pub fn solve(&mut self, start: Iterate, budget: Budget) -> Solution {
        let t0 = Instant::now();
        let mut it = start;
        let mut duals: Option<Vec<f64>> = None;
        let mut mu = 10.0f64;
        let mut status = Status::MaxIterations;
        let mut iterations = 0;
        let mut kkt = f64::INFINITY;
        let mut slowest = Duration::ZERO;
        for _ in 0..=self.cfg.max_iterations {
            let lin = self.linearise(&it);
            let data = self.subproblem_data(&it, &lin);
            if let Some(d) = &duals {
                kkt = self.kkt_residual(&it, &lin, &data.0, d);
                if kkt <= self.cfg.kkt_tol {
                    status = Status::Converged;
                    break;
                }
            }
            if iterations == self.cfg.max_iterations {
                break;
            }
            // Stop before an iteration that would not end within the budget, judging by the
            // slowest iteration so far, so the plan is published in time.
            let out_of_budget = match budget {
                Budget::Unlimited => false,
                Budget::Wall(b) => t0.elapsed() + slowest >= b,
                Budget::Iterations(n) => iterations >= n,
            };
            if out_of_budget {
                status = Status::Deadline;
                break;
            }
            let t_iter = Instant::now();
            let Some((w_qp, z)) = self.solve_subproblem(&it, &lin, data) else {
                status = Status::SubproblemFailed;
                break;
            };
            iterations += 1;
            let eq_rows = self.qp.as_ref().map_or(0, |q| q.eq_rows);
            let lam = z[..eq_rows].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            mu = mu.max(1.1 * lam + 1.0);
            // Backtracking on the L1 merit phi = f + mu |c|_1. The subproblem's step satisfies
            // the linearised equalities, so the directional derivative is at most
            // grad f . d - mu |c|_1.
            let merit =
                |nlp: &Nlp, p: &Iterate| nlp.penalised(p) + mu * nlp.equality_violation(p).0;
            let phi0 = self.penalised(&it) + mu * lin.violation.0;
            let grad = self.objective_gradient(&it.w);
            let slope: f64 = (0..it.w.len())
                .map(|i| grad[i] * (w_qp[i] - it.w[i]))
                .sum::<f64>()
                - mu * lin.violation.0;
            let mut alpha = 1.0;
            let mut accepted = None;
            // A step below rounding (from a KKT point, the subproblem returns it) moves
            // nothing the merit could judge: taken as it is, the KKT test above decides.
            let step =
                it.w.iter()
                    .zip(&w_qp)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs() / (1.0 + a.abs())));
            if step <= 1e-9 {
                accepted = Some(Iterate {
                    x0: it.x0,
                    w: w_qp.clone(),
                });
            }
            while accepted.is_none() && alpha >= 1.0 / 256.0 {
                let w: Vec<f64> =
                    it.w.iter()
                        .zip(&w_qp)
                        .map(|(a, b)| a + alpha * (b - a))
                        .collect();
                let trial = Iterate { x0: it.x0, w };
                // Armijo, with room for the merit's rounding (a step near a solution
                // changes it by less than its last digits can tell).
                let sufficient = phi0 + 1e-4 * alpha * slope.min(0.0) + 1e-12 * (1.0 + phi0.abs());
                if merit(self, &trial) <= sufficient {
                    accepted = Some(trial);
                    break;
                }
                // A full step the merit refuses only for its second-order constraint error
                // (the Maratos effect, which would stall the SQP near a solution): correct it
                // onto the equalities and try again before backtracking.
                if alpha == 1.0 {
                    let corrected = self.rolled_out(&trial);
                    if merit(self, &corrected) <= sufficient {
                        accepted = Some(corrected);
                        break;
                    }
                }
                alpha *= 0.5;
            }
            slowest = slowest.max(t_iter.elapsed());
            match accepted {
                Some(trial) => {
                    it = trial;
                    if self.cfg.exact_curvature {
                        self.update_curvature(&it, &z);
                    }
                    duals = Some(z);
                }
                None => {
                    duals = Some(z);
                    status = Status::Stalled;
                    break;
                }
            }
        }
        if kkt.is_infinite()
            && let Some(d) = &duals
        {
            let lin = self.linearise(&it);
            let data = self.subproblem_data(&it, &lin);
            kkt = self.kkt_residual(&it, &lin, &data.0, d);
        }
        Solution {
            status,
            iterations,
            kkt,
            violation: self.violation(&it),
            cost: self.objective(&it),
            solve_time: t0.elapsed(),
            iterate: it,
        }
    }
}

/// The effort reference of a wayset centred on `center`: the hover at its attitude,
/// allocated nearest the non-vectored hover ([`vehicle::tilt_quad::rotor::hover_at`]), or
/// the non-vectored hover where the rotor limits forbid that (validation refuses such a
/// wayset; an intermediate target keeps the wayset's attitude).
fn effort_reference(p: &VehicleParams, center: &[f64; 12]) -> Thrusts12 {
    // Level (any heading): the paper's z_ref itself, exactly.
    if center[3] == 0.0 && center[4] == 0.0 {
        return hover_thrusts(p);
    }
    vehicle::tilt_quad::rotor::hover_at(p, [center[3], center[4], center[5]])
        .unwrap_or_else(|_| hover_thrusts(p))
}

/// The CSC pattern of entries given in emission order: for each entry its position in the
/// value array, and the column pointers and row indices.
fn csc_pattern(entries: &[(usize, usize)], ncols: usize) -> (Vec<usize>, Vec<usize>, Vec<usize>) {
    let mut order: Vec<usize> = (0..entries.len()).collect();
    order.sort_by_key(|&k| (entries[k].1, entries[k].0));
    let mut perm = vec![0; entries.len()];
    let mut rowval = Vec::with_capacity(entries.len());
    let mut colptr = vec![0; ncols + 1];
    for (pos, &k) in order.iter().enumerate() {
        perm[k] = pos;
        rowval.push(entries[k].0);
        colptr[entries[k].1 + 1] += 1;
    }
    for c in 0..ncols {
        colptr[c + 1] += colptr[c];
    }
    (perm, colptr, rowval)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use vehicle::tilt_quad::Gains;

    pub(crate) fn paper_nlp() -> Nlp {
        let model = ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10);
        let mut center = [0.0; 12];
        center[0] = 1.0;
        center[2] = 1.0;
        let hw = [
            0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
        ];
        Nlp::new(model, Config::paper(), center, hw)
    }

    pub(crate) fn x0() -> State {
        State::from_column_slice(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    }

    /// The entries left out of A as structural zeros are zero, at any state and thrusts.
    #[test]
    fn structural_zeros_are_zero() {
        let nlp = paper_nlp();
        let x = State::from_column_slice(&[
            0.3, -0.2, 1.1, 0.2, -0.3, 0.4, 0.5, -0.1, 0.2, 0.3, -0.4, 0.2,
        ]);
        let z = nlp.z_ref
            + Thrusts12::from_column_slice(&[
                0.3, -0.2, 0.5, 0.1, 0.4, -0.3, -0.2, 0.1, 0.2, 0.6, -0.5, 0.1,
            ]);
        let (_, a, b) = nlp.model.thrust_step_with_jacobians(&x, &z);
        let mut kept = 0;
        for i in 0..12 {
            for c in 0..12 {
                assert!(
                    dyn_state_nz(i, c) || a[(i, c)].abs() < 1e-14,
                    "A[{i},{c}] = {}",
                    a[(i, c)]
                );
                assert!(
                    dyn_thrust_nz(&nlp.model.gamma, i, c) || b[(i, c)].abs() < 1e-14,
                    "B[{i},{c}] = {}",
                    b[(i, c)]
                );
                kept += usize::from(dyn_state_nz(i, c));
            }
        }
        // The pattern does leave entries out.
        assert!(kept < 144);
    }

    #[test]
    fn cold_solve_of_scenario_a_converges_and_meets_the_constraints() {
        let mut nlp = paper_nlp();
        let start = nlp.cold_start(&x0());
        let sol = nlp.solve(start, Budget::Unlimited);
        eprintln!(
            "status {:?} iterations {} kkt {:.2e} violation {:.2e} cost {:.4} time {:?}",
            sol.status, sol.iterations, sol.kkt, sol.violation, sol.cost, sol.solve_time
        );
        assert_eq!(sol.status, Status::Converged);
        assert!(sol.kkt <= 1e-6);
        assert!(sol.violation <= 1e-6, "{}", sol.violation);
        // (25)-(28) checked independently of the NLP's own residuals: the plan re-simulated
        // with the model, h of (29)-(30) against Gamma z, the rotor bounds from the recovered
        // actuator states, the final state against the wayset.
        let it = &sol.iterate;
        let mut x = x0();
        for j in 0..nlp.layout.n {
            let y = nlp.plan_command(it, j);
            let u = nlp.model.control(&x, &y);
            let z = Thrusts12::from_column_slice(&it.w[nlp.layout.z(j)..nlp.layout.z(j) + 12]);
            assert!((u - nlp.model.gamma * z).norm() < 1e-6, "(26) at stage {j}");
            x = nlp.model.step(&x, &y);
            assert!(
                (x - nlp.plan_state(it, j + 1)).norm() < 1e-6,
                "(25) at stage {j}"
            );
            for r in nlp.plan_rotors(it, j) {
                assert!(
                    vehicle::tilt_quad::rotor::within_bounds(&nlp.model.params, &r, 1e-6),
                    "(27) at stage {j}: {r:?}"
                );
            }
        }
        let hw = [
            0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
        ];
        let w = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for i in 0..12 {
            assert!(
                (x[i] - w[i]).abs() <= hw[i] + 1e-6,
                "(28): x_N[{i}] = {}",
                x[i]
            );
        }
    }

    /// A converged plan is a fixed point of the SQP: restarted from it, the solver stops at
    /// once, with the same cost.
    #[test]
    fn warm_start_from_the_solution_converges_at_once() {
        let mut nlp = paper_nlp();
        let sol = nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited);
        assert_eq!(sol.status, Status::Converged);
        // Solving again from the solution itself: already a KKT point.
        let again = nlp.solve(sol.iterate.clone(), Budget::Unlimited);
        assert_eq!(again.status, Status::Converged);
        assert!(
            again.iterations <= 1,
            "{} iterations from a KKT point",
            again.iterations
        );
        assert!((again.cost - sol.cost).abs() < 1e-6);
    }

    /// From a start at 3 m/s sideways the cold start is a feasible rollout that brakes:
    /// (25) and the rotor sets hold exactly at every stage, the first thrusts are not the
    /// hover's, the speed falls; and the first solve from it converges.
    #[test]
    fn a_cold_start_in_motion_is_a_feasible_braking_rollout() {
        let mut nlp = paper_nlp();
        let mut x = x0();
        x[7] = 3.0;
        let start = nlp.cold_start(&x);
        assert!(nlp.acceptable(&start));
        assert!(nlp.equality_violation(&start).1 < 1e-12);
        assert!((nlp.thrusts(&start.w, 0) - nlp.z_ref).norm() > 1.0);
        let l = nlp.layout;
        let v_end = nlp.plan_state(&start, l.n)[7];
        assert!(v_end.abs() < 1.0, "braked from 3 m/s to {v_end}");
        let sol = nlp.solve(start, Budget::Unlimited);
        assert_eq!(sol.status, Status::Converged, "{:?}", sol.status);
    }

    /// The intersample peak of a hover plan is the hover spin, sqrt(m g / (4 k_f)) =
    /// 454.43 rad/s for seed 000's vehicle (hand-worked), and of scenario A's plan at least
    /// the largest spin at its samples.
    #[test]
    fn the_intersample_peak_of_a_hover_is_the_hover_spin() {
        let model = ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10);
        let mut center = [0.0; 12];
        center[2] = 1.0;
        let hw = [0.05; 12];
        let mut nlp = Nlp::new(model, Config::paper(), center, hw);
        let sol = nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited);
        let peak = nlp.intersample_peak_spin(&sol.iterate);
        assert!((peak - 454.43).abs() < 0.01, "{peak}");

        let mut nlp = paper_nlp();
        let sol = nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited);
        let at_samples = (0..nlp.layout.n)
            .flat_map(|j| nlp.plan_rotors(&sol.iterate, j))
            .map(|r| r.spin_radps)
            .fold(0.0, f64::max);
        let peak = nlp.intersample_peak_spin(&sol.iterate);
        assert!(
            peak >= at_samples - 1e-6 && peak < 754.0,
            "{peak} vs {at_samples}"
        );
    }

    /// The translation's curvature in the Hessian: from a hard start (a wayset 2.7 m away
    /// in 3D, out of the horizon's reach) the SQP converges in fewer iterations than with the
    /// Gauss-Newton Hessian alone, to the same plan.
    #[test]
    fn the_curvature_speeds_up_a_hard_solve_to_the_same_plan() {
        let solve = |exact: bool| {
            let model = ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10);
            let mut center = [0.0; 12];
            center[0] = 2.0;
            center[1] = 1.5;
            center[2] = 2.0;
            let hw = [
                0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
            ];
            let cfg = Config {
                exact_curvature: exact,
                max_iterations: 200,
                ..Config::paper()
            };
            let mut nlp = Nlp::new(model, cfg, center, hw);
            nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited)
        };
        let (gn, exact) = (solve(false), solve(true));
        assert_eq!(
            (gn.status, exact.status),
            (Status::Converged, Status::Converged)
        );
        assert!(
            exact.iterations * 2 <= gn.iterations,
            "{} iterations with the curvature, {} without",
            exact.iterations,
            gn.iterations
        );
        assert!(
            (gn.cost - exact.cost).abs() < 1e-4,
            "{} vs {}",
            gn.cost,
            exact.cost
        );
    }

    /// A wayset the horizon cannot reach (2 m: the farthest the guidance aims by default)
    /// leaves the terminal slacks positive, and the SQP still converges, to the least
    /// weighted violation, with a plan that makes progress; and the exact penalty's weight
    /// lies above every terminal multiplier of scenario A, which is then the paper's
    /// problem: the same optimum with the weight at 30 or at 1000.
    #[test]
    fn an_unreachable_terminal_set_converges_to_its_least_violation() {
        let model = ClosedLoop::new(VehicleParams::paper(), Gains::paper(), 0.1, 10);
        let hw = [
            0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
        ];
        let mut center = [0.0; 12];
        center[0] = 2.0;
        center[2] = 1.0;
        let mut nlp = Nlp::new(model, Config::paper(), center, hw);
        let sol = nlp.solve(nlp.cold_start(&x0()), Budget::Unlimited);
        assert_eq!(sol.status, Status::Converged, "{sol:?}");
        let l = nlp.layout;
        let slack: f64 = sol.iterate.w[l.st()..l.st() + 12].iter().sum();
        assert!(
            slack > 0.1,
            "the terminal set is out of reach: slack {slack}"
        );
        let xn = nlp.plan_state(&sol.iterate, l.n);
        assert!(
            xn[0] > 0.5 && xn[0] < 2.0,
            "progress toward the wayset: {}",
            xn[0]
        );
        assert!(nlp.acceptable(&sol.iterate));

        let mut a = paper_nlp();
        let mut b = paper_nlp();
        b.cfg.terminal_slack_weight = 1e3;
        b.objective = b.objective_data();
        let (sa, sb) = (
            a.solve(a.cold_start(&x0()), Budget::Unlimited),
            b.solve(b.cold_start(&x0()), Budget::Unlimited),
        );
        assert_eq!(
            (sa.status, sb.status),
            (Status::Converged, Status::Converged)
        );
        assert!(
            (sa.cost - sb.cost).abs() < 1e-6,
            "{} vs {}",
            sa.cost,
            sb.cost
        );
        let (wa, wb) = (&sa.iterate.w, &sb.iterate.w);
        let d = wa
            .iter()
            .zip(wb)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(d < 1e-4, "the plans differ by {d}");
    }

    #[test]
    fn an_iteration_budget_of_zero_returns_the_start() {
        let mut nlp = paper_nlp();
        let start = nlp.cold_start(&x0());
        let sol = nlp.solve(start.clone(), Budget::Iterations(0));
        assert_eq!(sol.status, Status::Deadline);
        assert_eq!(sol.iterations, 0);
        assert_eq!(sol.iterate.w, start.w);
        let sol = nlp.solve(start, Budget::Wall(Duration::ZERO));
        assert_eq!(sol.status, Status::Deadline);
    }
}
