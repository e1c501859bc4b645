//! The SQP subproblem: the constraints linearised at an iterate, assembled into Clarabel's
//! sparse SOCP once (its pattern fixed) and refilled in place every iteration, then solved.

use super::problem::*;
use super::riccati::{Point, StageQp, Tolerances};
use super::socp::*;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{SMatrix, SVector};

type M12 = SMatrix<f64, 12, 12>;
type V12 = SVector<f64, 12>;

/// Structural non-zeros of the Jacobians of x_{j+1} = g^d(x_j, y_bar(x_j, Gamma z_j)): the
/// closed loop's translation is linear and decoupled per axis, and y_bar's position part
/// depends on r, v of its axis and on alpha (through D^T), so a translation row of axis a
/// depends on r_a, v_a and alpha; the attitude (alpha, omega) on itself only. Entries outside
/// are exactly zero, so they are left out of A, which keeps the subproblem's KKT system
/// sparse.
pub(super) fn group_of(state_index: usize) -> usize {
    // 0, 1, 2: the translation axes; 3: the attitude.
    match state_index {
        0..=2 => state_index,
        6..=8 => state_index - 6,
        _ => 3,
    }
}

pub(super) fn dyn_state_nz(i: usize, c: usize) -> bool {
    group_of(i) == group_of(c) || (group_of(i) < 3 && (3..6).contains(&c))
}

/// Whether thrust column c reaches state row i: translation rows through the force rows of
/// Gamma, attitude rows through its torque rows.
pub(super) fn dyn_thrust_nz(gamma: &vehicle::tilt_quad::rotor::Gamma, i: usize, c: usize) -> bool {
    let rows = if group_of(i) < 3 { 0..3 } else { 3..6 };
    rows.into_iter().any(|k| gamma[(k, c)] != 0.0)
}

impl Nlp {
    pub(super) fn linearise(&self, it: &Iterate) -> Linearisation {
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
    pub(super) fn emit(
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
    pub(super) fn block(&self, j: usize) -> [usize; 15] {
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
    pub(super) fn emit_p(&self, entries: &mut Vec<(usize, usize)>, values: &mut Vec<f64>) {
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
    pub(super) fn qp_objective(&self, w: &[f64]) -> (Vec<f64>, Vec<f64>) {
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

    /// P (diagonal) and q of the subproblem: (23) and the slack penalties, exactly.
    pub(super) fn objective_data(&self) -> (CscMatrix<f64>, Vec<f64>) {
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
    pub(super) fn subproblem_data(
        &self,
        it: &Iterate,
        lin: &Linearisation,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut values = Vec::new();
        let mut b = Vec::new();
        let mut e = Emitter {
            entries: None,
            values: &mut values,
        };
        self.emit(it, lin, &mut e, &mut b);
        (values, b)
    }

    /// Builds (first call) or updates the subproblem at `it` and solves it with the
    /// configured QP solver: the new point and the multipliers (Clarabel's order). `data` is
    /// [`Self::subproblem_data`] at `it`.
    pub(super) fn solve_subproblem(
        &mut self,
        it: &Iterate,
        lin: &Linearisation,
        data: (Vec<f64>, Vec<f64>),
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let (values, b) = data;
        // Clarabel's solver is built with the data of this first subproblem (updating it
        // again with the same values would change its rounding, and the lockstep truths).
        let fresh = self.qp.is_none();
        if fresh {
            self.qp = Some(self.build_subproblem(it, lin)?);
        }
        let (x, z, qp_iterations) = match self.cfg.qp_solver {
            QpSolver::Riccati => {
                let o = self.stage_qp(it, lin, &b).solve_ipm(Tolerances::tight());
                if !o.solved {
                    self.qp_iterations += o.iterations;
                    return None;
                }
                let (x, z) = self.unstage(&o.point);
                (x, z, o.iterations)
            }
            QpSolver::Clarabel => {
                if !fresh {
                    let qp = self.qp.as_mut()?;
                    for (k, v) in values.iter().enumerate() {
                        qp.nzval[qp.perm[k]] = *v;
                    }
                    let (p_values, q) = self.qp_objective(&it.w);
                    let qp = self.qp.as_mut()?;
                    let solver = qp.solver.as_mut()?;
                    solver.update_A(&qp.nzval).ok()?;
                    solver.update_b(&b).ok()?;
                    solver.update_P(&p_values).ok()?;
                    solver.update_q(&q).ok()?;
                }
                let qp = self.qp.as_mut()?;
                let solver = qp.solver.as_mut()?;
                debug_assert_eq!(b.len(), qp.rows);
                solver.solve();
                let k = solver.info.iterations as usize;
                match solver.solution.status {
                    SolverStatus::Solved | SolverStatus::AlmostSolved => {
                        (solver.solution.x.clone(), solver.solution.z.clone(), k)
                    }
                    _ => {
                        self.qp_iterations += k;
                        return None;
                    }
                }
            }
        };
        self.qp_iterations += qp_iterations;
        (x.iter().chain(z.iter()).all(|v| v.is_finite())).then_some((x, z))
    }

    /// A's pattern, and Clarabel's solver when it is the QP solver (its settings fixed).
    fn build_subproblem(&self, it: &Iterate, lin: &Linearisation) -> Option<Subproblem> {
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
        let eq_rows = match cones[0] {
            SupportedConeT::ZeroConeT(m) => m,
            _ => 0,
        };
        let solver = match self.cfg.qp_solver {
            QpSolver::Riccati => None,
            QpSolver::Clarabel => {
                let a = CscMatrix::new(rows, n, colptr, rowval, nzval.clone());
                let (p_values, q) = self.qp_objective(&it.w);
                let (_, p_colptr, p_rowval) = &self.p_pattern;
                let p = &CscMatrix::new(n, n, p_colptr.clone(), p_rowval.clone(), p_values);
                // Iterative refinement off: it doubled the cost of each interior-point
                // iteration (a residual product and a second triangular solve per right-hand
                // side) and changed neither the subproblem iterations nor the SQP's
                // convergence, which is judged on the NLP's own KKT residual, computed apart
                // from the subproblem.
                let settings = DefaultSettings::<f64> {
                    verbose: false,
                    max_iter: 100,
                    presolve_enable: false,
                    input_sparse_dropzeros: false,
                    iterative_refinement_enable: false,
                    ..DefaultSettings::default()
                };
                Some(DefaultSolver::new(p, &q, &a, &b, &cones, settings).ok()?)
            }
        };
        Some(Subproblem {
            solver,
            entries,
            perm,
            nzval,
            rows,
            eq_rows,
        })
    }

    /// The subproblem at `it` in stage form, for the Riccati interior point; `b` is A w + s
    /// = b's right-hand side ([`Self::subproblem_data`]), whose dynamics rows give c_j.
    pub(super) fn stage_qp(&self, it: &Iterate, lin: &Linearisation, b: &[f64]) -> StageQp {
        let l = self.layout;
        let n = l.n;
        let two = M12::identity() * 2.0;
        let (_, q) = self.qp_objective(&it.w);
        let v12 = |from: usize| V12::from_column_slice(&q[from..from + 12]);
        let mut qh = vec![two; n + 1];
        let mut sh = vec![M12::zeros(); n + 1];
        let mut rh = vec![M12::identity() * (2.0 * self.cfg.rho); n];
        for j in 1..n {
            let c = &self.curvature[j];
            for a in 0..3 {
                for d in 0..3 {
                    qh[j][(3 + a, 3 + d)] += c[(a, d)];
                }
                for k in 0..12 {
                    sh[j][(k, 3 + a)] = c[(3 + k, a)];
                }
            }
            let mut r = rh[j].fixed_view_mut::<12, 12>(0, 0);
            r += c.fixed_view::<12, 12>(3, 3);
        }
        let mut qx = vec![V12::zeros(); n + 1];
        for (j, v) in qx.iter_mut().enumerate().skip(1) {
            *v = v12(l.x(j));
        }
        StageQp {
            n,
            a: lin.dyn_.iter().map(|d| d.1).collect(),
            b: lin.dyn_.iter().map(|d| d.2).collect(),
            c: (0..n)
                .map(|j| V12::from_column_slice(&b[12 * j..12 * j + 12]))
                .collect(),
            qh,
            sh,
            rh,
            qx,
            rz: (0..n).map(|j| v12(l.z(j))).collect(),
            qt: v12(l.st()),
            half: self.set.half_spaces.iter().map(|h| (h.a, h.b)).collect(),
            f_max: self.set.thrust_max_n,
            center: self.center,
            half_width: self.half_width,
        }
    }

    /// A point of the stage form as the decision vector and Clarabel's duals.
    pub(super) fn unstage(&self, p: &Point) -> (Vec<f64>, Vec<f64>) {
        let l = self.layout;
        let mut w = vec![0.0; l.len()];
        for j in 0..l.n {
            w[l.z(j)..l.z(j) + 12].copy_from_slice(p.z[j].as_slice());
            w[l.x(j + 1)..l.x(j + 1) + 12].copy_from_slice(p.x[j + 1].as_slice());
        }
        w[l.st()..l.st() + 12].copy_from_slice(p.t.as_slice());
        let mut z: Vec<f64> = p.nu.iter().flat_map(|v| v.iter().copied()).collect();
        z.extend_from_slice(&p.y_half);
        z.extend(p.y_term.iter().flatten());
        z.extend(p.y_soc.iter().flat_map(|v| v.iter().copied()));
        (w, z)
    }
}
