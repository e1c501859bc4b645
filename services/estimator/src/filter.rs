//! The estimator's filters: attitude by a complementary filter on the quaternion with
//! gyro-bias estimation (seed 003's filter, after Mahony et al. on SO(3)); position and
//! velocity by Kalman filters fusing the IMU with motion capture (delayed) and range.
//!
//! # Attitude
//!
//! The quaternion integrates the bias-corrected gyro, q <- q (x) exp(omega dt), with
//! omega the mean of two successive samples. Each motion-capture sample corrects it by a
//! fraction of the error rotation e = log(q^-1 (x) q_m) (body frame), q <- q (x) exp(k_P T e),
//! and the gyro bias by b <- b - k_I T e (T the motion-capture period): the explicit
//! complementary filter of Mahony, Hamel and Pflimlin, with the measured attitude as its
//! reference. The accelerometer is not used for attitude: in flight it measures the
//! specific force, not gravity (seed 002 App. C), so it carries no attitude information a
//! motion-capture room does not give better.
//!
//! The filter has fixed gains; its error covariance is propagated all the same (per body
//! axis, attitude error and bias error, under the gyro noise and the fixed-gain
//! corrections), so the estimate carries a variance and measurements can be gated.
//!
//! # Position and velocity
//!
//! Per ground axis, a linear Kalman filter on (p, v, b), b a slowly varying acceleration
//! bias in the ground frame, driven by the accelerometer rotated into the ground frame plus
//! gravity: p <- p + v dt + (a - b) dt^2 / 2, v <- v + (a - b) dt. Motion capture measures
//! p; the range sensor measures p_z / cos(tilt). The three axes decouple exactly, so the
//! filter is three 3-state filters (a 1 kHz step costs about a microsecond).
//!
//! # Rotor drag (quad-x)
//!
//! A drag-affected vehicle's accelerometer measures the drag with the thrust (seed 002
//! App. C): the specific force is everything but gravity. The filter is driven by that
//! measurement, so the drag of (8) and (13) is measured, not modelled: no drag
//! coefficient enters the filter, and a wrong one cannot bias it. At the circle's 4 m/s the
//! drag is 2.2 m/s^2, so a filter that took the specific force for the thrust alone would
//! fail at once (`drag::the_drag_is_measured_not_modelled`).
//!
//! # Delay
//!
//! A motion-capture sample taken at t_s arrives at t_s + latency. The filter keeps 64 ms of
//! history (state, covariance, input and range sample of every tick), rolls back to t_s,
//! fuses the sample there, and re-propagates to the present through the stored inputs. The
//! attitude correction computed at t_s is applied to the present attitude.
//!
//! # Bad data
//!
//! Non-finite values, values outside physical bounds, samples out of order or too old, and
//! samples whose normalised innovation squared exceeds the chi-square gate are rejected and
//! counted. A sensor silent for too long sets a health bit; the covariance grows meanwhile,
//! so the gate opens again for the sensor's return.

use ipc_types::{TICK_NS, estimate_health};
use nalgebra::{Matrix2, Matrix3, UnitQuaternion, Vector2, Vector3};
use scenario::sensors::{FilterConfig, SensorConfig};
use std::collections::VecDeque;
use vehicle::rotation::{euler_from_quat, quat_from_euler};

const DT: f64 = TICK_NS as f64 * 1e-9;
/// Ticks of history kept for delayed measurements.
const HISTORY: usize = 64;
/// Motion capture is stale after this long without an accepted sample (ns).
pub const MOCAP_STALE_NS: u64 = 50_000_000;
/// The range sensor is stale after this long without an accepted sample (ns).
pub const RANGE_STALE_NS: u64 = 100_000_000;
/// Largest plausible gyro reading (rad/s; 2000 deg/s) and specific force (m/s^2; 16 g).
const GYRO_MAX: f64 = 35.0;
const ACCEL_MAX: f64 = 160.0;
/// Motion capture: the room (m).
const ROOM_M: f64 = 100.0;
/// Calibration of the tilt error's share of the acceleration-bias walk
/// ([`Filter::bias_walk`]).
const TILT_WALK: f64 = 0.25;

/// One Kalman filter of a ground axis: (p, v, b).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    x: Vector3<f64>,
    p: Matrix3<f64>,
}

impl Axis {
    fn predict(&mut self, a: f64, q_accel: f64, q_bias: f64) {
        let f = Matrix3::new(1.0, DT, -0.5 * DT * DT, 0.0, 1.0, -DT, 0.0, 0.0, 1.0);
        let g = Vector3::new(0.5 * DT * DT, DT, 0.0);
        self.x = f * self.x + g * a;
        let mut q = g * g.transpose() * q_accel;
        q[(2, 2)] += q_bias;
        self.p = f * self.p * f.transpose() + q;
    }

    /// Fuses a scalar measurement z = h . x + noise; the normalised innovation squared is
    /// returned, the update done only when `apply`.
    fn innovation(&self, z: f64, h: &Vector3<f64>, r: f64) -> (f64, f64) {
        let y = z - h.dot(&self.x);
        let s = (h.transpose() * self.p * h)[0] + r;
        (y, s)
    }

    fn update(&mut self, y: f64, s: f64, h: &Vector3<f64>) {
        let k = self.p * h / s;
        self.x += k * y;
        // Joseph form keeps P symmetric and positive.
        let i_kh = Matrix3::identity() - k * h.transpose();
        self.p = i_kh * self.p * i_kh.transpose()
            + k * k.transpose() * (s - (h.transpose() * self.p * h)[0]);
        self.p = (self.p + self.p.transpose()) * 0.5;
    }
}

/// One tick of history.
#[derive(Debug, Clone, Copy)]
struct Snapshot {
    t_ns: u64,
    q: UnitQuaternion<f64>,
    axes: [Axis; 3],
    /// The ground-frame acceleration that drove the step ending at `t_ns`.
    accel_g: Vector3<f64>,
    /// A range sample fused at `t_ns`: (distance, cos tilt, noise variance).
    range: Option<(f64, f64, f64)>,
}

/// Rejected and accepted measurements.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// IMU samples rejected (non-finite or out of bounds).
    pub imu_rejected: u64,
    /// Motion-capture samples rejected.
    pub mocap_rejected: u64,
    /// Range samples rejected.
    pub range_rejected: u64,
    /// Motion-capture samples fused.
    pub mocap_fused: u64,
    /// Range samples fused.
    pub range_fused: u64,
    /// Resets to motion capture after it was gated out for [`RESET_AFTER`] samples in a row.
    pub mocap_resets: u64,
}

/// Consecutive gated motion-capture samples after which the filter resets to the next one:
/// a filter whose covariance has come to understate its error must not lock itself out.
pub const RESET_AFTER: u32 = 20;

/// What the filter publishes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// x of seed 000 eq. (14).
    pub x: [f64; 12],
    /// Attitude `[w, x, y, z]`, body to ground.
    pub quat_gb: [f64; 4],
    /// Variance of each component of x (attitude: of the error rotation, body axes).
    pub variance: [f64; 12],
    /// Bits of [`estimate_health`].
    pub health: u32,
}

/// The noise model of the filter, from the scenario's sensors (with small floors, so a
/// noise-free configuration keeps a filter that still learns).
#[derive(Debug, Clone, Copy)]
struct Noise {
    gyro2: f64,
    gyro_walk2: f64,
    accel2: f64,
    accel_walk2: f64,
    mocap_pos2: f64,
    mocap_att2: f64,
    range2: f64,
}

impl Noise {
    fn of(s: &SensorConfig) -> Self {
        let sq = |v: f64, floor: f64| v.max(floor).powi(2);
        Self {
            gyro2: sq(s.imu.gyro_noise_radps, 1e-5),
            gyro_walk2: sq(s.imu.gyro_bias_walk, 1e-5),
            accel2: sq(s.imu.accel_noise_mps2, 1e-4),
            // The ground-frame bias also moves as the body turns a body-frame bias.
            accel_walk2: sq(s.imu.accel_bias_walk, 1e-3) + 1e-5,
            mocap_pos2: sq(s.mocap.position_noise_m, 1e-4),
            mocap_att2: sq(s.mocap.attitude_noise_rad, 1e-4),
            range2: sq(s.range.noise_m, 1e-4),
        }
    }
}

/// The chi-square value with `dof` degrees of freedom at the tail of `chi2_3` with 3, by
/// the Wilson-Hilferty approximation (within 1% in the tails used here).
fn chi2_same_tail(chi2_3: f64, dof: f64) -> f64 {
    let wh = |k: f64, z: f64| k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3);
    let k = 3.0;
    let z = ((chi2_3 / k).cbrt() - 1.0 + 2.0 / (9.0 * k)) / (2.0 / (9.0 * k)).sqrt();
    wh(dof, z)
}

/// The estimator's filter state.
pub struct Filter {
    cfg: FilterConfig,
    sensors: SensorConfig,
    noise: Noise,
    gravity: f64,
    gate1: f64,
    q: UnitQuaternion<f64>,
    gyro_bias: Vector3<f64>,
    /// Per body axis: covariance of (attitude error, gyro-bias error).
    att_p: [Matrix2<f64>; 3],
    axes: [Axis; 3],
    history: VecDeque<Snapshot>,
    last_gyro: Option<Vector3<f64>>,
    last_accel: Vector3<f64>,
    t_ns: u64,
    started: bool,
    last_mocap_sample_ns: Option<u64>,
    mocap_gated_in_a_row: u32,
    last_mocap_ok_ns: u64,
    last_range_ok_ns: u64,
    step_flags: u32,
    /// Counts of rejected and fused measurements.
    pub counters: Counters,
}

impl Filter {
    /// A filter with its prior: the state `x0` (eq. 14) at `t0_ns`, uncertain by 0.5 m in
    /// position, 0.5 m/s in velocity, 0.1 rad in attitude, with the gyro bias unknown
    /// (zero, 0.02 rad/s uncertain) and no acceleration bias (0.2 m/s^2 uncertain).
    pub fn new(
        cfg: FilterConfig,
        sensors: SensorConfig,
        gravity: f64,
        x0: &[f64; 12],
        t0_ns: u64,
    ) -> Self {
        let axes = std::array::from_fn(|i| Axis {
            x: Vector3::new(x0[i], x0[6 + i], 0.0),
            p: Matrix3::from_diagonal(&Vector3::new(0.25, 0.25, 0.04)),
        });
        let q = quat_from_euler(&Vector3::new(x0[3], x0[4], x0[5]));
        Self {
            cfg,
            sensors,
            noise: Noise::of(&sensors),
            gravity,
            gate1: chi2_same_tail(cfg.gate_chi2, 1.0),
            q,
            gyro_bias: Vector3::zeros(),
            att_p: [Matrix2::from_diagonal(&Vector2::new(0.01, 4e-4)); 3],
            axes,
            history: VecDeque::with_capacity(HISTORY + 1),
            last_gyro: None,
            last_accel: Vector3::new(0.0, 0.0, gravity),
            t_ns: t0_ns,
            started: false,
            last_mocap_sample_ns: None,
            mocap_gated_in_a_row: 0,
            last_mocap_ok_ns: t0_ns,
            last_range_ok_ns: t0_ns,
            step_flags: 0,
            counters: Counters::default(),
        }
    }

    /// The current gyro-bias estimate (rad/s).
    pub fn gyro_bias(&self) -> Vector3<f64> {
        self.gyro_bias
    }

    /// The current acceleration-bias estimate, ground frame (m/s^2).
    pub fn accel_bias_g(&self) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.axes[i].x[2])
    }

    /// Process noise of the acceleration biases over one tick, per ground axis. Besides the
    /// accelerometer's own bias walk, the attitude error e tilts the specific force f into
    /// the horizontal axes: |f| e, an error correlated over the attitude filter's time
    /// constant 1/k_P that the bias state absorbs, as a walk of intensity
    /// c k_P |f|^2 var(e). A first-order Gauss-Markov bound gives c = 2; c = 1/4
    /// ([`TILT_WALK`]) is what makes the velocity's normalised errors consistent (the
    /// `consistency` test, on flights of three seeds: mean NEES 2.6-3.1 against 3).
    fn bias_walk(&self, accel: &Vector3<f64>) -> [f64; 3] {
        let att_var = (self.att_p[0][(0, 0)] + self.att_p[1][(0, 0)]) * 0.5;
        let tilt = TILT_WALK * self.cfg.attitude_gain_per_s * accel.norm_squared() * att_var * DT;
        let own = self.noise.accel_walk2 * DT;
        [own + tilt, own + tilt, own]
    }

    /// One propagation step to `t_ns` with a gyro and accelerometer sample.
    fn propagate(&mut self, t_ns: u64, gyro: Vector3<f64>, accel: Vector3<f64>) {
        let mean = self.last_gyro.map_or(gyro, |g| (g + gyro) * 0.5);
        let w = mean - self.gyro_bias;
        let mid = self.q * UnitQuaternion::from_scaled_axis(w * (0.5 * DT));
        self.q *= UnitQuaternion::from_scaled_axis(w * DT);
        let accel_g = mid * accel - Vector3::new(0.0, 0.0, self.gravity);
        let walk = self.bias_walk(&accel);
        for (i, axis) in self.axes.iter_mut().enumerate() {
            axis.predict(accel_g[i], self.noise.accel2, walk[i]);
        }
        let f = Matrix2::new(1.0, -DT, 0.0, 1.0);
        let q = Matrix2::new(
            self.noise.gyro2 * DT * DT * 0.5,
            0.0,
            0.0,
            self.noise.gyro_walk2 * DT,
        );
        for p in &mut self.att_p {
            *p = f * *p * f.transpose() + q;
        }
        self.t_ns = t_ns;
        self.last_gyro = Some(gyro);
        self.last_accel = accel;
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(Snapshot {
            t_ns,
            q: self.q,
            axes: self.axes,
            accel_g,
            range: None,
        });
    }

    /// The IMU sample of tick `t_ns`. An invalid sample is rejected and the state propagated
    /// on the last valid one; missing ticks are propagated likewise. Returns whether the
    /// sample was used.
    pub fn imu(&mut self, t_ns: u64, gyro: [f64; 3], accel: [f64; 3]) -> bool {
        self.step_flags = 0;
        let g = Vector3::from(gyro);
        let a = Vector3::from(accel);
        let ok = g.iter().chain(a.iter()).all(|v| v.is_finite())
            && g.amax() <= GYRO_MAX
            && a.amax() <= ACCEL_MAX;
        if !self.started {
            // The first sample only sets the clock.
            self.started = true;
            self.t_ns = t_ns;
            self.last_mocap_ok_ns = t_ns;
            self.last_range_ok_ns = t_ns;
            if ok {
                self.last_gyro = Some(g);
                self.last_accel = a;
            }
            self.history.push_back(Snapshot {
                t_ns,
                q: self.q,
                axes: self.axes,
                accel_g: Vector3::zeros(),
                range: None,
            });
            return ok;
        }
        if t_ns <= self.t_ns {
            self.counters.imu_rejected += 1;
            self.step_flags |= estimate_health::INPUT_REJECTED;
            return false;
        }
        // Ticks without a sample: propagate on the last valid one.
        while self.t_ns + TICK_NS < t_ns {
            self.step_flags |= estimate_health::IMU_GAP;
            let (g0, a0) = (self.last_gyro.unwrap_or(Vector3::zeros()), self.last_accel);
            self.propagate(self.t_ns + TICK_NS, g0, a0);
        }
        if ok {
            self.propagate(t_ns, g, a);
        } else {
            self.counters.imu_rejected += 1;
            self.step_flags |= estimate_health::INPUT_REJECTED | estimate_health::IMU_GAP;
            let (g0, a0) = (self.last_gyro.unwrap_or(Vector3::zeros()), self.last_accel);
            self.propagate(t_ns, g0, a0);
        }
        ok
    }

    /// A motion-capture sample taken at `sample_ns` (at or before the present). Returns
    /// whether it was fused.
    pub fn mocap(&mut self, sample_ns: u64, pos: [f64; 3], quat: [f64; 4]) -> bool {
        let p = Vector3::from(pos);
        let qn = quat.iter().map(|v| v * v).sum::<f64>().sqrt();
        let valid = pos.iter().chain(&quat).all(|v| v.is_finite())
            && (qn - 1.0).abs() < 1e-3
            && p.amax() < ROOM_M
            && sample_ns <= self.t_ns
            && self.last_mocap_sample_ns.is_none_or(|s| sample_ns > s);
        let idx = self.history.iter().rposition(|s| s.t_ns == sample_ns);
        let (true, Some(idx)) = (valid, idx) else {
            return self.reject_mocap();
        };
        let qm = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            quat[0], quat[1], quat[2], quat[3],
        ));
        let snap = self.history[idx];
        // Attitude error at the sample time, as a small rotation in the body frame.
        let e = (snap.q.inverse() * qm).scaled_axis();
        let nis_att: f64 = (0..3)
            .map(|i| e[i] * e[i] / (self.att_p[i][(0, 0)] + self.noise.mocap_att2))
            .sum();
        let h = Vector3::new(1.0, 0.0, 0.0);
        let innov: [(f64, f64); 3] =
            std::array::from_fn(|i| snap.axes[i].innovation(p[i], &h, self.noise.mocap_pos2));
        let nis_pos: f64 = innov.iter().map(|(y, s)| y * y / s).sum();
        if nis_att > self.cfg.gate_chi2 || nis_pos > self.cfg.gate_chi2 {
            if self.mocap_gated_in_a_row < RESET_AFTER {
                self.mocap_gated_in_a_row += 1;
                return self.reject_mocap();
            }
            self.reset_to(idx, &p, qm);
            self.last_mocap_sample_ns = Some(sample_ns);
            self.last_mocap_ok_ns = sample_ns;
            self.counters.mocap_resets += 1;
            return true;
        }
        self.mocap_gated_in_a_row = 0;
        // Attitude: the fixed-gain correction, applied to the present and to the history
        // after the sample, and its effect on the error covariance.
        let period = 1.0 / f64::from(self.sensors.mocap.rate_hz);
        let kp = self.cfg.attitude_gain_per_s * period;
        let ki = self.cfg.bias_gain_per_s2 * period;
        let corr = UnitQuaternion::from_scaled_axis(e * kp);
        self.q *= corr;
        for s in self.history.iter_mut().skip(idx) {
            s.q *= corr;
        }
        self.gyro_bias -= e * ki;
        let g = Matrix2::new(1.0 - kp, 0.0, ki, 1.0);
        let gn = Vector2::new(kp, -ki);
        for pm in &mut self.att_p {
            *pm = g * *pm * g.transpose() + gn * gn.transpose() * self.noise.mocap_att2;
        }
        // Position: fuse at the sample, then re-propagate to the present.
        let mut axes = snap.axes;
        for (i, axis) in axes.iter_mut().enumerate() {
            axis.update(innov[i].0, innov[i].1, &h);
        }
        self.history[idx].axes = axes;
        self.replay_from(idx);
        self.last_mocap_sample_ns = Some(sample_ns);
        self.last_mocap_ok_ns = sample_ns;
        self.counters.mocap_fused += 1;
        true
    }

    /// Resets position and attitude to a motion-capture sample at history entry `idx`, with
    /// the covariance of a fresh start there, and re-propagates to the present.
    fn reset_to(&mut self, idx: usize, p: &Vector3<f64>, qm: UnitQuaternion<f64>) {
        let corr = self.history[idx].q.inverse() * qm;
        self.q *= corr;
        for s in self.history.iter_mut().skip(idx) {
            s.q *= corr;
        }
        self.att_p = [Matrix2::from_diagonal(&Vector2::new(self.noise.mocap_att2, 4e-4)); 3];
        let mut axes = self.history[idx].axes;
        for (i, axis) in axes.iter_mut().enumerate() {
            axis.x[0] = p[i];
            axis.p = Matrix3::from_diagonal(&Vector3::new(self.noise.mocap_pos2, 0.25, 0.04));
        }
        self.history[idx].axes = axes;
        self.replay_from(idx);
        self.mocap_gated_in_a_row = 0;
    }

    fn reject_mocap(&mut self) -> bool {
        self.counters.mocap_rejected += 1;
        self.step_flags |= estimate_health::INPUT_REJECTED;
        false
    }

    /// Re-propagates the history after entry `idx` from its (updated) state, re-fusing the
    /// range samples on the way, and makes the last entry the present.
    fn replay_from(&mut self, idx: usize) {
        let walk = self.bias_walk(&self.last_accel);
        let mut axes = self.history[idx].axes;
        for k in idx + 1..self.history.len() {
            let s = self.history[k];
            for (i, axis) in axes.iter_mut().enumerate() {
                axis.predict(s.accel_g[i], self.noise.accel2, walk[i]);
            }
            if let Some((d, up, r)) = s.range {
                let h = Vector3::new(1.0 / up, 0.0, 0.0);
                let (y, sv) = axes[2].innovation(d, &h, r);
                axes[2].update(y, sv, &h);
            }
            self.history[k].axes = axes;
        }
        self.axes = axes;
    }

    /// A range sample at the present tick: `None` when there was no echo. Returns whether it
    /// was fused.
    pub fn range(&mut self, t_ns: u64, distance: Option<f64>) -> bool {
        let Some(d) = distance else {
            return false;
        };
        let r = &self.sensors.range;
        let up = (self.q * Vector3::z()).z;
        if !d.is_finite() || d < r.min_m || d > r.max_m || t_ns != self.t_ns {
            self.counters.range_rejected += 1;
            self.step_flags |= estimate_health::INPUT_REJECTED;
            return false;
        }
        if up < 0.5 {
            // Too tilted for the geometry to be trusted: not an error of the sensor.
            return false;
        }
        // The attitude error enters the geometry: z = d cos(tilt), so an error e of the tilt
        // moves z by d (sin(tilt) e + e^2 / 2); its variance is added to the sensor's.
        let v = self.att_p[0][(0, 0)] + self.att_p[1][(0, 0)];
        let sin2 = 1.0 - up * up;
        let r_geo = (d * d) * (sin2 * v + 0.5 * v * v) / (up * up);
        let r_total = self.noise.range2 + r_geo;
        let h = Vector3::new(1.0 / up, 0.0, 0.0);
        let (y, s) = self.axes[2].innovation(d, &h, r_total);
        if y * y / s > self.gate1 {
            self.counters.range_rejected += 1;
            self.step_flags |= estimate_health::INPUT_REJECTED;
            return false;
        }
        self.axes[2].update(y, s, &h);
        if let Some(last) = self.history.back_mut() {
            last.axes = self.axes;
            last.range = Some((d, up, r_total));
        }
        self.last_range_ok_ns = t_ns;
        self.counters.range_fused += 1;
        true
    }

    /// The estimate at the present tick.
    pub fn estimate(&self) -> Estimate {
        let e = euler_from_quat(&self.q);
        let w = self.last_gyro.unwrap_or(Vector3::zeros()) - self.gyro_bias;
        let mut x = [0.0; 12];
        let mut var = [0.0; 12];
        for i in 0..3 {
            x[i] = self.axes[i].x[0];
            x[3 + i] = e[i];
            x[6 + i] = self.axes[i].x[1];
            x[9 + i] = w[i];
            var[i] = self.axes[i].p[(0, 0)];
            var[3 + i] = self.att_p[i][(0, 0)];
            var[6 + i] = self.axes[i].p[(1, 1)];
            var[9 + i] = self.noise.gyro2 + self.att_p[i][(1, 1)];
        }
        let mut health = self.step_flags;
        if self.t_ns.saturating_sub(self.last_mocap_ok_ns) > MOCAP_STALE_NS {
            health |= estimate_health::MOCAP_STALE;
        }
        if self.t_ns.saturating_sub(self.last_range_ok_ns) > RANGE_STALE_NS {
            health |= estimate_health::RANGE_STALE;
        }
        Estimate {
            x,
            quat_gb: [self.q.w, self.q.i, self.q.j, self.q.k],
            variance: var,
            health,
        }
    }
}

#[cfg(test)]
mod tests_support {
    use super::*;
    use nalgebra::Quaternion;
    use plant::sensors::Sensors;
    use scenario::sensors::SensorFault;
    use vehicle::dynamics::RigidBody;
    use vehicle::tilt_quad::VehicleParams;

    /// The true start of every test flight.
    pub const X0: [f64; 12] = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

    /// Errors of one tick (estimate minus truth): position, velocity, attitude (the error
    /// rotation in the body frame), with the estimate.
    #[derive(Debug, Clone, Copy)]
    pub struct Tick {
        pub t_s: f64,
        pub pos: Vector3<f64>,
        pub vel: Vector3<f64>,
        pub att: Vector3<f64>,
        pub est: Estimate,
    }

    /// A flight of the rigid body under hover thrust plus slow sinusoids, through the
    /// plant's sensor models, with the filter started from `prior`.
    pub fn fly(
        seconds: f64,
        cfg: SensorConfig,
        faults: Vec<SensorFault>,
        prior: [f64; 12],
    ) -> (Vec<Tick>, Filter, Sensors) {
        let p = VehicleParams::paper();
        let mut body = RigidBody::from_x(&X0);
        let mut sensors = Sensors::new(cfg, faults, 11, p.mass_kg);
        let mut f = Filter::new(FilterConfig::default(), cfg, p.gravity_mps2, &prior, 0);
        let mut force = Vector3::new(0.0, 0.0, p.weight_n());
        let mut out = Vec::new();
        let ticks = (seconds * 1e3) as u64;
        for k in 0..ticks {
            let t_ns = k * TICK_NS;
            let r = sensors.tick(t_ns, &body, &force);
            if let Some(s) = r.imu {
                f.imu(t_ns, s.gyro, s.accel);
            }
            for m in &r.mocap {
                f.mocap(m.sample_ns, m.pos, m.quat);
            }
            if let Some(s) = r.range {
                f.range(t_ns, s.distance);
            }
            let est = f.estimate();
            let q = UnitQuaternion::from_quaternion(Quaternion::new(
                est.quat_gb[0],
                est.quat_gb[1],
                est.quat_gb[2],
                est.quat_gb[3],
            ));
            out.push(Tick {
                t_s: t_ns as f64 * 1e-9,
                pos: Vector3::new(est.x[0], est.x[1], est.x[2]) - body.pos_g,
                vel: Vector3::new(est.x[6], est.x[7], est.x[8]) - body.vel_g,
                // The error rotation in the body frame, as the variance is.
                att: (body.quat_gb.inverse() * q).scaled_axis(),
                est,
            });
            let (fb, torque) = crate::testbed::tracking_wrench(&p, t_ns as f64 * 1e-9, &body);
            force = fb;
            body = body.rk4_step(&p.inertial(), &force, &torque, 1e-3);
        }
        (out, f, sensors)
    }

    pub fn noise_free() -> SensorConfig {
        let mut c = SensorConfig::default();
        c.imu.gyro_noise_radps = 0.0;
        c.imu.accel_noise_mps2 = 0.0;
        c.imu.gyro_bias_walk = 0.0;
        c.imu.accel_bias_walk = 0.0;
        c.imu.gyro_bias_radps = [0.02, -0.015, 0.01];
        c.mocap.position_noise_m = 0.0;
        c.mocap.attitude_noise_rad = 0.0;
        c.range.noise_m = 0.0;
        c.range.dropout_probability = 0.0;
        c
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::*;

    #[test]
    fn noise_free_converges_from_a_wrong_prior_and_recovers_the_gyro_bias() {
        let prior = [
            0.3, -0.2, 1.2, 0.1, -0.08, 0.15, 0.2, 0.0, -0.1, 0.0, 0.0, 0.0,
        ];
        let (ticks, f, sensors) = fly(10.0, noise_free(), Vec::new(), prior);
        let last = ticks.last().expect("ticks");
        eprintln!(
            "pos {:.2e} vel {:.2e} att {:.2e} bias {:?} counters {:?}",
            last.pos.norm(),
            last.vel.norm(),
            last.att.norm(),
            f.gyro_bias(),
            f.counters
        );
        assert!(last.pos.norm() < 1e-3, "position error {}", last.pos.norm());
        assert!(last.vel.norm() < 1e-2, "velocity error {}", last.vel.norm());
        assert!(last.att.norm() < 1e-3, "attitude error {}", last.att.norm());
        let b = sensors.imu_biases().0;
        assert!(
            (f.gyro_bias() - b).norm() < 1e-3,
            "gyro bias {} vs {}",
            f.gyro_bias(),
            b
        );
    }
}

#[cfg(test)]
mod drag {
    use super::*;
    use vehicle::quad_x::QuadXParams;
    use vehicle::quad_x::dynamics::QuadXState;

    /// A quad-x's accelerometer measures the rotor drag with the thrust (seed 002 App. C,
    /// eq. 8 and 13), and the filter integrates what it measures: with no drag model it
    /// follows a vehicle that coasts level at 4 m/s, braked by 2.2 m/s^2 of drag and lifted
    /// by k_h v_h^2, on the IMU alone for 1 s. A filter that took the specific force for
    /// the thrust alone would be 1.7 m/s and 0.9 m off by then.
    #[test]
    fn the_drag_is_measured_not_modelled() {
        let p = QuadXParams::reference();
        let f = [p.weight_n() / 4.0; 4];
        let mut x = QuadXState::at_rest(Vector3::new(0.0, 0.0, 1.0), UnitQuaternion::identity(), f);
        x.body.vel_g = Vector3::new(4.0, 0.0, 0.0);
        let prior = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let sensors = SensorConfig::default();
        let mut filter = Filter::new(FilterConfig::default(), sensors, p.gravity_mps2, &prior, 0);
        for k in 0..=1000u64 {
            let specific = x.loads(&p).force_b / p.mass_kg;
            assert!(filter.imu(k * TICK_NS, x.body.omega_b.into(), specific.into()));
            if k < 1000 {
                x = x.rk4_step(&p, &f, &Default::default(), DT);
            }
        }
        let e = filter.estimate();
        let (pos, vel) = (
            Vector3::new(e.x[0], e.x[1], e.x[2]),
            Vector3::new(e.x[6], e.x[7], e.x[8]),
        );
        // The drag did act: the vehicle lost 1.7 m/s.
        assert!(
            (x.body.vel_g[0] - 4.0 * (-0.544f64).exp()).abs() < 1e-3,
            "{}",
            x.body.vel_g
        );
        assert!(
            (vel - x.body.vel_g).norm() < 1e-3,
            "{vel} vs {}",
            x.body.vel_g
        );
        assert!(
            (pos - x.body.pos_g).norm() < 1e-3,
            "{pos} vs {}",
            x.body.pos_g
        );
    }
}

#[cfg(test)]
mod consistency {
    use super::tests_support::*;
    use scenario::sensors::SensorConfig;

    /// The mean normalised estimation error squared of position, velocity and attitude over
    /// a 60 s noisy flight, one sample every 250 ms (longer than the filters' correlation
    /// times, so the samples are close to independent): each must lie in the two-sided 99%
    /// band of the mean of that many chi-square(3) variables.
    #[test]
    fn covariance_is_consistent_with_the_errors() {
        let (ticks, _, _) = fly(60.0, SensorConfig::default(), Vec::new(), X0);
        let picked: Vec<_> = ticks.iter().filter(|t| t.t_s >= 5.0).step_by(250).collect();
        let n = picked.len() as f64;
        let nees = |f: &dyn Fn(&Tick) -> f64| picked.iter().map(|t| f(t)).sum::<f64>() / n;
        let pos = nees(&|t| (0..3).map(|i| t.pos[i].powi(2) / t.est.variance[i]).sum());
        let vel = nees(&|t| {
            (0..3)
                .map(|i| t.vel[i].powi(2) / t.est.variance[6 + i])
                .sum()
        });
        let att = nees(&|t| {
            (0..3)
                .map(|i| t.att[i].powi(2) / t.est.variance[3 + i])
                .sum()
        });
        // Mean of n chi-square(3): mean 3, variance 6 / n; 99% two-sided at 2.576 sigma.
        let half = 2.576 * (6.0 / n).sqrt();
        eprintln!(
            "n {n} NEES position {pos:.2} velocity {vel:.2} attitude {att:.2} (band 3 +- {half:.2})"
        );
        for (name, v) in [("position", pos), ("velocity", vel), ("attitude", att)] {
            assert!(
                (3.0 - half..=3.0 + half).contains(&v),
                "{name} NEES {v:.2} outside 3 +- {half:.2}"
            );
        }
    }
}

#[cfg(test)]
mod bad_data {
    use super::tests_support::*;
    use super::*;
    use scenario::sensors::{SensorFault, SensorFaultKind, SensorKind};

    #[test]
    fn bad_measurements_are_rejected_and_counted() {
        let (ticks, mut f, _) = fly(2.0, SensorConfig::default(), Vec::new(), X0);
        let t = (ticks.len() as u64) * TICK_NS;
        let est = ticks.last().expect("ticks").est;
        let pos = [est.x[0], est.x[1], est.x[2]];
        let before = f.counters;
        // IMU: NaN and an impossible rate are rejected, the state propagated on the last
        // valid sample and flagged.
        assert!(!f.imu(t, [f64::NAN, 0.0, 0.0], [0.0, 0.0, 9.8]));
        let e = f.estimate();
        assert!(
            e.health & estimate_health::IMU_GAP != 0
                && e.health & estimate_health::INPUT_REJECTED != 0
        );
        assert!(e.x.iter().all(|v| v.is_finite()));
        assert!(!f.imu(t + TICK_NS, [100.0, 0.0, 0.0], [0.0, 0.0, 9.8]));
        assert!(f.imu(t + 2 * TICK_NS, [0.0; 3], [0.0, 0.0, 9.81]));
        let now = t + 2 * TICK_NS;
        // Motion capture: NaN, not a unit quaternion, far from the estimate (gated), older
        // than the last fused sample, later than now.
        let q = est.quat_gb;
        assert!(!f.mocap(now, [f64::NAN, 0.0, 1.0], q));
        assert!(!f.mocap(now, pos, [0.9, 0.0, 0.0, 0.0]));
        assert!(!f.mocap(now, [pos[0] + 1.0, pos[1], pos[2]], q));
        assert!(!f.mocap(now - 1_000 * TICK_NS, pos, q));
        assert!(!f.mocap(now + TICK_NS, pos, q));
        // Range: NaN, beyond its span, inconsistent with the altitude.
        assert!(!f.range(now, Some(f64::NAN)));
        assert!(!f.range(now, Some(40.0)));
        assert!(!f.range(now, Some(pos[2] + 0.5)));
        assert!(f.range(now, Some(pos[2])));
        let c = f.counters;
        assert_eq!(c.imu_rejected - before.imu_rejected, 2);
        assert_eq!(c.mocap_rejected - before.mocap_rejected, 5);
        assert_eq!(c.range_rejected - before.range_rejected, 3);
        assert!(f.estimate().x.iter().all(|v| v.is_finite()));
    }

    /// A motion capture that jumps (a re-calibrated room) is gated out at first, then the
    /// filter resets to it rather than locking itself out.
    #[test]
    fn a_filter_gated_out_for_long_resets_to_the_measurement() {
        let (ticks, mut f, _) = fly(2.0, SensorConfig::default(), Vec::new(), X0);
        let est = ticks.last().expect("ticks").est;
        let mut t = ticks.len() as u64 * TICK_NS;
        let shifted = [est.x[0] + 0.5, est.x[1], est.x[2]];
        let mut fused = Vec::new();
        for _ in 0..=RESET_AFTER {
            for _ in 0..10 {
                f.imu(t, [0.0; 3], [0.0, 0.0, 9.81]);
                t += TICK_NS;
            }
            fused.push(f.mocap(t - TICK_NS, shifted, est.quat_gb));
        }
        assert!(fused[..RESET_AFTER as usize].iter().all(|ok| !ok));
        assert!(fused[RESET_AFTER as usize]);
        assert_eq!(f.counters.mocap_resets, 1);
        assert!((f.estimate().x[0] - shifted[0]).abs() < 0.01);
    }

    /// One second without motion capture: the health says so within its staleness bound,
    /// the position estimate stays within the wayset's size (5 cm) of the truth on the IMU
    /// and range alone, and the filter is back to millimetres once it returns.
    #[test]
    fn a_silent_mocap_degrades_health_and_the_filter_recovers() {
        let fault = SensorFault {
            sensor: SensorKind::Mocap,
            kind: SensorFaultKind::Dropout,
            start_ns: 3_000_000_000,
            end_ns: Some(4_000_000_000),
        };
        let (ticks, f, _) = fly(7.0, SensorConfig::default(), vec![fault], X0);
        let stale = |t: &Tick| t.est.health & estimate_health::MOCAP_STALE != 0;
        let first_stale = ticks
            .iter()
            .find(|t| stale(t))
            .expect("staleness flagged")
            .t_s;
        // The last sample before the fault was taken at 2.99 s.
        assert!(
            first_stale > 2.99 + 0.05 - 1e-9 && first_stale <= 2.99 + 0.051,
            "{first_stale}"
        );
        assert!(ticks.iter().filter(|t| t.t_s > 4.05).all(|t| !stale(t)));
        let worst = ticks
            .iter()
            .filter(|t| (3.0..4.1).contains(&t.t_s))
            .map(|t| t.pos.norm())
            .fold(0.0, f64::max);
        let after = ticks
            .iter()
            .filter(|t| t.t_s > 5.0)
            .map(|t| t.pos.norm())
            .fold(0.0, f64::max);
        eprintln!(
            "worst during the dropout {worst:.4} m, after {after:.4} m, {:?}",
            f.counters
        );
        assert!(worst < 0.05, "{worst}");
        assert!(after < 0.005, "{after}");
    }
}
