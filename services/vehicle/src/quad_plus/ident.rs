//! Identification of one attitude axis from a flight record (seed 003's square-signal mode):
//! the first-order model from the commanded torque to the angular acceleration,
//!
//! ```text
//! tau v' + v = u,    p' = G v,
//! ```
//!
//! u the commanded torque about the axis, v the torque the rotors make (their speed lags the
//! command by the motor time constant tau), p the body rate, G = 1 / I the inverse inertia.
//! Sampled at dt with the command held over each step, as the plant flies it, exactly (zero-
//! order hold): with e = exp(-dt / tau),
//! `p[k+1] - p[k] = G x[k]`, `x[k] = dt u[k] - tau (1 - e) (u[k] - v[k])` (the integral of v
//! over the step) and `v[k+1] = u[k] + e (v[k] - u[k])`. The rates are fitted as levels,
//! `p[k] = p0 + G X[k]` with `X[k] = x[0] + ... + x[k-1]`: a rate sensor's noise is white
//! on the levels, where on the increments it would be differenced (correlated, and the
//! increments' least-squares errors would be wrong by orders of magnitude). For each tau,
//! p0 and G are linear least squares; tau is the one of least residual (a grid, then a
//! golden-section search in the best cell). Their standard errors: G's of the linear fit
//! at the best tau, tau's from the residual's curvature there (the profile's Gauss-Newton
//! approximation, var(tau) = 2 s^2 / rss''(tau), s^2 = rss / (n - 3)).

/// A fitted first-order axis model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFit {
    /// G (rad/s^2 per N m): the inverse of the axis's inertia.
    pub gain: f64,
    /// G's standard error.
    pub gain_se: f64,
    /// tau (s): the lag from command to torque.
    pub time_constant_s: f64,
    /// tau's standard error.
    pub time_constant_se: f64,
    /// Degrees of freedom of the residual (the rates less the three parameters).
    pub dof: usize,
    /// RMS of the rates the model leaves unexplained (rad/s).
    pub residual_rms: f64,
    /// RMS of the rates about their mean, for scale (rad/s).
    pub rate_rms: f64,
}

/// For lag `tau`: the gain of least squares, the residual sum of squares, the regressor's
/// centred sum of squares, and the rates' centred sum of squares.
fn gain_for(u: &[f64], p: &[f64], dt: f64, tau: f64) -> (f64, f64, f64, f64) {
    let e = (-dt / tau).exp();
    let n = u.len().min(p.len());
    let mut v = 0.0;
    let mut x_sum = 0.0;
    let mut xs = Vec::with_capacity(n);
    for &uk in &u[..n] {
        xs.push(x_sum);
        x_sum += dt * uk - tau * (1.0 - e) * (uk - v);
        v = uk + e * (v - uk);
    }
    let nf = n as f64;
    let (xm, pm) = (xs.iter().sum::<f64>() / nf, p[..n].iter().sum::<f64>() / nf);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in xs.iter().zip(&p[..n]) {
        let (dx, dy) = (x - xm, y - pm);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    if sxx <= 0.0 {
        return (0.0, syy, 0.0, syy);
    }
    let g = sxy / sxx;
    // The residual summed again, not as syy - g sxy (which cancels to rounding).
    let rss = xs
        .iter()
        .zip(&p[..n])
        .map(|(x, y)| (y - pm - g * (x - xm)).powi(2))
        .sum();
    (g, rss, sxx, syy)
}

/// Fits the axis model to commands `u` (N m) and rates `p` (rad/s), both sampled every `dt`
/// (s), `u[k]` held over the step from `p[k]` to `p[k+1]`; the lag searched in
/// `[tau_lo, tau_hi]`. `None` without excitation (fewer than 3 samples, or u all zero).
pub fn fit_axis(u: &[f64], p: &[f64], dt: f64, tau_lo: f64, tau_hi: f64) -> Option<AxisFit> {
    let n = u.len().min(p.len());
    if n < 3 || u.iter().all(|x| *x == 0.0) || !(dt > 0.0 && tau_lo > 0.0 && tau_hi > tau_lo) {
        return None;
    }
    let cost = |tau: f64| gain_for(u, p, dt, tau).1;
    // A logarithmic grid, then golden section in the best cell.
    const CELLS: usize = 60;
    let r = (tau_hi / tau_lo).powf(1.0 / CELLS as f64);
    let grid: Vec<f64> = (0..=CELLS).map(|i| tau_lo * r.powi(i as i32)).collect();
    let best = (0..=CELLS)
        .min_by(|&i, &j| cost(grid[i]).total_cmp(&cost(grid[j])))
        .expect("a grid");
    let (mut lo, mut hi) = (grid[best.saturating_sub(1)], grid[(best + 1).min(CELLS)]);
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
    let (mut fa, mut fb) = (cost(a), cost(b));
    for _ in 0..60 {
        if fa < fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - phi * (hi - lo);
            fa = cost(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + phi * (hi - lo);
            fb = cost(b);
        }
    }
    let tau = 0.5 * (lo + hi);
    let (gain, rss, sxx, syy) = gain_for(u, p, dt, tau);
    let dof = n.saturating_sub(3);
    let s2 = rss / dof.max(1) as f64;
    let h = 1e-3 * tau;
    let curvature = (cost(tau + h) - 2.0 * rss + cost(tau - h)) / (h * h);
    let time_constant_se = if curvature > 0.0 {
        (2.0 * s2 / curvature).sqrt()
    } else {
        f64::INFINITY
    };
    Some(AxisFit {
        gain,
        gain_se: (s2 / sxx).sqrt(),
        time_constant_s: tau,
        time_constant_se,
        dof,
        residual_rms: (rss / n as f64).sqrt(),
        rate_rms: (syy / n as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 s square of +-a from t = 0.
    fn square(t: f64, a: f64) -> f64 {
        if t.rem_euclid(1.0) < 0.5 { a } else { -a }
    }

    /// `n` ticks of the sampled model itself (G = 1 / 0.0201, tau = 0.05, dt = 1 ms) under
    /// the square and a rate feedback: the commands and the rates, each rate plus `noise()`.
    fn sampled(n: usize, mut noise: impl FnMut() -> f64) -> (Vec<f64>, Vec<f64>) {
        let (dt, gain, tau): (f64, f64, f64) = (1e-3, 1.0 / 0.0201, 0.05);
        let e = (-dt / tau).exp();
        let (mut v, mut p) = (0.0, 0.0);
        let mut us = Vec::new();
        let mut ps = vec![0.0];
        for k in 0..n {
            let u = square(k as f64 * dt, 0.05) - 0.3 * p;
            p += gain * (dt * u - tau * (1.0 - e) * (u - v));
            v = u + e * (v - u);
            us.push(u);
            ps.push(p + noise());
        }
        (us, ps)
    }

    /// Records from the sampled model itself: the fit finds its gain and lag exactly.
    #[test]
    fn the_fit_recovers_the_sampled_model() {
        let (dt, gain, tau): (f64, f64, f64) = (1e-3, 1.0 / 0.0201, 0.05);
        let (us, ps) = sampled(4000, || 0.0);
        let f = fit_axis(&us, &ps, dt, 0.005, 0.5).expect("a fit");
        assert!((f.gain / gain - 1.0).abs() < 1e-6, "{f:?}");
        assert!((f.time_constant_s / tau - 1.0).abs() < 1e-4, "{f:?}");
        assert!(f.residual_rms < 1e-9 * f.rate_rms.max(1.0), "{f:?}");
    }

    /// Records from the continuous model, integrated by Euler steps 1000 times finer than
    /// sampled: the fit is off by that integration's error only, under 0.1 %.
    #[test]
    fn the_fit_recovers_a_continuous_axis() {
        let (dt, gain, tau) = (1e-3, 1.0 / 0.0201, 0.05);
        let h = dt / 1000.0;
        let (mut v, mut p) = (0.0, 0.0);
        let mut us = Vec::new();
        let mut ps = vec![0.0];
        for k in 0..4000 {
            let u = square(k as f64 * dt, 0.05) - 0.3 * p;
            for _ in 0..1000 {
                p += h * gain * v;
                v += h / tau * (u - v);
            }
            us.push(u);
            ps.push(p);
        }
        let f = fit_axis(&us, &ps, dt, 0.005, 0.5).expect("a fit");
        assert!((f.gain / gain - 1.0).abs() < 1e-3, "{f:?}");
        assert!((f.time_constant_s / tau - 1.0).abs() < 1e-3, "{f:?}");
    }

    /// Rates with white noise (a gyro's 5 mrad/s) over 40 records: the mean fit within three
    /// standard errors of the mean of the truth, and the standard errors each fit reports
    /// within 40 % of the fits' spread.
    #[test]
    fn the_standard_errors_are_the_noise_s_spread() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let (dt, gain, tau): (f64, f64, f64) = (1e-3, 1.0 / 0.0201, 0.05);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let gyro = Normal::new(0.0, 0.005).expect("a normal");
        let fits: Vec<AxisFit> = (0..40)
            .map(|_| {
                let (us, ps) = sampled(5000, || gyro.sample(&mut rng));
                fit_axis(&us, &ps, dt, 0.005, 0.5).expect("a fit")
            })
            .collect();
        let spread = |x: &dyn Fn(&AxisFit) -> f64| {
            let m = fits.iter().map(x).sum::<f64>() / fits.len() as f64;
            let var = fits.iter().map(|f| (x(f) - m).powi(2)).sum::<f64>();
            (m, (var / (fits.len() - 1) as f64).sqrt())
        };
        let (g_mean, g_sd) = spread(&|f| f.gain);
        let (t_mean, t_sd) = spread(&|f| f.time_constant_s);
        let g_se = fits.iter().map(|f| f.gain_se).sum::<f64>() / fits.len() as f64;
        let t_se = fits.iter().map(|f| f.time_constant_se).sum::<f64>() / fits.len() as f64;
        eprintln!("G: se {g_se:.4e}, spread {g_sd:.4e}; tau: se {t_se:.4e}, spread {t_sd:.4e}");
        assert!(
            (g_mean - gain).abs() < 3.0 * g_sd / 40f64.sqrt(),
            "{g_mean} {g_sd}"
        );
        assert!(
            (t_mean - tau).abs() < 3.0 * t_sd / 40f64.sqrt(),
            "{t_mean} {t_sd}"
        );
        assert!(
            (g_se / g_sd - 1.0).abs() < 0.4,
            "G: se {g_se}, spread {g_sd}"
        );
        assert!(
            (t_se / t_sd - 1.0).abs() < 0.4,
            "tau: se {t_se}, spread {t_sd}"
        );
    }

    #[test]
    fn no_excitation_no_fit() {
        assert_eq!(fit_axis(&[0.0; 10], &[0.0; 10], 1e-3, 0.005, 0.5), None);
        assert_eq!(fit_axis(&[1.0; 2], &[0.0; 2], 1e-3, 0.005, 0.5), None);
    }
}
