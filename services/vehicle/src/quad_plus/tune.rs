//! Seed 003 tunes its PIDs with Simulink's Tune function: a loop-shaping design for a target
//! phase margin (60 degrees by default) on the axis's linear model. This is that design, done
//! in the open, and the loop's margins computed from its discrete frequency response.
//!
//! The axis: J y'' + c y' = tau, tau lagging the PID's output by the motors' T_m, the PID run
//! every `period_s` (the paper's 100 Hz) with its output held (a zero-order hold), its
//! derivative on the measurement through the filter N, and a setpoint weight b on the
//! proportional term (a 2-DOF PID, as Simulink's PID block allows: u = kp (b r - y) +
//! ki int(r - y) - kd dy/dt; the derivative's weight c is 0). The feedback loop, and so every
//! margin, does not depend on b; b shapes the step.
//!
//! The design ([`tune`]): for a crossover wc and an integral ratio rho = ki / (kp wc), the
//! loop L = C G is made to pass through |L| = 1 at the phase -180 + PM at wc: C(j wc) =
//! e^{j(PM - 180 - arg G)} / |G|, two real equations linear in (kp, kd) once ki = rho kp wc.
//! There the plant is the continuous model with the hold as a half-period delay and the PID
//! is its discrete form at z = e^{j wc T}. Of every (wc, rho) whose gains are positive, and
//! every b in [0, 1], the design keeps the one whose linear step settles (2 %) soonest with an
//! overshoot of at most [`OVERSHOOT_PCT`]: the fastest loop the target margin allows.
//!
//! The check ([`margins`]) takes none of that: the plant discretised exactly under the hold
//! (the matrix exponential), the PID's difference equations as a transfer function in z, the
//! product swept over frequency, the crossover found where |L| falls through 1 and the
//! phase crossings where the unwrapped phase passes -180 degrees.

use super::pid::{Pid, PidGains, step_figures};
use nalgebra::{Complex, Matrix3, Matrix4, Vector3};

/// The design's bound on the linear step's overshoot (%): the flight adds the coupling of
/// the other axes, which the single-axis model has not, so it keeps a margin below 15 %.
pub const OVERSHOOT_PCT: f64 = 10.0;

/// The integral ratios rho = ki / (kp wc) the design tries: the integral's corner from a
/// tenth of the crossover (the classic rule: a slower one rejects a disturbance torque only
/// over many seconds, the push of seed 003's Fig. 9 among them) to half of it.
pub const RHO: [f64; 5] = [0.1, 0.15, 0.2, 0.3, 0.5];

/// One axis's linear model and its controller's fixed parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    /// Inertia J (kg m^2), or the mass (kg) of the altitude axis.
    pub j: f64,
    /// Linear damping c (N m s or N s/m): 0 for the attitude, k_d for the altitude.
    pub c: f64,
    /// Motor lag T_m (s).
    pub t_m: f64,
    /// The PID's period T (s).
    pub period_s: f64,
    /// The derivative filter N (rad/s).
    pub n: f64,
}

/// What [`tune`] chose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tuned {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (per s).
    pub ki: f64,
    /// Derivative gain (s).
    pub kd: f64,
    /// The setpoint weight b of the proportional term.
    pub b: f64,
    /// The crossover it was designed for (rad/s).
    pub crossover_radps: f64,
}

/// A loop's margins from its discrete frequency response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// Where |L| falls through 1 (rad/s).
    pub crossover_radps: f64,
    /// 180 + arg L there (degrees).
    pub phase_margin_deg: f64,
    /// 1 / |L| where the phase falls through -180 above the crossover (dB); infinite when
    /// it does not below the Nyquist frequency.
    pub gain_margin_db: f64,
    /// The gain reduction margin of a conditionally stable loop: |L| (dB) where the phase
    /// rises through -180 below the crossover (a PID on a double integrator has three
    /// integrators, -270 degrees at low frequency); infinite when it does not.
    pub lower_gain_margin_db: f64,
}

impl Axis {
    /// The PID's frequency response split by gain, at z = e^{j w T}: C = kp + ki I + kd D
    /// for the difference equations of [`Pid::step`]: the integral adds ki e T after the
    /// output (I = T z^-1 / (1 - z^-1)), the derivative is backward Euler through the filter
    /// (D = (1 - z^-1) / (1/N + T - z^-1 / N)).
    fn pid_basis(&self, w: f64) -> (Complex<f64>, Complex<f64>) {
        let t = self.period_s;
        let zi = Complex::from_polar(1.0, -w * t);
        let one = Complex::new(1.0, 0.0);
        let tf = 1.0 / self.n;
        let i = zi * t / (one - zi);
        let d = (one - zi) / (one * (tf + t) - zi * tf);
        (i, d)
    }

    /// The design's plant: 1 / (s (J s + c) (T_m s + 1)) with the hold as a delay of T / 2.
    fn plant_continuous(&self, w: f64) -> Complex<f64> {
        let s = Complex::new(0.0, w);
        let one = Complex::new(1.0, 0.0);
        (s * (-self.period_s / 2.0)).exp() / (s * (s * self.j + self.c) * (s * self.t_m + one))
    }

    /// The gains that put the loop through |L| = 1 at the phase -180 + `pm_deg` at `wc`,
    /// with ki = `rho` kp wc; `None` if a gain would be negative.
    fn gains_at(&self, wc: f64, rho: f64, pm_deg: f64) -> Option<(f64, f64, f64)> {
        let g = self.plant_continuous(wc);
        let want = Complex::from_polar(1.0 / g.norm(), (pm_deg - 180.0).to_radians() - g.arg());
        let (i, d) = self.pid_basis(wc);
        // kp (1 + rho wc I) + kd D = want.
        let a = Complex::new(1.0, 0.0) + i * (rho * wc);
        let det = a.re * d.im - a.im * d.re;
        if det.abs() < 1e-15 {
            return None;
        }
        let kp = (want.re * d.im - want.im * d.re) / det;
        let kd = (a.re * want.im - a.im * want.re) / det;
        let ki = rho * kp * wc;
        (kp > 0.0 && kd >= 0.0 && ki > 0.0).then_some((kp, ki, kd))
    }

    /// The plant discretised exactly under the zero-order hold: x = (y, y', tau),
    /// x_{k+1} = A x_k + B u_k, by the exponential of [[A_c, B_c], [0, 0]] T.
    fn zoh(&self) -> (Matrix3<f64>, Vector3<f64>) {
        let mut m = Matrix4::zeros();
        m[(0, 1)] = 1.0;
        m[(1, 1)] = -self.c / self.j;
        m[(1, 2)] = 1.0 / self.j;
        m[(2, 2)] = -1.0 / self.t_m;
        m[(2, 3)] = 1.0 / self.t_m;
        let e = (m * self.period_s).exp();
        (
            e.fixed_view::<3, 3>(0, 0).into_owned(),
            e.fixed_view::<3, 1>(0, 3).into_owned(),
        )
    }

    /// The linear step of the discrete loop, the plant exact under the hold: samples
    /// (t s, y) of a unit step for `seconds`.
    pub fn step(&self, g: &PidGains, seconds: f64) -> Vec<(f64, f64)> {
        let (a, b) = self.zoh();
        let mut pid = Pid::new(*g);
        // The loop at rest on a zero reference before the step.
        pid.step(0.0, 0.0, 0.0, self.period_s);
        let mut x = Vector3::zeros();
        let steps = (seconds / self.period_s).round() as usize;
        (0..steps)
            .map(|k| {
                let y = x[0];
                let u = pid.step(1.0, y, 0.0, self.period_s);
                x = a * x + b * u;
                (k as f64 * self.period_s, y)
            })
            .collect()
    }
}

/// The PID of `axis` for the phase margin `pm_deg`, as described in the module's comment:
/// a coarse grid (wc by factors of 1.2 up to a quarter of the Nyquist frequency, six
/// integral ratios, b by tenths), then a finer one about its best. `None` if no crossover
/// gives positive gains with a step that settles.
pub fn tune(axis: &Axis, pm_deg: f64) -> Option<Tuned> {
    static DESIGNS: Memo<6, Option<Tuned>> = std::sync::OnceLock::new();
    let key = [axis.j, axis.c, axis.t_m, axis.period_s, axis.n, pm_deg].map(f64::to_bits);
    memo(&DESIGNS, key, || design(axis, pm_deg))
}

/// Every process of a run validates the scenario, four loops each: designs and margins are
/// kept by their inputs (bit for bit) for the process's life.
type Memo<const K: usize, T> =
    std::sync::OnceLock<std::sync::Mutex<std::collections::HashMap<[u64; K], T>>>;

fn memo<const K: usize, T: Copy>(cache: &Memo<K, T>, key: [u64; K], f: impl FnOnce() -> T) -> T {
    let cache = cache.get_or_init(Default::default);
    if let Some(t) = cache.lock().ok().and_then(|c| c.get(&key).copied()) {
        return t;
    }
    let t = f();
    if let Ok(mut c) = cache.lock() {
        c.insert(key, t);
    }
    t
}

fn design(axis: &Axis, pm_deg: f64) -> Option<Tuned> {
    const SECONDS: f64 = 8.0;
    // The settling time of a design, if it meets the overshoot bound and settles.
    let score = |wc: f64, rho: f64, b: f64| -> Option<(f64, Tuned)> {
        let (kp, ki, kd) = axis.gains_at(wc, rho, pm_deg)?;
        let g = PidGains {
            kp,
            ki,
            kd,
            b,
            n: axis.n,
            limits: [f64::NEG_INFINITY, f64::INFINITY],
            kt: 0.0,
        };
        let (_, overshoot, settling, _) = step_figures(&axis.step(&g, SECONDS), 0.0, 1.0, 0.0);
        let settling = settling.filter(|s| *s < SECONDS - 1.0)?;
        (overshoot <= OVERSHOOT_PCT).then_some((
            settling,
            Tuned {
                kp,
                ki,
                kd,
                b,
                crossover_radps: wc,
            },
        ))
    };
    let keep = |best: &mut Option<(f64, Tuned)>, c: Option<(f64, Tuned)>| {
        if let Some(c) = c
            && best.is_none_or(|b| c.0 < b.0)
        {
            *best = Some(c);
        }
    };
    let nyquist = std::f64::consts::PI / axis.period_s;
    let mut best = None;
    let mut wc = 0.2;
    while wc < nyquist / 4.0 {
        for rho in RHO {
            if axis.gains_at(wc, rho, pm_deg).is_none() {
                continue;
            }
            for k in 0..=10 {
                keep(&mut best, score(wc, rho, f64::from(k) * 0.1));
            }
        }
        wc *= 1.2;
    }
    let (_, coarse) = best?;
    let rho0 = coarse.ki / (coarse.kp * coarse.crossover_radps);
    for fw in [0.9, 0.95, 1.0, 1.05, 1.1] {
        for fr in [0.7, 0.85, 1.0, 1.2, 1.4] {
            for k in -5..=5 {
                let b = (coarse.b + f64::from(k) * 0.02).clamp(0.0, 1.0);
                let rho = (rho0 * fr).max(RHO[0]);
                keep(&mut best, score(coarse.crossover_radps * fw, rho, b));
            }
        }
    }
    best.map(|(_, t)| t)
}

/// The margins of the loop of PID `g` on `axis`, from the discrete frequency response (see
/// the module's comment): independent of [`tune`].
pub fn margins(axis: &Axis, g: &PidGains) -> Margins {
    static MARGINS: Memo<8, Margins> = std::sync::OnceLock::new();
    let key = [
        axis.j,
        axis.c,
        axis.t_m,
        axis.period_s,
        g.n,
        g.kp,
        g.ki,
        g.kd,
    ]
    .map(f64::to_bits);
    memo(&MARGINS, key, || sweep(axis, g))
}

fn sweep(axis: &Axis, g: &PidGains) -> Margins {
    let (a, b) = axis.zoh();
    let t = axis.period_s;
    let tf = 1.0 / g.n;
    let one = Complex::new(1.0, 0.0);
    let loop_at = |w: f64| {
        let z = Complex::from_polar(1.0, w * t);
        let zi = one / z;
        let c = one * g.kp
            + zi * (g.ki * t) / (one - zi)
            + (one - zi) * g.kd / (one * (tf + t) - zi * tf);
        // G(z) = e1^T (z I - A)^-1 B.
        let m = nalgebra::Matrix3::<Complex<f64>>::identity() * z - a.map(|v| one * v);
        let x = m
            .lu()
            .solve(&b.map(|v| one * v))
            .unwrap_or_else(nalgebra::Vector3::zeros);
        c * x[0]
    };
    // A log sweep from 1e-3 rad/s to just below the Nyquist frequency, the phase unwrapped
    // from the low end.
    let nyquist = std::f64::consts::PI / t;
    let n = 20_000;
    let (lo, hi) = (1e-3f64.ln(), (0.999 * nyquist).ln());
    // The phase's branch at the low end: L ~ K / s^n there, its phase -90 n degrees, n read
    // off the slope of |L| over the sweep's first decade.
    let slope = (loop_at(1e-2).norm() / loop_at(1e-3).norm()).log10();
    let low = -90.0 * (-slope).round();
    let mut prev: Option<(f64, Complex<f64>, f64)> = None;
    let mut out = Margins {
        crossover_radps: f64::NAN,
        phase_margin_deg: f64::NAN,
        gain_margin_db: f64::INFINITY,
        lower_gain_margin_db: f64::INFINITY,
    };
    for k in 0..=n {
        let w = (lo + (hi - lo) * k as f64 / n as f64).exp();
        let l = loop_at(w);
        let mut phase = l.arg().to_degrees();
        let reference = prev.map_or(low, |p| p.2);
        while phase - reference > 180.0 {
            phase -= 360.0;
        }
        while phase - reference < -180.0 {
            phase += 360.0;
        }
        if let Some((w0, l0, p0)) = prev {
            // Linear interpolation in log frequency between the two samples.
            let at = |f0: f64, f1: f64, level: f64| {
                let s = (level - f0) / (f1 - f0);
                ((w0.ln() + s * (w.ln() - w0.ln())).exp(), s)
            };
            let (g0, g1) = (20.0 * l0.norm().log10(), 20.0 * l.norm().log10());
            if g0 >= 0.0 && g1 < 0.0 {
                let (wc, s) = at(g0, g1, 0.0);
                out.crossover_radps = wc;
                out.phase_margin_deg = 180.0 + p0 + s * (phase - p0);
                out.gain_margin_db = f64::INFINITY;
            }
            if p0 > -180.0 && phase <= -180.0 && out.crossover_radps.is_finite() {
                let (_, s) = at(p0, phase, -180.0);
                out.gain_margin_db = out.gain_margin_db.min(-(g0 + s * (g1 - g0)));
            }
            if p0 < -180.0 && phase >= -180.0 && !out.crossover_radps.is_finite() {
                let (_, s) = at(p0, phase, -180.0);
                out.lower_gain_margin_db = g0 + s * (g1 - g0);
            }
        }
        prev = Some((w, l, phase));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gains(kp: f64, ki: f64, kd: f64, n: f64) -> PidGains {
        PidGains {
            kp,
            ki,
            kd,
            b: 1.0,
            n,
            limits: [f64::NEG_INFINITY, f64::INFINITY],
            kt: 0.0,
        }
    }

    /// A case worked by hand: a pure integrator under P control, sampled at T. Then G(z) = T / (z - 1) and L = kp T / (z - 1),
    /// |e^{j w T} - 1| = 2 sin(w T / 2): the crossover is (2 / T) asin(kp T / 2), the phase
    /// there -90 - w T / 2 degrees (so PM = 90 - wc T / 2 in degrees), and the phase reaches
    /// -180 only at the Nyquist frequency, where |L| = kp T / 2.
    #[test]
    fn margins_of_a_hand_worked_loop() {
        // The axis as an integrator: with J and T_m a million times below T, the poles at
        // -c / J and -1 / T_m decay within a sample, and 1 / (s (J s + c) (T_m s + 1))
        // sampled under the hold is T / (c (z - 1)) to rounding.
        let t = 0.01;
        let axis = Axis {
            j: 1e-6,
            c: 1.0,
            t_m: 1e-6,
            period_s: t,
            n: 1e6,
        };
        let kp = 20.0;
        let m = margins(&axis, &gains(kp, 0.0, 0.0, 1e6));
        let wc = 2.0 / t * (kp * t / 2.0f64).asin();
        assert!((m.crossover_radps / wc - 1.0).abs() < 1e-3, "{m:?} vs {wc}");
        let pm = 90.0 - (wc * t / 2.0).to_degrees();
        assert!((m.phase_margin_deg - pm).abs() < 0.05, "{m:?} vs {pm}");
        assert!(m.gain_margin_db.is_infinite() && m.lower_gain_margin_db.is_infinite());
    }

    /// The design meets its target margin on the "+" quad's roll axis, as the independent
    /// frequency sweep finds it, at the crossover it was designed for; its linear step stays
    /// within the overshoot bound and settles.
    #[test]
    fn the_tuned_roll_loop_has_the_margin_it_was_designed_for() {
        let axis = Axis {
            j: 0.0201,
            c: 0.0,
            t_m: 0.05,
            period_s: 0.01,
            n: 100.0,
        };
        for pm in [45.0, 60.0] {
            let t = tune(&axis, pm).expect("a design");
            let g = PidGains {
                b: t.b,
                ..gains(t.kp, t.ki, t.kd, axis.n)
            };
            let m = margins(&axis, &g);
            eprintln!("target {pm}: {t:?} {m:?}");
            assert!((m.phase_margin_deg - pm).abs() < 1.0, "{m:?}");
            assert!(
                (m.crossover_radps / t.crossover_radps - 1.0).abs() < 0.02,
                "{m:?}"
            );
            assert!(m.gain_margin_db > 6.0, "{m:?}");
            let (_, overshoot, settling, _) = step_figures(&axis.step(&g, 10.0), 0.0, 1.0, 0.0);
            assert!(overshoot <= OVERSHOOT_PCT && settling.expect("settles") < 9.0);
        }
    }
}
