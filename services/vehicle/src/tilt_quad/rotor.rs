//! The rotor set of seed 000 section 2.1: thrust and reaction torque (1)-(2), the rotor
//! thrust vector z_i of (7), the control mapping u = Gamma z of Lemma 1 (8)-(11), and the
//! admissible set of z_i under the bounds (3), (12), (13).
//!
//! Geometry (fixed once, see `ipc-types`): rotor `i` sits at `l (cos g_i, sin g_i, 0)` with
//! `g_i = pi/4 + (i-1) pi/2`. Its frame S_bi is the body frame turned by `g_i` about z_b,
//! so x_bi points out along the arm: epsilon (about x_bi) tilts the thrust across the arm,
//! eta (about the tilted y axis) along it. With the paper's bounds the choice only rotates
//! each rotor's admissible set about z, which is symmetric, so nothing depends on it.

use super::params::VehicleParams;
use crate::rotation::skew;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// The control vector u = (f_b, tau_b) of eq. (6).
pub type Wrench6 = SVector<f64, 6>;
/// The stacked rotor thrusts z = (z_1, .., z_4) of eq. (9), each in its S_bi.
pub type Thrusts12 = SVector<f64, 12>;
/// The control mapping Gamma of eq. (10).
pub type Gamma = SMatrix<f64, 6, 12>;

/// The spin sign (-1)^(i+1) of rotor `i` (1-based), eq. (2).
pub const fn spin_sign(rotor: usize) -> f64 {
    if rotor % 2 == 1 { 1.0 } else { -1.0 }
}

/// Arm angle g_i of rotor `i` (1-based).
pub fn arm_angle(rotor: usize) -> f64 {
    std::f64::consts::FRAC_PI_4 + (rotor as f64 - 1.0) * std::f64::consts::FRAC_PI_2
}

/// Arm vector l_ib from B to R_i in the body frame.
pub fn arm_vector(p: &VehicleParams, rotor: usize) -> Vector3<f64> {
    let g = arm_angle(rotor);
    Vector3::new(p.arm_m * g.cos(), p.arm_m * g.sin(), 0.0)
}

/// D^{b/b_i}: takes S_bi components to S_b components.
pub fn rotor_frame(rotor: usize) -> Matrix3<f64> {
    let (s, c) = arm_angle(rotor).sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The actuator state of one rotor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RotorState {
    /// Spin rate omega_i (rad/s).
    pub spin_radps: f64,
    /// Tilt epsilon_i about axis 1 (rad).
    pub eps_rad: f64,
    /// Tilt eta_i about axis 2 (rad).
    pub eta_rad: f64,
}

/// z_i of eq. (7): the thrust of a rotor in its S_bi.
pub fn thrust_vector(p: &VehicleParams, r: &RotorState) -> Vector3<f64> {
    let f = p.kf * r.spin_radps * r.spin_radps;
    let (se, ce) = r.eps_rad.sin_cos();
    let (sn, cn) = r.eta_rad.sin_cos();
    Vector3::new(f * sn, -f * se * cn, f * ce * cn)
}

/// Inverse of eq. (7): the actuator state producing `z`. The spin rate is
/// `sqrt(|z| / k^f)`, `eta = asin(z_1 / |z|)` (cos eta >= 0), `eps = atan2(-z_2, z_3)`.
/// For `z = 0` the tilt angles are not defined: the rotor keeps the angles of `previous`
/// (no servo motion for a rotor that produces no thrust).
pub fn rotor_state_from_thrust(
    p: &VehicleParams,
    z: &Vector3<f64>,
    previous: &RotorState,
) -> RotorState {
    let f = z.norm();
    // Below a micro-newton the direction is numerical noise.
    if f < 1e-9 {
        return RotorState {
            spin_radps: 0.0,
            ..*previous
        };
    }
    RotorState {
        spin_radps: (f / p.kf).sqrt(),
        eps_rad: (-z[1]).atan2(z[2]),
        eta_rad: (z[0] / f).clamp(-1.0, 1.0).asin(),
    }
}

/// Gamma of eq. (10)-(11): u = Gamma z.
pub fn gamma(p: &VehicleParams) -> Gamma {
    let mut g = Gamma::zeros();
    for i in 1..=4 {
        let d = rotor_frame(i);
        let m = Matrix3::identity() * (spin_sign(i) * p.ktau / p.kf) + skew(&arm_vector(p, i));
        let c = 3 * (i - 1);
        g.fixed_view_mut::<3, 3>(0, c).copy_from(&d);
        g.fixed_view_mut::<3, 3>(3, c).copy_from(&(m * d));
    }
    g
}

/// Force and torque of the rotors by the direct sums (4)-(5) of (1)-(2), computed from the
/// rotor axes z_ri = D^{b/b_i} R_1(eps) R_2(eta) e_3 (elementary rotations of S_ri w.r.t.
/// S_bi, axis 1 then axis 2): independent of eq. (7) and Gamma.
pub fn wrench_direct(p: &VehicleParams, rotors: &[RotorState; 4]) -> (Vector3<f64>, Vector3<f64>) {
    let mut force = Vector3::zeros();
    let mut torque = Vector3::zeros();
    for (k, r) in rotors.iter().enumerate() {
        let i = k + 1;
        let rx = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), r.eps_rad);
        let ry = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), r.eta_rad);
        let axis_b = rotor_frame(i) * (rx * ry * Vector3::z());
        let w2 = r.spin_radps * r.spin_radps;
        let f = axis_b * (p.kf * w2); // eq. (1)
        let tau = axis_b * (spin_sign(i) * p.ktau * w2); // eq. (2)
        force += f; // eq. (4)
        torque += tau + arm_vector(p, i).cross(&f); // eq. (5)
    }
    (force, torque)
}

/// Stacks four rotor thrusts into z.
pub fn stack(zs: &[Vector3<f64>; 4]) -> Thrusts12 {
    let mut z = Thrusts12::zeros();
    for (k, zi) in zs.iter().enumerate() {
        z.fixed_rows_mut::<3>(3 * k).copy_from(zi);
    }
    z
}

/// Rotor `k` (0-based) of z.
pub fn rotor_of(z: &Thrusts12, k: usize) -> Vector3<f64> {
    z.fixed_rows::<3>(3 * k).into_owned()
}

/// z_ref of seed 000 (23): hover with non-vectored rotors, each carrying m g / 4.
pub fn hover_thrusts(p: &VehicleParams) -> Thrusts12 {
    let up = Vector3::new(0.0, 0.0, p.weight_n() / 4.0);
    stack(&[up; 4])
}

/// Gamma^+ = Gamma^T (Gamma Gamma^T)^-1 of every rotor: Gamma has full row rank.
pub fn gamma_pinv(p: &VehicleParams) -> SMatrix<f64, 12, 6> {
    let g = gamma(p);
    g.transpose()
        * (g * g.transpose())
            .try_inverse()
            .expect("Gamma of a quadrotor has full row rank")
}

/// The thrusts that hold the vehicle still at attitude `euler` (rad): the hover wrench
/// (the weight in body axes, no torque) allocated nearest to z_ref,
/// z = z_ref + Gamma^+ (u - Gamma z_ref), as the mixer's first step does. `None` when that
/// leaves a rotor's admissible set (the mixer would flag every command of such a hover
/// saturated), with the rotor (0-based) and its state.
pub fn hover_at(p: &VehicleParams, euler: [f64; 3]) -> Result<Thrusts12, (usize, RotorState)> {
    let g = gamma(p);
    let pinv = gamma_pinv(p);
    let z_ref = hover_thrusts(p);
    let mut u = Wrench6::zeros();
    let f = crate::rotation::attitude_matrix(&Vector3::from(euler))
        * Vector3::new(0.0, 0.0, p.weight_n());
    u.fixed_rows_mut::<3>(0).copy_from(&f);
    let z = z_ref + pinv * (u - g * z_ref);
    let set = RotorSet::new(p);
    match (0..4).find(|&k| set.violation(&rotor_of(&z, k)) > 1e-9) {
        None => Ok(z),
        Some(k) => Err((
            k,
            rotor_state_from_thrust(p, &rotor_of(&z, k), &RotorState::default()),
        )),
    }
}

/// A half-space `a . z_i <= b` of a rotor's convex admissible set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSpace {
    /// Normal a.
    pub a: Vector3<f64>,
    /// Offset b.
    pub b: f64,
}

/// The convex admissible set C of one rotor thrust z_i used for allocation:
/// `|z_i| <= k^f (omega^max)^2` and the half-spaces of [`RotorSet::half_spaces`].
///
/// With the bounds of seed 000 (omega^min = 0, tilts within +-pi/2) C is exactly the set
/// that (3), (12), (13) give through (7): the closed upper half ball. For narrower bounds
/// C is an inner (conservative) convex approximation of that set, which is not convex:
/// - epsilon in [eps_min, eps_max]: a wedge in the (z_2, z_3) plane, two half-planes: exact.
/// - eta in [eta_min, eta_max]: exactly `tan(eta_min) r <= z_1 <= tan(eta_max) r` with
///   `r = |(z_2, z_3)|`; since `z_3 <= r` this is replaced by the same bounds on `z_3`.
/// - omega >= omega^min: `|z_i| >= k^f (omega^min)^2` is replaced by `z_3 >= k^f (omega^min)^2`.
///
/// The bounds must contain the non-vectored rotor: eps_min <= 0 <= eps_max, and so for eta.
#[derive(Debug, Clone, PartialEq)]
pub struct RotorSet {
    /// Largest thrust magnitude (N).
    pub thrust_max_n: f64,
    /// The linear part of C.
    pub half_spaces: Vec<HalfSpace>,
}

impl RotorSet {
    /// The admissible set of the vehicle's bounds.
    pub fn new(p: &VehicleParams) -> Self {
        let mut h = Vec::new();
        // eps <= eps_max: with (-z_2, z_3) = r (sin eps, cos eps), sin(eps - eps_max) <= 0.
        let (s, c) = p.eps_max_rad.sin_cos();
        h.push(HalfSpace {
            a: Vector3::new(0.0, -c, -s),
            b: 0.0,
        });
        // eps >= eps_min: sin(eps - eps_min) >= 0.
        let (s, c) = p.eps_min_rad.sin_cos();
        h.push(HalfSpace {
            a: Vector3::new(0.0, c, s),
            b: 0.0,
        });
        let half_pi = std::f64::consts::FRAC_PI_2 - 1e-12;
        if p.eta_max_rad < half_pi {
            h.push(HalfSpace {
                a: Vector3::new(1.0, 0.0, -p.eta_max_rad.tan()),
                b: 0.0,
            });
        }
        if p.eta_min_rad > -half_pi {
            h.push(HalfSpace {
                a: Vector3::new(-1.0, 0.0, p.eta_min_rad.tan()),
                b: 0.0,
            });
        }
        let f_min = p.thrust_min_n();
        if f_min > 0.0 {
            h.push(HalfSpace {
                a: Vector3::new(0.0, 0.0, -1.0),
                b: -f_min,
            });
        }
        // eps within +-pi/2 gives z_3 >= 0 twice: keep one of each.
        h.dedup_by(|a, b| (a.a - b.a).norm() < 1e-12 && (a.b - b.b).abs() < 1e-12);
        Self {
            thrust_max_n: p.thrust_max_n(),
            half_spaces: h,
        }
    }

    /// Largest violation of C by z_i (0 inside; infinite for a z_i that is not a number).
    pub fn violation(&self, z: &Vector3<f64>) -> f64 {
        if !z.iter().all(|c| c.is_finite()) {
            return f64::INFINITY;
        }
        let mut v = (z.norm() - self.thrust_max_n).max(0.0);
        for h in &self.half_spaces {
            v = v.max(h.a.dot(z) - h.b);
        }
        v
    }
}

/// Whether an actuator state lies within the bounds (3), (12), (13), up to `tol`.
pub fn within_bounds(p: &VehicleParams, r: &RotorState, tol: f64) -> bool {
    r.spin_radps >= p.spin_min_radps - tol
        && r.spin_radps <= p.spin_max_radps + tol
        && r.eps_rad >= p.eps_min_rad - tol
        && r.eps_rad <= p.eps_max_rad + tol
        && r.eta_rad >= p.eta_min_rad - tol
        && r.eta_rad <= p.eta_max_rad + tol
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn rotor() -> impl Strategy<Value = RotorState> {
        (0.0f64..900.0, -1.6f64..1.6, -1.6f64..1.6).prop_map(|(w, e, n)| RotorState {
            spin_radps: w,
            eps_rad: e,
            eta_rad: n,
        })
    }

    proptest! {
        /// Eq. (7) inverted: the state recovered from z_i gives z_i back, and inside the
        /// bounds it is the state itself.
        #[test]
        fn thrust_inversion_round_trips(r in rotor()) {
            let p = VehicleParams::paper();
            prop_assume!(r.spin_radps > 1.0);
            let z = thrust_vector(&p, &r);
            let back = rotor_state_from_thrust(&p, &z, &RotorState::default());
            prop_assert!((thrust_vector(&p, &back) - z).norm() < 1e-9 * (1.0 + z.norm()));
            if r.eps_rad.abs() < 1.5 && r.eta_rad.abs() < 1.5 {
                prop_assert!((back.spin_radps - r.spin_radps).abs() < 1e-7);
                prop_assert!((back.eps_rad - r.eps_rad).abs() < 1e-7);
                prop_assert!((back.eta_rad - r.eta_rad).abs() < 1e-7);
            }
        }

        /// The convex set C contains exactly what the bounds give (paper bounds), and is an
        /// inner approximation for narrower ones.
        #[test]
        fn rotor_set_matches_the_bounds(r in rotor(), narrow in any::<bool>()) {
            let mut p = VehicleParams::paper();
            if narrow {
                p.eps_min_rad = -0.5; p.eps_max_rad = 0.7; p.eta_min_rad = -0.6; p.eta_max_rad = 0.4;
                p.spin_min_radps = 100.0;
            }
            let set = RotorSet::new(&p);
            let z = thrust_vector(&p, &r);
            if set.violation(&z) <= 0.0 && r.spin_radps > 1.0 {
                let back = rotor_state_from_thrust(&p, &z, &RotorState::default());
                prop_assert!(within_bounds(&p, &back, 1e-9), "{back:?} from {z}");
            }
            if !narrow && within_bounds(&p, &r, 0.0) {
                prop_assert!(set.violation(&z) < 1e-9, "{r:?} -> {z}");
            }
        }
    }

    /// Seed 000's sums (4)-(5) of (1)-(2), written from the conventions alone, sharing no
    /// helper with [`gamma`] or [`wrench_direct`]: rotor i at l (cos g_i, sin g_i, 0) for
    /// g_i = 45, 135, 225, 315 deg as literal unit vectors, spin signs (-1)^(i+1) as a
    /// literal table, the rotor axis R_1(eps) R_2(eta) e_3 from hand-written elementary
    /// rotations, taken into S_b by the frame whose x axis points out along the arm.
    fn paper_sums(p: &VehicleParams, rs: &[RotorState; 4]) -> ([f64; 3], [f64; 3]) {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let arm_dir = [[h, h], [-h, h], [-h, -h], [h, -h]];
        let sign = [1.0, -1.0, 1.0, -1.0];
        let (mut f, mut t) = ([0.0; 3], [0.0; 3]);
        for k in 0..4 {
            let (se, ce) = rs[k].eps_rad.sin_cos();
            let (sn, cn) = rs[k].eta_rad.sin_cos();
            // R_2(eta) e_3 = (sin eta, 0, cos eta); R_1(eps) of that.
            let a_bi = [sn, -se * cn, ce * cn];
            // S_bi -> S_b: x_bi = arm direction, y_bi = z_b x x_bi, z_bi = z_b.
            let [ax, ay] = arm_dir[k];
            let a = [
                ax * a_bi[0] - ay * a_bi[1],
                ay * a_bi[0] + ax * a_bi[1],
                a_bi[2],
            ];
            let w2 = rs[k].spin_radps * rs[k].spin_radps;
            let fi = a.map(|c| p.kf * w2 * c);
            let l = [p.arm_m * ax, p.arm_m * ay, 0.0];
            let lxf = [
                l[1] * fi[2] - l[2] * fi[1],
                l[2] * fi[0] - l[0] * fi[2],
                l[0] * fi[1] - l[1] * fi[0],
            ];
            for d in 0..3 {
                f[d] += fi[d];
                t[d] += sign[k] * p.ktau * w2 * a[d] + lxf[d];
            }
        }
        (f, t)
    }

    proptest! {
        /// Gamma z of Lemma 1 and the plant's [`wrench_direct`] against [`paper_sums`].
        #[test]
        fn gamma_and_the_plant_match_the_papers_sums(rs in prop::array::uniform4(rotor())) {
            let p = VehicleParams::paper();
            let z = stack(&[0, 1, 2, 3].map(|k| thrust_vector(&p, &rs[k])));
            let u = gamma(&p) * z;
            let (f, t) = paper_sums(&p, &rs);
            let (fd, td) = wrench_direct(&p, &rs);
            let scale = 1.0 + Vector3::from(f).norm() + Vector3::from(t).norm();
            for d in 0..3 {
                prop_assert!((u[d] - f[d]).abs() < 1e-12 * scale, "f[{d}]: {} vs {}", u[d], f[d]);
                prop_assert!((u[3 + d] - t[d]).abs() < 1e-12 * scale, "tau[{d}]: {} vs {}", u[3 + d], t[d]);
                prop_assert!((fd[d] - f[d]).abs() < 1e-12 * scale);
                prop_assert!((td[d] - t[d]).abs() < 1e-12 * scale);
            }
        }
    }

    /// The conventions of `ipc-types`, by hand: rotors counter-clockwise from +45 deg,
    /// spin sign (-1)^(i+1), the rotor frame a proper rotation with x along the arm.
    #[test]
    fn rotor_conventions_by_hand() {
        let p = VehicleParams::paper();
        let h = std::f64::consts::FRAC_1_SQRT_2 * p.arm_m;
        let arms = [[h, h], [-h, h], [-h, -h], [h, -h]];
        for i in 1..=4 {
            assert_eq!(spin_sign(i), [1.0, -1.0, 1.0, -1.0][i - 1], "rotor {i}");
            let l = arm_vector(&p, i);
            assert!((l - Vector3::new(arms[i - 1][0], arms[i - 1][1], 0.0)).norm() < 1e-15);
            let d = rotor_frame(i);
            assert!(
                (d * Vector3::x() - l / p.arm_m).norm() < 1e-15,
                "x_bi along the arm"
            );
            assert!((d * Vector3::y() - Vector3::z().cross(&(l / p.arm_m))).norm() < 1e-15);
            assert!((d.determinant() - 1.0).abs() < 1e-15);
        }
    }

    /// The bounds are closed and `tol` widens them on both sides, for every bound.
    #[test]
    fn within_bounds_is_closed_and_tol_widens_it() {
        let mut p = VehicleParams::paper();
        p.spin_min_radps = 100.0;
        (p.eps_min_rad, p.eps_max_rad, p.eta_min_rad, p.eta_max_rad) = (-0.5, 0.7, -0.6, 0.4);
        let inside = RotorState {
            spin_radps: 300.0,
            eps_rad: 0.0,
            eta_rad: 0.0,
        };
        assert!(within_bounds(&p, &inside, 0.0));
        let edges: [fn(&mut RotorState, &VehicleParams, f64); 6] = [
            |r, p, d| r.spin_radps = p.spin_min_radps + d,
            |r, p, d| r.spin_radps = p.spin_max_radps - d,
            |r, p, d| r.eps_rad = p.eps_min_rad + d,
            |r, p, d| r.eps_rad = p.eps_max_rad - d,
            |r, p, d| r.eta_rad = p.eta_min_rad + d,
            |r, p, d| r.eta_rad = p.eta_max_rad - d,
        ];
        for (k, edge) in edges.iter().enumerate() {
            let at = |d| {
                let mut r = inside;
                edge(&mut r, &p, d);
                r
            };
            assert!(within_bounds(&p, &at(0.0), 0.0), "bound {k} is closed");
            assert!(!within_bounds(&p, &at(-1e-3), 0.0), "bound {k} outside");
            assert!(within_bounds(&p, &at(-1e-3), 2e-3), "bound {k} within tol");
            assert!(!within_bounds(&p, &at(-3e-3), 2e-3), "bound {k} beyond tol");
        }
    }

    /// A thrust of 1 nN or more has a direction: a spin and tilts of its own.
    #[test]
    fn the_smallest_thrust_with_a_direction() {
        let p = VehicleParams::paper();
        let prev = RotorState {
            spin_radps: 300.0,
            eps_rad: 0.2,
            eta_rad: -0.1,
        };
        let r = rotor_state_from_thrust(&p, &Vector3::new(0.0, 0.0, 1e-9), &prev);
        assert!((r.spin_radps - (1e-9 / p.kf).sqrt()).abs() < 1e-12, "{r:?}");
        assert_eq!((r.eps_rad, r.eta_rad), (0.0, 0.0));
    }

    #[test]
    fn stack_and_rotor_of_are_inverse() {
        let zs: [Vector3<f64>; 4] =
            std::array::from_fn(|k| Vector3::new(k as f64, 10.0 + k as f64, 20.0 + k as f64));
        let z = stack(&zs);
        for (k, zk) in zs.iter().enumerate() {
            assert_eq!(rotor_of(&z, k), *zk, "rotor {k}");
        }
    }

    /// Inside the narrow set (a spin floor, tilt wedges) a thrust has no violation; outside
    /// each bound, the violation is its distance in that bound's terms.
    #[test]
    fn violation_of_the_narrow_set_by_hand() {
        let mut p = VehicleParams::paper();
        p.spin_min_radps = 100.0;
        (p.eps_min_rad, p.eps_max_rad, p.eta_min_rad, p.eta_max_rad) = (-0.5, 0.7, -0.6, 0.4);
        let set = RotorSet::new(&p);
        let hover = Vector3::new(0.0, 0.0, p.weight_n() / 4.0);
        assert_eq!(set.violation(&hover), 0.0);
        // Above f_max straight up: |z| - f_max.
        let up = Vector3::new(0.0, 0.0, p.thrust_max_n() + 2.0);
        assert!((set.violation(&up) - 2.0).abs() < 1e-12);
        // Below the floor: f_min - z_3.
        let low = Vector3::new(0.0, 0.0, 0.5 * p.thrust_min_n());
        assert!((set.violation(&low) - 0.5 * p.thrust_min_n()).abs() < 1e-15);
        assert_eq!(
            set.violation(&Vector3::new(f64::NAN, 0.0, 1.0)),
            f64::INFINITY
        );
    }

    #[test]
    fn thrust_bounds_by_hand() {
        let mut p = VehicleParams::paper();
        p.spin_min_radps = 100.0;
        assert!((p.thrust_min_n() - p.kf * 1e4).abs() < 1e-15);
        assert!((p.thrust_max_n() - p.kf * 754.0 * 754.0).abs() < 1e-12);
    }

    #[test]
    fn hover_thrusts_balance_the_weight_with_no_torque() {
        let p = VehicleParams::paper();
        let u = gamma(&p) * hover_thrusts(&p);
        assert!((u[2] - p.weight_n()).abs() < 1e-12);
        for k in [0, 1, 3, 4, 5] {
            assert!(u[k].abs() < 1e-12, "u[{k}] = {}", u[k]);
        }
    }

    #[test]
    fn zero_thrust_keeps_the_previous_tilts() {
        let p = VehicleParams::paper();
        let prev = RotorState {
            spin_radps: 300.0,
            eps_rad: 0.2,
            eta_rad: -0.1,
        };
        let r = rotor_state_from_thrust(&p, &Vector3::zeros(), &prev);
        assert_eq!(
            r,
            RotorState {
                spin_radps: 0.0,
                eps_rad: 0.2,
                eta_rad: -0.1
            }
        );
    }

    #[test]
    fn gamma_has_full_row_rank() {
        let g = gamma(&VehicleParams::paper());
        let svd = (g * g.transpose()).symmetric_eigenvalues();
        assert!(svd.min() > 1e-3, "{svd}");
    }
}
