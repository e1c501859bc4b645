//! Seed 003's second model: the "+" quadcopter by the Euler-Lagrange formalism ((15)-(23):
//! generalised coordinates q = (x, y, z, phi, theta, psi), M(q) q'' + C(q, q') q' + G = tau).
//!
//! Derived again, because the text's (22) is not symmetric (its m13 is not its m31) and counts
//! only the motors as point masses:
//! - The body rates of the Z-Y-X angle rates: omega_b = W(eta) eta' with
//!   W = [[1, 0, -s_theta], [0, c_phi, s_phi c_theta], [0, -s_phi, c_phi c_theta]] (the
//!   inverse of (14), `rotation::euler_zyx_rates_matrix`).
//! - The rotational kinetic energy omega_b^T I omega_b / 2 = eta'^T M eta' / 2 with
//!   M(eta) = W^T I W: symmetric, and positive definite wherever det W = cos theta is not 0.
//!   At theta = +-90 degrees it is singular (the gimbal lock of the Z-Y-X angles): the model
//!   cannot be flown there, the quaternion plant (`model.rs`) can.
//! - C from the Christoffel symbols of M: C_kj = sum_i (dM_kj/d eta_i + dM_ki/d eta_j -
//!   dM_ij/d eta_k) eta'_i / 2, so that M' - 2 C is skew-symmetric.
//! - The generalised torques are the body torque through W: the virtual work tau_b . omega_b
//!   = (W^T tau_b) . eta'.
//! - The translational coordinates have M = m I_3 and no C; G = (0, 0, m g, 0, 0, 0) (the
//!   centre of mass is the body origin, so gravity has no rotational share), and the
//!   translational forces are the thrust R (0, 0, T) and the linear friction -k_d v of (4).
//!
//! The two models are the same dynamics in other coordinates: flown on the same commands
//! they agree to the integrators' tolerance (the tests below, and `tests/tests/quad_plus.rs`).

use super::model::wrench_of_speeds;
use super::params::QuadPlusParams;
use crate::dynamics::RigidBody;
use crate::rotation::{euler_zyx_from_quat, quat_from_euler_zyx, zyx_matrix};
use nalgebra::{Matrix3, Vector3};

/// W(eta): omega_b = W eta' for the Z-Y-X angles eta = (phi, theta, psi).
pub fn rates_to_body(eta: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = eta[0].sin_cos();
    let (st, ct) = eta[1].sin_cos();
    Matrix3::new(1.0, 0.0, -st, 0.0, cf, sf * ct, 0.0, -sf, cf * ct)
}

/// dW / d eta_i (W does not depend on psi).
fn rates_to_body_derivative(eta: &Vector3<f64>, i: usize) -> Matrix3<f64> {
    let (sf, cf) = eta[0].sin_cos();
    let (st, ct) = eta[1].sin_cos();
    match i {
        0 => Matrix3::new(0.0, 0.0, 0.0, 0.0, -sf, cf * ct, 0.0, -cf, -sf * ct),
        1 => Matrix3::new(0.0, 0.0, -ct, 0.0, 0.0, -sf * st, 0.0, 0.0, -cf * st),
        _ => Matrix3::zeros(),
    }
}

/// The rotational mass matrix M(eta) = W^T I W.
pub fn mass_matrix(p: &QuadPlusParams, eta: &Vector3<f64>) -> Matrix3<f64> {
    let w = rates_to_body(eta);
    w.transpose() * Matrix3::from_diagonal(&Vector3::from(p.inertia_kgm2)) * w
}

/// dM / d eta_i, from dW / d eta_i.
fn mass_matrix_derivative(p: &QuadPlusParams, eta: &Vector3<f64>, i: usize) -> Matrix3<f64> {
    let w = rates_to_body(eta);
    let dw = rates_to_body_derivative(eta, i);
    let j = Matrix3::from_diagonal(&Vector3::from(p.inertia_kgm2));
    dw.transpose() * j * w + w.transpose() * j * dw
}

/// The Coriolis and centripetal matrix C(eta, eta') of the Christoffel symbols of M.
pub fn coriolis(p: &QuadPlusParams, eta: &Vector3<f64>, eta_dot: &Vector3<f64>) -> Matrix3<f64> {
    let dm: [Matrix3<f64>; 3] = std::array::from_fn(|i| mass_matrix_derivative(p, eta, i));
    Matrix3::from_fn(|k, j| {
        (0..3)
            .map(|i| 0.5 * (dm[i][(k, j)] + dm[j][(k, i)] - dm[k][(i, j)]) * eta_dot[i])
            .sum()
    })
}

/// The plant's state in the Euler-Lagrange coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagrangeState {
    /// Position (m), ground frame.
    pub pos_g: Vector3<f64>,
    /// Velocity (m/s), ground frame.
    pub vel_g: Vector3<f64>,
    /// The Z-Y-X angles (rad).
    pub eta: Vector3<f64>,
    /// Their rates (rad/s).
    pub eta_dot: Vector3<f64>,
    /// Motor speeds (rad/s).
    pub speed_radps: [f64; 4],
}

/// How close to theta = +-90 degrees the model is refused: |cos theta| below this.
pub const SINGULAR_COS: f64 = 1e-3;

impl LagrangeState {
    /// The state of a rigid body and its motors.
    pub fn of(body: &RigidBody, speed_radps: [f64; 4]) -> Self {
        let eta = euler_zyx_from_quat(&body.quat_gb);
        Self {
            pos_g: body.pos_g,
            vel_g: body.vel_g,
            eta,
            eta_dot: crate::rotation::euler_zyx_rates_matrix(&eta) * body.omega_b,
            speed_radps,
        }
    }

    /// As a rigid body (the attitude a quaternion, the body rates W eta').
    pub fn body(&self) -> RigidBody {
        RigidBody {
            pos_g: self.pos_g,
            vel_g: self.vel_g,
            quat_gb: quat_from_euler_zyx(&self.eta),
            omega_b: rates_to_body(&self.eta) * self.eta_dot,
        }
    }

    /// Whether the angles are too near theta = +-90 degrees for M to be inverted.
    pub fn singular(&self) -> bool {
        self.eta[1].cos().abs() < SINGULAR_COS
    }

    /// q'' of M q'' + C q' + G = tau, with the motor lag: the state's derivative.
    fn derivative(
        &self,
        p: &QuadPlusParams,
        cmd: &[f64; 4],
        ext_g: &Vector3<f64>,
        ext_tau_b: &Vector3<f64>,
    ) -> Self {
        let (thrust, tau) = wrench_of_speeds(p, &self.speed_radps);
        let r = zyx_matrix(&self.eta);
        let force = r * Vector3::new(0.0, 0.0, thrust) - p.k_d * self.vel_g + ext_g;
        let w = rates_to_body(&self.eta);
        let tau_eta = w.transpose() * (tau + ext_tau_b);
        let m = mass_matrix(p, &self.eta);
        let c = coriolis(p, &self.eta, &self.eta_dot);
        let eta_ddot = m
            .lu()
            .solve(&(tau_eta - c * self.eta_dot))
            .unwrap_or_else(|| Vector3::repeat(f64::NAN));
        Self {
            pos_g: self.vel_g,
            vel_g: force / p.mass_kg - Vector3::new(0.0, 0.0, p.gravity_mps2),
            eta: self.eta_dot,
            eta_dot: eta_ddot,
            speed_radps: std::array::from_fn(|i| {
                (cmd[i] - self.speed_radps[i]) / p.motor_time_constant_s
            }),
        }
    }

    fn add(&self, d: &Self, h: f64) -> Self {
        Self {
            pos_g: self.pos_g + d.pos_g * h,
            vel_g: self.vel_g + d.vel_g * h,
            eta: self.eta + d.eta * h,
            eta_dot: self.eta_dot + d.eta_dot * h,
            speed_radps: std::array::from_fn(|i| self.speed_radps[i] + d.speed_radps[i] * h),
        }
    }

    /// One RK4 step of `h`, the commanded motor speeds and the external force (ground
    /// frame) and torque (body frame) held; `None` at the singularity (see [`SINGULAR_COS`]).
    pub fn rk4_step(
        &self,
        p: &QuadPlusParams,
        cmd: &[f64; 4],
        ext_force_g: &Vector3<f64>,
        ext_torque_b: &Vector3<f64>,
        h: f64,
    ) -> Option<Self> {
        let d = |s: &Self| s.derivative(p, cmd, ext_force_g, ext_torque_b);
        let k1 = d(self);
        let k2 = d(&self.add(&k1, h / 2.0));
        let k3 = d(&self.add(&k2, h / 2.0));
        let k4 = d(&self.add(&k3, h));
        let s = self
            .add(&k1, h / 6.0)
            .add(&k2, h / 3.0)
            .add(&k3, h / 3.0)
            .add(&k4, h / 6.0);
        (!s.singular() && s.eta_dot.iter().all(|v| v.is_finite())).then_some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quad_plus::model::QuadPlusState;
    use proptest::prelude::*;

    fn p() -> QuadPlusParams {
        QuadPlusParams::seed003()
    }

    proptest! {
        /// M is symmetric positive definite away from theta = +-90 degrees, and M' - 2 C is
        /// skew-symmetric, M' by a central difference along eta' (independent of C's
        /// Christoffel sums and of the analytic dW).
        #[test]
        fn m_is_spd_and_m_dot_minus_2c_is_skew(
            phi in -1.5f64..1.5, theta in -1.4f64..1.4, psi in -3.0f64..3.0,
            rates in prop::array::uniform3(-3.0f64..3.0),
        ) {
            let p = p();
            let eta = Vector3::new(phi, theta, psi);
            let eta_dot = Vector3::from(rates);
            let m = mass_matrix(&p, &eta);
            prop_assert!((m - m.transpose()).norm() < 1e-15);
            let eig = m.symmetric_eigenvalues();
            prop_assert!(eig.iter().all(|&l| l > 0.0), "{eig}");
            let h = 1e-6;
            let m_dot = (mass_matrix(&p, &(eta + eta_dot * h)) - mass_matrix(&p, &(eta - eta_dot * h))) / (2.0 * h);
            let n = m_dot - 2.0 * coriolis(&p, &eta, &eta_dot);
            prop_assert!((n + n.transpose()).norm() < 1e-8 * (1.0 + m_dot.norm()), "{n}");
        }

        /// The rotational kinetic energy is the same in both coordinates: eta'^T M eta' / 2
        /// = omega^T I omega / 2 with omega = W eta'; and W inverts (14).
        #[test]
        fn energy_is_the_same_in_both_coordinates(
            phi in -1.5f64..1.5, theta in -1.4f64..1.4,
            rates in prop::array::uniform3(-3.0f64..3.0),
        ) {
            let p = p();
            let eta = Vector3::new(phi, theta, 0.3);
            let eta_dot = Vector3::from(rates);
            let w = rates_to_body(&eta) * eta_dot;
            let j = Vector3::from(p.inertia_kgm2);
            let a = 0.5 * eta_dot.dot(&(mass_matrix(&p, &eta) * eta_dot));
            let b = 0.5 * w.dot(&j.component_mul(&w));
            prop_assert!((a - b).abs() < 1e-12 * (1.0 + b));
            let back = crate::rotation::euler_zyx_rates_matrix(&eta) * w;
            prop_assert!((back - eta_dot).norm() < 1e-9);
        }
    }

    /// The same commands flown on both models for 3 s, from a tumbling start, with unequal
    /// motors (roll, pitch and yaw torques at once) and a push: the two trajectories agree to
    /// RK4's tolerance. At 1 ms they are 2.7e-5 m and 3.4e-5 rad apart at the end, and the
    /// gap shrinks as h^4 (16 times at half the step): it is the integration error (of the
    /// angles' equations, the more nonlinear of the two), not a difference of the models.
    #[test]
    fn both_models_fly_the_same_trajectory() {
        let p = p();
        let wh = p.hover_speed_radps();
        let body =
            RigidBody::from_x(&[0.0, 0.0, 5.0, 0.1, -0.2, 0.5, 1.0, 0.0, 0.0, 0.3, -0.2, 0.4]);
        let cmd = [wh * 1.02, wh * 0.99, wh * 0.97, wh * 1.01];
        let (f, t) = (
            Vector3::new(0.5, -0.2, 0.0),
            Vector3::new(0.01, 0.0, -0.005),
        );
        let gap = |h: f64| {
            let mut ne = QuadPlusState {
                body,
                speed_radps: [wh; 4],
            };
            let mut el = LagrangeState::of(&body, [wh; 4]);
            for _ in 0..(3.0 / h).round() as usize {
                ne = ne.rk4_step(&p, &cmd, &f, &t, h);
                el = el
                    .rk4_step(&p, &cmd, &f, &t, h)
                    .expect("away from the singularity");
            }
            let b = el.body();
            assert!(ne.body.quat_gb.angle_to(&body.quat_gb) > 0.5, "it did turn");
            (b.pos_g - ne.body.pos_g).norm() + b.quat_gb.angle_to(&ne.body.quat_gb)
        };
        let (at_1ms, at_half) = (gap(1e-3), gap(5e-4));
        assert!(at_1ms < 1e-4, "{at_1ms}");
        let order = at_1ms / at_half;
        assert!(
            (12.0..20.0).contains(&order),
            "{at_1ms} / {at_half} = {order}"
        );
    }

    /// The singularity: a state at theta = 90 degrees is refused.
    #[test]
    fn the_singularity_is_refused() {
        let p = p();
        let mut s = LagrangeState::of(&RigidBody::from_x(&[0.0; 12]), [0.0; 4]);
        s.eta[1] = std::f64::consts::FRAC_PI_2;
        assert!(s.singular());
        s.eta[1] = 1.0;
        assert!(
            s.rk4_step(&p, &[0.0; 4], &Vector3::zeros(), &Vector3::zeros(), 1e-3)
                .is_some()
        );
        s.eta[1] = std::f64::consts::FRAC_PI_2 - 5e-4;
        assert!(
            s.rk4_step(&p, &[0.0; 4], &Vector3::zeros(), &Vector3::zeros(), 1e-3)
                .is_none()
        );
    }
}
