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
//! `p[k+1] - p[k] = G (dt u[k] - tau (1 - e) (u[k] - v[k]))` (the integral of v over the
//! step) and `v[k+1] = u[k] + e (v[k] - u[k])`. For each tau the gain G is linear least
//! squares; tau is the one of least residual (a grid, then a golden-section search in the
//! best cell).

/// A fitted first-order axis model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFit {
    /// G (rad/s^2 per N m): the inverse of the axis's inertia.
    pub gain: f64,
    /// tau (s): the lag from command to torque.
    pub time_constant_s: f64,
    /// RMS of the rate increments the model leaves unexplained (rad/s per step).
    pub residual_rms: f64,
    /// RMS of the rate increments themselves, for scale.
    pub increment_rms: f64,
}

/// The gain of least squares for lag `tau`, and the residual sum of squares.
fn gain_for(u: &[f64], p: &[f64], dt: f64, tau: f64) -> (f64, f64) {
    let e = (-dt / tau).exp();
    let mut v = 0.0;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for k in 0..u.len().min(p.len()).saturating_sub(1) {
        let x = dt * u[k] - tau * (1.0 - e) * (u[k] - v);
        v = u[k] + e * (v - u[k]);
        let y = p[k + 1] - p[k];
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    if sxx <= 0.0 {
        return (0.0, syy);
    }
    let g = sxy / sxx;
    (g, (syy - g * sxy).max(0.0))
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
    let (gain, rss) = gain_for(u, p, dt, tau);
    let steps = (n - 1) as f64;
    let inc = (1..n).map(|k| (p[k] - p[k - 1]).powi(2)).sum::<f64>();
    Some(AxisFit {
        gain,
        time_constant_s: tau,
        residual_rms: (rss / steps).sqrt(),
        increment_rms: (inc / steps).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1 s square of +-a from t = 0.
    fn square(t: f64, a: f64) -> f64 {
        if t.rem_euclid(1.0) < 0.5 { a } else { -a }
    }

    /// Records from the sampled model itself: the fit finds its gain and lag exactly.
    #[test]
    fn the_fit_recovers_the_sampled_model() {
        let (dt, gain, tau): (f64, f64, f64) = (1e-3, 1.0 / 0.0201, 0.05);
        let e = (-dt / tau).exp();
        let (mut v, mut p) = (0.0, 0.0);
        let mut us = Vec::new();
        let mut ps = vec![0.0];
        for k in 0..4000 {
            let u = square(k as f64 * dt, 0.05) - 0.3 * p;
            p += gain * (dt * u - tau * (1.0 - e) * (u - v));
            v = u + e * (v - u);
            us.push(u);
            ps.push(p);
        }
        let f = fit_axis(&us, &ps, dt, 0.005, 0.5).expect("a fit");
        assert!((f.gain / gain - 1.0).abs() < 1e-6, "{f:?}");
        assert!((f.time_constant_s / tau - 1.0).abs() < 1e-4, "{f:?}");
        assert!(f.residual_rms < 1e-9 * f.increment_rms.max(1.0), "{f:?}");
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

    #[test]
    fn no_excitation_no_fit() {
        assert_eq!(fit_axis(&[0.0; 10], &[0.0; 10], 1e-3, 0.005, 0.5), None);
        assert_eq!(fit_axis(&[1.0; 2], &[0.0; 2], 1e-3, 0.005, 0.5), None);
    }
}
