//! The stack's frames in MAVLink's: the ground frame `g` (x, y horizontal, z up; taken as
//! east, north, up, as ROS's REP 103 does) to north-east-down, the body frame (x forward,
//! y left, z up) to forward-right-down, and local positions to latitude and longitude about
//! an origin by the azimuthal equidistant projection PX4's `map_projection` uses.

use nalgebra::{Quaternion, UnitQuaternion};

/// A ground-frame vector in north-east-down: `(y, x, -z)`.
pub fn ned(v_g: [f64; 3]) -> [f64; 3] {
    [v_g[1], v_g[0], -v_g[2]]
}

/// A body-frame vector in forward-right-down: `(x, -y, -z)`.
pub fn frd(v_b: [f64; 3]) -> [f64; 3] {
    [v_b[0], -v_b[1], -v_b[2]]
}

/// The attitude `q_gb` (`[w, x, y, z]`, body to ground) as MAVLink's: FRD body to NED,
/// `q_ned_frd = q(g -> ned) q_gb q(frd -> b)`, with `w >= 0`. The frame changes are half
/// turns: about `(x + y) / sqrt 2` for the ground (it swaps x and y and turns z over), about
/// x for the body.
pub fn attitude_ned(q_gb: [f64; 4]) -> [f64; 4] {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let g_to_ned = Quaternion::new(0.0, h, h, 0.0);
    let frd_to_b = Quaternion::new(0.0, 1.0, 0.0, 0.0);
    let q = Quaternion::new(q_gb[0], q_gb[1], q_gb[2], q_gb[3]);
    let r = UnitQuaternion::from_quaternion(g_to_ned * q * frd_to_b).into_inner();
    let s = if r.w < 0.0 { -1.0 } else { 1.0 };
    [s * r.w, s * r.i, s * r.j, s * r.k]
}

/// Roll, pitch and yaw (Z-Y-X, rad) of an FRD-to-NED attitude `[w, x, y, z]`, as ATTITUDE
/// carries them; yaw in (-pi, pi].
pub fn euler_zyx(q: [f64; 4]) -> [f64; 3] {
    let r = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix()
        .into_inner();
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    [roll, pitch, yaw]
}

/// The Earth's radius of the projection (m), PX4's `CONSTANTS_RADIUS_OF_EARTH`.
pub const EARTH_RADIUS_M: f64 = 6_371_000.0;

/// Latitude and longitude (deg) of the point `north_m`, `east_m` from the origin `lat0`,
/// `lon0` (deg), by the azimuthal equidistant projection.
pub fn reproject(lat0_deg: f64, lon0_deg: f64, north_m: f64, east_m: f64) -> (f64, f64) {
    let (lat0, lon0) = (lat0_deg.to_radians(), lon0_deg.to_radians());
    let x = north_m / EARTH_RADIUS_M;
    let y = east_m / EARTH_RADIUS_M;
    let c = x.hypot(y);
    if c == 0.0 {
        return (lat0_deg, lon0_deg);
    }
    let (sin_c, cos_c) = c.sin_cos();
    let (sin_lat0, cos_lat0) = lat0.sin_cos();
    let lat = (cos_c * sin_lat0 + x * sin_c * cos_lat0 / c).asin();
    let lon = lon0 + (y * sin_c).atan2(c * cos_lat0 * cos_c - x * sin_lat0 * sin_c);
    (lat.to_degrees(), lon.to_degrees())
}

/// The north and east offsets (m) of `lat`, `lon` from the origin (deg): the inverse of
/// [`reproject`].
pub fn project(lat0_deg: f64, lon0_deg: f64, lat_deg: f64, lon_deg: f64) -> (f64, f64) {
    let (lat0, lon0) = (lat0_deg.to_radians(), lon0_deg.to_radians());
    let (lat, lon) = (lat_deg.to_radians(), lon_deg.to_radians());
    let (sin_lat0, cos_lat0) = lat0.sin_cos();
    let (sin_lat, cos_lat) = lat.sin_cos();
    let cos_dlon = (lon - lon0).cos();
    let arg = (sin_lat0 * sin_lat + cos_lat0 * cos_lat * cos_dlon).clamp(-1.0, 1.0);
    let c = arg.acos();
    let k = if c.abs() > 0.0 { c / c.sin() } else { 1.0 };
    let north = k * (cos_lat0 * sin_lat - sin_lat0 * cos_lat * cos_dlon) * EARTH_RADIUS_M;
    let east = k * cos_lat * (lon - lon0).sin() * EARTH_RADIUS_M;
    (north, east)
}

/// A body rate vector of the stack's (FLU) in FRD, as `[roll, pitch, yaw]` speeds.
pub fn rates_frd(omega_b: [f64; 3]) -> [f64; 3] {
    frd(omega_b)
}

/// Rotates `v` by the unit quaternion `[w, x, y, z]`.
#[cfg(test)]
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let u = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    let r = u * nalgebra::Vector3::from(v);
    [r.x, r.y, r.z]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Vector3};

    /// The attitude through matrices, independently: R_ned_frd = P_g R_gb P_b.
    fn matrix_way(q_gb: [f64; 4]) -> Matrix3<f64> {
        let r_gb =
            UnitQuaternion::from_quaternion(Quaternion::new(q_gb[0], q_gb[1], q_gb[2], q_gb[3]))
                .to_rotation_matrix()
                .into_inner();
        let p_g = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
        let p_b = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        p_g * r_gb * p_b
    }

    fn some_attitudes() -> Vec<[f64; 4]> {
        let mut out = vec![[1.0, 0.0, 0.0, 0.0]];
        for k in 0..40 {
            let a = 0.37 * k as f64;
            let u = UnitQuaternion::from_euler_angles(
                0.3 * a.sin(),
                -0.7 * (1.3 * a).cos(),
                2.9 * (0.7 * a).sin(),
            );
            let q = u.into_inner();
            out.push([q.w, q.i, q.j, q.k]);
        }
        out
    }

    #[test]
    fn the_attitude_in_ned_is_the_matrices_product() {
        for q in some_attitudes() {
            let m = matrix_way(q);
            let qn = attitude_ned(q);
            // Every body axis lands where the matrices put it.
            for e in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
                let a = rotate(qn, e);
                let b = m * Vector3::from(e);
                for i in 0..3 {
                    assert!((a[i] - b[i]).abs() < 1e-12, "{q:?}: {a:?} vs {b:?}");
                }
            }
            assert!(qn[0] >= 0.0);
        }
    }

    #[test]
    fn level_and_facing_east_is_yaw_90_degrees() {
        // Yaw 0 in the stack faces +x, east: in NED that is a heading of +90 deg.
        let e = euler_zyx(attitude_ned([1.0, 0.0, 0.0, 0.0]));
        assert!(e[0].abs() < 1e-12 && e[1].abs() < 1e-12);
        assert!((e[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // Nose up (a rotation about the stack's y, which points left): pitch up in FRD too.
        let up = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -0.2).into_inner();
        let e = euler_zyx(attitude_ned([up.w, up.i, up.j, up.k]));
        assert!((e[1] - 0.2).abs() < 1e-12, "{e:?}");
        // Right wing down: rolled about the stack's x by a positive angle (y, left, rises).
        let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3).into_inner();
        let e = euler_zyx(attitude_ned([r.w, r.i, r.j, r.k]));
        assert!((e[0] - 0.3).abs() < 1e-12, "{e:?}");
    }

    #[test]
    fn euler_angles_rebuild_the_matrix() {
        for q in some_attitudes() {
            let m = matrix_way(q);
            let [roll, pitch, yaw] = euler_zyx(attitude_ned(q));
            let (sr, cr) = roll.sin_cos();
            let (sp, cp) = pitch.sin_cos();
            let (sy, cy) = yaw.sin_cos();
            let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
            let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
            let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
            assert!((rz * ry * rx - m).norm() < 1e-12);
        }
    }

    #[test]
    fn a_degree_of_latitude_is_the_earth_s_radius_over_57_3() {
        let one_deg = EARTH_RADIUS_M * std::f64::consts::PI / 180.0;
        let (lat, lon) = reproject(47.0, 8.0, one_deg, 0.0);
        assert!((lat - 48.0).abs() < 1e-9 && (lon - 8.0).abs() < 1e-12);
        // East along a parallel: the longitude grows by about 1/cos(lat) degrees per degree.
        let (lat, lon) = reproject(60.0, 8.0, 0.0, 1000.0);
        let expect = 1000.0 / (one_deg * 60f64.to_radians().cos());
        assert!((lon - 8.0 - expect).abs() < 1e-6 && (lat - 60.0).abs() < 1e-5);
    }

    #[test]
    fn projection_and_reprojection_are_inverse() {
        for &(n, e) in &[
            (0.0, 0.0),
            (3.2, -1.5),
            (-250.0, 1200.0),
            (10_000.0, 7_000.0),
        ] {
            let (lat, lon) = reproject(47.397742, 8.545594, n, e);
            let (n2, e2) = project(47.397742, 8.545594, lat, lon);
            assert!(
                (n - n2).abs() < 1e-6 && (e - e2).abs() < 1e-6,
                "{n} {e}: {n2} {e2}"
            );
        }
    }
}
