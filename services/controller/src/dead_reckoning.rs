//! The controller's fallback when state estimates stop: strapdown dead reckoning from the
//! last valid estimate on the IMU (seed 002 App. B-C), and the descent it flies.
//!
//! Per IMU sample of period dt: q <- q exp(omega_m dt / 2) (the gyro in body axes),
//! v <- v + (D^T f_m - g e3) dt (f_m the specific force the accelerometer measures),
//! r <- r + v dt. The sensor biases are not known here: the drift they cause over a few
//! seconds of descent is the price of flying on without an estimator.

use ipc_types::EstimatedState;
use nalgebra::UnitQuaternion;
use vehicle::OutputCommand;
use vehicle::Vector3;
use vehicle::rotation::{euler_from_quat, quat_from_array};

/// The dead-reckoned state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadReckoner {
    /// Simulated time of the state (ns).
    pub t_ns: u64,
    /// Position, ground frame (m).
    pub pos_g: Vector3<f64>,
    /// Velocity, ground frame (m/s).
    pub vel_g: Vector3<f64>,
    /// Attitude, body to ground.
    pub quat_gb: UnitQuaternion<f64>,
    /// Body rates, the last gyro sample (rad/s).
    pub omega_b: Vector3<f64>,
    gravity: f64,
    /// Where the descent started and its heading.
    start: (u64, Vector3<f64>, f64),
}

impl DeadReckoner {
    /// Starts from an estimate.
    pub fn new(s: &EstimatedState, gravity: f64) -> Self {
        let x = &s.x;
        let pos_g = Vector3::new(x[0], x[1], x[2]);
        Self {
            t_ns: s.header.sim_time_ns,
            pos_g,
            vel_g: Vector3::new(x[6], x[7], x[8]),
            quat_gb: quat_from_array(s.quat_gb),
            omega_b: Vector3::new(x[9], x[10], x[11]),
            gravity,
            start: (s.header.sim_time_ns, pos_g, x[5]),
        }
    }

    /// Integrates one IMU sample taken at `t_ns` (ignored unless newer than the state).
    pub fn imu(&mut self, t_ns: u64, gyro: [f64; 3], accel: [f64; 3]) {
        if t_ns <= self.t_ns || gyro.iter().chain(accel.iter()).any(|v| !v.is_finite()) {
            return;
        }
        let dt = (t_ns - self.t_ns) as f64 * 1e-9;
        let w = Vector3::from(gyro);
        let a_g = self.quat_gb * Vector3::from(accel) - Vector3::new(0.0, 0.0, self.gravity);
        // Trapezoid on the position with the velocity's change over the sample.
        self.pos_g += (self.vel_g + 0.5 * a_g * dt) * dt;
        self.vel_g += a_g * dt;
        self.quat_gb *= UnitQuaternion::from_scaled_axis(w * dt);
        self.omega_b = w;
        self.t_ns = t_ns;
    }

    /// The state vector x of seed 000 (14): position, Euler 1-2-3, velocity, body rates.
    pub fn x(&self) -> [f64; 12] {
        let e = euler_from_quat(&self.quat_gb);
        [
            self.pos_g.x,
            self.pos_g.y,
            self.pos_g.z,
            e.x,
            e.y,
            e.z,
            self.vel_g.x,
            self.vel_g.y,
            self.vel_g.z,
            self.omega_b.x,
            self.omega_b.y,
            self.omega_b.z,
        ]
    }

    /// The descent's output command at `t_ns`: level, the heading of the loss, above the
    /// horizontal position of the loss, the altitude setpoint going down at `rate_mps` from
    /// the altitude of the loss (the PD law then flies that rate).
    pub fn descent(&self, t_ns: u64, rate_mps: f64) -> OutputCommand {
        let (t0, p0, psi) = self.start;
        let dz = rate_mps * t_ns.saturating_sub(t0) as f64 * 1e-9;
        OutputCommand {
            pos_g: Vector3::new(p0.x, p0.y, p0.z - dz),
            euler: Vector3::new(0.0, 0.0, psi),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle::rotation::{quat_from_euler, quat_to_array};

    fn state(x: [f64; 12]) -> EstimatedState {
        let q = quat_from_euler(&Vector3::new(x[3], x[4], x[5]));
        EstimatedState {
            x,
            quat_gb: quat_to_array(&q),
            ..EstimatedState::default()
        }
    }

    /// Hover (specific force g up, no rotation) keeps the state; a constant specific force
    /// gives the closed-form r0 + v0 t + a t^2 / 2 (exact with the trapezoid).
    #[test]
    fn constant_specific_force_integrates_exactly() {
        let g = 9.81;
        let mut d = DeadReckoner::new(
            &state([1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.5, -0.25, 0.0, 0.0, 0.0, 0.0]),
            g,
        );
        let a = [0.3, -0.1, g + 0.2];
        for k in 1..=1000u64 {
            d.imu(k * 1_000_000, [0.0; 3], a);
        }
        let t: f64 = 1.0;
        let want = [
            1.0 + 0.5 * t + 0.5 * 0.3 * t * t,
            2.0 - 0.25 * t - 0.5 * 0.1 * t * t,
            3.0 + 0.5 * 0.2 * t * t,
        ];
        for (got, want) in d.pos_g.iter().zip(want) {
            assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        }
        assert!((d.vel_g.z - 0.2).abs() < 1e-9);
    }

    /// A constant body rate about z turns the heading by omega t; the accelerometer's
    /// reading is rotated by the current attitude (a body-x force at 90 degrees of heading
    /// pushes along ground y).
    #[test]
    fn gyro_rotates_the_attitude_and_the_specific_force() {
        let g = 9.81;
        let mut d = DeadReckoner::new(&state([0.0; 12]), g);
        let w = std::f64::consts::FRAC_PI_2;
        for k in 1..=1000u64 {
            d.imu(k * 1_000_000, [0.0, 0.0, w], [0.0, 0.0, g]);
        }
        let x = d.x();
        assert!((x[5] - w).abs() < 1e-9, "psi {}", x[5]);
        assert!(x[3].abs() < 1e-12 && x[4].abs() < 1e-12);
        let v0 = d.vel_g;
        d.imu(1_001_000_000, [0.0; 3], [1.0, 0.0, g]);
        let dv = d.vel_g - v0;
        assert!((dv.y - 1e-3).abs() < 1e-9 && dv.x.abs() < 1e-9, "{dv:?}");
    }

    /// The descent setpoint goes down at the rate from the altitude of the loss, level, at
    /// its heading; samples older than the state, or not finite, are ignored.
    #[test]
    fn descent_setpoint_and_input_checks() {
        let mut d = DeadReckoner::new(
            &state([1.0, 2.0, 5.0, 0.1, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            9.81,
        );
        let y = d.descent(2_000_000_000, 0.5);
        assert_eq!(y.pos_g, Vector3::new(1.0, 2.0, 4.0));
        assert_eq!(y.euler, Vector3::new(0.0, 0.0, 0.7));
        let before = d;
        d.imu(0, [1.0; 3], [1.0; 3]);
        d.imu(1_000_000, [f64::NAN; 3], [1.0; 3]);
        assert_eq!(d, before);
    }
}
