//! The forces, torques and motion of the "+" quadcopter: seed 003 eq. (2)-(13), (24).
//!
//! Derived again (the text's (1), (14), (15) are garbled, and its (5), (8), (9) disagree in
//! sign with its own geometry):
//! - Frame z up, gravity -g e3 as (10) writes it. Motors 1 and 3 on the body x axis, 2 and 4
//!   on y: motor 1 at (L, 0, 0), 2 at (0, L, 0), 3 at (-L, 0, 0), 4 at (0, -L, 0), each thrust
//!   T_i = k omega_i^2 along body z (2)-(3).
//! - tau = sum r_i x T_i: r_1 x T_1 = (0, -L T_1, 0), r_3 x T_3 = (0, L T_3, 0), so
//!   tau_y = L k (omega_3^2 - omega_1^2): (7) as printed; r_2 x T_2 = (L T_2, 0, 0),
//!   r_4 x T_4 = (-L T_4, 0, 0), so tau_x = L k (omega_2^2 - omega_4^2). The text's (8)
//!   (labelled tau_theta) and the first row of (9) have the roll and pitch rows swapped and
//!   the roll row's sign flipped; the r x T sum is used here.
//! - Yaw (6): b (-omega_1^2 + omega_2^2 - omega_3^2 + omega_4^2): the drag torques of 1 and 3
//!   push the body about -z, of 2 and 4 about +z. (5)'s (-1)^(i+1) gives the opposite signs
//!   for the same motors; (6) is used.
//! - The rotation matrix (1) is garbled (its (1,3), (2,2), (2,3) entries): the body-to-ground
//!   matrix of roll, pitch, yaw about x, y, z is R = R_z(psi) R_y(theta) R_x(phi), Z-Y-X
//!   (`rotation::zyx_matrix`). That is not the stack's 1-2-3 (whose R = (D^{b/g})^T =
//!   R_x(phi) R_y(theta) R_z(psi)): the two differ whenever two angles are non-zero, so the
//!   "+" quad's references, PIDs, complementary filter and step figures are on the Z-Y-X
//!   angles ([`super::paper_angles`]), converted at its edges from the wire's 1-2-3. (14),
//!   the Z-Y-X rates, is `rotation::euler_zyx_rates_matrix`. The plant integrates the
//!   quaternion.
//! - Linear friction (4) acts in the ground frame, F_D = -k_d v.

use super::params::QuadPlusParams;
use crate::dynamics::RigidBody;
use nalgebra::{Matrix4, Quaternion, UnitQuaternion, Vector3, Vector4};

/// Where each motor sits, body frame (m).
pub fn motor_position(p: &QuadPlusParams, i: usize) -> Vector3<f64> {
    let l = p.arm_m;
    [
        Vector3::new(l, 0.0, 0.0),
        Vector3::new(0.0, l, 0.0),
        Vector3::new(-l, 0.0, 0.0),
        Vector3::new(0.0, -l, 0.0),
    ][i]
}

/// The sign of each motor's drag torque about body z, (6).
pub const YAW_SIGN: [f64; 4] = [-1.0, 1.0, -1.0, 1.0];

/// `[T, tau_x, tau_y, tau_z] = M [omega_1^2, .., omega_4^2]`: (3) and (9) as derived.
pub fn mixing_matrix(p: &QuadPlusParams) -> Matrix4<f64> {
    let (k, lk, b) = (p.k, p.arm_m * p.k, p.b);
    Matrix4::new(
        k, k, k, k, //
        0.0, lk, 0.0, -lk, //
        -lk, 0.0, lk, 0.0, //
        -b, b, -b, b,
    )
}

/// Collective thrust (N) and body torque (N m) of motor speeds `w` (rad/s).
pub fn wrench_of_speeds(p: &QuadPlusParams, w: &[f64; 4]) -> (f64, Vector3<f64>) {
    let u = mixing_matrix(p) * Vector4::from(w.map(|x| x * x));
    (u[0], Vector3::new(u[1], u[2], u[3]))
}

/// The plant's state: rigid body and motor speeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadPlusState {
    /// Position, velocity, attitude (body to ground), body rates.
    pub body: RigidBody,
    /// Motor speeds omega_i (rad/s).
    pub speed_radps: [f64; 4],
}

#[derive(Debug, Clone, Copy)]
struct Raw {
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    quat: Quaternion<f64>,
    omega: Vector3<f64>,
    w: [f64; 4],
}

impl Raw {
    fn add(&self, d: &Raw, h: f64) -> Raw {
        Raw {
            pos: self.pos + d.pos * h,
            vel: self.vel + d.vel * h,
            quat: self.quat + d.quat * h,
            omega: self.omega + d.omega * h,
            w: std::array::from_fn(|i| self.w[i] + d.w[i] * h),
        }
    }
}

/// (24) with the motor lag: x1' = x2, m x2' = -m g e3 + R T_B + F_D, the attitude by the
/// quaternion, x4' = I^-1 (tau + tau_ext - x4 x I x4), omega_i' = (omega_cmd,i - omega_i) / T_m.
fn derivative(
    p: &QuadPlusParams,
    s: &Raw,
    cmd: &[f64; 4],
    ext_g: &Vector3<f64>,
    ext_tau: &Vector3<f64>,
) -> Raw {
    let rot = UnitQuaternion::from_quaternion(s.quat);
    let (thrust, tau) = wrench_of_speeds(p, &s.w);
    let j = Vector3::from(p.inertia_kgm2);
    let force = rot * Vector3::new(0.0, 0.0, thrust) - p.k_d * s.vel + ext_g;
    Raw {
        pos: s.vel,
        vel: force / p.mass_kg - Vector3::new(0.0, 0.0, p.gravity_mps2),
        quat: s.quat * Quaternion::from_parts(0.0, s.omega) * 0.5,
        omega: (tau + ext_tau - s.omega.cross(&j.component_mul(&s.omega))).component_div(&j),
        w: std::array::from_fn(|i| (cmd[i] - s.w[i]) / p.motor_time_constant_s),
    }
}

impl QuadPlusState {
    /// One RK4 step of `h` with the commanded motor speeds and an external force (ground
    /// frame) and torque (body frame) held.
    pub fn rk4_step(
        &self,
        p: &QuadPlusParams,
        cmd: &[f64; 4],
        ext_force_g: &Vector3<f64>,
        ext_torque_b: &Vector3<f64>,
        h: f64,
    ) -> Self {
        let s0 = Raw {
            pos: self.body.pos_g,
            vel: self.body.vel_g,
            quat: *self.body.quat_gb.quaternion(),
            omega: self.body.omega_b,
            w: self.speed_radps,
        };
        let d = |s: &Raw| derivative(p, s, cmd, ext_force_g, ext_torque_b);
        let k1 = d(&s0);
        let k2 = d(&s0.add(&k1, h / 2.0));
        let k3 = d(&s0.add(&k2, h / 2.0));
        let k4 = d(&s0.add(&k3, h));
        let s = s0
            .add(&k1, h / 6.0)
            .add(&k2, h / 3.0)
            .add(&k3, h / 3.0)
            .add(&k4, h / 6.0);
        Self {
            body: RigidBody {
                pos_g: s.pos,
                vel_g: s.vel,
                quat_gb: UnitQuaternion::from_quaternion(s.quat),
                omega_b: s.omega,
            },
            speed_radps: s.w,
        }
    }

    /// The non-gravitational force per unit mass in the body frame: what the accelerometer
    /// measures (seed 002 App. C): the thrust and the friction.
    pub fn specific_force_b(&self, p: &QuadPlusParams) -> Vector3<f64> {
        let (thrust, _) = wrench_of_speeds(p, &self.speed_radps);
        let f_g = self.body.quat_gb * Vector3::new(0.0, 0.0, thrust) - p.k_d * self.body.vel_g;
        (self.body.quat_gb.inverse() * f_g) / p.mass_kg
    }
}

/// The "+" control mixing (seed 003 Fig. 6) as an allocation: the motor speeds of a
/// collective thrust (N) and body torque (N m), inside [0, omega_max]. Saturation, stated:
/// the speeds squared are solved exactly; when one leaves [0, omega_max^2], first the yaw
/// torque is given up along the direction that changes it alone (-1, 1, -1, 1), until the
/// worst motor sits on its bound; then the collective thrust is shifted; then the speeds are
/// clipped (the priorities of seed 002's Algorithm 1: roll and pitch, then thrust, then yaw).
/// Returns the speeds and whether the demand was met.
pub fn allocate(p: &QuadPlusParams, thrust: f64, tau: &Vector3<f64>) -> ([f64; 4], bool) {
    let hi = p.speed_max_radps().powi(2);
    let m = mixing_matrix(p);
    let rhs = Vector4::new(thrust, tau[0], tau[1], tau[2]);
    let s = m
        .lu()
        .solve(&rhs)
        .unwrap_or_else(|| Vector4::repeat(thrust / (4.0 * p.k)));
    let mut s = [s[0], s[1], s[2], s[3]];
    let viol = |x: f64| {
        if x > hi {
            x - hi
        } else if x < 0.0 {
            x
        } else {
            0.0
        }
    };
    let worst = |s: &[f64; 4]| {
        (0..4)
            .map(|i| (i, viol(s[i])))
            .filter(|(_, v)| v.abs() > 1e-9)
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
    };
    let met = worst(&s).is_none();
    if let Some((j, v)) = worst(&s)
        && tau[2] != 0.0
    {
        let t = -v / YAW_SIGN[j];
        for i in 0..4 {
            s[i] += t * YAW_SIGN[i];
        }
    }
    if worst(&s).is_some() {
        let (above, below) = (s.iter().any(|&x| x > hi), s.iter().any(|&x| x < 0.0));
        if !(above && below)
            && let Some((_, v)) = worst(&s)
        {
            for x in &mut s {
                *x -= v;
            }
        }
    }
    (s.map(|x| x.clamp(0.0, hi).sqrt()), met)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn p() -> QuadPlusParams {
        QuadPlusParams::seed003()
    }

    proptest! {
        /// (9) as derived against a direct sum of r x T over the four rotors, and the yaw
        /// of (6).
        #[test]
        fn torques_are_the_sum_of_r_cross_t(w in proptest::array::uniform4(0.0f64..795.0)) {
            let p = p();
            let (thrust, tau) = wrench_of_speeds(&p, &w);
            let mut direct = Vector3::zeros();
            let mut total = 0.0;
            for i in 0..4 {
                let t = Vector3::new(0.0, 0.0, p.k * w[i] * w[i]);
                direct += motor_position(&p, i).cross(&t);
                direct[2] += YAW_SIGN[i] * p.b * w[i] * w[i];
                total += t[2];
            }
            prop_assert!((tau - direct).norm() < 1e-9 * (1.0 + direct.norm()));
            prop_assert!((thrust - total).abs() < 1e-9 * (1.0 + total));
        }

        /// The allocation meets any demand whose speeds lie in range; otherwise it keeps roll
        /// and pitch whenever a yaw change alone can bring the speeds in range, and never
        /// leaves [0, omega_max].
        #[test]
        fn allocation_meets_or_keeps_roll_and_pitch(
            t in 0.0f64..50.0, tx in -3.0f64..3.0, ty in -3.0f64..3.0, tz in -0.1f64..0.1,
        ) {
            let p = p();
            let tau = Vector3::new(tx, ty, tz);
            let (w, met) = allocate(&p, t, &tau);
            prop_assert!(w.iter().all(|&x| (0.0..=p.speed_max_radps() + 1e-9).contains(&x)));
            let (tg, taug) = wrench_of_speeds(&p, &w);
            if met {
                prop_assert!((tg - t).abs() < 1e-6 && (taug - tau).norm() < 1e-6);
            }
            // Yaw freedom: with the yaw torque free, the speeds squared move along
            // (-1, 1, -1, 1); feasible when the interval of that move is not empty.
            let hi = p.speed_max_radps().powi(2);
            let s = mixing_matrix(&p).lu().solve(&Vector4::new(t, tx, ty, tz)).expect("invertible");
            let (mut lo_t, mut hi_t) = (f64::NEG_INFINITY, f64::INFINITY);
            for i in 0..4 {
                let (a, b) = ((0.0 - s[i]) / YAW_SIGN[i], (hi - s[i]) / YAW_SIGN[i]);
                lo_t = lo_t.max(a.min(b));
                hi_t = hi_t.min(a.max(b));
            }
            if !met && lo_t <= hi_t && tz != 0.0 {
                prop_assert!((taug[0] - tx).abs() < 1e-6 && (taug[1] - ty).abs() < 1e-6 && (tg - t).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn hover_holds_and_friction_decays_the_velocity() {
        let p = p();
        let wh = p.hover_speed_radps();
        let mut x = QuadPlusState {
            body: RigidBody {
                pos_g: Vector3::new(0.0, 0.0, 1.0),
                vel_g: Vector3::zeros(),
                quat_gb: UnitQuaternion::identity(),
                omega_b: Vector3::zeros(),
            },
            speed_radps: [wh; 4],
        };
        for _ in 0..1000 {
            x = x.rk4_step(&p, &[wh; 4], &Vector3::zeros(), &Vector3::zeros(), 1e-3);
        }
        assert!((x.body.pos_g[2] - 1.0).abs() < 1e-9, "{}", x.body.pos_g);
        // Level at hover thrust, moving at 2 m/s along x: v' = -k_d v / m, so after t the
        // speed is 2 exp(-k_d t / m).
        x.body.vel_g = Vector3::new(2.0, 0.0, 0.0);
        for _ in 0..1000 {
            x = x.rk4_step(&p, &[wh; 4], &Vector3::zeros(), &Vector3::zeros(), 1e-3);
        }
        let want = 2.0 * (-p.k_d / p.mass_kg).exp();
        assert!(
            (x.body.vel_g[0] - want).abs() < 1e-9,
            "{} vs {want}",
            x.body.vel_g[0]
        );
        // The accelerometer sees the friction: -k_d v / m along x, g along z.
        let f = x.specific_force_b(&p);
        assert!(
            (f[0] + p.k_d * x.body.vel_g[0] / p.mass_kg).abs() < 1e-9 && (f[2] - 9.81).abs() < 1e-9,
            "{f}"
        );
        // The throttle map inverts.
        for u in [0.0, 17.0, 50.0, 100.0] {
            assert!((p.throttle_of_speed(p.speed_of_throttle(u)) - u).abs() < 1e-9);
        }
    }
}
