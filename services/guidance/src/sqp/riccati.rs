//! The SQP's subproblem solved in its own structure: a primal-dual interior point
//! (Mehrotra's predictor-corrector, Nesterov-Todd scaling of the rotors' cones, as in
//! Vandenberghe's CVXOPT cone QP) whose Newton systems are solved stage by stage with a
//! Riccati recursion.
//!
//! The subproblem is an optimal-control QP: stages j = 0..N-1 with the state x_j (x_0 fixed)
//! and the thrusts z_j, the linearised dynamics x_{j+1} = A_j x_j + B_j z_j + c_j, a cost
//! quadratic per stage (the curvature couples alpha_j with z_j), the rotor sets (27) on each
//! z_j (per rotor: a second-order cone |z_r| <= f_max and half-spaces) and the terminal box
//! (28) softened by slacks t >= 0 of linear cost. A general sparse solver (Clarabel) factors
//! its KKT matrix of about 1,400 rows at each of its ~12 interior-point iterations; here each
//! Newton system costs N factorisations of 12 x 12 blocks, so an iteration is O(N n^3) with
//! n = 12 and nothing else. The cones' scalings (W, with W z = W^-T s = lambda) enter the
//! stage Hessians: each rotor's 3 x 3 block and each terminal slack, eliminated by its own
//! Schur complement, a diagonal term of x_N.
//!
//! Signs and the order of the duals are Clarabel's (`P w + q + A^T y = 0`, `A w + s = b`,
//! the rows as `Nlp::emit` lays them out), so the SQP reads either solver's multipliers
//! the same way; `tests.rs` checks the two solvers give the same point and multipliers.

// The stage loops index several per-stage arrays in step (dynamics, Hessians, the point).
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, Matrix4, SMatrix, SVector, Vector3, Vector4};

type M12 = SMatrix<f64, 12, 12>;
type V12 = SVector<f64, 12>;

/// The subproblem in stage form.
pub(super) struct StageQp {
    /// Horizon N.
    pub n: usize,
    /// x_{j+1} = a[j] x_j + b[j] z_j + c[j]; a[0] is not used (x_0 is data, inside c[0]).
    pub a: Vec<M12>,
    pub b: Vec<M12>,
    pub c: Vec<V12>,
    /// The Hessian blocks: qh[j] on x_j (j = 1..=N; [0] unused), sh[j] between z_j (rows)
    /// and x_j (columns; [0] unused), rh[j] on z_j.
    pub qh: Vec<M12>,
    pub sh: Vec<M12>,
    pub rh: Vec<M12>,
    /// The linear terms: qx[j] of x_j ([0] unused), rz[j] of z_j, qt of the slacks t.
    pub qx: Vec<V12>,
    pub rz: Vec<V12>,
    pub qt: V12,
    /// Each rotor's half-spaces a . z_r <= b.
    pub half: Vec<(Vector3<f64>, f64)>,
    /// Each rotor's thrust bound |z_r| <= f_max.
    pub f_max: f64,
    /// The terminal box |x_N - center| <= half_width + t.
    pub center: V12,
    pub half_width: V12,
}

/// When the interior point stops.
#[derive(Debug, Clone, Copy)]
pub(super) struct Tolerances {
    /// Residuals of the KKT conditions, relative to 1 + the data's size.
    pub feas: f64,
    /// The duality gap s^T y, absolute and relative to the objective.
    pub gap: f64,
    pub max_iter: usize,
}

impl Tolerances {
    /// Clarabel's defaults for the residuals; the gap to 1e-7 (relative to the objective):
    /// at 1e-8 some of guidance-waypoints' subproblems stalled near 1e-4 of gap (on
    /// objectives of 1e3) until the iteration limit, and the SQP over them ended 16 of its
    /// 217 plans degraded (1 at 1e-7).
    pub const fn tight() -> Self {
        Self {
            feas: 1e-8,
            gap: 1e-7,
            max_iter: 60,
        }
    }
}

/// A point of the subproblem: primal (z_j, x_j, t), the dynamics' multipliers nu_j, and
/// each inequality's slack s and dual y (half-spaces j, r, h; terminal rows i, k; cones j, r).
#[derive(Clone)]
pub(super) struct Point {
    pub z: Vec<V12>,
    /// x_j for j = 1..=N at [j] ([0] is x_0's place, zero).
    pub x: Vec<V12>,
    pub t: V12,
    pub nu: Vec<V12>,
    pub s_half: Vec<f64>,
    pub y_half: Vec<f64>,
    pub s_term: Vec<[f64; 3]>,
    pub y_term: Vec<[f64; 3]>,
    pub s_soc: Vec<Vector4<f64>>,
    pub y_soc: Vec<Vector4<f64>>,
}

/// The interior point's result.
pub(super) struct Outcome {
    pub point: Point,
    pub iterations: usize,
    pub solved: bool,
}

/// One cone's Nesterov-Todd scaling.
#[derive(Clone, Copy)]
struct Soc {
    w: Matrix4<f64>,
    w_inv: Matrix4<f64>,
    lambda: Vector4<f64>,
    /// (W^T W)^-1 = W^-2.
    sigma: Matrix4<f64>,
}

/// The scalings of every inequality: the orthant's w = sqrt(s / y), lambda = sqrt(s y),
/// sigma = y / s; the cones'.
struct Scaling {
    half: Vec<(f64, f64, f64)>,
    term: Vec<[(f64, f64, f64); 3]>,
    soc: Vec<Soc>,
}

fn orthant(s: f64, y: f64) -> (f64, f64, f64) {
    ((s / y).sqrt(), (s * y).sqrt(), y / s)
}

/// det of u in the cone's Jordan algebra: u0^2 - |u1|^2.
fn det(u: &Vector4<f64>) -> f64 {
    u[0] * u[0] - (u[1] * u[1] + u[2] * u[2] + u[3] * u[3])
}

/// The Nesterov-Todd scaling of s, y in the interior of the cone: W = eta W_bar with
/// W_bar = [w0 w1^T; w1 I + w1 w1^T / (1 + w0)], w the normalised scaling point.
fn nt_scaling(s: &Vector4<f64>, y: &Vector4<f64>) -> Soc {
    let (ds, dy) = (det(s).max(f64::MIN_POSITIVE), det(y).max(f64::MIN_POSITIVE));
    let sb = s / ds.sqrt();
    let yb = y / dy.sqrt();
    let gamma = ((1.0 + sb.dot(&yb)) / 2.0).sqrt();
    let mut wb = Vector4::new(sb[0] + yb[0], sb[1] - yb[1], sb[2] - yb[2], sb[3] - yb[3]);
    wb /= 2.0 * gamma;
    let eta = (ds / dy).powf(0.25);
    let w1 = Vector3::new(wb[1], wb[2], wb[3]);
    let mut bar = Matrix4::zeros();
    bar[(0, 0)] = wb[0];
    let lower = Matrix3::identity() + w1 * w1.transpose() / (1.0 + wb[0]);
    for i in 0..3 {
        bar[(0, 1 + i)] = w1[i];
        bar[(1 + i, 0)] = w1[i];
        for k in 0..3 {
            bar[(1 + i, 1 + k)] = lower[(i, k)];
        }
    }
    // W_bar^-1 = J W_bar J.
    let mut bar_inv = bar;
    for i in 1..4 {
        bar_inv[(0, i)] = -bar_inv[(0, i)];
        bar_inv[(i, 0)] = -bar_inv[(i, 0)];
    }
    let w = bar * eta;
    let w_inv = bar_inv / eta;
    Soc {
        w,
        w_inv,
        lambda: w * y,
        sigma: w_inv * w_inv,
    }
}

/// The Jordan product u o v of the second-order cone.
fn jordan(u: &Vector4<f64>, v: &Vector4<f64>) -> Vector4<f64> {
    let mut r = Vector4::zeros();
    r[0] = u.dot(v);
    for i in 1..4 {
        r[i] = u[0] * v[i] + v[0] * u[i];
    }
    r
}

/// x with lambda o x = d.
fn jordan_div(l: &Vector4<f64>, d: &Vector4<f64>) -> Vector4<f64> {
    let l1 = Vector3::new(l[1], l[2], l[3]);
    let d1 = Vector3::new(d[1], d[2], d[3]);
    let x0 = (l[0] * d[0] - l1.dot(&d1)) / det(l);
    let x1 = (d1 - l1 * x0) / l[0];
    Vector4::new(x0, x1[0], x1[1], x1[2])
}

/// The largest step a in (0, 1] with u + a d in the cone (its interior before the cap).
fn soc_step(u: &Vector4<f64>, d: &Vector4<f64>) -> f64 {
    // det(u + a d) = A a^2 + B a + C, C = det(u) > 0: its first positive root.
    let a = det(d);
    let b = 2.0 * (u[0] * d[0] - (u[1] * d[1] + u[2] * d[2] + u[3] * d[3]));
    let c = det(u);
    let mut best = f64::INFINITY;
    if a.abs() < 1e-300 {
        if b < 0.0 {
            best = -c / b;
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let q = -0.5 * (b + b.signum() * disc.sqrt());
            for r in [q / a, if q != 0.0 { c / q } else { f64::INFINITY }] {
                if r > 0.0 {
                    best = best.min(r);
                }
            }
        }
    }
    // A line leaving through the origin's side: u0 + a d0 must stay positive.
    if d[0] < 0.0 {
        best = best.min(-u[0] / d[0]);
    }
    best
}

/// X A for A given by its non-zeros (row, column, value).
fn times_sparse(x: &M12, nz: &[(usize, usize, f64)]) -> M12 {
    let mut out = M12::zeros();
    for &(i, c, v) in nz {
        let mut col = out.column_mut(c);
        col.axpy(v, &x.column(i), 1.0);
    }
    out
}

fn orthant_step(u: f64, d: f64) -> f64 {
    if d < 0.0 { -u / d } else { f64::INFINITY }
}

fn rotor(z: &V12, r: usize) -> Vector3<f64> {
    Vector3::new(z[3 * r], z[3 * r + 1], z[3 * r + 2])
}

/// A direction, or a right-hand side, in the primal and the dynamics' multipliers.
struct Primal {
    z: Vec<V12>,
    x: Vec<V12>,
    t: V12,
}

impl Primal {
    fn zeros(n: usize) -> Self {
        Self {
            z: vec![V12::zeros(); n],
            x: vec![V12::zeros(); n + 1],
            t: V12::zeros(),
        }
    }
}

/// A vector over the inequality rows.
#[derive(Clone)]
struct Ineq {
    half: Vec<f64>,
    term: Vec<[f64; 3]>,
    soc: Vec<Vector4<f64>>,
}

impl Ineq {
    fn zeros(qp: &StageQp) -> Self {
        Self {
            half: vec![0.0; qp.n * 4 * qp.half.len()],
            term: vec![[0.0; 3]; 12],
            soc: vec![Vector4::zeros(); qp.n * 4],
        }
    }
    fn dot(&self, o: &Self) -> f64 {
        let h: f64 = self.half.iter().zip(&o.half).map(|(a, b)| a * b).sum();
        let t: f64 = self
            .term
            .iter()
            .zip(&o.term)
            .map(|(a, b)| a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
            .sum();
        let c: f64 = self.soc.iter().zip(&o.soc).map(|(a, b)| a.dot(b)).sum();
        h + t + c
    }
    fn amax(&self) -> f64 {
        let h = self.half.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let t = self
            .term
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let c = self.soc.iter().fold(0.0f64, |m, v| m.max(v.amax()));
        h.max(t).max(c)
    }
}

/// The Riccati factorisation of one Newton system: per stage R_bar_j^-1,
/// K_j = -R_bar_j^-1 S_bar_j and the cost-to-go P_{j+1}; the terminal slacks' Schur
/// complements.
struct Factor {
    r_inv: Vec<M12>,
    k: Vec<M12>,
    s_bar: Vec<M12>,
    p: Vec<M12>,
    /// Per terminal component: (xt, tt) of its 2 x 2 block [xx xt; xt tt].
    term: [(f64, f64); 12],
}

/// The inverse of a symmetric positive definite matrix, by its Cholesky factor L (L^-1
/// formed, then L^-T L^-1), or `None` when it is not positive definite. Written out for
/// 12 x 12: nalgebra's triangular solves with many right-hand sides took a fifth of an
/// interior-point iteration.
fn spd_inverse(m: &M12) -> Option<M12> {
    let mut l = M12::zeros();
    let scale = (0..12).fold(0.0f64, |a, c| a.max(m[(c, c)].abs()));
    for c in 0..12 {
        let mut d = m[(c, c)];
        for k in 0..c {
            d -= l[(c, k)] * l[(c, k)];
        }
        if d.is_nan() || d <= 1e-14 * scale {
            return None;
        }
        let d = d.sqrt();
        l[(c, c)] = d;
        for r in c + 1..12 {
            let mut v = m[(r, c)];
            for k in 0..c {
                v -= l[(r, k)] * l[(c, k)];
            }
            l[(r, c)] = v / d;
        }
    }
    // L^-1, lower triangular, column by column.
    let mut li = M12::zeros();
    for c in 0..12 {
        li[(c, c)] = 1.0 / l[(c, c)];
        for r in c + 1..12 {
            let mut v = 0.0;
            for k in c..r {
                v -= l[(r, k)] * li[(k, c)];
            }
            li[(r, c)] = v / l[(r, r)];
        }
    }
    Some(li.transpose() * li)
}

impl StageQp {
    fn nh(&self) -> usize {
        self.half.len()
    }

    fn hi(&self, j: usize, r: usize, h: usize) -> usize {
        (j * 4 + r) * self.nh() + h
    }

    /// G w for the inequality rows (A w of Clarabel's nonnegative and cone rows).
    fn g_times(&self, z: &[V12], x_n: &V12, t: &V12) -> Ineq {
        let mut out = Ineq::zeros(self);
        for j in 0..self.n {
            for r in 0..4 {
                let zr = rotor(&z[j], r);
                for (h, (a, _)) in self.half.iter().enumerate() {
                    out.half[self.hi(j, r, h)] = a.dot(&zr);
                }
                out.soc[j * 4 + r] = Vector4::new(0.0, -zr[0], -zr[1], -zr[2]);
            }
        }
        for i in 0..12 {
            out.term[i] = [x_n[i] - t[i], -x_n[i] - t[i], -t[i]];
        }
        out
    }

    /// h of `G w + s = h`.
    fn h_vec(&self) -> Ineq {
        let mut out = Ineq::zeros(self);
        for j in 0..self.n {
            for r in 0..4 {
                for (h, (_, b)) in self.half.iter().enumerate() {
                    out.half[self.hi(j, r, h)] = *b;
                }
                out.soc[j * 4 + r] = Vector4::new(self.f_max, 0.0, 0.0, 0.0);
            }
        }
        for i in 0..12 {
            out.term[i] = [
                self.center[i] + self.half_width[i],
                -self.center[i] + self.half_width[i],
                0.0,
            ];
        }
        out
    }

    /// G^T v, added into `out`.
    fn gt_times_add(&self, v: &Ineq, out: &mut Primal) {
        for j in 0..self.n {
            for r in 0..4 {
                let mut g = Vector3::zeros();
                for (h, (a, _)) in self.half.iter().enumerate() {
                    g += a * v.half[self.hi(j, r, h)];
                }
                let c = &v.soc[j * 4 + r];
                g -= Vector3::new(c[1], c[2], c[3]);
                for d in 0..3 {
                    out.z[j][3 * r + d] += g[d];
                }
            }
        }
        for i in 0..12 {
            let [a, b, c] = v.term[i];
            out.x[self.n][i] += a - b;
            out.t[i] += -a - b - c;
        }
    }

    /// P w + q (the gradient of the objective).
    fn objective_gradient(&self, p: &Point) -> Primal {
        let n = self.n;
        let mut g = Primal::zeros(n);
        for j in 0..n {
            g.z[j] = self.rh[j] * p.z[j] + self.rz[j];
            if j >= 1 {
                g.z[j] += self.sh[j] * p.x[j];
            }
        }
        for j in 1..=n {
            g.x[j] = self.qh[j] * p.x[j] + self.qx[j];
            if j < n {
                g.x[j] += self.sh[j].transpose() * p.z[j];
            }
        }
        g.t = self.qt;
        g
    }

    /// The dual residual P w + q + A_eq^T nu + G^T y.
    fn dual_residual(&self, p: &Point) -> Primal {
        let n = self.n;
        let mut g = self.objective_gradient(p);
        for j in 0..n {
            g.x[j + 1] += p.nu[j];
            if j >= 1 {
                g.x[j] -= self.a[j].transpose() * p.nu[j];
            }
            g.z[j] -= self.b[j].transpose() * p.nu[j];
        }
        let y = Ineq {
            half: p.y_half.clone(),
            term: p.y_term.clone(),
            soc: p.y_soc.clone(),
        };
        self.gt_times_add(&y, &mut g);
        g
    }

    /// x_{j+1} - A_j x_j - B_j z_j - c_j.
    fn equality_residual(&self, p: &Point) -> Vec<V12> {
        (0..self.n)
            .map(|j| {
                let mut r = p.x[j + 1] - self.b[j] * p.z[j] - self.c[j];
                if j >= 1 {
                    r -= self.a[j] * p.x[j];
                }
                r
            })
            .collect()
    }

    /// The stage Hessians with the scalings' G^T Sigma G, factorised by the Riccati
    /// recursion from the last stage back.
    fn factor(&self, sc: &Scaling) -> Option<Factor> {
        let n = self.n;
        let mut term = [(0.0, 0.0); 12];
        let mut q_n = self.qh[n];
        for (i, t) in term.iter_mut().enumerate() {
            let [a, b, c] = sc.term[i];
            let (xt, tt) = (-a.2 + b.2, a.2 + b.2 + c.2);
            // xx - xt^2 / tt with xx = s0 + s1, written without its cancellation (the
            // sigmas of active rows grow without bound near the solution).
            q_n[(i, i)] += ((a.2 + b.2) * c.2 + 4.0 * a.2 * b.2) / tt;
            *t = (xt, tt);
        }
        let mut p = vec![M12::zeros(); n + 1];
        p[n] = q_n;
        let mut r_inv = vec![M12::zeros(); n];
        let mut k = vec![M12::zeros(); n];
        let mut s_bar = vec![M12::zeros(); n];
        let mut nz = Vec::with_capacity(144);
        for j in (0..n).rev() {
            let mut r_t = self.rh[j];
            for r in 0..4 {
                let mut blk = Matrix3::zeros();
                for (h, (a, _)) in self.half.iter().enumerate() {
                    blk += a * a.transpose() * sc.half[self.hi(j, r, h)].2;
                }
                let s = &sc.soc[j * 4 + r].sigma;
                blk += s.fixed_view::<3, 3>(1, 1);
                let mut v = r_t.fixed_view_mut::<3, 3>(3 * r, 3 * r);
                v += blk;
            }
            let pb = p[j + 1] * self.b[j];
            let ri = spd_inverse(&(r_t + self.b[j].tr_mul(&pb)))?;
            if j >= 1 {
                // A_j is sparse (translation axes decoupled, the attitude apart): its
                // products are taken over its non-zeros.
                nz.clear();
                for c in 0..12 {
                    for i in 0..12 {
                        let v = self.a[j][(i, c)];
                        if v != 0.0 {
                            nz.push((i, c, v));
                        }
                    }
                }
                let pa = times_sparse(&p[j + 1], &nz);
                let sb = self.sh[j] + times_sparse(&pb.transpose(), &nz);
                let kj = -(ri * sb);
                let mut pj =
                    self.qh[j] + times_sparse(&pa.transpose(), &nz).transpose() + sb.tr_mul(&kj);
                pj = (pj + pj.transpose()) * 0.5;
                p[j] = pj;
                k[j] = kj;
                s_bar[j] = sb;
            }
            r_inv[j] = ri;
        }
        Some(Factor {
            r_inv,
            k,
            s_bar,
            p,
            term,
        })
    }

    /// Solves H~ dw + A_eq^T dnu = -g, A_eq dw = e (dx_0 = 0) with a factorisation:
    /// the step of the LQ problem min 1/2 dw^T H~ dw + g^T dw.
    fn solve(&self, f: &Factor, g: &Primal, e: &[V12]) -> (Primal, Vec<V12>) {
        let n = self.n;
        let mut gx_n = g.x[n];
        for i in 0..12 {
            let (xt, tt) = f.term[i];
            gx_n[i] -= xt * g.t[i] / tt;
        }
        let mut pv = vec![V12::zeros(); n + 1];
        pv[n] = gx_n;
        let mut kv = vec![V12::zeros(); n];
        for j in (0..n).rev() {
            let v = f.p[j + 1] * e[j] + pv[j + 1];
            let r_bar = g.z[j] + self.b[j].tr_mul(&v);
            kv[j] = -(f.r_inv[j] * r_bar);
            if j >= 1 {
                pv[j] = g.x[j] + self.a[j].tr_mul(&v) + f.s_bar[j].tr_mul(&kv[j]);
            }
        }
        let mut d = Primal::zeros(n);
        let mut nu = vec![V12::zeros(); n];
        for j in 0..n {
            d.z[j] = kv[j];
            if j >= 1 {
                d.z[j] += f.k[j] * d.x[j];
            }
            let mut xn = self.b[j] * d.z[j] + e[j];
            if j >= 1 {
                xn += self.a[j] * d.x[j];
            }
            d.x[j + 1] = xn;
            nu[j] = -(f.p[j + 1] * xn + pv[j + 1]);
        }
        for i in 0..12 {
            let (xt, tt) = f.term[i];
            d.t[i] = -(g.t[i] + xt * d.x[n][i]) / tt;
        }
        (d, nu)
    }

    /// Sigma v per cone.
    fn sigma_times(&self, sc: &Scaling, v: &Ineq) -> Ineq {
        Ineq {
            half: v.half.iter().zip(&sc.half).map(|(v, s)| v * s.2).collect(),
            term: v
                .term
                .iter()
                .zip(&sc.term)
                .map(|(v, s)| [v[0] * s[0].2, v[1] * s[1].2, v[2] * s[2].2])
                .collect(),
            soc: v
                .soc
                .iter()
                .zip(&sc.soc)
                .map(|(v, s)| s.sigma * v)
                .collect(),
        }
    }

    /// One Newton direction for the complementarity right-hand side xi = lambda \ d:
    /// (dw, dnu, ds, dy).
    #[allow(clippy::too_many_arguments)]
    fn direction(
        &self,
        f: &Factor,
        sc: &Scaling,
        r_d: &Primal,
        r_eq: &[V12],
        r_in: &Ineq,
        w_xi: &Ineq,
    ) -> (Primal, Vec<V12>, Ineq, Ineq) {
        // dy = Sigma (G dw + r_in + W^T xi); the reduced system's gradient
        // g = r_d + G^T Sigma (r_in + W^T xi).
        let mut base = r_in.clone();
        add(&mut base, w_xi, 1.0);
        let sb = self.sigma_times(sc, &base);
        let mut g = Primal {
            z: r_d.z.clone(),
            x: r_d.x.clone(),
            t: r_d.t,
        };
        self.gt_times_add(&sb, &mut g);
        let e: Vec<V12> = r_eq.iter().map(|v| -v).collect();
        let (d, nu) = self.solve(f, &g, &e);
        let gd = self.g_times(&d.z, &d.x[self.n], &d.t);
        let mut ds = r_in.clone();
        add(&mut ds, &gd, 1.0);
        scale(&mut ds, -1.0);
        let mut inner = gd;
        add(&mut inner, &base, 1.0);
        let dy = self.sigma_times(sc, &inner);
        (d, nu, ds, dy)
    }

    /// [`Self::direction`] with iterative refinement: the reduced system carries the
    /// scalings of active rows, which grow without bound near the solution, and its
    /// multipliers lose digits to them; the residual of the full Newton system (its
    /// stationarity and dynamics rows; the cone rows hold by construction) is solved for
    /// with the same factorisation and added, at most twice.
    #[allow(clippy::too_many_arguments)]
    fn refined_direction(
        &self,
        f: &Factor,
        sc: &Scaling,
        r_d: &Primal,
        r_eq: &[V12],
        r_in: &Ineq,
        w_xi: &Ineq,
        tol: f64,
    ) -> (Primal, Vec<V12>, Ineq, Ineq) {
        let (mut d, mut nu, mut ds, mut dy) = self.direction(f, sc, r_d, r_eq, r_in, w_xi);
        let zero = Ineq::zeros(self);
        for _ in 0..2 {
            let step = Point {
                z: d.z.clone(),
                x: d.x.clone(),
                t: d.t,
                nu: nu.clone(),
                s_half: Vec::new(),
                y_half: dy.half.clone(),
                s_term: Vec::new(),
                y_term: dy.term.clone(),
                s_soc: Vec::new(),
                y_soc: dy.soc.clone(),
            };
            // P dw + A_eq^T dnu + G^T dy + r_d, and A_eq dw + r_eq.
            let mut e1 = self.dual_residual(&step);
            for j in 0..self.n {
                e1.z[j] += r_d.z[j] - self.rz[j];
                e1.x[j + 1] += r_d.x[j + 1] - self.qx[j + 1];
            }
            e1.t += r_d.t - self.qt;
            let e2: Vec<V12> = self
                .equality_residual(&step)
                .iter()
                .zip(&self.c)
                .zip(r_eq)
                .map(|((e, c), r)| e + c + r)
                .collect();
            let err =
                e1.z.iter()
                    .chain(&e1.x)
                    .chain(&e2)
                    .fold(e1.t.amax(), |m, v| m.max(v.amax()));
            if err <= tol {
                break;
            }
            let (cd, cnu, cds, cdy) = self.direction(f, sc, &e1, &e2, &zero, &zero);
            for j in 0..self.n {
                d.z[j] += cd.z[j];
                d.x[j + 1] += cd.x[j + 1];
                nu[j] += cnu[j];
            }
            d.t += cd.t;
            add(&mut ds, &cds, 1.0);
            add(&mut dy, &cdy, 1.0);
        }
        (d, nu, ds, dy)
    }

    /// Solves the subproblem from the standard starting point.
    pub(super) fn solve_ipm(&self, tol: Tolerances) -> Outcome {
        let n = self.n;
        let nh = self.nh();
        let m_deg = (n * 4 * nh + 36 + n * 4) as f64;
        let hv = self.h_vec();
        // The start of CVXOPT: the Newton system with unit scalings, then s and y moved
        // into their cones' interiors.
        let unit = Scaling {
            half: vec![(1.0, 1.0, 1.0); n * 4 * nh],
            term: vec![[(1.0, 1.0, 1.0); 3]; 12],
            soc: vec![
                Soc {
                    w: Matrix4::identity(),
                    w_inv: Matrix4::identity(),
                    lambda: Vector4::new(1.0, 0.0, 0.0, 0.0),
                    sigma: Matrix4::identity(),
                };
                n * 4
            ],
        };
        let Some(f0) = self.factor(&unit) else {
            return self.failed(0);
        };
        let mut g = Primal {
            z: self.rz.clone(),
            x: self.qx.clone(),
            t: self.qt,
        };
        let mut neg_h = hv.clone();
        scale(&mut neg_h, -1.0);
        self.gt_times_add(&neg_h, &mut g);
        let (w0, nu0) = self.solve(&f0, &g, &self.c);
        let gw = self.g_times(&w0.z, &w0.x[n], &w0.t);
        let mut s = hv.clone();
        add(&mut s, &gw, -1.0);
        let mut y = s.clone();
        scale(&mut y, -1.0);
        into_interior(&mut s);
        into_interior(&mut y);
        let mut p = Point {
            z: w0.z,
            x: w0.x,
            t: w0.t,
            nu: nu0,
            s_half: s.half,
            y_half: y.half,
            s_term: s.term,
            y_term: y.term,
            s_soc: s.soc,
            y_soc: y.soc,
        };
        let scale_q = 1.0
            + self
                .rz
                .iter()
                .chain(&self.qx)
                .fold(self.qt.amax(), |m, v| m.max(v.amax()));
        let scale_b = 1.0 + self.c.iter().fold(hv.amax(), |m, v| m.max(v.amax()));
        let mut almost: Option<(Point, usize)> = None;
        let give_up = |almost: Option<(Point, usize)>, it: usize| match almost {
            Some((point, _)) => Outcome {
                point,
                iterations: it,
                solved: true,
            },
            None => self.failed(it),
        };
        for it in 0..tol.max_iter {
            let s = Ineq {
                half: p.s_half.clone(),
                term: p.s_term.clone(),
                soc: p.s_soc.clone(),
            };
            let y = Ineq {
                half: p.y_half.clone(),
                term: p.y_term.clone(),
                soc: p.y_soc.clone(),
            };
            let r_d = self.dual_residual(&p);
            let r_eq = self.equality_residual(&p);
            let mut r_in = self.g_times(&p.z, &p.x[n], &p.t);
            add(&mut r_in, &s, 1.0);
            add(&mut r_in, &hv, -1.0);
            let gap = s.dot(&y);
            let obj = self.objective(&p);
            let res_d = r_d
                .z
                .iter()
                .chain(&r_d.x)
                .fold(r_d.t.amax(), |m, v| m.max(v.amax()));
            let res_p = r_eq.iter().fold(r_in.amax(), |m, v| m.max(v.amax()));
            if res_d <= tol.feas * scale_q
                && res_p <= tol.feas * scale_b
                && (gap <= tol.gap || gap <= tol.gap * obj.abs())
            {
                return Outcome {
                    point: p,
                    iterations: it,
                    solved: true,
                };
            }
            // Clarabel's reduced tolerances: a point this close is kept, and returned if
            // the iterations cannot go on (a step lost to rounding near the solution, the
            // scalings past a factorisation's reach), as Clarabel's `AlmostSolved`.
            if res_d <= 1e-4 * scale_q
                && res_p <= 1e-4 * scale_b
                && (gap <= 5e-5 || gap <= 5e-5 * obj.abs())
            {
                almost = Some((p.clone(), it));
            }
            let mu = gap / m_deg;
            let sc = Scaling {
                half: s
                    .half
                    .iter()
                    .zip(&y.half)
                    .map(|(s, y)| orthant(*s, *y))
                    .collect(),
                term: s
                    .term
                    .iter()
                    .zip(&y.term)
                    .map(|(s, y)| std::array::from_fn(|k| orthant(s[k], y[k])))
                    .collect(),
                soc: s
                    .soc
                    .iter()
                    .zip(&y.soc)
                    .map(|(s, y)| nt_scaling(s, y))
                    .collect(),
            };
            let Some(f) = self.factor(&sc) else {
                return give_up(almost, it);
            };
            // The affine direction: lambda o (W^-T ds + W dy) = -lambda o lambda, so
            // xi = -lambda and W^T xi = -s.
            let mut w_xi = s.clone();
            scale(&mut w_xi, -1.0);
            let (_, _, ds_a, dy_a) =
                self.refined_direction(&f, &sc, &r_d, &r_eq, &r_in, &w_xi, 1e-3 * tol.feas);
            let a_aff = step_length(&s, &ds_a).min(step_length(&y, &dy_a)).min(1.0);
            let mut s_a = s.clone();
            add(&mut s_a, &ds_a, a_aff);
            let mut y_a = y.clone();
            add(&mut y_a, &dy_a, a_aff);
            let sigma = (s_a.dot(&y_a) / gap).clamp(0.0, 1.0).powi(3);
            // The combined direction: d = -lambda o lambda - (W^-T ds_a) o (W dy_a)
            // + sigma mu e; xi = lambda \ d.
            let mut w_xi = Ineq::zeros(self);
            for (k, sc) in sc.half.iter().enumerate() {
                let (w, l, _) = *sc;
                let d = -l * l - (ds_a.half[k] / w) * (w * dy_a.half[k]) + sigma * mu;
                w_xi.half[k] = w * d / l;
            }
            for (i, sct) in sc.term.iter().enumerate() {
                for (k, &(w, l, _)) in sct.iter().enumerate() {
                    let d = -l * l - (ds_a.term[i][k] / w) * (w * dy_a.term[i][k]) + sigma * mu;
                    w_xi.term[i][k] = w * d / l;
                }
            }
            for (k, c) in sc.soc.iter().enumerate() {
                let mut d = -jordan(&c.lambda, &c.lambda)
                    - jordan(&(c.w_inv * ds_a.soc[k]), &(c.w * dy_a.soc[k]));
                d[0] += sigma * mu;
                w_xi.soc[k] = c.w * jordan_div(&c.lambda, &d);
            }
            let (dw, dnu, ds, dy) =
                self.refined_direction(&f, &sc, &r_d, &r_eq, &r_in, &w_xi, 1e-3 * tol.feas);
            let alpha = (0.99 * step_length(&s, &ds).min(step_length(&y, &dy))).min(1.0);
            for j in 0..n {
                p.z[j] += dw.z[j] * alpha;
                p.x[j + 1] += dw.x[j + 1] * alpha;
                p.nu[j] += dnu[j] * alpha;
            }
            p.t += dw.t * alpha;
            let mut s = s;
            add(&mut s, &ds, alpha);
            let mut y = y;
            add(&mut y, &dy, alpha);
            (p.s_half, p.s_term, p.s_soc) = (s.half, s.term, s.soc);
            (p.y_half, p.y_term, p.y_soc) = (y.half, y.term, y.soc);
            let finite = p.nu.iter().all(|v| v.iter().all(|c| c.is_finite()));
            if !alpha.is_finite() || alpha <= 0.0 || !finite {
                return give_up(almost, it + 1);
            }
        }
        give_up(almost, tol.max_iter)
    }

    fn failed(&self, iterations: usize) -> Outcome {
        let n = self.n;
        let nh = self.nh();
        Outcome {
            point: Point {
                z: vec![V12::zeros(); n],
                x: vec![V12::zeros(); n + 1],
                t: V12::zeros(),
                nu: vec![V12::zeros(); n],
                s_half: vec![0.0; n * 4 * nh],
                y_half: vec![0.0; n * 4 * nh],
                s_term: vec![[0.0; 3]; 12],
                y_term: vec![[0.0; 3]; 12],
                s_soc: vec![Vector4::zeros(); n * 4],
                y_soc: vec![Vector4::zeros(); n * 4],
            },
            iterations,
            solved: false,
        }
    }

    /// 1/2 w^T P w + q^T w.
    pub(super) fn objective(&self, p: &Point) -> f64 {
        let g = self.objective_gradient(p);
        let mut v = 0.0;
        for j in 0..self.n {
            v += 0.5 * p.z[j].dot(&(g.z[j] + self.rz[j]));
            v += 0.5 * p.x[j + 1].dot(&(g.x[j + 1] + self.qx[j + 1]));
        }
        v + self.qt.dot(&p.t)
    }
}

fn add(u: &mut Ineq, v: &Ineq, a: f64) {
    for (x, y) in u.half.iter_mut().zip(&v.half) {
        *x += a * y;
    }
    for (x, y) in u.term.iter_mut().zip(&v.term) {
        for k in 0..3 {
            x[k] += a * y[k];
        }
    }
    for (x, y) in u.soc.iter_mut().zip(&v.soc) {
        *x += y * a;
    }
}

fn scale(u: &mut Ineq, a: f64) {
    u.half.iter_mut().for_each(|x| *x *= a);
    u.term.iter_mut().flatten().for_each(|x| *x *= a);
    u.soc.iter_mut().for_each(|x| *x *= a);
}

/// The largest step in (0, inf) that keeps u + a d in the cones.
fn step_length(u: &Ineq, d: &Ineq) -> f64 {
    let mut a = f64::INFINITY;
    for (u, d) in u.half.iter().zip(&d.half) {
        a = a.min(orthant_step(*u, *d));
    }
    for (u, d) in u.term.iter().zip(&d.term) {
        for k in 0..3 {
            a = a.min(orthant_step(u[k], d[k]));
        }
    }
    for (u, d) in u.soc.iter().zip(&d.soc) {
        a = a.min(soc_step(u, d));
    }
    a
}

/// u + (1 + a) e when u is not in the cones' interior by a margin, a its most negative
/// eigenvalue (CVXOPT's start).
fn into_interior(u: &mut Ineq) {
    let mut worst = f64::NEG_INFINITY;
    for v in &u.half {
        worst = worst.max(-v);
    }
    for v in u.term.iter().flatten() {
        worst = worst.max(-v);
    }
    for v in &u.soc {
        worst = worst.max(Vector3::new(v[1], v[2], v[3]).norm() - v[0]);
    }
    if worst >= -1e-8 {
        let shift = 1.0 + worst.max(0.0);
        u.half.iter_mut().for_each(|x| *x += shift);
        u.term.iter_mut().flatten().for_each(|x| *x += shift);
        u.soc.iter_mut().for_each(|x| x[0] += shift);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scaling's defining identities: W y = W^-1 s = lambda, W W^-1 = I, on random
    /// interior points.
    #[test]
    fn nesterov_todd_scaling_maps_s_and_y_to_the_same_point() {
        let pts = [
            (
                Vector4::new(2.0, 0.3, -0.5, 1.0),
                Vector4::new(1.5, -0.2, 0.4, 0.1),
            ),
            (
                Vector4::new(10.0, 9.0, 0.1, -1.0),
                Vector4::new(0.01, 0.0, 0.005, 0.0),
            ),
        ];
        for (s, y) in pts {
            let c = nt_scaling(&s, &y);
            assert!((c.w * y - c.w_inv * s).amax() < 1e-12, "{s} {y}");
            assert!((c.w * c.w_inv - Matrix4::identity()).amax() < 1e-12);
            assert!((c.lambda - c.w * y).amax() < 1e-15);
            // lambda o lambda's scalar part is s^T y.
            assert!((jordan(&c.lambda, &c.lambda)[0] - s.dot(&y)).abs() < 1e-12);
        }
    }

    /// The written-out inverse against nalgebra's, and a matrix that is not positive
    /// definite refused.
    #[test]
    fn the_spd_inverse_is_the_inverse() {
        let b = M12::from_fn(|i, k| ((i * 7 + k * 3) % 11) as f64 / 11.0 - 0.4);
        let m = b * b.transpose() + M12::identity() * 0.1;
        let inv = spd_inverse(&m).expect("positive definite");
        assert!((inv * m - M12::identity()).amax() < 1e-10);
        let want = m.try_inverse().expect("invertible");
        assert!((inv - want).amax() < 1e-9 * want.amax());
        let mut bad = m;
        bad[(5, 5)] = -10.0;
        assert!(spd_inverse(&bad).is_none());
    }

    /// The inverse Jordan product, and the cone's step: to the boundary, exactly.
    #[test]
    fn jordan_division_and_the_cone_s_step() {
        let l = Vector4::new(2.0, 0.3, -0.5, 1.0);
        let d = Vector4::new(0.7, -1.0, 0.2, 0.4);
        assert!((jordan(&l, &jordan_div(&l, &d)) - d).amax() < 1e-14);
        let u = Vector4::new(1.0, 0.0, 0.0, 0.0);
        // Along (0, 1, 0, 0) the boundary is at a = 1; along (-1, 0, 0, 0) at a = 1 too.
        assert!((soc_step(&u, &Vector4::new(0.0, 1.0, 0.0, 0.0)) - 1.0).abs() < 1e-15);
        assert!((soc_step(&u, &Vector4::new(-1.0, 0.0, 0.0, 0.0)) - 1.0).abs() < 1e-15);
        assert!(soc_step(&u, &Vector4::new(1.0, 0.5, 0.0, 0.0)).is_infinite());
        let a = soc_step(&l, &d.scale(-3.0));
        assert!(det(&(l + d.scale(-3.0 * a))).abs() < 1e-12);
    }
}
