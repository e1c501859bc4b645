//! Rotors of the X quadrotor of seed 002: the thrust and drag-torque maps (3)-(4), the
//! drag-torque coefficient kappa(f) (5), the mixing (1)-(2), the iterative thrust mixing of
//! section 4.2.3 and the saturation with input priorities of Algorithm 1.
//!
//! Rotor numbering and spin of seed 002's Fig. 2 and eq. (1): rotor 1 front left (+x, +y),
//! 2 front right (+x, -y), 3 rear right (-x, -y), 4 rear left (-x, +y), each at l / sqrt(2)
//! from both body axes; rotors 1 and 3 turn so that their drag torque on the body is +z
//! (clockwise seen from above), 2 and 4 the other way. Arrays over rotors are indexed i - 1.

use super::params::QuadXParams;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

/// The direction in thrust space that changes the yaw torque alone: rows (1, 2) of eq. (1)
/// and eq. (2) vanish on it.
const YAW_DIRECTION: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

fn poly(k: &[f64; 3], u: f64) -> f64 {
    (k[0] * u + k[1]) * u + k[2]
}

impl QuadXParams {
    /// Rotor thrust f(u) of eq. (3) at the voltage the map was identified at (N).
    pub fn thrust_of_input(&self, u: f64) -> f64 {
        poly(&self.thrust_map, u)
    }

    /// Rotor drag torque tau(u) of eq. (4) (N m).
    pub fn torque_of_input(&self, u: f64) -> f64 {
        poly(&self.torque_map, u)
    }

    /// The motor input that gives thrust `f` through eq. (3), the root of eq. (5); thrusts
    /// outside the map's range give the input at its nearest end.
    pub fn input_of_thrust(&self, f: f64) -> f64 {
        let [k2, k1, k0] = self.thrust_map;
        let [lo, hi] = self.input_range;
        let u = if k2.abs() < 1e-12 {
            (f - k0) / k1
        } else {
            let disc = k1 * k1 - 4.0 * k2 * (k0 - f);
            if disc <= 0.0 {
                -k1 / (2.0 * k2)
            } else {
                (-k1 + disc.sqrt()) / (2.0 * k2)
            }
        };
        u.clamp(lo, hi)
    }

    /// The thrust range of one rotor over the input range, at the identified voltage (N).
    pub fn thrust_range_n(&self) -> [f64; 2] {
        let [lo, hi] = self.input_range;
        [self.thrust_of_input(lo), self.thrust_of_input(hi)]
    }

    /// The drag-torque coefficient kappa(f) = tau(u(f)) / f of eq. (5) (m). At (near) zero
    /// thrust, its limit: the ratio of the maps' slopes; beyond the largest thrust, its
    /// value there (a demand the rotor cannot make gets the coefficient of the nearest
    /// thrust it can, not tau(u_max) / f, which would fall as 1 / f).
    pub fn kappa(&self, f: f64) -> f64 {
        let [lo, hi] = self.thrust_range_n();
        let floor = lo.max(0.0) + 1e-6;
        let f = f.clamp(floor, hi.max(floor));
        self.torque_of_input(self.input_of_thrust(f)) / f
    }

    /// The rotor's drag torque magnitude at thrust f, kappa(f) f (N m).
    pub fn rotor_torque(&self, f: f64) -> f64 {
        self.kappa(f) * f.max(0.0)
    }

    /// The mixing matrix of eq. (1)-(2): `[eta_x, eta_y, eta_z, m c] = M f`.
    pub fn mixing_matrix(&self, kappa: &[f64; 4]) -> Matrix4<f64> {
        let s = std::f64::consts::FRAC_1_SQRT_2 * self.arm_m;
        Matrix4::new(
            s, -s, -s, s, //
            -s, -s, s, s, //
            kappa[0], -kappa[1], kappa[2], -kappa[3], //
            1.0, 1.0, 1.0, 1.0,
        )
    }

    /// Body torque and mass-normalised collective thrust of rotor thrusts `f` (eq. 1-2),
    /// with kappa at each rotor's thrust.
    pub fn wrench_of_thrusts(&self, f: &[f64; 4]) -> (Vector3<f64>, f64) {
        let kappa = f.map(|fi| self.kappa(fi));
        let m = self.mixing_matrix(&kappa) * Vector4::from(*f);
        (Vector3::new(m[0], m[1], m[2]), m[3] / self.mass_kg)
    }
}

/// How the mixer enforces the rotor thrust range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Saturation {
    /// Algorithm 1: roll and pitch first, then the collective thrust, then yaw.
    Priorities,
    /// Each rotor clipped to its range.
    Clip,
}

/// What the mixing did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mix {
    /// Rotor thrusts, inside their range (N).
    pub thrust_n: [f64; 4],
    /// The unsaturated thrusts of the iterative mixing (N).
    pub demand_n: [f64; 4],
    /// Iterations of the kappa fixed point.
    pub iterations: u32,
    /// Whether any unsaturated thrust lay outside the range.
    pub saturated: bool,
    /// The yaw torque given up to avoid saturation (Algorithm 1's first stage).
    pub yaw_reduced: bool,
    /// The collective thrust shifted (second stage).
    pub thrust_shifted: bool,
    /// Rotors clipped at the end.
    pub clipped: bool,
}

/// Tolerance of the iterative mixing on the rotor thrusts (N), and its iteration cap.
pub const MIX_TOLERANCE_N: f64 = 1e-12;
/// See [`MIX_TOLERANCE_N`].
pub const MIX_MAX_ITERATIONS: u32 = 50;

/// Solves eq. (1)-(2) for the rotor thrusts with the given kappas.
fn solve(p: &QuadXParams, kappa: &[f64; 4], eta: &Vector3<f64>, c: f64) -> [f64; 4] {
    let m = p.mixing_matrix(kappa);
    let rhs = Vector4::new(eta[0], eta[1], eta[2], p.mass_kg * c);
    let f = m.lu().solve(&rhs).unwrap_or_else(|| {
        // Singular only when the kappas cancel (not for a physical map): spread evenly.
        Vector4::repeat(p.mass_kg * c / 4.0)
    });
    [f[0], f[1], f[2], f[3]]
}

/// The iterative thrust mixing of section 4.2.3: start from equal thrusts (64), then
/// alternate kappa_i = kappa(f_i) (5) and solving (1)-(2), to [`MIX_TOLERANCE_N`].
pub fn mix_iterative(p: &QuadXParams, eta: &Vector3<f64>, c: f64) -> ([f64; 4], u32) {
    let mut f = [p.mass_kg * c / 4.0; 4];
    for it in 1..=MIX_MAX_ITERATIONS {
        let kappa = f.map(|fi| p.kappa(fi));
        let next = solve(p, &kappa, eta, c);
        let step = (0..4).map(|i| (next[i] - f[i]).abs()).fold(0.0, f64::max);
        f = next;
        if step <= MIX_TOLERANCE_N {
            return (f, it);
        }
    }
    (f, MIX_MAX_ITERATIONS)
}

/// By how much thrust `f` lies outside `[lo, hi]`, signed: positive above, negative below.
fn violation(f: f64, lo: f64, hi: f64) -> f64 {
    if f > hi {
        f - hi
    } else if f < lo {
        f - lo
    } else {
        0.0
    }
}

/// The rotor that violates its range the most, with its signed violation.
fn worst(f: &[f64; 4], lo: f64, hi: f64) -> Option<(usize, f64)> {
    let tol = 1e-12;
    (0..4)
        .map(|i| (i, violation(f[i], lo, hi)))
        .filter(|(_, v)| v.abs() > tol)
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
}

/// Mixes torque `eta` and mass-normalised collective thrust `c` into rotor thrusts inside
/// `[lo, hi]` (N): the iterative mixing, then Algorithm 1 or clipping. `eta_z_assured` is
/// Algorithm 1's assured yaw torque (N m).
pub fn mix(
    p: &QuadXParams,
    eta: &Vector3<f64>,
    c: f64,
    range: [f64; 2],
    saturation: Saturation,
    eta_z_assured: f64,
) -> Mix {
    let [lo, hi] = range;
    let (demand, iterations) = mix_iterative(p, eta, c);
    let mut f = demand;
    let mut out = Mix {
        thrust_n: demand,
        demand_n: demand,
        iterations,
        saturated: worst(&f, lo, hi).is_some(),
        yaw_reduced: false,
        thrust_shifted: false,
        clipped: false,
    };
    if !out.saturated {
        return out;
    }
    if saturation == Saturation::Priorities {
        // Yaw-torque saturation: move along the direction that changes yaw alone until the
        // worst rotor sits on its limit (equal rates on every rotor, so the worst rotor is
        // the one that needs the largest change).
        let kappa = demand.map(|fi| p.kappa(fi));
        let yaw_of =
            |f: &[f64; 4]| kappa[0] * f[0] - kappa[1] * f[1] + kappa[2] * f[2] - kappa[3] * f[3];
        if eta[2].abs() > eta_z_assured
            && let Some((j, v)) = worst(&f, lo, hi)
        {
            let t = -v / YAW_DIRECTION[j];
            for (fi, w) in f.iter_mut().zip(YAW_DIRECTION) {
                *fi += t * w;
            }
            out.yaw_reduced = true;
            let eta_z = yaw_of(&f);
            if eta[2].signum() * eta_z < eta_z_assured {
                let assured = Vector3::new(eta[0], eta[1], eta[2].signum() * eta_z_assured);
                f = solve(p, &kappa, &assured, c);
            }
        }
        // Collective-thrust saturation.
        if worst(&f, lo, hi).is_some() {
            let above = f.iter().any(|&fi| fi > hi);
            let below = f.iter().any(|&fi| fi < lo);
            if !(above && below)
                && let Some((_, v)) = worst(&f, lo, hi)
            {
                for fi in &mut f {
                    *fi -= v;
                }
                out.thrust_shifted = true;
            }
        }
    }
    // Thrust clipping.
    if worst(&f, lo, hi).is_some() {
        out.clipped = true;
    }
    out.thrust_n = f.map(|fi| fi.clamp(lo, hi));
    out
}

/// The body torque of rotor thrusts `f` whose drag torques are `tau` (eq. 1 with the torques
/// given, e.g. measured): for the torque estimate of the body-rate law.
pub fn torque_of(p: &QuadXParams, f: &[f64; 4]) -> Vector3<f64> {
    p.wrench_of_thrusts(f).0
}

/// Inertia matrix J.
pub fn inertia_matrix(p: &QuadXParams) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::from(p.inertia_kgm2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn p() -> QuadXParams {
        QuadXParams::reference()
    }

    #[test]
    fn the_maps_invert_and_kappa_is_their_ratio() {
        let p = p();
        for u in [-0.9, -0.5, 0.0, 0.2, 0.44, 0.8, 1.0] {
            let f = p.thrust_of_input(u);
            assert!((p.input_of_thrust(f) - u).abs() < 1e-12);
            assert!((p.kappa(f) * f - p.torque_of_input(u)).abs() < 1e-14);
        }
        // u = -1 stops the motor: no thrust, no torque.
        assert!(p.thrust_of_input(-1.0).abs() < 1e-15 && p.torque_of_input(-1.0).abs() < 1e-15);
        // The limit at zero thrust: the maps' slopes' ratio at u = -1, tau'(-1) / f'(-1) =
        // (0.06085 - 2 0.0239) / (3.6 - 2 1.375) = 0.015353 m.
        assert!(
            (p.kappa(0.0) - 0.01305 / 0.85).abs() < 1e-5,
            "{}",
            p.kappa(0.0)
        );
        // Over the whole range kappa grows by 10 % (seed 002's Fig. 4: "about 10 %").
        let (k_lo, k_hi) = (p.kappa(0.0), p.kappa(7.2));
        assert!((k_hi / k_lo - 1.10).abs() < 0.005, "{k_lo} {k_hi}");
        assert!((p.thrust_range_n()[1] - 7.2).abs() < 1e-12);
    }

    #[test]
    fn iterative_mixing_meets_eq_1_and_2() {
        let p = p();
        let eta = Vector3::new(0.05, -0.03, 0.01);
        let c = 11.0;
        let (f, it) = mix_iterative(&p, &eta, c);
        assert!(it < 20, "{it} iterations");
        // (1)-(2) with kappa at the solution's own thrusts.
        let (e, cc) = p.wrench_of_thrusts(&f);
        assert!((e - eta).norm() < 1e-9, "{e} vs {eta}");
        assert!((cc - c).abs() < 1e-9);
        let m = mix(&p, &eta, c, p.thrust_range_n(), Saturation::Priorities, 0.0);
        assert!(!m.saturated);
        assert_eq!(m.thrust_n, f);
    }

    #[test]
    fn a_hand_worked_mix_with_equal_kappas() {
        // Equal thrusts for a pure collective: f_i = m c / 4.
        let p = p();
        let (f, _) = mix_iterative(&p, &Vector3::zeros(), 9.81);
        for fi in f {
            assert!((fi - 0.73 * 9.81 / 4.0).abs() < 1e-12);
        }
        // A pure roll torque: rotors 1 and 4 (+y) up, 2 and 3 down, by eta / (4 l / sqrt2).
        let eta_x = 0.02;
        let (f, _) = mix_iterative(&p, &Vector3::new(eta_x, 0.0, 0.0), 9.81);
        let d = eta_x / (4.0 * 0.17 * std::f64::consts::FRAC_1_SQRT_2);
        let h = 0.73 * 9.81 / 4.0;
        for (fi, want) in f.iter().zip([h + d, h - d, h - d, h + d]) {
            // kappa differs slightly between the up and down pairs, which a small yaw-free
            // correction absorbs.
            assert!((fi - want).abs() < 1e-3 * d.max(1e-3), "{f:?}");
        }
    }

    /// The feasible interval of t for thrusts f + t (1, -1, 1, -1) inside [lo, hi].
    fn yaw_interval(f: &[f64; 4], lo: f64, hi: f64) -> (f64, f64) {
        let mut t = (f64::NEG_INFINITY, f64::INFINITY);
        for i in 0..4 {
            let w = YAW_DIRECTION[i];
            let (a, b) = ((lo - f[i]) / w, (hi - f[i]) / w);
            t.0 = t.0.max(a.min(b));
            t.1 = t.1.min(a.max(b));
        }
        t
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn algorithm_1_keeps_its_priorities(
            ex in -0.6f64..0.6, ey in -0.6f64..0.6, ez in -0.15f64..0.15,
            c in 0.0f64..45.0, assured in 0.0f64..0.02,
        ) {
            let p = p();
            let (lo, hi) = (0.0, 7.2);
            let eta = Vector3::new(ex, ey, ez);
            let m = mix(&p, &eta, c, [lo, hi], Saturation::Priorities, assured);
            prop_assert!(m.thrust_n.iter().all(|&f| (lo..=hi).contains(&f)));
            let kappa = m.demand_n.map(|f| p.kappa(f));
            let got = p.mixing_matrix(&kappa) * Vector4::from(m.thrust_n);
            let rp_met = (got[0] - ex).abs() < 1e-9 && (got[1] - ey).abs() < 1e-9;
            let c_met = (got[3] / p.mass_kg - c).abs() < 1e-9;
            // Yaw alone can remove the saturation: along the yaw direction some point is
            // inside the range with a yaw torque Algorithm 1 accepts (at least the assured
            // one in the demanded sense), and the yaw stage runs (|eta_z| > assured).
            let (t_lo, t_hi) = yaw_interval(&m.demand_n, lo, hi);
            let yaw_at = |t: f64| {
                let f: Vec<f64> = (0..4).map(|i| m.demand_n[i] + t * YAW_DIRECTION[i]).collect();
                kappa[0] * f[0] - kappa[1] * f[1] + kappa[2] * f[2] - kappa[3] * f[3]
            };
            if m.saturated && ez.abs() > assured && t_lo <= t_hi {
                // The yaw torque is affine in t: the accepted half-line meets the interval
                // iff one of its ends is accepted.
                let ok = [t_lo, t_hi].iter().any(|&t| ez.signum() * yaw_at(t) >= assured);
                if ok {
                    prop_assert!(rp_met && c_met, "yaw alone could: {m:?}");
                }
            }
            if !m.saturated {
                prop_assert!(rp_met && c_met);
            }
        }

        #[test]
        fn without_yaw_freedom_a_shift_keeps_roll_and_pitch(
            ex in -0.6f64..0.6, ey in -0.6f64..0.6, ez in -0.05f64..0.05,
            c in 0.0f64..45.0,
        ) {
            let p = p();
            let (lo, hi) = (0.0, 7.2);
            let eta = Vector3::new(ex, ey, ez);
            // The assured yaw at least the demand: the yaw stage never runs.
            let m = mix(&p, &eta, c, [lo, hi], Saturation::Priorities, 0.05);
            prop_assert!(m.thrust_n.iter().all(|&f| (lo..=hi).contains(&f)));
            let spread = m.demand_n.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
                - m.demand_n.iter().fold(f64::INFINITY, |a, &b| a.min(b));
            if spread <= hi - lo - 1e-9 {
                let kappa = m.demand_n.map(|f| p.kappa(f));
                let got = p.mixing_matrix(&kappa) * Vector4::from(m.thrust_n);
                prop_assert!((got[0] - ex).abs() < 1e-9 && (got[1] - ey).abs() < 1e-9, "{m:?}");
            }
        }
    }

    #[test]
    fn clipping_misses_what_priorities_keep() {
        // A hard yaw demand at high thrust: clipping loses roll, Algorithm 1 keeps it.
        let p = p();
        let eta = Vector3::new(0.3, 0.0, 0.12);
        let c = 30.0;
        let pr = mix(&p, &eta, c, [0.0, 7.2], Saturation::Priorities, 0.0);
        let cl = mix(&p, &eta, c, [0.0, 7.2], Saturation::Clip, 0.0);
        let roll = |f: &[f64; 4]| p.wrench_of_thrusts(f).0[0];
        assert!(pr.saturated && pr.yaw_reduced);
        assert!((roll(&pr.thrust_n) - 0.3).abs() < 1e-9);
        assert!((roll(&cl.thrust_n) - 0.3).abs() > 1e-3);
    }
}
