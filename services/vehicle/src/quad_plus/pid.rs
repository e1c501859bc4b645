//! A PID as a real flight controller needs it: derivative on the measurement through a
//! first-order filter (coefficient N), back-calculation anti-windup, output limits, and a
//! bumpless hand-over between modes; and its gains from pole placement on the linearised
//! single-axis model, J y'' + c y' = u delayed by the motors' first-order lag T_m.

use nalgebra::{Complex, DMatrix};

/// Gains and limits of one PID.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (per s).
    pub ki: f64,
    /// Derivative gain (s).
    pub kd: f64,
    /// Setpoint weight b of the proportional term (a 2-DOF PID): kp (b r - y). 1 is the
    /// classic PID; the loop's margins do not depend on it.
    pub b: f64,
    /// Derivative filter coefficient N (rad/s): D(s) = kd N s / (s + N).
    pub n: f64,
    /// Output limits [min, max].
    pub limits: [f64; 2],
    /// Back-calculation gain of the anti-windup (per s): the integrator is driven by
    /// kt (u_applied - u_computed).
    pub kt: f64,
}

/// One PID's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    /// Its gains.
    pub gains: PidGains,
    integral: f64,
    derivative: f64,
    last_y: Option<f64>,
}

impl Pid {
    /// A PID at rest.
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            integral: 0.0,
            derivative: 0.0,
            last_y: None,
        }
    }

    /// One step of `dt` for reference `r`, measurement `y` and feed-forward `ff`: the
    /// output, inside the limits.
    pub fn step(&mut self, r: f64, y: f64, ff: f64, dt: f64) -> f64 {
        let g = &self.gains;
        let e = r - y;
        // The first step starts as if the loop had long held the measurement as its
        // reference: the integral carries the proportional term's setpoint share
        // kp (1 - b) y that it would have built (without it a weight b < 1 would sag an
        // altitude loop started at 1 m by kp (1 - b) 1 m until the integral caught up; a
        // take-off from y = 0 starts from nothing and steps as designed).
        if self.last_y.is_none() {
            self.integral += g.kp * (1.0 - g.b) * y;
        }
        // Derivative of -y, filtered (backward Euler): no kick on a reference step.
        if let Some(last) = self.last_y {
            let tf = 1.0 / g.n;
            self.derivative = (tf * self.derivative - g.kd * (y - last)) / (tf + dt);
        }
        self.last_y = Some(y);
        let v = g.kp * (g.b * r - y) + self.integral + self.derivative + ff;
        let u = v.clamp(g.limits[0], g.limits[1]);
        self.integral += (g.ki * e + g.kt * (u - v)) * dt;
        u
    }

    /// Bumpless hand-over: the integral set so that, at reference `r` and measurement `y`,
    /// the output is `u` (the output of the mode handing over).
    pub fn handover(&mut self, u: f64, r: f64, y: f64, ff: f64) {
        self.integral = u - self.gains.kp * (self.gains.b * r - y) - self.derivative - ff;
        self.last_y = Some(y);
    }

    /// The integral term.
    pub fn integral(&self) -> f64 {
        self.integral
    }
}

/// The closed-loop poles the design places: a pair at `omega` (rad/s) with damping `zeta`,
/// a double real pole and a fifth real pole, both fixed by the motor lag and the derivative
/// filter (the s^4 and s^3 coefficients of the loop do not depend on the gains).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Design {
    /// Natural frequency of the dominant pair (rad/s).
    pub omega: f64,
    /// Its damping.
    pub zeta: f64,
}

/// Gains placed by [`place`], with the real poles they come with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (per s).
    pub ki: f64,
    /// Derivative gain (s).
    pub kd: f64,
    /// The double real pole, -p (rad/s).
    pub p: f64,
    /// The fifth pole, -q (rad/s).
    pub q: f64,
}

/// The PID gains placing every pole of the loop of a PID with its derivative filter N on
/// the single-axis model 1 / (s (J s + c) (T_m s + 1)): the characteristic polynomial
/// J T_m s^5 + (J + c T_m + N J T_m) s^4 + (c + N (J + c T_m)) s^3 + (c N + kp + kd N) s^2 +
/// (kp N + ki) s + ki N equals J T_m (s^2 + 2 zeta omega s + omega^2) (s + p)^2 (s + q).
/// The s^4 and s^3 coefficients fix p and q (a quadratic in p); the other three give the
/// gains. `None` when no such p, q are real and positive or a gain would be negative: the
/// pair is too fast for the lag and the filter.
pub fn place(j: f64, c: f64, t_m: f64, n: f64, d: &Design) -> Option<Placed> {
    let jt = j * t_m;
    let a4 = (j + c * t_m + n * jt) / jt;
    let a3 = (c + n * (j + c * t_m)) / jt;
    let (w, z) = (d.omega, d.zeta);
    let s = a4 - 2.0 * z * w; // = 2 p + q
    // 3 p^2 - 2 s p + (a3 - w^2 - 2 z w s) = 0.
    let c0 = a3 - w * w - 2.0 * z * w * s;
    let disc = 4.0 * s * s - 12.0 * c0;
    if disc < 0.0 {
        return None;
    }
    let candidates = [(2.0 * s - disc.sqrt()) / 6.0, (2.0 * s + disc.sqrt()) / 6.0];
    let (p, q) = candidates
        .iter()
        .map(|&p| (p, s - 2.0 * p))
        .filter(|&(p, q)| p > 0.0 && q > 0.0)
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    // The target's s^2, s^1, s^0 coefficients.
    let target = mul(
        &mul(&[1.0, 2.0 * z * w, w * w], &mul(&[1.0, p], &[1.0, p])),
        &[1.0, q],
    );
    let (t2, t1, t0) = (target[3], target[4], target[5]);
    let ki = t0 * jt / n;
    let kp = (t1 * jt - ki) / n;
    let kd = (t2 * jt - c * n - kp) / n;
    (kp >= 0.0 && ki >= 0.0 && kd >= 0.0).then_some(Placed { kp, ki, kd, p, q })
}

fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (k, y) in b.iter().enumerate() {
            out[i + k] += x * y;
        }
    }
    out
}

fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    // Coefficients from the highest power: align at the constant term.
    let pad = |v: &[f64]| {
        let mut p = vec![0.0; n - v.len()];
        p.extend_from_slice(v);
        p
    };
    let (a, b) = (pad(a), pad(b));
    a.iter().zip(&b).map(|(x, y)| x + y).collect()
}

/// The roots of a polynomial given from its highest power, by the companion matrix.
pub fn roots(poly: &[f64]) -> Vec<Complex<f64>> {
    let lead = poly[0];
    let n = poly.len() - 1;
    let mut m = DMatrix::<f64>::zeros(n, n);
    for k in 0..n {
        m[(0, k)] = -poly[k + 1] / lead;
        if k + 1 < n {
            m[(k + 1, k)] = 1.0;
        }
    }
    m.complex_eigenvalues().iter().copied().collect()
}

/// The closed-loop characteristic polynomial (highest power first) of the PID `g` with its
/// derivative filter on 1 / (s (J s + c) (T_m s + 1)):
/// s (s + N) s (J s + c) (T_m s + 1) + kp s (s + N) + ki (s + N) + kd N s^2.
pub fn closed_loop(j: f64, c: f64, t_m: f64, g: &PidGains) -> Vec<f64> {
    let plant_den = mul(&mul(&[1.0, 0.0], &[j, c]), &[t_m, 1.0]);
    let ctrl_den = [1.0, g.n, 0.0];
    let lhs = mul(&ctrl_den, &plant_den);
    let num = add(
        &add(&mul(&[g.kp, 0.0], &[1.0, g.n]), &mul(&[g.ki], &[1.0, g.n])),
        &[g.kd * g.n, 0.0, 0.0],
    );
    add(&lhs, &num)
}

/// Step-response figures of samples (t s, y) of a step from `from` to `to` taken at `at`
/// (s): rise time 10-90 % (s), overshoot (% of the step), 2 % settling time after the step
/// (s), and the steady-state error (the reference less the mean over the last 0.5 s).
pub fn step_figures(
    samples: &[(f64, f64)],
    from: f64,
    to: f64,
    at: f64,
) -> (Option<f64>, f64, Option<f64>, f64) {
    let d = to - from;
    let frac = |y: f64| (y - from) / d;
    let first = |level: f64| {
        samples
            .iter()
            .find(|(_, y)| frac(*y) >= level)
            .map(|(t, _)| *t)
    };
    let rise = match (first(0.1), first(0.9)) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    let peak = samples
        .iter()
        .map(|(_, y)| frac(*y))
        .fold(f64::NEG_INFINITY, f64::max);
    let settled = samples
        .iter()
        .rev()
        .find(|(_, y)| (frac(*y) - 1.0).abs() > 0.02)
        .map(|(t, _)| t - at);
    let end = samples.last().map_or(0.0, |s| s.0);
    let tail: Vec<f64> = samples
        .iter()
        .filter(|(t, _)| *t + 0.5 >= end)
        .map(|s| s.1)
        .collect();
    let mean = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
    (rise, 100.0 * (peak - 1.0).max(0.0), settled, to - mean)
}

/// The linear design's prediction of a step of `step` at t = 0 for `seconds`: the
/// single-axis model J y'' + c y' = tau, tau lagging the PID's output by T_m, integrated at
/// 1 kHz, the PID run every `period_s` and held between (the flight law's discrete loop).
pub fn linear_step(
    g: &PidGains,
    j: f64,
    c: f64,
    t_m: f64,
    period_s: f64,
    step: f64,
    seconds: f64,
) -> Vec<(f64, f64)> {
    let dt = 1e-3;
    let every = (period_s / dt).round().max(1.0) as usize;
    let mut pid = Pid::new(*g);
    // The loop at rest on a zero reference before the step.
    pid.step(0.0, 0.0, 0.0, period_s);
    let (mut y, mut v, mut tau, mut u) = (0.0, 0.0, 0.0, 0.0);
    let mut out = Vec::new();
    for k in 0..(seconds / dt).round() as usize {
        if k % every == 0 {
            u = pid.step(step, y, 0.0, period_s);
        }
        out.push((k as f64 * dt, y));
        // Exact over the tick for the lag; semi-implicit Euler for the axis.
        tau += (u - tau) * (1.0 - (-dt / t_m).exp());
        v += (tau - c * v) / j * dt;
        y += v * dt;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const J: f64 = 0.0201;
    const TM: f64 = 0.05;

    /// A response worked by hand, 0.1 s apart: 10 % first reached at 0.2 s, 90 % at 0.4 s
    /// (rise 0.2 s), a peak of 1.15 (15 %), the last sample off by more than 2 % at 0.6 s
    /// (3 % off: a band of 5 % would settle at 0.5 s),
    /// and 0.99 over the last 0.5 s (an error of 0.01). The same mirrored about 0 and
    /// stretched by 2 (from 1 to -1) gives the same figures, its error -0.02; a step taken at
    /// 0.1 s settles 0.1 s sooner after it.
    #[test]
    fn step_figures_of_a_hand_worked_response() {
        let y = [
            0.0, 0.05, 0.3, 0.6, 0.95, 1.15, 1.03, 1.01, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.99,
            0.99, 0.99, 0.99, 0.99, 0.99,
        ];
        let up: Vec<(f64, f64)> = y
            .iter()
            .enumerate()
            .map(|(k, v)| (k as f64 * 0.1, *v))
            .collect();
        let (rise, overshoot, settling, error) = step_figures(&up, 0.0, 1.0, 0.0);
        assert!((rise.expect("rises") - 0.2).abs() < 1e-12, "{rise:?}");
        assert!((overshoot - 15.0).abs() < 1e-9, "{overshoot}");
        assert!(
            (settling.expect("settles") - 0.6).abs() < 1e-12,
            "{settling:?}"
        );
        assert!((error - 0.01).abs() < 1e-12, "{error}");
        let down: Vec<(f64, f64)> = up.iter().map(|(t, v)| (*t, 1.0 - 2.0 * v)).collect();
        let (rise, overshoot, settling, error) = step_figures(&down, 1.0, -1.0, 0.1);
        assert!((rise.expect("rises") - 0.2).abs() < 1e-12, "{rise:?}");
        assert!((overshoot - 15.0).abs() < 1e-9, "{overshoot}");
        assert!(
            (settling.expect("settles") - 0.5).abs() < 1e-12,
            "{settling:?}"
        );
        assert!((error + 0.02).abs() < 1e-12, "{error}");
        // One that never gets to 90 %: no rise time.
        let short: Vec<(f64, f64)> = up.iter().map(|(t, v)| (*t, 0.5 * v)).collect();
        assert_eq!(step_figures(&short, 0.0, 1.0, 0.0).0, None);
    }

    fn gains() -> PidGains {
        let g = place(
            J,
            0.0,
            TM,
            100.0,
            &Design {
                omega: 6.0,
                zeta: 0.7,
            },
        )
        .expect("placeable");
        PidGains {
            kp: g.kp,
            ki: g.ki,
            kd: g.kd,
            b: 1.0,
            n: 100.0,
            limits: [-2.0, 2.0],
            kt: 20.0,
        }
    }

    #[test]
    fn the_placed_poles_are_the_closed_loop_poles() {
        // Attitude (c = 0) and altitude (c = k_d, m for J), each against the roots of the
        // loop's characteristic polynomial built from the gains (companion matrix).
        for (j, c, w) in [(J, 0.0, 6.0), (1.4, 0.25, 3.0)] {
            let d = Design {
                omega: w,
                zeta: 0.7,
            };
            let pl = place(j, c, TM, 100.0, &d).expect("placeable");
            let g = PidGains {
                kp: pl.kp,
                ki: pl.ki,
                kd: pl.kd,
                b: 1.0,
                n: 100.0,
                limits: [-1e9, 1e9],
                kt: 0.0,
            };
            let mut r = roots(&closed_loop(j, c, TM, &g));
            r.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
            let pair = Complex::new(-0.7 * w, w * (1.0f64 - 0.49).sqrt());
            let want = [
                Complex::new(-pl.q, 0.0),
                Complex::new(-pl.p, 0.0),
                Complex::new(-pl.p, 0.0),
                pair,
                pair.conj(),
            ];
            for z in &want {
                // A double root is found to about the square root of the rounding.
                let best = r
                    .iter()
                    .map(|x| (x - z).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(best < 1e-4 * (1.0 + z.norm()), "{z} not in {r:?}");
            }
            assert!(r.iter().all(|z| z.re < 0.0));
        }
        // A pair too fast for the 50 ms lag cannot be placed.
        assert!(
            place(
                J,
                0.0,
                TM,
                100.0,
                &Design {
                    omega: 60.0,
                    zeta: 0.7
                }
            )
            .is_none()
        );
    }

    /// The linear roll axis J phi'' = tau, tau lagging the command by T_m, at 1 kHz.
    fn simulate(
        pid: &mut Pid,
        r: impl Fn(f64) -> f64,
        seconds: f64,
        limit: impl Fn(f64) -> f64,
    ) -> Vec<(f64, f64, f64)> {
        let dt = 1e-3;
        let (mut phi, mut rate, mut tau) = (0.0, 0.0, 0.0);
        let mut out = Vec::new();
        for k in 0..(seconds / dt) as usize {
            let t = k as f64 * dt;
            let lim = limit(t);
            pid.gains.limits = [-lim, lim];
            let u = pid.step(r(t), phi, 0.0, dt);
            tau += (u - tau) * dt / TM;
            rate += tau / J * dt;
            phi += rate * dt;
            out.push((t, phi, u));
        }
        out
    }

    #[test]
    fn no_derivative_kick_on_a_reference_step() {
        let mut pid = Pid::new(gains());
        let u0 = pid.step(0.0, 0.0, 0.0, 1e-3);
        let u1 = pid.step(0.1745, 0.0, 0.0, 1e-3);
        // The jump is the proportional term's (and one step of the integral), not kd / dt.
        let g = gains();
        assert!(
            (u1 - u0 - g.kp * 0.1745).abs() < g.ki * 0.1745 * 1e-3 + 1e-12,
            "{u0} -> {u1}"
        );
    }

    #[test]
    fn a_step_meets_the_design_and_outputs_stay_in_limits() {
        let mut pid = Pid::new(gains());
        let run = simulate(&mut pid, |_| 0.1745, 5.0, |_| 2.0);
        assert!(run.iter().all(|(_, _, u)| u.abs() <= 2.0));
        let last = run.last().expect("samples").1;
        assert!((last - 0.1745).abs() < 1e-3, "{last}");
    }

    #[test]
    fn anti_windup_bounds_the_overshoot_after_saturation() {
        // The actuator held at a tenth of what the step needs for 2 s, then released.
        let limit = |t: f64| if t < 2.0 { 0.005 } else { 2.0 };
        let peak = |kt: f64| {
            let mut pid = Pid::new(PidGains { kt, ..gains() });
            let run = simulate(&mut pid, |_| 0.1745, 6.0, limit);
            run.iter()
                .filter(|(t, _, _)| *t >= 2.0)
                .map(|r| r.1)
                .fold(f64::MIN, f64::max)
        };
        let with = peak(20.0);
        let without = peak(0.0);
        // With back-calculation the overshoot stays below 25 %; without, the wound-up
        // integral throws it far beyond.
        assert!(with < 0.1745 * 1.25, "with anti-windup: {with}");
        assert!(without > 0.1745 * 1.5, "without: {without}");
    }

    /// A setpoint weight b shapes a reference's change, not where the loop starts: at its
    /// first step on r = y the output is the feed-forward (an altitude loop held at 1 m does
    /// not sag), and a step of the reference then moves the output by kp b, not kp; started
    /// at y = 0 on r = 1 (a take-off) it steps by kp b at once.
    #[test]
    fn a_weighted_loop_starts_at_its_operating_point() {
        let mut pid = Pid::new(PidGains {
            b: 0.5,
            limits: [-1e3, 1e3],
            ..gains()
        });
        let u0 = pid.step(1.0, 1.0, 13.7, 0.01);
        assert!((u0 - 13.7).abs() < 1e-12, "{u0}");
        let u1 = pid.step(1.0, 1.0, 13.7, 0.01);
        let u2 = pid.step(2.0, 1.0, 13.7, 0.01);
        assert!((u1 - 13.7).abs() < 1e-12, "{u1}");
        let g = gains();
        assert!((u2 - u1 - 0.5 * g.kp).abs() < 1e-12, "{u1} -> {u2}");
        let mut takeoff = Pid::new(PidGains {
            b: 0.5,
            limits: [-1e3, 1e3],
            ..gains()
        });
        let u = takeoff.step(1.0, 0.0, 13.7, 0.01);
        assert!((u - 13.7 - 0.5 * g.kp).abs() < 1e-12, "{u}");
    }

    #[test]
    fn a_handover_is_bumpless() {
        let mut pid = Pid::new(gains());
        pid.step(0.0, 0.05, 0.0, 1e-3);
        pid.handover(0.3, 0.0, 0.05, 0.0);
        let u = pid.step(0.0, 0.05, 0.0, 1e-3);
        assert!((u - 0.3).abs() < 1e-3, "{u}");
    }
}
