//! Reference trajectories of flat outputs (position with four derivatives, heading with
//! two), for the vehicles that track one (seed 002 section 4.1): hover, a minimum-snap move
//! from point to point, a horizontal circle, a lemniscate, minimum-snap polynomials
//! through timed waypoints, and legs from a moving reference to rest on a target (a
//! run-time target's, [`Leg`]).
//!
//! The circle and the lemniscate are curves p(theta) flown with a phase theta(t) whose rate
//! ramps up from rest and back down with a 7th-order smooth step (continuous snap); the
//! derivatives of p(theta(t)) come from Faa di Bruno's formula. The polynomials are of
//! degree 7 per segment, the minimiser of the integral of the squared snap through the
//! waypoints with rest at both ends (the Euler-Lagrange equation makes the 8th derivative
//! zero on each segment and the free derivatives 4 to 6 continuous at the waypoints).

use nalgebra::{DMatrix, DVector, Vector3};
use std::f64::consts::{PI, TAU};

/// One sample of a flat-output reference: position and its four derivatives, heading and
/// its two.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FlatOutput {
    /// Position p (m).
    pub pos: Vector3<f64>,
    /// Velocity v (m/s).
    pub vel: Vector3<f64>,
    /// Acceleration a (m/s^2).
    pub acc: Vector3<f64>,
    /// Jerk j (m/s^3).
    pub jerk: Vector3<f64>,
    /// Snap s (m/s^4).
    pub snap: Vector3<f64>,
    /// Heading psi (rad).
    pub heading: f64,
    /// Heading rate (rad/s).
    pub heading_rate: f64,
    /// Heading acceleration (rad/s^2).
    pub heading_acc: f64,
}

/// The smooth step sigma(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7 on [0, 1] and its
/// derivatives 0..=3, and its integral (index 4): rest-to-rest with zero derivatives up to
/// the third at both ends.
fn smooth_step(tau: f64) -> [f64; 5] {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    let t4 = t2 * t2;
    [
        t4 * (35.0 - 84.0 * t + 70.0 * t2 - 20.0 * t3),
        t3 * (140.0 - 420.0 * t + 420.0 * t2 - 140.0 * t3),
        t2 * (420.0 - 1680.0 * t + 2100.0 * t2 - 840.0 * t3),
        t * (840.0 - 5040.0 * t + 8400.0 * t2 - 4200.0 * t3),
        t4 * t * (7.0 - 14.0 * t + 10.0 * t2 - 2.5 * t3),
    ]
}

/// A phase theta(t) and its derivatives 1..=4: rate ramping from 0 to `rate` over `ramp_s`,
/// held for `cruise_s`, ramping back to 0 over `ramp_s`; theta(0) = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    /// Cruise rate (rad/s).
    pub rate: f64,
    /// Ramp duration (s).
    pub ramp_s: f64,
    /// Cruise duration (s).
    pub cruise_s: f64,
}

impl Phase {
    /// [theta, theta', theta'', theta''', theta''''] at `t` (s from the start).
    pub fn at(&self, t: f64) -> [f64; 5] {
        let (w, tr, tc) = (self.rate, self.ramp_s, self.cruise_s);
        let up = w * tr * 0.5;
        if t <= 0.0 {
            return [0.0; 5];
        }
        if t < tr {
            let s = smooth_step(t / tr);
            return [
                w * tr * s[4],
                w * s[0],
                w * s[1] / tr,
                w * s[2] / (tr * tr),
                w * s[3] / (tr * tr * tr),
            ];
        }
        if t < tr + tc {
            return [up + w * (t - tr), w, 0.0, 0.0, 0.0];
        }
        let cruise_end = up + w * tc;
        if t < 2.0 * tr + tc {
            // The ramp down: theta' = w sigma(1 - tau).
            let tau = (t - tr - tc) / tr;
            let s = smooth_step(1.0 - tau);
            let integral = tr * (0.5 - smooth_step(1.0 - tau)[4]);
            return [
                cruise_end + w * integral,
                w * s[0],
                -w * s[1] / tr,
                w * s[2] / (tr * tr),
                -w * s[3] / (tr * tr * tr),
            ];
        }
        [cruise_end + up, 0.0, 0.0, 0.0, 0.0]
    }

    /// The whole duration (s).
    pub fn duration_s(&self) -> f64 {
        2.0 * self.ramp_s + self.cruise_s
    }
}

/// A closed curve p(theta) = centre + sum of harmonics a sin(n theta + phi), per axis.
#[derive(Debug, Clone, PartialEq)]
struct Curve {
    center: Vector3<f64>,
    /// (axis, amplitude, n, phi).
    terms: Vec<(usize, f64, f64, f64)>,
}

impl Curve {
    /// d^k p / d theta^k for k = 0..=4.
    fn derivatives(&self, theta: f64) -> [Vector3<f64>; 5] {
        let mut g = [Vector3::zeros(); 5];
        g[0] = self.center;
        for &(axis, amp, n, phi) in &self.terms {
            for (k, gk) in g.iter_mut().enumerate() {
                gk[axis] += amp * n.powi(k as i32) * (n * theta + phi + k as f64 * PI / 2.0).sin();
            }
        }
        g
    }
}

/// Faa di Bruno: derivatives 0..=4 of p(theta(t)) from those of p in theta and theta in t.
fn compose(g: &[Vector3<f64>; 5], th: &[f64; 5]) -> [Vector3<f64>; 5] {
    let (t1, t2, t3, t4) = (th[1], th[2], th[3], th[4]);
    [
        g[0],
        g[1] * t1,
        g[2] * t1 * t1 + g[1] * t2,
        g[3] * t1.powi(3) + g[2] * (3.0 * t1 * t2) + g[1] * t3,
        g[4] * t1.powi(4)
            + g[3] * (6.0 * t1 * t1 * t2)
            + g[2] * (3.0 * t2 * t2 + 4.0 * t1 * t3)
            + g[1] * t4,
    ]
}

/// Piecewise polynomials of degree 7 through timed waypoints, one per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct MinSnap {
    /// Segment end times, from the start (s); segment i spans [times[i-1], times[i]].
    times: Vec<f64>,
    /// coeffs[axis][segment][k]: the coefficient of tau^k, tau from the segment's start.
    coeffs: Vec<Vec<[f64; 8]>>,
}

/// d^r/dtau^r of tau^k: k! / (k - r)! tau^(k - r).
fn dpow(k: usize, r: usize, tau: f64) -> f64 {
    if r > k {
        return 0.0;
    }
    let f: f64 = ((k - r + 1)..=k).map(|x| x as f64).product();
    f * tau.powi((k - r) as i32)
}

impl MinSnap {
    /// Through `points[i]` at `times[i]` (s, strictly increasing, `times[0]` = 0), at rest
    /// (velocity, acceleration and jerk zero) at the first and the last. Each point holds
    /// one value per axis.
    pub fn new<const N: usize>(points: &[[f64; N]], times: &[f64]) -> Result<Self, String> {
        if points.len() < 2 || points.len() != times.len() {
            return Err(format!(
                "a minimum-snap path needs at least 2 points with one time each (got {} points, {} times)",
                points.len(),
                times.len()
            ));
        }
        if times[0] != 0.0 || times.windows(2).any(|w| w[1] <= w[0]) {
            return Err("waypoint times must start at 0 and increase strictly".into());
        }
        let n = points.len() - 1;
        let size = 8 * n;
        // The same matrix for every axis.
        let mut m = DMatrix::<f64>::zeros(size, size);
        let mut row = 0;
        let dur = |i: usize| times[i + 1] - times[i];
        // Start: position, then rest.
        for r in 0..4 {
            m[(row, r)] = dpow(r, r, 0.0);
            row += 1;
        }
        for i in 0..n {
            // End position of segment i.
            for k in 0..8 {
                m[(row, 8 * i + k)] = dpow(k, 0, dur(i));
            }
            row += 1;
            if i + 1 < n {
                // Start position of segment i + 1, then continuity of derivatives 1..=6.
                m[(row, 8 * (i + 1))] = 1.0;
                row += 1;
                for r in 1..=6 {
                    for k in 0..8 {
                        m[(row, 8 * i + k)] = dpow(k, r, dur(i));
                    }
                    m[(row, 8 * (i + 1) + r)] -= dpow(r, r, 0.0);
                    row += 1;
                }
            }
        }
        // End: rest.
        for r in 1..4 {
            for k in 0..8 {
                m[(row, 8 * (n - 1) + k)] = dpow(k, r, dur(n - 1));
            }
            row += 1;
        }
        debug_assert_eq!(row, size);
        let lu = m.lu();
        let mut coeffs = Vec::with_capacity(N);
        #[allow(clippy::needless_range_loop)]
        for axis in 0..N {
            let mut b = DVector::<f64>::zeros(size);
            b[0] = points[0][axis];
            let mut row = 4;
            for i in 0..n {
                b[row] = points[i + 1][axis];
                row += 1;
                if i + 1 < n {
                    b[row] = points[i + 1][axis];
                    row += 7;
                }
            }
            let c = lu
                .solve(&b)
                .ok_or_else(|| "the minimum-snap system is singular".to_string())?;
            coeffs.push(
                (0..n)
                    .map(|i| std::array::from_fn(|k| c[8 * i + k]))
                    .collect(),
            );
        }
        Ok(Self {
            times: times.to_vec(),
            coeffs,
        })
    }

    /// Derivatives 0..=4 of axis `axis` at `t`; outside the time range, the end's value
    /// at rest (the polynomials' snap does not vanish at the ends, a path held there does).
    pub fn axis(&self, axis: usize, t: f64) -> [f64; 5] {
        let end = *self.times.last().unwrap_or(&0.0);
        if t < 0.0 || t > end {
            let v = self.axis(axis, t.clamp(0.0, end))[0];
            return [v, 0.0, 0.0, 0.0, 0.0];
        }
        let i = self.times[1..]
            .iter()
            .position(|&ti| t <= ti)
            .unwrap_or(self.times.len() - 2);
        let tau = t - self.times[i];
        let c = &self.coeffs[axis][i];
        std::array::from_fn(|r| (0..8).map(|k| c[k] * dpow(k, r, tau)).sum())
    }

    /// The duration (s).
    pub fn duration_s(&self) -> f64 {
        *self.times.last().unwrap_or(&0.0)
    }

    /// The integral of the squared snap of axis `axis`, by Gauss-Legendre quadrature per
    /// segment (exact for these degrees).
    pub fn snap_cost(&self, axis: usize) -> f64 {
        // 4-point Gauss-Legendre is exact to degree 7; snap^2 is degree 6.
        let nodes = [
            (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
            (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
            (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
        ];
        let mut total = 0.0;
        for i in 0..self.times.len() - 1 {
            let (t0, t1) = (self.times[i], self.times[i + 1]);
            let h = t1 - t0;
            for (x, w) in nodes {
                let t = t0 + 0.5 * h * (x + 1.0);
                let s = self.axis(axis, t)[4];
                total += 0.5 * h * w * s * s;
            }
        }
        total
    }
}

/// A leg to a position at rest, from the reference in force: a minimum-snap step (per axis
/// the polynomial of degree 7 from rest at the start's position to rest at the end, the
/// smooth step) plus a blend that takes the start's velocity, acceleration and jerk to
/// zero within [`Leg::BLEND_S`] (the polynomial of degree 7 from (0, v, a, j) to rest at
/// 0: the least squared snap under those conditions). The sum starts on the reference (its
/// position and three derivatives), ends at rest on the target, and never swings far past
/// it however long the step (a single polynomial from a moving start over a long leg
/// would, by about the start's speed times the leg's time). The heading is the leg's from
/// the start. How a trajectory-tracking law flies a run-time target instead of a ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    /// step[axis][k]: the coefficient of t^k of the step, t (s) from the leg's start.
    step: [[f64; 8]; 3],
    /// The same of the blend.
    blend: [[f64; 8]; 3],
    duration_s: f64,
    heading: f64,
}

/// Per axis, the polynomial of degree 7 over [0, `t`] from `head` (position, velocity,
/// acceleration, jerk) to `end` at rest.
fn rest_polynomial(head: [f64; 4], end: f64, t: f64) -> [f64; 8] {
    let c = [head[0], head[1], head[2] / 2.0, head[3] / 6.0];
    let m = nalgebra::Matrix4::from_fn(|r, j| dpow(j + 4, r, t));
    let goal = [end, 0.0, 0.0, 0.0];
    let b = nalgebra::Vector4::from_fn(|r, _| {
        goal[r] - (0..4).map(|k| c[k] * dpow(k, r, t)).sum::<f64>()
    });
    // Invertible for t > 0 (the Hermite interpolation problem).
    let tail = m.lu().solve(&b).unwrap_or_else(nalgebra::Vector4::zeros);
    std::array::from_fn(|k| if k < 4 { c[k] } else { tail[k - 4] })
}

impl Leg {
    /// The shortest step (s): a target a few millimetres off is not a jolt.
    pub const MIN_DURATION_S: f64 = 0.5;
    /// The time within which the start's motion is blended out (s).
    pub const BLEND_S: f64 = 1.0;

    /// The duration of a step of `distance_m` whose peak speed is `speed_mps`: the smooth
    /// step's peak rate is 35/16 (at half way), so 35/16 d / v, and at least
    /// [`Leg::MIN_DURATION_S`] (a speed of 0 steps to it as fast as that).
    pub fn duration_for(distance_m: f64, speed_mps: f64) -> f64 {
        let t = if speed_mps > 0.0 {
            35.0 / 16.0 * distance_m / speed_mps
        } else {
            0.0
        };
        t.max(Self::MIN_DURATION_S)
    }

    /// From `start` (its position and three derivatives) to rest at `to`, the step taking
    /// `duration_s` (> 0), at `heading` (rad).
    pub fn new(start: &FlatOutput, to: Vector3<f64>, heading: f64, duration_s: f64) -> Self {
        Self {
            step: std::array::from_fn(|a| {
                rest_polynomial([start.pos[a], 0.0, 0.0, 0.0], to[a], duration_s)
            }),
            blend: std::array::from_fn(|a| {
                rest_polynomial(
                    [0.0, start.vel[a], start.acc[a], start.jerk[a]],
                    0.0,
                    Self::BLEND_S,
                )
            }),
            duration_s,
            heading,
        }
    }

    /// The duration (s): the step's, or the blend's if longer.
    pub fn duration_s(&self) -> f64 {
        self.duration_s.max(Self::BLEND_S)
    }

    /// The reference `t_s` into the leg; before it, its start, after it at rest at its end.
    pub fn sample(&self, t_s: f64) -> FlatOutput {
        let t_s = t_s.max(0.0);
        let eval = |c: &[[f64; 8]; 3], t: f64, r: usize| {
            Vector3::from_fn(|axis, _| (0..8).map(|k| c[axis][k] * dpow(k, r, t)).sum::<f64>())
        };
        let d = |r: usize| {
            let step = match t_s < self.duration_s {
                true => eval(&self.step, t_s, r),
                false if r == 0 => eval(&self.step, self.duration_s, 0),
                false => Vector3::zeros(),
            };
            let blend = match t_s < Self::BLEND_S {
                true => eval(&self.blend, t_s, r),
                // Ends at 0 with its three derivatives.
                false => Vector3::zeros(),
            };
            step + blend
        };
        FlatOutput {
            pos: d(0),
            vel: d(1),
            acc: d(2),
            jerk: d(3),
            snap: d(4),
            heading: self.heading,
            ..FlatOutput::default()
        }
    }
}

/// A reference trajectory, in time from its start.
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// Hold a position and heading.
    Hover {
        /// Position (m).
        pos: Vector3<f64>,
        /// Heading (rad).
        heading: f64,
    },
    /// Minimum-snap polynomials (x, y, z, heading) through timed points; a move from point
    /// to point is the case of two points.
    MinSnap(MinSnap),
    /// A curve flown with a ramped phase.
    Phased {
        /// The curve.
        curve: CurveSpec,
        /// The phase.
        phase: Phase,
        /// Constant heading (rad).
        heading: f64,
    },
}

/// The curves a [`Trajectory::Phased`] flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CurveSpec {
    /// Horizontal circle, counter-clockwise seen from above, starting at centre + (r, 0, 0).
    Circle {
        /// Centre (m).
        center: Vector3<f64>,
        /// Radius (m).
        radius: f64,
    },
    /// Lemniscate of Gerono, x = a sin theta, y = (a / 2) sin 2 theta, from its centre.
    Lemniscate {
        /// Centre (m).
        center: Vector3<f64>,
        /// Half-width a (m).
        size: f64,
    },
}

impl CurveSpec {
    fn curve(&self) -> Curve {
        match *self {
            Self::Circle { center, radius } => Curve {
                center,
                terms: vec![(0, radius, 1.0, PI / 2.0), (1, radius, 1.0, 0.0)],
            },
            Self::Lemniscate { center, size } => Curve {
                center,
                terms: vec![(0, size, 1.0, 0.0), (1, size / 2.0, 2.0, 0.0)],
            },
        }
    }

    /// The largest speed along the curve per unit phase rate, |dp/dtheta| (m/rad).
    pub fn peak_speed_per_rate(&self) -> f64 {
        match *self {
            Self::Circle { radius, .. } => radius,
            // |dp/dtheta| = a sqrt(cos^2 theta + cos^2 2 theta), largest at theta = 0.
            Self::Lemniscate { size, .. } => size * std::f64::consts::SQRT_2,
        }
    }
}

impl Trajectory {
    /// A circle of `radius` about `center` at `speed`, `loops` full loops at that speed
    /// between a ramp up from rest and a ramp down, each `ramp_s` long.
    pub fn circle(
        center: Vector3<f64>,
        radius: f64,
        speed: f64,
        loops: f64,
        ramp_s: f64,
        heading: f64,
    ) -> Self {
        let rate = speed / radius;
        Self::Phased {
            curve: CurveSpec::Circle { center, radius },
            phase: Phase {
                rate,
                ramp_s,
                cruise_s: loops * TAU / rate,
            },
            heading,
        }
    }

    /// A lemniscate of half-width `size` about `center` whose fastest point is flown at
    /// `peak_speed`, `loops` full figures between the ramps.
    pub fn lemniscate(
        center: Vector3<f64>,
        size: f64,
        peak_speed: f64,
        loops: f64,
        ramp_s: f64,
        heading: f64,
    ) -> Self {
        let curve = CurveSpec::Lemniscate { center, size };
        let rate = peak_speed / curve.peak_speed_per_rate();
        Self::Phased {
            curve,
            phase: Phase {
                rate,
                ramp_s,
                cruise_s: loops * TAU / rate,
            },
            heading,
        }
    }

    /// The flat output at `t` (s from the trajectory's start; held at the ends).
    pub fn sample(&self, t: f64) -> FlatOutput {
        match self {
            Self::Hover { pos, heading } => FlatOutput {
                pos: *pos,
                heading: *heading,
                ..Default::default()
            },
            Self::MinSnap(m) => {
                let ax: [[f64; 5]; 4] = std::array::from_fn(|a| m.axis(a, t));
                let v = |r: usize| Vector3::new(ax[0][r], ax[1][r], ax[2][r]);
                FlatOutput {
                    pos: v(0),
                    vel: v(1),
                    acc: v(2),
                    jerk: v(3),
                    snap: v(4),
                    heading: ax[3][0],
                    heading_rate: ax[3][1],
                    heading_acc: ax[3][2],
                }
            }
            Self::Phased {
                curve,
                phase,
                heading,
            } => {
                let th = phase.at(t);
                let d = compose(&curve.curve().derivatives(th[0]), &th);
                FlatOutput {
                    pos: d[0],
                    vel: d[1],
                    acc: d[2],
                    jerk: d[3],
                    snap: d[4],
                    heading: *heading,
                    heading_rate: 0.0,
                    heading_acc: 0.0,
                }
            }
        }
    }

    /// Its duration (s); 0 for a hover.
    pub fn duration_s(&self) -> f64 {
        match self {
            Self::Hover { .. } => 0.0,
            Self::MinSnap(m) => m.duration_s(),
            Self::Phased { phase, .. } => phase.duration_s(),
        }
    }

    /// The time span (s) of full-speed loops `from..=to` (1-based) of a phased curve: loop k
    /// spans the cruise's k-th full turn of the phase.
    pub fn loops_window(&self, from: f64, to: f64) -> Option<(f64, f64)> {
        match self {
            Self::Phased { phase, .. } => {
                let period = TAU / phase.rate;
                let start = phase.ramp_s + (from - 1.0) * period;
                Some((
                    start,
                    (phase.ramp_s + to * period).min(phase.ramp_s + phase.cruise_s),
                ))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A leg from rest is the smooth step (the single-segment minimum-snap path, which
    /// `MinSnap` computes independently): its position and derivatives agree, its peak
    /// speed is 35/16 d / T at half way, and `duration_for` gives the asked peak speed.
    #[test]
    fn a_leg_from_rest_is_the_minimum_snap_step() {
        let from = Vector3::new(0.5, -1.0, 0.2);
        let to = Vector3::new(1.5, 1.0, 1.2);
        let d = (to - from).norm();
        let t_leg = Leg::duration_for(d, 0.8);
        let leg = Leg::new(
            &FlatOutput {
                pos: from,
                ..FlatOutput::default()
            },
            to,
            0.3,
            t_leg,
        );
        let path =
            MinSnap::new(&[[0.5, -1.0, 0.2], [1.5, 1.0, 1.2]], &[0.0, t_leg]).expect("a path");
        for k in 0..=20 {
            let t = t_leg * k as f64 / 20.0;
            let s = leg.sample(t);
            for axis in 0..3 {
                let want = path.axis(axis, t);
                let got = [
                    s.pos[axis],
                    s.vel[axis],
                    s.acc[axis],
                    s.jerk[axis],
                    s.snap[axis],
                ];
                for r in 0..5 {
                    // The end sample is held at rest (its snap zeroed).
                    if k == 20 && r == 4 {
                        continue;
                    }
                    assert!(
                        (got[r] - want[r]).abs() < 1e-9 * (1.0 + want[r].abs()),
                        "t {t}, axis {axis}, derivative {r}: {} vs {}",
                        got[r],
                        want[r]
                    );
                }
            }
            assert_eq!(s.heading, 0.3);
        }
        let peak = leg.sample(t_leg / 2.0).vel.norm();
        assert!((peak - 0.8).abs() < 1e-9, "peak {peak}");
        assert!((peak - 35.0 / 16.0 * d / t_leg).abs() < 1e-9);
        assert_eq!(Leg::duration_for(0.001, 1.0), Leg::MIN_DURATION_S);
        assert_eq!(Leg::duration_for(1.0, 0.0), Leg::MIN_DURATION_S);
    }

    /// The landing that a single polynomial flew 0.45 m off course (a quad-X mission's last
    /// item, reached at 0.36 m/s across and then 1.2 m down at 0.3 m/s, 8.75 s): the blend
    /// takes the crossing speed out within its second, so the path stays within 0.1 m of
    /// the straight line's span across.
    #[test]
    fn a_long_leg_from_motion_does_not_swing_past_its_target() {
        let start = FlatOutput {
            pos: Vector3::new(1.0, 0.147, 1.0),
            vel: Vector3::new(0.02, -0.36, 0.0),
            ..FlatOutput::default()
        };
        let to = Vector3::new(1.0, 0.0, -0.2);
        let t = Leg::duration_for((to - start.pos).norm(), 0.3);
        let leg = Leg::new(&start, to, 0.0, t);
        let (lo, hi) = (0..=1000)
            .map(|k| leg.sample(t * k as f64 / 1000.0).pos[1])
            .fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(y), b.max(y)));
        assert!(lo > -0.1 && hi < 0.147 + 1e-9, "across: {lo} to {hi}");
    }

    /// A leg from a moving reference starts on it (position, velocity, acceleration, jerk),
    /// ends at rest on the target, holds there after, and its derivatives are each other's
    /// (central differences).
    #[test]
    fn a_leg_from_motion_starts_on_the_reference_and_ends_at_rest() {
        let start = FlatOutput {
            pos: Vector3::new(1.0, 2.0, 1.0),
            vel: Vector3::new(0.7, -0.2, 0.1),
            acc: Vector3::new(-0.5, 0.3, 0.0),
            jerk: Vector3::new(0.2, 0.0, -0.4),
            ..FlatOutput::default()
        };
        let to = Vector3::new(0.0, 2.5, 1.5);
        let leg = Leg::new(&start, to, -1.0, 2.0);
        let s0 = leg.sample(0.0);
        for (a, b) in [
            (s0.pos, start.pos),
            (s0.vel, start.vel),
            (s0.acc, start.acc),
            (s0.jerk, start.jerk),
        ] {
            assert!((a - b).norm() < 1e-12, "{a} vs {b}");
        }
        assert_eq!(leg.duration_s(), 2.0);
        let end = leg.sample(2.0 - 1e-12);
        assert!((end.pos - to).norm() < 1e-9);
        assert!(end.vel.norm() < 1e-9 && end.acc.norm() < 1e-9 && end.jerk.norm() < 1e-9);
        let after = leg.sample(3.0);
        assert!((after.pos - to).norm() < 1e-9);
        assert_eq!(after.vel, Vector3::zeros());
        let h = 1e-5;
        for k in 0..20 {
            let t = 0.05 + 0.1 * k as f64;
            let (a, b, s) = (leg.sample(t - h), leg.sample(t + h), leg.sample(t));
            for (lo, hi, mid) in [
                (a.pos, b.pos, s.vel),
                (a.vel, b.vel, s.acc),
                (a.acc, b.acc, s.jerk),
                (a.jerk, b.jerk, s.snap),
            ] {
                let fd = (hi - lo) / (2.0 * h);
                assert!(
                    (fd - mid).norm() < 1e-5 * (1.0 + mid.norm()),
                    "t {t}: {fd} vs {mid}"
                );
            }
        }
    }

    /// Central differences of `f` at `t`: how each derivative compares with the next one's
    /// value.
    fn check_derivatives(tr: &Trajectory, t: f64, tol: f64) {
        let h = 1e-5;
        let (a, b) = (tr.sample(t - h), tr.sample(t + h));
        let s = tr.sample(t);
        let fd = |x: Vector3<f64>, y: Vector3<f64>| (y - x) / (2.0 * h);
        let pairs = [
            (fd(a.pos, b.pos), s.vel, "velocity"),
            (fd(a.vel, b.vel), s.acc, "acceleration"),
            (fd(a.acc, b.acc), s.jerk, "jerk"),
            (fd(a.jerk, b.jerk), s.snap, "snap"),
        ];
        for (num, got, what) in pairs {
            let scale = 1.0 + got.norm();
            assert!(
                (num - got).norm() < tol * scale,
                "{what} at t = {t}: {got} vs {num}"
            );
        }
        assert!(
            ((b.heading - a.heading) / (2.0 * h) - s.heading_rate).abs()
                < tol * (1.0 + s.heading_rate.abs())
        );
        assert!(
            ((b.heading_rate - a.heading_rate) / (2.0 * h) - s.heading_acc).abs()
                < tol * (1.0 + s.heading_acc.abs())
        );
    }

    #[test]
    fn circle_and_lemniscate_derivatives_agree_with_finite_differences() {
        let c = Trajectory::circle(Vector3::new(0.0, 0.0, 1.0), 1.8, 4.0, 2.0, 2.0, 0.0);
        let l = Trajectory::lemniscate(Vector3::new(0.0, 0.0, 1.0), 2.0, 4.0, 2.0, 2.0, 0.0);
        for tr in [&c, &l] {
            let end = tr.duration_s();
            for k in 1..200 {
                check_derivatives(tr, end * k as f64 / 200.0 + 1e-3, 1e-5);
            }
        }
        // At cruise the circle is flown at 4 m/s with a centripetal v^2 / r.
        let s = c.sample(4.0);
        assert!((s.vel.norm() - 4.0).abs() < 1e-12);
        assert!((s.acc.norm() - 16.0 / 1.8).abs() < 1e-9);
        assert!(((s.pos - Vector3::new(0.0, 0.0, 1.0)).norm() - 1.8).abs() < 1e-12);
        // The lemniscate's peak speed is 4 m/s.
        let peak = (0..20000)
            .map(|k| l.sample(2.0 + k as f64 * 1e-3).vel.norm())
            .fold(0.0, f64::max);
        assert!((peak - 4.0).abs() < 1e-4, "{peak}");
        // Rest at both ends, and the phase ends where the ramps say.
        assert_eq!(c.sample(0.0).vel, Vector3::zeros());
        assert!(c.sample(c.duration_s() + 1.0).vel.norm() < 1e-12);
    }

    #[test]
    fn phase_ramps_are_continuous_to_the_snap() {
        let p = Phase {
            rate: 2.0,
            ramp_s: 1.5,
            cruise_s: 3.0,
        };
        for t in [0.0, 1.5, 4.5, 6.0] {
            let (a, b) = (p.at(t - 1e-9), p.at(t + 1e-9));
            for k in 0..5 {
                assert!(
                    (a[k] - b[k]).abs() < 1e-6,
                    "theta^({k}) jumps at {t}: {a:?} {b:?}"
                );
            }
        }
        // Each ramp covers rate * ramp / 2 of phase.
        assert!((p.at(6.0)[0] - (2.0 * 3.0 + 2.0 * 1.5)).abs() < 1e-12);
    }

    #[test]
    fn min_snap_passes_its_points_at_rest_and_is_smooth() {
        let pts = [
            [0.0, 0.0, 1.0, 0.0],
            [1.0, 2.0, 1.5, 0.5],
            [3.0, 1.0, 1.0, 1.0],
            [2.0, -1.0, 2.0, 0.0],
        ];
        let times = [0.0, 1.5, 3.0, 5.0];
        let m = MinSnap::new(&pts, &times).expect("solves");
        let tr = Trajectory::MinSnap(m.clone());
        for (p, &t) in pts.iter().zip(&times) {
            for (a, want) in p.iter().enumerate() {
                assert!((m.axis(a, t)[0] - want).abs() < 1e-9);
            }
        }
        for a in 0..4 {
            for r in 1..4 {
                assert!(m.axis(a, 0.0)[r].abs() < 1e-9 && m.axis(a, 5.0)[r].abs() < 1e-9);
            }
        }
        for k in 1..500 {
            check_derivatives(&tr, 5.0 * k as f64 / 500.0 + 1e-4, 1e-4);
        }
    }

    #[test]
    fn min_snap_is_the_minimum() {
        // An independent computation: minimise the squared snap over polynomials of degree 9
        // per segment with only the points, rest at the ends and C3 continuity imposed (the
        // KKT system of the equality-constrained QP). Its optimum is the degree-7 solution.
        let pts = [[0.0], [1.0], [0.5], [2.0]];
        let times = [0.0, 1.0, 2.5, 3.0];
        let m = MinSnap::new(&pts, &times).expect("solves");
        const D: usize = 10;
        let n = 3;
        let nv = D * n;
        let ff = |k: usize| dpow(k, 4, 1.0);
        let mut rows: Vec<(Vec<f64>, f64)> = Vec::new();
        let unit = |seg: usize, r: usize, tau: f64, sign: f64, row: &mut Vec<f64>| {
            for k in 0..D {
                row[D * seg + k] += sign * dpow(k, r, tau);
            }
        };
        let dur = |i: usize| times[i + 1] - times[i];
        for r in 0..4 {
            let mut row = vec![0.0; nv];
            unit(0, r, 0.0, 1.0, &mut row);
            rows.push((row, if r == 0 { pts[0][0] } else { 0.0 }));
            let mut row = vec![0.0; nv];
            unit(n - 1, r, dur(n - 1), 1.0, &mut row);
            rows.push((row, if r == 0 { pts[n][0] } else { 0.0 }));
        }
        for i in 0..n - 1 {
            let mut row = vec![0.0; nv];
            unit(i, 0, dur(i), 1.0, &mut row);
            rows.push((row, pts[i + 1][0]));
            let mut row = vec![0.0; nv];
            unit(i + 1, 0, 0.0, 1.0, &mut row);
            rows.push((row, pts[i + 1][0]));
            for r in 1..4 {
                let mut row = vec![0.0; nv];
                unit(i, r, dur(i), 1.0, &mut row);
                unit(i + 1, r, 0.0, -1.0, &mut row);
                rows.push((row, 0.0));
            }
        }
        let nc = rows.len();
        let mut kkt = DMatrix::<f64>::zeros(nv + nc, nv + nc);
        let mut rhs = DVector::<f64>::zeros(nv + nc);
        for seg in 0..n {
            let t = dur(seg);
            for k in 4..D {
                for l in 4..D {
                    let e = (k + l - 7) as i32;
                    kkt[(D * seg + k, D * seg + l)] = 2.0 * ff(k) * ff(l) * t.powi(e) / e as f64;
                }
            }
        }
        for (c, (row, b)) in rows.iter().enumerate() {
            for v in 0..nv {
                kkt[(nv + c, v)] = row[v];
                kkt[(v, nv + c)] = row[v];
            }
            rhs[nv + c] = *b;
        }
        let sol = kkt.lu().solve(&rhs).expect("KKT solves");
        for seg in 0..n {
            for k in 0..D {
                let mine = if k < 8 { m.coeffs[0][seg][k] } else { 0.0 };
                let scale = 1.0 + mine.abs();
                assert!(
                    (sol[D * seg + k] - mine).abs() < 1e-6 * scale,
                    "segment {seg}, tau^{k}: {} vs {mine}",
                    sol[D * seg + k]
                );
            }
        }
    }
}
