//! The control cascade of seed 002: the high-level position law (47)-(56), the quaternion
//! attitude law (57)-(59) and the body-rate LQR (60)-(63).

use super::flatness::{FlatOutput, ReferenceInputs, reference_inputs};
use super::lqr;
use super::params::QuadXParams;
use nalgebra::{DMatrix, Matrix3, SMatrix, UnitQuaternion, Vector3};

/// Gains of the cascade.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpgGains {
    /// K_pos = diag(..) of (48) (1/s^2).
    pub k_pos: [f64; 3],
    /// K_vel = diag(..) of (48) (1/s).
    pub k_vel: [f64; 3],
    /// k_rp of (59) (1/s).
    pub k_rp: f64,
    /// k_y of (59) (1/s).
    pub k_y: f64,
    /// Q = diag(q_omega_x, q_omega_y, q_omega_z, q_eta_x, q_eta_y, q_eta_z) of (61); R = I.
    pub lqr_q: [f64; 6],
}

impl RpgGains {
    /// The defaults of seed 002's authors' repository: K_pos = diag(10, 10, 15), K_vel = diag(4, 4, 6),
    /// k_rp = 12, k_y = 5. Q is this stack's choice for the reference vehicle (seed 002
    /// gives none): Q = diag(0.1, 0.1, 0.1, 0.01, 0.01, 0.01) puts the roll and pitch poles at
    /// -42 +- 22i rad/s (damping 0.88) and yaw at -36 +- 5i, against the motors' -50.
    pub const fn rpg() -> Self {
        Self {
            k_pos: [10.0, 10.0, 15.0],
            k_vel: [4.0, 4.0, 6.0],
            k_rp: 12.0,
            k_y: 5.0,
            lqr_q: [0.1, 0.1, 0.1, 0.01, 0.01, 0.01],
        }
    }
}

/// The linearised body-rate and torque dynamics (60): state (omega, eta), input eta_des.
pub fn rate_model(p: &QuadXParams) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut a = DMatrix::<f64>::zeros(6, 6);
    let mut b = DMatrix::<f64>::zeros(6, 3);
    let inv_alpha = 1.0 / p.motor_time_constant_s;
    for i in 0..3 {
        a[(i, 3 + i)] = 1.0 / p.inertia_kgm2[i];
        a[(3 + i, 3 + i)] = -inv_alpha;
        b[(3 + i, i)] = inv_alpha;
    }
    (a, b)
}

/// The LQR gain K_lqr (62) of (60) with the scenario's Q and R = I, from the CARE.
pub fn lqr_gain(p: &QuadXParams, q: &[f64; 6]) -> Option<SMatrix<f64, 3, 6>> {
    let (a, b) = rate_model(p);
    let qm = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(q));
    let r = DMatrix::<f64>::identity(3, 3);
    let pm = lqr::care(&a, &b, &qm, &r)?;
    let k = b.transpose() * pm;
    Some(SMatrix::<f64, 3, 6>::from_fn(|i, j| k[(i, j)]))
}

/// What the high-level law commands (section 4.1.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HighLevel {
    /// Desired orientation (53).
    pub rot_des: Matrix3<f64>,
    /// Collective thrust command c_cmd (54) (m/s^2).
    pub thrust_cmd: f64,
    /// Desired body rates (55).
    pub omega_des: Vector3<f64>,
    /// Desired angular accelerations (56).
    pub omega_dot_des: Vector3<f64>,
    /// The reference inputs it was computed from.
    pub reference: ReferenceInputs,
}

/// The estimated state the cascade works on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position (m).
    pub pos: Vector3<f64>,
    /// Velocity (m/s).
    pub vel: Vector3<f64>,
    /// Attitude, body to world.
    pub quat: UnitQuaternion<f64>,
    /// Body rates (rad/s).
    pub omega: Vector3<f64>,
}

/// The high-level law (47)-(56) for reference `r`; with `drag = false` the reference
/// inputs and the law ignore the rotor drag and the k_h term (D = 0, k_h = 0).
pub fn high_level(
    p: &QuadXParams,
    gains: &RpgGains,
    s: &BodyState,
    r: &FlatOutput,
    drag: bool,
) -> HighLevel {
    let (d, k_h) = if drag {
        (p.drag.d, p.drag.k_h)
    } else {
        ([0.0; 3], 0.0)
    };
    let g = p.gravity_mps2;
    let rot = s.quat.to_rotation_matrix().into_inner();
    let refi = reference_inputs(r, d, k_h, g, Some(&rot));
    let kp = Vector3::from(gains.k_pos);
    let kv = Vector3::from(gains.k_vel);
    // (48), (49), (47).
    let a_fb = -kp.component_mul(&(s.pos - r.pos)) - kv.component_mul(&(s.vel - r.vel));
    let dm = Matrix3::from_diagonal(&Vector3::from(d));
    let a_rd = -refi.rot * dm * refi.rot.transpose() * r.vel;
    let a_des = a_fb + r.acc - a_rd + g * Vector3::z();
    // (50)-(53), with (51)'s degenerate case handled as Appendix A's (195).
    let (sp, cp) = r.heading.sin_cos();
    let yc = Vector3::new(-sp, cp, 0.0);
    let zb = if a_des.norm() > 1e-6 {
        a_des.normalize()
    } else {
        Vector3::z()
    };
    let xb_raw = yc.cross(&zb);
    let xb = if xb_raw.norm() > 1e-6 {
        xb_raw.normalize()
    } else {
        let xe = rot.column(0).into_owned();
        let proj = xe - xe.dot(&yc) * yc;
        if proj.norm() > 1e-6 {
            proj.normalize()
        } else {
            Vector3::new(cp, sp, 0.0)
        }
    };
    let yb = zb.cross(&xb);
    let rot_des = Matrix3::from_columns(&[xb, yb, zb]);
    // (54) on the actual body axes.
    let (bx, by, bz) = (rot.column(0), rot.column(1), rot.column(2));
    let vh = s.vel.dot(&(bx + by));
    let thrust_cmd = a_des.dot(&bz) - k_h * vh * vh;
    // (55), (56).
    let rt_rref = rot.transpose() * refi.rot;
    let omega_des = rt_rref * refi.omega;
    let omega_dot_des = rt_rref * refi.omega_dot - s.omega.cross(&omega_des);
    HighLevel {
        rot_des,
        thrust_cmd,
        omega_des,
        omega_dot_des,
        reference: refi,
    }
}

/// The attitude law (57)-(59): feedback body rates from the error quaternion.
pub fn attitude_feedback(
    gains: &RpgGains,
    q: &UnitQuaternion<f64>,
    q_des: &UnitQuaternion<f64>,
) -> Vector3<f64> {
    let qe = q.inverse() * q_des;
    let e = qe.quaternion();
    let sign = if e.w >= 0.0 { 2.0 } else { -2.0 };
    sign * Vector3::new(gains.k_rp * e.i, gains.k_rp * e.j, gains.k_y * e.k)
}

/// The body-rate law (63): the torque to command for the rates and torque estimate.
#[allow(clippy::too_many_arguments)]
pub fn body_rate_torque(
    p: &QuadXParams,
    k_lqr: &SMatrix<f64, 3, 6>,
    omega_des: &Vector3<f64>,
    omega_fb: &Vector3<f64>,
    omega_dot_des: &Vector3<f64>,
    omega: &Vector3<f64>,
    eta: &Vector3<f64>,
) -> Vector3<f64> {
    let j = Matrix3::from_diagonal(&Vector3::from(p.inertia_kgm2));
    let eta_ref = omega_des.cross(&(j * omega_des)) + j * omega_dot_des;
    let mut s = nalgebra::SVector::<f64, 6>::zeros();
    s.fixed_rows_mut::<3>(0)
        .copy_from(&(omega_des + omega_fb - omega));
    s.fixed_rows_mut::<3>(3).copy_from(&(eta_ref - eta));
    k_lqr * s + omega.cross(&(j * omega)) + j * omega_dot_des
}
