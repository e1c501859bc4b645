//! Estimator mode `complementary`: seed 003's filter (its ref. [12]) of the gyro-integrated
//! attitude and the accelerometer-derived roll and pitch, phi <- a (phi + phi' dt) +
//! (1 - a) phi_acc with a = tau / (tau + dt); yaw by the gyro alone; altitude from the range
//! sensor (z = d cos(phi) cos(theta)) and its rate by a filtered difference. Position and
//! velocity across the ground are not estimated (zero, with an unbounded variance): the
//! paper's vehicle has no position loop.
//!
//! The angles are the paper's Z-Y-X (its (1), R = R_z(psi) R_y(theta) R_x(phi)), their rates
//! W^-1 omega (its (14)); the estimate's wire angles are the stack's 1-2-3 of the same
//! rotation. The accelerometer angles assume that the specific force is the reaction to
//! gravity alone: at rest it is g R^T e3 = g (-sin theta, cos theta sin phi, cos theta cos phi),
//! whatever the yaw, so phi = atan2(f_y, f_z), theta = atan2(-f_x, sqrt(f_y^2 + f_z^2)).
//! Its known limit: under a sustained horizontal acceleration a the specific force of a
//! vehicle that makes it by tilting is along its body z, so the accelerometer angle is level
//! while the vehicle is tilted by atan(a / g), and the estimate drifts to that error (11.5
//! degrees at 2 m/s^2).

use nalgebra::Vector3;
use vehicle::rotation::euler_zyx_rates_matrix;

/// The filter's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Complementary {
    /// Time constant of the blend (s): below it the accelerometer, above it the gyro.
    pub tau_s: f64,
    /// Roll, pitch, yaw (rad), Z-Y-X.
    pub euler: Vector3<f64>,
    /// Body rates of the last sample (rad/s).
    pub rates: Vector3<f64>,
    /// The yaw it started at (rad): a calibration at rest restarts from it.
    pub start_yaw: f64,
    /// Altitude (m) and its rate (m/s).
    pub z: f64,
    /// See `z`.
    pub vz: f64,
    last_range: Option<(u64, f64)>,
}

impl Complementary {
    /// A filter at attitude `euler` (Z-Y-X), altitude `z`, blend time constant `tau_s`.
    pub fn new(tau_s: f64, euler: Vector3<f64>, z: f64) -> Self {
        Self {
            tau_s,
            euler,
            start_yaw: euler[2],
            rates: Vector3::zeros(),
            z,
            vz: 0.0,
            last_range: None,
        }
    }

    /// An IMU sample over `dt`.
    pub fn imu(&mut self, gyro: &Vector3<f64>, accel: &Vector3<f64>, dt: f64) {
        self.rates = *gyro;
        let predicted = self.euler + euler_zyx_rates_matrix(&self.euler) * gyro * dt;
        let (fx, fy, fz) = (accel[0], accel[1], accel[2]);
        let a = self.tau_s / (self.tau_s + dt);
        if accel.norm() > 1e-3 {
            let phi = fy.atan2(fz);
            let theta = (-fx).atan2((fy * fy + fz * fz).sqrt());
            self.euler[0] = a * predicted[0] + (1.0 - a) * phi;
            self.euler[1] = a * predicted[1] + (1.0 - a) * theta;
        } else {
            self.euler[0] = predicted[0];
            self.euler[1] = predicted[1];
        }
        self.euler[2] = vehicle::rotation::wrap_angle(predicted[2]);
    }

    /// A range sample at `t_ns`, the distance along body -z (m), or none.
    pub fn range(&mut self, t_ns: u64, d: Option<f64>) {
        let Some(d) = d else { return };
        let z = d * self.euler[0].cos() * self.euler[1].cos();
        if let Some((t0, z0)) = self.last_range
            && t_ns > t0
        {
            let dt = (t_ns - t0) as f64 * 1e-9;
            // A first-order filter of 0.1 s on the difference.
            let k = dt / (0.1 + dt);
            self.vz += k * ((z - z0) / dt - self.vz);
        }
        self.last_range = Some((t_ns, z));
        self.z = z;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle::rotation::zyx_matrix;

    /// The specific force of a vehicle at attitude `e` (Z-Y-X) whose thrust makes
    /// acceleration `acc_g` (ground frame): R^T (acc + g e3).
    fn specific(e: &Vector3<f64>, acc_g: &Vector3<f64>) -> Vector3<f64> {
        zyx_matrix(e).transpose() * (acc_g + Vector3::new(0.0, 0.0, 9.81))
    }

    #[test]
    fn at_rest_it_finds_the_tilt_and_holds_it() {
        // Two angles and a yaw: the Z-Y-X angles themselves (1-2-3 would differ here).
        let truth = Vector3::new(0.12, -0.08, 0.4);
        let mut f = Complementary::new(0.5, Vector3::zeros(), 1.0);
        let fb = specific(&truth, &Vector3::zeros());
        // The yaw comes from the gyro: start it right (no gyro motion here).
        f.euler[2] = truth[2];
        // 20 time constants.
        for _ in 0..10_000 {
            f.imu(&Vector3::zeros(), &fb, 1e-3);
        }
        assert!((f.euler - truth).norm() < 1e-9, "{} vs {truth}", f.euler);
    }

    #[test]
    fn its_limit_under_sustained_horizontal_acceleration() {
        // A vehicle holding 2 m/s^2 along y by rolling: its thrust (the specific force) is
        // along body z, tilted by atan(2 / 9.81) = 11.5 degrees.
        let a = 2.0;
        let roll = -(a / 9.81f64).atan();
        let truth = Vector3::new(roll, 0.0, 0.0);
        let fb = specific(&truth, &Vector3::new(0.0, a, 0.0));
        assert!(
            fb[0].abs() < 1e-12 && fb[1].abs() < 1e-12,
            "along body z: {fb}"
        );
        let mut f = Complementary::new(0.5, truth, 1.0);
        let mut errs = Vec::new();
        for _ in 0..20_000 {
            f.imu(&Vector3::zeros(), &fb, 1e-3);
            errs.push((f.euler[0] - truth[0]).abs());
        }
        // The accelerometer says level: the estimate leaves the truth with the filter's
        // time constant and ends the full tilt off.
        let end = *errs.last().expect("samples");
        assert!((end - roll.abs()).abs() < 1e-6, "{end} vs {}", roll.abs());
        assert!((end.to_degrees() - 11.52).abs() < 0.01);
        // After one time constant it is 1 - 1/e of the way.
        let at_tau = errs[499];
        assert!(
            (at_tau / roll.abs() - (1.0 - (-1.0f64).exp())).abs() < 0.01,
            "{at_tau}"
        );
    }

    #[test]
    fn the_gyro_carries_fast_rotations() {
        // A roll at 1 rad/s for 0.2 s: the gyro integrates it; the accelerometer (as if the
        // vehicle rotated about its centre in free space) barely pulls it.
        let mut f = Complementary::new(0.5, Vector3::zeros(), 1.0);
        let mut truth = Vector3::zeros();
        for _ in 0..200 {
            truth[0] += 1e-3;
            let fb = specific(&truth, &Vector3::zeros());
            f.imu(&Vector3::new(1.0, 0.0, 0.0), &fb, 1e-3);
        }
        assert!((f.euler[0] - 0.2).abs() < 2e-3, "{}", f.euler);
    }
}
