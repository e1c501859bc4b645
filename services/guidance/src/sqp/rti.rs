//! The real-time iteration (`[guidance] method = "rti"`, Diehl's RTI): one SQP step per
//! sample from the previous plan shifted, split in two. The preparation, done once a plan is
//! published and before the next state arrives: the plan shifted by a sample from the
//! state it predicts there (x_1 of the last plan), the dynamics linearised at that point
//! with their exact Jacobians, the curvature shifted with it. The feedback, once the state
//! x_0 is known: the subproblem's data at that point, its first dynamics rows moved to x_0
//! by the prepared Jacobian (x_1 = f(x_bar_0, z_bar_0) + A_0 (x_0 - x_bar_0) + B_0 (z_0 -
//! z_bar_0)), one QP solve, and its thrusts, taken whole (no line search), with the states
//! rolled out under them, are the plan.
//!
//! An interior point has nothing to factorise before x_0 is known (its Newton systems
//! depend on its iterates, which depend on x_0), so the feedback is the QP solve; what the
//! preparation holds is the linearisation, the larger part of an SQP iteration's work
//! besides it.

use super::problem::*;
use super::socp::Linearisation;
use crate::model::State;
use std::time::{Duration, Instant};

/// A real-time iteration prepared before its state: the shifted plan and its linearisation.
pub struct Prepared {
    pub(super) guess: Iterate,
    pub(super) lin: Linearisation,
    /// Wall time of the preparation.
    pub time: Duration,
}

impl Nlp {
    /// The preparation phase after the plan `prev`: shifted by a sample from the state it
    /// predicts one sample on, linearised there; the curvature shifted with it.
    pub fn rti_prepare(&mut self, prev: &Iterate) -> Prepared {
        let t0 = Instant::now();
        let predicted = self.state(prev, 1);
        // The curvature at the last plan with its QP's multipliers, then shifted with it.
        if let Some(z) = self.rti_duals.take()
            && self.cfg.exact_curvature
        {
            self.update_curvature(prev, &z);
        }
        self.shift_curvature();
        let guess = self.shifted(prev, &predicted);
        let lin = self.linearise(&guess);
        Prepared {
            guess,
            lin,
            time: t0.elapsed(),
        }
    }

    /// The feedback phase from the state `x0`: one QP at the prepared point, its first
    /// stage's dynamics moved to x0, its solution the new iterate. The status is
    /// [`Status::Iterated`] when the QP was solved, [`Status::SubproblemFailed`] (the
    /// iterate the prepared one, from x0) when not.
    pub fn rti_feedback(&mut self, p: &Prepared, x0: &State) -> Solution {
        let t0 = Instant::now();
        self.qp_iterations = 0;
        // The target may have moved since the preparation (`retarget`): the terminal rows
        // of b and q are taken now.
        let (values, mut b) = self.subproblem_data(&p.guess, &p.lin);
        let shift = p.lin.dyn_[0].1 * (x0 - p.guess.x0);
        for (i, v) in shift.iter().enumerate() {
            b[i] += v;
        }
        let start = Iterate {
            x0: *x0,
            w: p.guess.w.clone(),
        };
        let (status, iterate, iterations) = match self.solve_subproblem(&start, &p.lin, (values, b))
        {
            Some((w, z)) => {
                // Its curvature is the next preparation's work.
                self.rti_duals = Some(z);
                // The QP's states meet the linearised dynamics only (a few mm off the
                // model after a large step): the plan flies its thrusts, so its states
                // are rolled out under them from x_0, and what it predicts is the
                // model's own (the rotor sets untouched; (25) met exactly).
                (
                    Status::Iterated,
                    self.rolled_out(&Iterate { x0: *x0, w }),
                    1,
                )
            }
            None => (Status::SubproblemFailed, self.rolled_out(&start), 0),
        };
        let solve_time = t0.elapsed();
        Solution {
            status,
            iterations,
            // Not evaluated: it would take a linearisation at the new iterate.
            kkt: f64::NAN,
            violation: self.violation(&iterate),
            cost: self.objective(&iterate),
            solve_time,
            qp_iterations: self.qp_iterations,
            iterate,
        }
    }
}
