//! The NLP's measures at an iterate: the objective (23), the L1 merit, the violations of the
//! constraints, acceptability, the KKT residual.

use super::problem::*;
use super::socp::*;
use crate::model::State;
use vehicle::tilt_quad::rotor::Wrench6;
use vehicle::tilt_quad::rotor::rotor_of;

impl Nlp {
    /// The gradient of the subproblem's objective, P w + q, at `w`.
    pub(super) fn objective_gradient(&self, w: &[f64]) -> Vec<f64> {
        let (p, q) = &self.objective;
        w.iter()
            .zip(&p.nzval)
            .zip(q)
            .map(|((w, p), q)| p * w + q)
            .collect()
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
    pub(super) fn penalised(&self, it: &Iterate) -> f64 {
        let l = self.layout;
        let terminal: f64 = it.w[l.st()..l.st() + 12].iter().sum();
        self.objective(it) + self.cfg.terminal_slack_weight * terminal
    }

    /// |c|_1 and |c|_inf of the nonlinear equalities (25).
    pub(super) fn equality_violation(&self, it: &Iterate) -> (f64, f64) {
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
    pub(super) fn allocation_violation(&self, it: &Iterate) -> f64 {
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

    /// The KKT residual (max-norm) of the NLP at `it` with multipliers `duals`: stationarity
    /// of the Lagrangian, with the constraints linearised at `it` itself, and the violation
    /// of (25)-(26). (The sets (27)-(28) hold by construction: each iterate is a convex
    /// combination of points inside them, and the subproblem's complementarity is Clarabel's.)
    pub(super) fn kkt_residual(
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
}
