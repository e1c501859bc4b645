//! The curvature the subproblem's Hessian adds to (23)'s: the translation rows' second
//! derivatives weighted by their multipliers, convexified; reset, and shifted with the plan.

use super::problem::*;
use nalgebra::{SMatrix, SVector};

impl Nlp {
    /// The curvature of the Lagrangian at `it` with the multipliers `duals` of the
    /// dynamics rows: per stage, minus that of mu . r_bar_j (mu = Psi^T lambda of the
    /// translation rows; [`ClosedLoop::position_command_curvature`]), added to (23)'s
    /// Hessian block and projected onto matrices with eigenvalues of at least 2 rho, so the
    /// subproblem stays strictly convex. The attitude rows' curvature (through M(alpha)) is
    /// left out.
    pub(super) fn update_curvature(&mut self, it: &Iterate, duals: &[f64]) {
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
}
