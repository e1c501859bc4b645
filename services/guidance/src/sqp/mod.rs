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
//! Each iteration solves one sparse SOCP (with Clarabel, or the interior point of `riccati.rs`). Its structure is fixed (the pattern
//! of A, the cones, P and q never change), so the solver is built once and every iteration
//! and every sample only updates A's values and b in place. Steps are globalised by a
//! backtracking line search on the L1 merit function; convergence is declared on the KKT
//! residual of the NLP, evaluated with the subproblem's multipliers.
//!
//! The files: `problem.rs` (the NLP and its parameters), `start.rs` (cold, shifted and
//! rebased starts), `subproblem.rs` (the linearised SOCP, assembled; its data in `socp.rs`), `curvature.rs` (the Hessian's
//! curvature), `merit.rs` (objective, merit, violations, KKT residual), `solve.rs` (the SQP
//! loop and its line search), `riccati.rs` (the subproblem's own interior point, over a
//! Riccati recursion: `qp-solver = "riccati"`), `rti.rs` (the real-time iteration's
//! preparation and feedback phases: `method = "rti"`).

mod curvature;
mod merit;
mod problem;
mod riccati;
mod rti;
mod socp;
mod solve;
mod start;
mod subproblem;
#[cfg(test)]
pub(crate) mod tests;

pub use problem::{Budget, Config, Iterate, Layout, Nlp, QpSolver, Solution, Status};
pub use rti::Prepared;
