//! Rigid-body dynamics of seed 000 eq. (16).
//!
//! The plant integrates the body-to-ground unit quaternion instead of the Euler angles (the
//! kinematics of seed 002 eq. (190)-(193), q_dot = q (x) [0, omega_b] / 2), with classic RK4
//! and the wrench held over the step (zero-order hold of the actuators), and projects the
//! quaternion back to unit norm after each step. The Euler form of (16) is kept for the
//! guidance model and to check the quaternion form against it.

use crate::rotation::{attitude_matrix, euler_rates_matrix, quat_from_euler};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// What the rigid-body dynamics need of a vehicle, whatever its kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Total mass m (kg).
    pub mass_kg: f64,
    /// Principal moments of inertia, J_b = diag(..) (kg m^2).
    pub inertia_kgm2: [f64; 3],
    /// Local gravity g (m/s^2).
    pub gravity_mps2: f64,
}

/// The rigid-body state the plant integrates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Position r_g (m).
    pub pos_g: Vector3<f64>,
    /// Velocity v_g (m/s).
    pub vel_g: Vector3<f64>,
    /// Attitude, body to ground.
    pub quat_gb: UnitQuaternion<f64>,
    /// Body rates omega_b (rad/s).
    pub omega_b: Vector3<f64>,
}

/// Time derivative of a [`RigidBody`], with the raw (non-unit) quaternion rate.
#[derive(Debug, Clone, Copy)]
struct Derivative {
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    quat: Quaternion<f64>,
    omega: Vector3<f64>,
}

/// The state while integrating: the quaternion is not kept unit between RK4 stages.
#[derive(Debug, Clone, Copy)]
struct Raw {
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    quat: Quaternion<f64>,
    omega: Vector3<f64>,
}

impl Raw {
    fn add(&self, d: &Derivative, h: f64) -> Raw {
        Raw {
            pos: self.pos + d.pos * h,
            vel: self.vel + d.vel * h,
            quat: self.quat + d.quat * h,
            omega: self.omega + d.omega * h,
        }
    }
}

/// Inertia matrix J_b as its diagonal.
fn inertia(p: &Inertial) -> Vector3<f64> {
    Vector3::from(p.inertia_kgm2)
}

fn derivative(
    p: &Inertial,
    s: &Raw,
    force_b: &Vector3<f64>,
    torque_b: &Vector3<f64>,
) -> Derivative {
    let j = inertia(p);
    // The rotation of the (possibly non-unit) stage quaternion, normalised for the force only.
    let rot = UnitQuaternion::from_quaternion(s.quat);
    let jw = j.component_mul(&s.omega);
    Derivative {
        pos: s.vel,
        // v_dot = (1/m) (D^{b/g})^T f_b - g e3
        vel: rot * force_b / p.mass_kg - Vector3::new(0.0, 0.0, p.gravity_mps2),
        // q_dot = q (x) [0, omega_b] / 2
        quat: s.quat * Quaternion::from_parts(0.0, s.omega) * 0.5,
        // omega_dot = J^-1 (tau - omega x J omega)
        omega: (torque_b - s.omega.cross(&jw)).component_div(&j),
    }
}

impl RigidBody {
    /// A state from the x of seed 000 eq. (14) (position, Euler 1-2-3, velocity, body rates).
    pub fn from_x(x: &[f64; 12]) -> Self {
        Self {
            pos_g: Vector3::new(x[0], x[1], x[2]),
            quat_gb: quat_from_euler(&Vector3::new(x[3], x[4], x[5])),
            vel_g: Vector3::new(x[6], x[7], x[8]),
            omega_b: Vector3::new(x[9], x[10], x[11]),
        }
    }

    /// The x of eq. (14).
    pub fn to_x(&self) -> [f64; 12] {
        let e = crate::rotation::euler_from_quat(&self.quat_gb);
        [
            self.pos_g[0],
            self.pos_g[1],
            self.pos_g[2],
            e[0],
            e[1],
            e[2],
            self.vel_g[0],
            self.vel_g[1],
            self.vel_g[2],
            self.omega_b[0],
            self.omega_b[1],
            self.omega_b[2],
        ]
    }

    /// The state as the integrators step it (the quaternion unnormalised).
    fn raw(&self) -> Raw {
        Raw {
            pos: self.pos_g,
            vel: self.vel_g,
            quat: *self.quat_gb.quaternion(),
            omega: self.omega_b,
        }
    }

    /// The state of an integrator's step, its quaternion normalised.
    fn from_raw(s: Raw) -> Self {
        Self {
            pos_g: s.pos,
            vel_g: s.vel,
            quat_gb: UnitQuaternion::from_quaternion(s.quat),
            omega_b: s.omega,
        }
    }

    /// One RK4 step of length `h` with the body wrench held constant.
    pub fn rk4_step(
        &self,
        p: &Inertial,
        force_b: &Vector3<f64>,
        torque_b: &Vector3<f64>,
        h: f64,
    ) -> Self {
        let s0 = self.raw();
        let k1 = derivative(p, &s0, force_b, torque_b);
        let k2 = derivative(p, &s0.add(&k1, h / 2.0), force_b, torque_b);
        let k3 = derivative(p, &s0.add(&k2, h / 2.0), force_b, torque_b);
        let k4 = derivative(p, &s0.add(&k3, h), force_b, torque_b);
        let sum = Derivative {
            pos: k1.pos + (k2.pos + k3.pos) * 2.0 + k4.pos,
            vel: k1.vel + (k2.vel + k3.vel) * 2.0 + k4.vel,
            quat: k1.quat + (k2.quat + k3.quat) * 2.0 + k4.quat,
            omega: k1.omega + (k2.omega + k3.omega) * 2.0 + k4.omega,
        };
        Self::from_raw(s0.add(&sum, h / 6.0))
    }

    /// One explicit (forward) Euler step of length `h` with the body wrench held constant:
    /// x + h f(x), the quaternion then normalised. First order; seed 000's own numerics.
    pub fn euler_step(
        &self,
        p: &Inertial,
        force_b: &Vector3<f64>,
        torque_b: &Vector3<f64>,
        h: f64,
    ) -> Self {
        let s0 = self.raw();
        Self::from_raw(s0.add(&derivative(p, &s0, force_b, torque_b), h))
    }

    /// Rotational kinetic energy omega^T J omega / 2 (J).
    pub fn rotational_energy(&self, p: &Inertial) -> f64 {
        0.5 * self.omega_b.dot(&inertia(p).component_mul(&self.omega_b))
    }

    /// Angular momentum in the ground frame, (D^{b/g})^T J omega_b (kg m^2/s).
    pub fn angular_momentum_g(&self, p: &Inertial) -> Vector3<f64> {
        self.quat_gb * inertia(p).component_mul(&self.omega_b)
    }

    /// The ground plane z = 0 under the body, after a step: a unilateral contact, perfectly
    /// inelastic, with friction enough to hold the body. A body whose centre of mass went
    /// below the plane is put back on it and held there (velocity and body rates zero: it
    /// lies where it came down, at the attitude it came down at); the speed it was moving
    /// down with is returned. A body above the plane is left alone, so rotors that lift it
    /// take it off again. `None`: not on the ground.
    pub fn ground_contact(&mut self) -> Option<f64> {
        if self.pos_g.z >= 0.0 {
            return None;
        }
        let down = (-self.vel_g.z).max(0.0);
        self.pos_g.z = 0.0;
        self.vel_g = Vector3::zeros();
        self.omega_b = Vector3::zeros();
        Some(down)
    }

    /// The specific force an accelerometer on a body held by the ground measures (body
    /// frame, m/s^2): the ground's reaction balances everything else, so the body is at rest
    /// and the reading is g, up.
    pub fn specific_force_at_rest_b(&self, gravity: f64) -> Vector3<f64> {
        self.quat_gb.inverse() * Vector3::new(0.0, 0.0, gravity)
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.pos_g
            .iter()
            .chain(self.vel_g.iter())
            .chain(self.omega_b.iter())
            .all(|v| v.is_finite())
            && self.quat_gb.coords.iter().all(|v| v.is_finite())
    }
}

/// x_dot = g(x) + B(x) u of seed 000 eq. (16), in Euler form, with u = (f_b, tau_b).
pub fn euler_state_derivative(
    p: &Inertial,
    x: &[f64; 12],
    force_b: &Vector3<f64>,
    torque_b: &Vector3<f64>,
) -> [f64; 12] {
    let e = Vector3::new(x[3], x[4], x[5]);
    let v = Vector3::new(x[6], x[7], x[8]);
    let w = Vector3::new(x[9], x[10], x[11]);
    let j = inertia(p);
    let alpha_dot = euler_rates_matrix(&e) * w;
    let vel_dot = attitude_matrix(&e).transpose() * force_b / p.mass_kg
        - Vector3::new(0.0, 0.0, p.gravity_mps2);
    let w_dot = (torque_b - w.cross(&j.component_mul(&w))).component_div(&j);
    [
        v[0],
        v[1],
        v[2],
        alpha_dot[0],
        alpha_dot[1],
        alpha_dot[2],
        vel_dot[0],
        vel_dot[1],
        vel_dot[2],
        w_dot[0],
        w_dot[1],
        w_dot[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tilt_quad::VehicleParams;
    use crate::tilt_quad::rotor::{gamma, hover_thrusts};

    const H: f64 = 1e-3;

    /// Dropped from 2 m with no thrust, the body meets the ground at sqrt(2 g h) = 6.264 m/s
    /// after sqrt(2 h / g) = 0.6386 s, then lies there; a thrust above its weight lifts it off.
    #[test]
    fn a_dropped_body_lands_at_the_free_fall_speed_and_a_thrust_lifts_it_off() {
        let v = VehicleParams::paper();
        let p = v.inertial();
        let g = p.gravity_mps2;
        let mut s =
            RigidBody::from_x(&[0.0, 0.0, 2.0, 0.1, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let none = Vector3::zeros();
        let mut landed = None;
        for k in 1..=1000 {
            s = s.rk4_step(&p, &none, &none, H);
            if let Some(v) = s.ground_contact() {
                landed = Some((k as f64 * H, v));
                break;
            }
        }
        let (t, speed) = landed.expect("it lands");
        // The step that crosses the plane ends up to 1 ms after the crossing.
        assert!((t - (2.0 * 2.0 / g).sqrt()).abs() <= H, "landed at {t} s");
        assert!(
            (speed - (2.0 * g * 2.0).sqrt()).abs() <= g * H,
            "at {speed} m/s"
        );
        assert_eq!(s.pos_g.z, 0.0);
        assert_eq!((s.vel_g, s.omega_b), (Vector3::zeros(), Vector3::zeros()));
        // It lies there, at the attitude it came down at, and its accelerometer reads g up.
        let roll = s.to_x()[3];
        for _ in 0..100 {
            s = s.rk4_step(&p, &none, &none, H);
            let v = s.ground_contact().expect("still on the ground");
            assert!(v <= g * H + 1e-12);
        }
        assert!((s.to_x()[3] - roll).abs() < 1e-12);
        let f = s.specific_force_at_rest_b(g);
        assert!((s.quat_gb * f - Vector3::new(0.0, 0.0, g)).norm() < 1e-12);
        // Thrust along the body z axis, 1.5 weights: it leaves the ground.
        let lift = Vector3::new(0.0, 0.0, 1.5 * p.mass_kg * g / roll.cos());
        for _ in 0..10 {
            s = s.rk4_step(&p, &lift, &none, H);
            assert_eq!(s.ground_contact(), None);
        }
        assert!(s.pos_g.z > 0.0 && s.vel_g.z > 0.0);
    }

    #[test]
    fn hover_is_an_equilibrium() {
        let v = VehicleParams::paper();
        let p = v.inertial();
        let u = gamma(&v) * hover_thrusts(&v);
        let f = Vector3::new(u[0], u[1], u[2]);
        let t = Vector3::new(u[3], u[4], u[5]);
        let x0 = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut s = RigidBody::from_x(&x0);
        for _ in 0..10_000 {
            s = s.rk4_step(&p, &f, &t, H);
        }
        let x = s.to_x();
        for k in 0..12 {
            assert!((x[k] - x0[k]).abs() < 1e-9, "x[{k}] drifted to {}", x[k]);
        }
        let d = euler_state_derivative(&p, &x0, &f, &t);
        assert!(d.iter().all(|v| v.abs() < 1e-12));
    }

    /// A torque-free tumbling body: |q| = 1 is kept, and the rotational energy and the
    /// angular momentum in the ground frame are conserved. Over 10 s (10,000 RK4 steps at
    /// 1 kHz, |omega| ~ 3 rad/s about all three axes) both drift less than 1e-9 relative.
    #[test]
    fn torque_free_body_conserves_energy_and_momentum() {
        let v = VehicleParams::paper();
        let p = v.inertial();
        let mut s =
            RigidBody::from_x(&[0.0, 0.0, 1.0, 0.3, -0.2, 0.5, 0.0, 0.0, 0.0, 2.0, -1.5, 1.0]);
        let e0 = s.rotational_energy(&p);
        let l0 = s.angular_momentum_g(&p);
        let zero = Vector3::zeros();
        let mut worst_norm: f64 = 0.0;
        for _ in 0..10_000 {
            // Gravity is balanced by an upward force so that only the rotation matters; the
            // energy and momentum of the rotation are independent of translation anyway.
            s = s.rk4_step(&p, &zero, &zero, H);
            worst_norm = worst_norm.max((s.quat_gb.quaternion().norm() - 1.0).abs());
        }
        let e1 = s.rotational_energy(&p);
        let l1 = s.angular_momentum_g(&p);
        assert!(worst_norm < 1e-15, "quaternion norm error {worst_norm}");
        assert!(((e1 - e0) / e0).abs() < 1e-9, "energy {e0} -> {e1}");
        assert!((l1 - l0).norm() / l0.norm() < 1e-9, "momentum {l0} -> {l1}");
    }

    /// The energy and momentum of a hand-worked case: rates (1, 2, 3) rad/s, level.
    #[test]
    fn energy_and_momentum_by_hand() {
        let v = VehicleParams::paper();
        let p = v.inertial();
        let [jx, jy, jz] = p.inertia_kgm2;
        let s = RigidBody::from_x(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0]);
        let e = 0.5 * (jx + 4.0 * jy + 9.0 * jz);
        assert!(
            (s.rotational_energy(&p) - e).abs() < 1e-15 * e,
            "{}",
            s.rotational_energy(&p)
        );
        let l = s.angular_momentum_g(&p);
        assert!((l - Vector3::new(jx, 2.0 * jy, 3.0 * jz)).norm() < 1e-15);
    }

    /// One non-finite component of any part of the state makes it non-finite.
    #[test]
    fn one_nan_makes_the_state_non_finite() {
        let x = [0.0, 0.0, 1.0, 0.1, -0.1, 0.2, 0.5, 0.0, 0.0, 0.3, 0.2, -0.1];
        assert!(RigidBody::from_x(&x).is_finite());
        for k in [0, 1, 2, 6, 7, 8, 9, 10, 11] {
            let mut s = RigidBody::from_x(&x);
            match k {
                0..=2 => s.pos_g[k] = f64::NAN,
                6..=8 => s.vel_g[k - 6] = f64::INFINITY,
                _ => s.omega_b[k - 9] = f64::NAN,
            }
            assert!(!s.is_finite(), "component {k}");
        }
    }

    /// Free fall: the closed-form z(t) = z0 - g t^2 / 2, which RK4 integrates exactly.
    /// Forward Euler by hand: from rest under a constant acceleration a, after N steps of h
    /// the speed is N h a (exact) and the position h^2 a N (N - 1) / 2 (the sum of the
    /// speeds at the steps' starts), a t h / 2 short of the exact a t^2 / 2. On a tumbling
    /// body its error is first order: halving h halves it (RK4 as the reference).
    #[test]
    fn the_euler_step_is_forward_euler() {
        let v = VehicleParams::paper();
        let p = v.inertial();
        let up = Vector3::new(0.0, 0.0, 30.0);
        let a = up[2] / p.mass_kg - p.gravity_mps2;
        let mut s =
            RigidBody::from_x(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let n = 500;
        for _ in 0..n {
            s = s.euler_step(&p, &up, &Vector3::zeros(), H);
        }
        let nf = f64::from(n);
        assert!((s.vel_g[2] - nf * H * a).abs() < 1e-12, "{}", s.vel_g);
        let want = 1.0 + H * H * a * nf * (nf - 1.0) / 2.0;
        assert!(
            (s.pos_g[2] - want).abs() < 1e-12,
            "{} vs {want}",
            s.pos_g[2]
        );
        let tumble = |h: f64, euler: bool| {
            let mut s =
                RigidBody::from_x(&[0.0, 0.0, 1.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0, -2.0, 3.0]);
            let t = Vector3::new(0.01, 0.02, -0.01);
            for _ in 0..(0.5 / h).round() as usize {
                s = if euler {
                    s.euler_step(&p, &up, &t, h)
                } else {
                    s.rk4_step(&p, &up, &t, h)
                };
            }
            s
        };
        let exact = tumble(1e-4, false);
        let err = |h: f64| {
            let s = tumble(h, true);
            (s.omega_b - exact.omega_b).norm() + (s.pos_g - exact.pos_g).norm()
        };
        let ratio = err(2e-3) / err(1e-3);
        assert!((ratio - 2.0).abs() < 0.1, "error ratio {ratio}");
    }

    #[test]
    fn free_fall_matches_the_closed_form() {
        let v = VehicleParams::paper();
        let p = v.inertial();
        let mut s =
            RigidBody::from_x(&[0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        for _ in 0..1000 {
            s = s.rk4_step(&p, &Vector3::zeros(), &Vector3::zeros(), H);
        }
        assert!((s.pos_g[2] - (10.0 - 0.5 * p.gravity_mps2)).abs() < 1e-9);
        assert!((s.pos_g[0] - 1.0).abs() < 1e-12);
    }

    /// The quaternion integration against an RK4 integration of the Euler form of (16),
    /// with a constant wrench: both integrate the same ODE.
    #[test]
    fn quaternion_form_matches_the_euler_form() {
        let v = VehicleParams::paper();
        let p = v.inertial();
        let f = Vector3::new(1.0, -0.5, 22.0);
        let t = Vector3::new(0.02, -0.03, 0.01);
        let x0 = [0.0, 0.0, 1.0, 0.1, -0.1, 0.2, 0.5, 0.0, 0.0, 0.3, 0.2, -0.1];
        let mut s = RigidBody::from_x(&x0);
        let mut x = x0;
        let add = |a: &[f64; 12], b: &[f64; 12], h: f64| -> [f64; 12] {
            std::array::from_fn(|k| a[k] + b[k] * h)
        };
        for _ in 0..500 {
            s = s.rk4_step(&p, &f, &t, H);
            let k1 = euler_state_derivative(&p, &x, &f, &t);
            let k2 = euler_state_derivative(&p, &add(&x, &k1, H / 2.0), &f, &t);
            let k3 = euler_state_derivative(&p, &add(&x, &k2, H / 2.0), &f, &t);
            let k4 = euler_state_derivative(&p, &add(&x, &k3, H), &f, &t);
            x = std::array::from_fn(|k| {
                x[k] + H / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k])
            });
        }
        let xq = s.to_x();
        for k in 0..12 {
            assert!(
                (xq[k] - x[k]).abs() < 1e-9,
                "x[{k}]: quaternion {} vs euler {}",
                xq[k],
                x[k]
            );
        }
    }
}
