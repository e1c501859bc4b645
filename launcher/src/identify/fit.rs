//! The estimators of `launcher identify`: linear least squares with the standard errors of
//! its coefficients, Student's t quantile for their 95 % intervals, and the first-order
//! step response (6) fitted to a series of steps (variable projection, then Gauss-Newton).

use nalgebra::{DMatrix, DVector};

/// One estimated figure: its value, standard error and 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Estimate {
    /// The estimate.
    pub value: f64,
    /// Its standard error.
    pub se: f64,
    /// The 95 % interval's lower end.
    pub lo: f64,
    /// The 95 % interval's upper end.
    pub hi: f64,
}

impl Estimate {
    /// `value` with standard error `se` on `dof` degrees of freedom.
    pub fn new(value: f64, se: f64, dof: usize) -> Self {
        let half = t95(dof) * se;
        Self {
            value,
            se,
            lo: value - half,
            hi: value + half,
        }
    }
}

/// The two-sided 95 % quantile of Student's t with `dof` degrees of freedom (the normal's
/// 1.959964 for many): the tables' for 1 to 6, the Cornish-Fisher expansion in 1/dof beyond
/// (within 5e-5 of the tables from 7 on).
pub fn t95(dof: usize) -> f64 {
    let z = 1.959_963_984_540_054_f64;
    match dof {
        0 => f64::INFINITY,
        1 => 12.706_204_736_174_7,
        2 => 4.302_652_729_749_464,
        3 => 3.182_446_305_284_263,
        4 => 2.776_445_105_197_799,
        5 => 2.570_581_835_636_314,
        6 => 2.446_911_851_144_969,
        n => {
            let v = n as f64;
            let (z3, z5, z7, z9) = (z.powi(3), z.powi(5), z.powi(7), z.powi(9));
            z + (z3 + z) / (4.0 * v)
                + (5.0 * z5 + 16.0 * z3 + 3.0 * z) / (96.0 * v * v)
                + (3.0 * z7 + 19.0 * z5 + 17.0 * z3 - 15.0 * z) / (384.0 * v.powi(3))
                + (79.0 * z9 + 776.0 * z7 + 1482.0 * z5 - 1920.0 * z3 - 945.0 * z)
                    / (92160.0 * v.powi(4))
        }
    }
}

/// A linear least-squares fit.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearFit {
    /// The coefficients, with their standard errors and intervals.
    pub coef: Vec<Estimate>,
    /// RMS of the residuals.
    pub rms: f64,
    /// Degrees of freedom (points less coefficients).
    pub dof: usize,
}

/// Fits `y ~ X c` (rows of X given) by least squares; `None` with fewer points than
/// coefficients or a rank-deficient X.
pub fn least_squares(rows: &[Vec<f64>], y: &[f64]) -> Option<LinearFit> {
    let (n, p) = (rows.len(), rows.first()?.len());
    if n < p || p == 0 {
        return None;
    }
    let x = DMatrix::from_fn(n, p, |i, j| rows[i][j]);
    let yv = DVector::from_column_slice(y);
    let xtx = x.transpose() * &x;
    let inv = xtx.clone().try_inverse()?;
    let c = &inv * (x.transpose() * &yv);
    let r = &yv - &x * &c;
    let rss = r.norm_squared();
    let dof = n - p;
    let s2 = if dof > 0 { rss / dof as f64 } else { 0.0 };
    Some(LinearFit {
        coef: (0..p)
            .map(|j| Estimate::new(c[j], (s2 * inv[(j, j)]).max(0.0).sqrt(), dof))
            .collect(),
        rms: (rss / n as f64).sqrt(),
        dof,
    })
}

/// A quadratic `[k2, k1, k0]` at `u`.
pub fn poly(k: &[f64; 3], u: f64) -> f64 {
    (k[0] * u + k[1]) * u + k[2]
}

/// One step of a series: its samples, one a tick from the tick its input changed.
pub struct Step<'a> {
    /// The samples.
    pub y: &'a [f64],
}

/// The first-order response fitted to a series of steps.
#[derive(Debug, Clone)]
pub struct FirstOrder {
    /// The per-tick factor g of y_k = L + (P - L) g^k.
    pub g: Estimate,
    /// Each step's final level L, with its standard error.
    pub levels: Vec<Estimate>,
    /// RMS of the residuals.
    pub rms: f64,
}

/// Fits y_k = L_j + (P_j - L_j) g^k to every step j (a level and a start each, the factor g
/// shared): the response of a first-order lag to a step, sampled every tick. Variable
/// projection (for each g the levels by least squares, g by golden section), then
/// Gauss-Newton on every parameter for the optimum and the covariance.
pub fn first_order(steps: &[Step]) -> Option<FirstOrder> {
    let m = steps.len();
    let n: usize = steps.iter().map(|s| s.y.len()).sum();
    if m == 0 || n < 2 * m + 2 {
        return None;
    }
    // For a given g, each step's (L, P) by 2x2 least squares: basis 1 - g^k and g^k.
    let levels_at = |g: f64| -> (Vec<(f64, f64)>, f64) {
        let mut out = Vec::with_capacity(m);
        let mut rss = 0.0;
        for s in steps {
            let (mut aa, mut ab, mut bb, mut ay, mut by) = (0.0, 0.0, 0.0, 0.0, 0.0);
            let mut gk = 1.0;
            for &y in s.y {
                let (a, b) = (1.0 - gk, gk);
                aa += a * a;
                ab += a * b;
                bb += b * b;
                ay += a * y;
                by += b * y;
                gk *= g;
            }
            let det = aa * bb - ab * ab;
            let (l, p) = if det.abs() > 1e-300 {
                ((ay * bb - by * ab) / det, (by * aa - ay * ab) / det)
            } else {
                (ay / aa.max(1e-300), 0.0)
            };
            let mut gk = 1.0;
            for &y in s.y {
                let r = y - (l + (p - l) * gk);
                rss += r * r;
                gk *= g;
            }
            out.push((l, p));
        }
        (out, rss)
    };
    // Golden section over g in (0, 1).
    let (mut a, mut b) = (1e-3, 1.0 - 1e-9);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - phi * (b - a), a + phi * (b - a));
    let (mut fc, mut fd) = (levels_at(c).1, levels_at(d).1);
    for _ in 0..200 {
        if (b - a) < 1e-14 {
            break;
        }
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - phi * (b - a);
            fc = levels_at(c).1;
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + phi * (b - a);
            fd = levels_at(d).1;
        }
    }
    let mut g = 0.5 * (a + b);
    let (lp, _) = levels_at(g);
    let mut l: Vec<f64> = lp.iter().map(|x| x.0).collect();
    let mut p: Vec<f64> = lp.iter().map(|x| x.1).collect();
    // Gauss-Newton on (g, L_1, P_1, ..., L_m, P_m): J^T J accumulated sample by sample
    // (each sample touches g and its own step's two).
    let dim = 1 + 2 * m;
    let normal = |g: f64, l: &[f64], p: &[f64]| {
        let mut jtj = DMatrix::<f64>::zeros(dim, dim);
        let mut jtr = DVector::<f64>::zeros(dim);
        let mut rss = 0.0;
        for (j, s) in steps.iter().enumerate() {
            let (il, ip) = (1 + 2 * j, 2 + 2 * j);
            let mut gk = 1.0;
            let mut gk1 = 0.0; // g^(k-1)
            for (k, &y) in s.y.iter().enumerate() {
                let r = y - (l[j] + (p[j] - l[j]) * gk);
                let dg = (p[j] - l[j]) * k as f64 * gk1;
                let (dl, dp) = (1.0 - gk, gk);
                let idx = [0, il, ip];
                let der = [dg, dl, dp];
                for u in 0..3 {
                    jtr[idx[u]] += der[u] * r;
                    for v in 0..3 {
                        jtj[(idx[u], idx[v])] += der[u] * der[v];
                    }
                }
                rss += r * r;
                gk1 = gk;
                gk *= g;
            }
        }
        (jtj, jtr, rss)
    };
    for _ in 0..5 {
        let (jtj, jtr, _) = normal(g, &l, &p);
        let Some(delta) = jtj.clone().lu().solve(&jtr) else {
            break;
        };
        let g_next = g + delta[0];
        if !(g_next > 0.0 && g_next < 1.0) {
            break;
        }
        g = g_next;
        for j in 0..m {
            l[j] += delta[1 + 2 * j];
            p[j] += delta[2 + 2 * j];
        }
    }
    let (jtj, _, rss) = normal(g, &l, &p);
    let dof = n - dim;
    let s2 = rss / dof as f64;
    let cov = jtj.try_inverse()?;
    let se = |i: usize| (s2 * cov[(i, i)]).max(0.0).sqrt();
    Some(FirstOrder {
        g: Estimate::new(g, se(0), dof),
        levels: (0..m)
            .map(|j| Estimate::new(l[j], se(1 + 2 * j), dof))
            .collect(),
        rms: (rss / n as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The t quantile against the tables (two-sided 95 %).
    #[test]
    fn t_quantiles_match_the_tables() {
        for (dof, table) in [
            (1, 12.7062),
            (2, 4.3027),
            (3, 3.1824),
            (5, 2.5706),
            (7, 2.3646),
            (8, 2.3060),
            (10, 2.2281),
            (30, 2.0423),
            (1000, 1.9623),
        ] {
            assert!((t95(dof) - table).abs() < 1e-4, "dof {dof}: {}", t95(dof));
        }
    }

    /// A hand-worked line: y = 2 + 3 x at x = 0, 1, 2, 3 with residuals +-0.1 alternating
    /// (+0.1, -0.1, -0.1, +0.1: orthogonal to 1 and x) leaves the line exact, and its
    /// standard errors are s sqrt(diag((X^T X)^-1)), s^2 = 0.04 / 2.
    #[test]
    fn a_line_by_hand() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let e = [0.1, -0.1, -0.1, 0.1];
        let rows: Vec<Vec<f64>> = x.iter().map(|&x| vec![1.0, x]).collect();
        let y: Vec<f64> = x.iter().zip(e).map(|(x, e)| 2.0 + 3.0 * x + e).collect();
        let f = least_squares(&rows, &y).expect("a fit");
        assert!((f.coef[0].value - 2.0).abs() < 1e-12 && (f.coef[1].value - 3.0).abs() < 1e-12);
        // X^T X = [[4, 6], [6, 14]], its inverse [[14, -6], [-6, 4]] / 20.
        let s2 = 0.04 / 2.0;
        assert!((f.coef[0].se - (s2 * 14.0 / 20.0_f64).sqrt()).abs() < 1e-12);
        assert!((f.coef[1].se - (s2 * 4.0 / 20.0_f64).sqrt()).abs() < 1e-12);
        assert_eq!(f.dof, 2);
        assert!(
            (0.5 * (f.coef[1].hi - f.coef[1].lo) - 4.302_652_729_749_464 * f.coef[1].se).abs()
                < 1e-12
        );
    }

    /// Noise-free exponential steps give g and the levels back to rounding.
    #[test]
    fn a_first_order_fit_recovers_noise_free_steps() {
        let g = (-0.001_f64 / 0.02).exp();
        let series = [(0.0, 3.0), (3.0, 1.0), (1.0, 5.5)];
        let ys: Vec<Vec<f64>> = series
            .iter()
            .map(|&(p, l)| (0..300).map(|k| l + (p - l) * g.powi(k)).collect())
            .collect();
        let steps: Vec<Step> = ys.iter().map(|y| Step { y }).collect();
        let f = first_order(&steps).expect("a fit");
        assert!((f.g.value - g).abs() < 1e-12, "{} against {g}", f.g.value);
        for (e, (p, l)) in f.levels.iter().zip(series) {
            assert!((e.value - l).abs() < 1e-10);
            let _ = p;
        }
    }
}
