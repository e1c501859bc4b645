//! Attitude representations: Euler angles 1-2-3 of seed 000, the ground-to-body attitude
//! matrix D^{b/g}, and the body-to-ground unit quaternion the plant integrates.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// The ground-to-body attitude matrix D^{b/g} = R3(psi) R2(theta) R1(phi) of the Euler
/// angles 1-2-3 `(phi, theta, psi)`, with the elementary attitude matrices of Shuster
/// (seed 000 ref. [8]): `v_b = D v_g`.
pub fn attitude_matrix(euler: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = euler[0].sin_cos();
    let (st, ct) = euler[1].sin_cos();
    let (sp, cp) = euler[2].sin_cos();
    Matrix3::new(
        ct * cp,
        cf * sp + sf * st * cp,
        sf * sp - cf * st * cp,
        -ct * sp,
        cf * cp - sf * st * sp,
        sf * cp + cf * st * sp,
        st,
        -sf * ct,
        cf * ct,
    )
}

/// The Euler angles 1-2-3 of an attitude matrix D^{b/g}; theta in [-pi/2, pi/2].
pub fn euler_from_attitude_matrix(d: &Matrix3<f64>) -> Vector3<f64> {
    let theta = d[(2, 0)].clamp(-1.0, 1.0).asin();
    let phi = (-d[(2, 1)]).atan2(d[(2, 2)]);
    let psi = (-d[(1, 0)]).atan2(d[(0, 0)]);
    Vector3::new(phi, theta, psi)
}

/// The body-to-ground quaternion of Euler angles 1-2-3: its rotation matrix is (D^{b/g})^T.
pub fn quat_from_euler(euler: &Vector3<f64>) -> UnitQuaternion<f64> {
    let r_gb = attitude_matrix(euler).transpose();
    UnitQuaternion::from_matrix(&r_gb)
}

/// The Euler angles 1-2-3 of a body-to-ground quaternion.
pub fn euler_from_quat(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let d = q.to_rotation_matrix().into_inner().transpose();
    euler_from_attitude_matrix(&d)
}

/// The kinematic matrix M(alpha) of seed 000 eq. (16): alpha_dot = M(alpha) omega_b.
/// Singular at theta = +-pi/2.
pub fn euler_rates_matrix(euler: &Vector3<f64>) -> Matrix3<f64> {
    let (st, ct) = euler[1].sin_cos();
    let (sp, cp) = euler[2].sin_cos();
    let tt = st / ct;
    Matrix3::new(cp / ct, -sp / ct, 0.0, sp, cp, 0.0, -cp * tt, sp * tt, 1.0)
}

/// The body-to-ground rotation of seed 003's (1): R = R_z(psi) R_y(theta) R_x(phi), the
/// Z-Y-X (yaw, pitch, roll) angles `(phi, theta, psi)` of aeronautics, each an active
/// rotation about a ground-fixed axis applied x first. Not the stack's 1-2-3: its
/// R = (D^{b/g})^T = R_x(phi) R_y(theta) R_z(psi), which applies z first; the two agree when
/// at most one angle is non-zero.
pub fn zyx_matrix(euler: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = euler[0].sin_cos();
    let (st, ct) = euler[1].sin_cos();
    let (sp, cp) = euler[2].sin_cos();
    Matrix3::new(
        cp * ct,
        cp * st * sf - sp * cf,
        cp * st * cf + sp * sf,
        sp * ct,
        sp * st * sf + cp * cf,
        sp * st * cf - cp * sf,
        -st,
        ct * sf,
        ct * cf,
    )
}

/// The Z-Y-X angles of a body-to-ground rotation matrix; theta in [-pi/2, pi/2].
pub fn euler_zyx_from_matrix(r: &Matrix3<f64>) -> Vector3<f64> {
    let theta = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let phi = r[(2, 1)].atan2(r[(2, 2)]);
    let psi = r[(1, 0)].atan2(r[(0, 0)]);
    Vector3::new(phi, theta, psi)
}

/// The body-to-ground quaternion of Z-Y-X angles.
pub fn quat_from_euler_zyx(euler: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_matrix(&zyx_matrix(euler))
}

/// The Z-Y-X angles of a body-to-ground quaternion.
pub fn euler_zyx_from_quat(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    euler_zyx_from_matrix(&q.to_rotation_matrix().into_inner())
}

/// Z-Y-X angles from the stack's 1-2-3 (the wire's `euler_rad`), through the rotation.
pub fn zyx_of_123(euler_123: &Vector3<f64>) -> Vector3<f64> {
    euler_zyx_from_quat(&quat_from_euler(euler_123))
}

/// The stack's 1-2-3 angles of Z-Y-X angles.
pub fn euler_123_of_zyx(euler_zyx: &Vector3<f64>) -> Vector3<f64> {
    euler_from_quat(&quat_from_euler_zyx(euler_zyx))
}

/// The Z-Y-X angles' rates of body rates, seed 003's (14) derived again: alpha_dot =
/// W^-1 omega_b with W^-1 = [[1, s_phi t_theta, c_phi t_theta], [0, c_phi, -s_phi],
/// [0, s_phi / c_theta, c_phi / c_theta]]. Singular at theta = +-pi/2.
pub fn euler_zyx_rates_matrix(euler: &Vector3<f64>) -> Matrix3<f64> {
    let (sf, cf) = euler[0].sin_cos();
    let (st, ct) = euler[1].sin_cos();
    Matrix3::new(
        1.0,
        sf * st / ct,
        cf * st / ct,
        0.0,
        cf,
        -sf,
        0.0,
        sf / ct,
        cf / ct,
    )
}

/// A quaternion `[w, x, y, z]` as a nalgebra unit quaternion (normalised).
pub fn quat_from_array(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// A quaternion as the wire array `[w, x, y, z]`.
pub fn quat_to_array(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// The skew-symmetric matrix [v x].
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut w = a % two_pi;
    if w > std::f64::consts::PI {
        w -= two_pi;
    } else if w <= -std::f64::consts::PI {
        w += two_pi;
    }
    w
}

/// The unit quaternion `[w, x, y, z]` of a rotation matrix (body to ground).
pub fn quat_of_matrix(r: &nalgebra::Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r));
    quat_to_array(&q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn elementary(axis: usize, a: f64) -> Matrix3<f64> {
        // Attitude (passive) elementary rotation about `axis`.
        let (s, c) = a.sin_cos();
        match axis {
            1 => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c),
            2 => Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c),
            _ => Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0),
        }
    }

    proptest! {
        #[test]
        fn attitude_matrix_is_the_product_of_elementary_rotations(
            phi in -3.0f64..3.0, theta in -1.5f64..1.5, psi in -3.0f64..3.0
        ) {
            let e = Vector3::new(phi, theta, psi);
            let d = elementary(3, psi) * elementary(2, theta) * elementary(1, phi);
            prop_assert!((attitude_matrix(&e) - d).norm() < 1e-12);
            let back = euler_from_attitude_matrix(&d);
            prop_assert!((back - e).norm() < 1e-9, "{back} vs {e}");
            let q = quat_from_euler(&e);
            prop_assert!((euler_from_quat(&q) - e).norm() < 1e-9);
        }

        /// Seed 003's (1) as the product of the three active elementary rotations, its
        /// angles recovered, and the rates matrix against a central difference of R: along
        /// alpha_dot = W^-1 omega, R_dot = R [omega x].
        #[test]
        fn zyx_angles_are_seed_003s_rotation(
            phi in -1.5f64..1.5, theta in -1.4f64..1.4, psi in -3.0f64..3.0,
            w in prop::array::uniform3(-2.0f64..2.0)
        ) {
            let e = Vector3::new(phi, theta, psi);
            let active = |axis: usize, a: f64| elementary(axis, a).transpose();
            let r = active(3, psi) * active(2, theta) * active(1, phi);
            prop_assert!((zyx_matrix(&e) - r).norm() < 1e-12);
            prop_assert!((euler_zyx_from_quat(&quat_from_euler_zyx(&e)) - e).norm() < 1e-9);
            prop_assert!((euler_123_of_zyx(&zyx_of_123(&e)) - e).norm() < 1e-9);
            let w = Vector3::from(w);
            let h = 1e-6;
            let rate = euler_zyx_rates_matrix(&e) * w;
            let fd = (zyx_matrix(&(e + rate * h)) - zyx_matrix(&(e - rate * h))) / (2.0 * h);
            prop_assert!((fd - r * skew(&w)).norm() < 1e-6, "{fd}");
        }

        /// M(alpha) of eq. (16) against a central finite difference of the attitude
        /// matrix: the kinematics D_dot = -[omega_b x] D must hold along alpha_dot = M omega.
        #[test]
        fn euler_rates_match_the_attitude_kinematics(
            phi in -1.0f64..1.0, theta in -1.2f64..1.2, psi in -3.0f64..3.0,
            w in prop::array::uniform3(-2.0f64..2.0)
        ) {
            let e = Vector3::new(phi, theta, psi);
            let w = Vector3::from(w);
            let h = 1e-6;
            let rate = euler_rates_matrix(&e) * w;
            let fd = (attitude_matrix(&(e + rate * h)) - attitude_matrix(&(e - rate * h))) / (2.0 * h);
            let exact = -skew(&w) * attitude_matrix(&e);
            prop_assert!((fd - exact).norm() < 1e-6, "{fd} vs {exact}");
        }
    }

    /// The case: at (0.3, 0.2, 0.5) rad, Z-Y-X and 1-2-3 give rotations that differ
    /// by 0.17 in one entry; with one angle non-zero they are the same.
    #[test]
    fn zyx_and_123_differ_when_two_angles_are_not_zero() {
        let e = Vector3::new(0.3, 0.2, 0.5);
        let d = zyx_matrix(&e) - attitude_matrix(&e).transpose();
        let worst = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!((worst - 0.17).abs() < 0.01, "{d}");
        for k in 0..3 {
            let mut one = Vector3::zeros();
            one[k] = 0.4;
            assert!((zyx_matrix(&one) - attitude_matrix(&one).transpose()).norm() < 1e-15);
        }
    }

    #[test]
    fn wrap_angle_is_in_range() {
        for a in [-10.0, -3.2, 0.0, 3.2, 7.0, std::f64::consts::PI] {
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            let turns = (a - w) / std::f64::consts::TAU;
            assert!((turns - turns.round()).abs() < 1e-12, "{a} -> {w}");
        }
    }
}
