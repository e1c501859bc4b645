//! Reference inputs from a flat-output reference, with rotor drag: seed 002 eq. (14)-(46)
//! and the singularity treatment of its Appendix A.
//!
//! Derived again before coding (seed 002 is a text extraction). With
//! G = d/dt (R D R^T v) = R (w^ D - D w^) R^T v + R D R^T a, the dynamics (8) give
//! j + G = c z_B' + c' z_B; projecting on x_B, y_B, z_B gives (24), (25), (45), and the
//! heading constraint x_B^T y_C = 0 differentiated gives (26). One more derivative gives
//! (39)-(44) with xi = G' less its terms in w', which is (46). In (26) and (37) seed 002
//! writes ||y_C x z_B||; that equals y_B^T y_C whenever y_B^T y_C >= 0 (x_B is orthogonal to
//! y_C, so y_C lies in the span of y_B and z_B); the signed form is used here, which stays
//! right in inverted flight.

use nalgebra::{Matrix3, Vector3};

pub use crate::trajectory::FlatOutput;

/// The reference inputs of a [`FlatOutput`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceInputs {
    /// Orientation R = [x_B y_B z_B] (21), body to world.
    pub rot: Matrix3<f64>,
    /// Mass-normalised collective thrust c (22) (m/s^2).
    pub thrust: f64,
    /// The thrust input c_cmd of (23), less the k_h term of (13) (m/s^2).
    pub thrust_cmd: f64,
    /// Its rate c' (45) (m/s^3).
    pub thrust_rate: f64,
    /// Body rates omega (27)-(29) (rad/s).
    pub omega: Vector3<f64>,
    /// Angular accelerations omega' (39)-(41) (rad/s^2).
    pub omega_dot: Vector3<f64>,
    /// Which singular case of Appendix A was met, if any.
    pub singular: Option<Singularity>,
}

/// The singular cases of Appendix A.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Singularity {
    /// y_C x alpha = 0: x_B from the estimated body x axis (195).
    XAxis,
    /// beta x x_B = 0: y_B from the estimated body z axis (196).
    YAxis,
    /// A_2 = 0 or B_1 C_3 - B_3 C_1 = 0 (ballistic): body rates and accelerations zero.
    Rates,
}

/// Below this norm a cross product or denominator is taken for zero.
const EPS: f64 = 1e-6;

fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    crate::rotation::skew(w)
}

/// Reference inputs of `r` for a vehicle with drag coefficients `d` (D = diag d), thrust
/// coefficient `k_h` and gravity `g`. `est` is the estimated orientation, used only in the
/// singular cases of Appendix A (x_B,est, z_B,est); `None` uses the heading frame.
pub fn reference_inputs(
    r: &FlatOutput,
    d: [f64; 3],
    k_h: f64,
    g: f64,
    est: Option<&Matrix3<f64>>,
) -> ReferenceInputs {
    let [dx, dy, dz] = d;
    let zw = Vector3::z();
    let (v, a, j, s) = (r.vel, r.acc, r.jerk, r.snap);
    let (sp, cp) = r.heading.sin_cos();
    let xc = Vector3::new(cp, sp, 0.0);
    let yc = Vector3::new(-sp, cp, 0.0);
    let alpha = a + g * zw + dx * v;
    let beta = a + g * zw + dy * v;
    let mut singular = None;

    // (18), or (195).
    let xb_raw = yc.cross(&alpha);
    let xb = if xb_raw.norm() > EPS {
        xb_raw.normalize()
    } else {
        singular = Some(Singularity::XAxis);
        let xe = est.map_or(xc, |e| e.column(0).into_owned());
        let proj = xe - xe.dot(&yc) * yc;
        if proj.norm() > EPS {
            proj.normalize()
        } else {
            xc
        }
    };
    // (19), or (196).
    let yb_raw = beta.cross(&xb);
    let yb = if yb_raw.norm() > EPS {
        yb_raw.normalize()
    } else {
        singular = Some(Singularity::YAxis);
        let ze = est.map_or(zw, |e| e.column(2).into_owned());
        let c = ze.cross(&xb);
        if c.norm() > EPS { c.normalize() } else { yc }
    };
    let zb = xb.cross(&yb);
    let rot = Matrix3::from_columns(&[xb, yb, zb]);

    let c = zb.dot(&(a + g * zw + dz * v));
    let vh = v.dot(&(xb + yb));
    let thrust_cmd = c - k_h * vh * vh;

    // (24)-(26) as B1 w_y + C1 w_z = D1, A2 w_x + C2 w_z = D2, B3 w_y + C3 w_z = D3.
    let b1 = c - (dz - dx) * zb.dot(&v);
    let c1 = -(dx - dy) * yb.dot(&v);
    let d1 = xb.dot(&j) + dx * xb.dot(&a);
    let a2 = c + (dy - dz) * zb.dot(&v);
    let c2 = (dx - dy) * xb.dot(&v);
    let d2 = -yb.dot(&j) - dy * yb.dot(&a);
    let b3 = -yc.dot(&zb);
    let c3 = yc.dot(&yb);
    let d3 = r.heading_rate * xc.dot(&xb);
    let det = b1 * c3 - b3 * c1;
    if a2.abs() < EPS || det.abs() < EPS {
        return ReferenceInputs {
            rot,
            thrust: c,
            thrust_cmd,
            thrust_rate: 0.0,
            omega: Vector3::zeros(),
            omega_dot: Vector3::zeros(),
            singular: Some(Singularity::Rates),
        };
    }
    let wy = (-c1 * d3 + c3 * d1) / det;
    let wz = (b1 * d3 - b3 * d1) / det;
    let wx = (d2 - c2 * wz) / a2;
    let w = Vector3::new(wx, wy, wz);

    // (45), (46), then (42)-(44) and (39)-(41).
    let c_dot =
        zb.dot(&j) + wx * (dy - dz) * yb.dot(&v) + wy * (dz - dx) * xb.dot(&v) + dz * zb.dot(&a);
    let dm = Matrix3::from_diagonal(&Vector3::from(d));
    let wh = hat(&w);
    let rt = rot.transpose();
    let xi = rot * (wh * wh * dm + dm * wh * wh + 2.0 * wh * dm * wh.transpose()) * rt * v
        + 2.0 * rot * (wh * dm + dm * wh.transpose()) * rt * a
        + rot * dm * rt * j;
    let e1 = xb.dot(&s) - 2.0 * c_dot * wy - c * wx * wz + xb.dot(&xi);
    let e2 = -yb.dot(&s) - 2.0 * c_dot * wx + c * wy * wz - yb.dot(&xi);
    let (pd, pdd) = (r.heading_rate, r.heading_acc);
    let e3 = pdd * xc.dot(&xb) + 2.0 * pd * wz * xc.dot(&yb)
        - 2.0 * pd * wy * xc.dot(&zb)
        - wx * wy * yc.dot(&yb)
        - wx * wz * yc.dot(&zb);
    let wy_dot = (-c1 * e3 + c3 * e1) / det;
    let wz_dot = (b1 * e3 - b3 * e1) / det;
    let wx_dot = (e2 - c2 * wz_dot) / a2;
    ReferenceInputs {
        rot,
        thrust: c,
        thrust_cmd,
        thrust_rate: c_dot,
        omega: w,
        omega_dot: Vector3::new(wx_dot, wy_dot, wz_dot),
        singular,
    }
}
