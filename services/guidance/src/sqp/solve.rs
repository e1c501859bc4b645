//! The SQP loop: one subproblem an iteration, a backtracking line search on the L1 merit, the
//! budget, convergence on the NLP's KKT residual.

use super::problem::*;
use std::time::{Duration, Instant};

impl Nlp {
    /// Solves from `start` within `budget`.
    pub fn solve(&mut self, start: Iterate, budget: Budget) -> Solution {
        let t0 = Instant::now();
        self.qp_iterations = 0;
        // A converged solve sets its own curvature: a real-time iteration's multipliers from
        // before it (a waypoint's switch in the middle of real-time iterations) are stale.
        self.rti_duals = None;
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
            qp_iterations: self.qp_iterations,
            iterate: it,
        }
    }
}
