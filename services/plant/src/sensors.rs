//! The simulated sensors: IMU (1 kHz), motion capture (100 Hz, delayed), range (50 Hz).
//!
//! - IMU: gyro = omega_b + b_g + n; accelerometer = the specific force f_b / m + b_a + n, the
//!   rotor force per unit mass in the body frame over the step that ended at the sample
//!   (seed 002 App. C: an accelerometer never measures gravity; at hover it reads +g along
//!   body z). Both biases walk randomly.
//! - Motion capture: position and attitude (a small random rotation in the body frame),
//!   sampled on its period and delivered `latency` later.
//! - Range: the distance along the body's -z axis to the ground plane z = 0, z / cos(tilt),
//!   with noise; no echo outside [min, max], beyond 84 deg of tilt, or at random (dropout).
//!
//! Each sensor draws from its own generator, seeded from the run's seed, and draws at every
//! one of its samples whether or not a fault silences it: a fault changes nothing else of
//! the run, so a faulted run can be compared sample by sample with the clean one.

use ipc_types::TICK_NS;
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use scenario::sensors::{SensorConfig, SensorFault, SensorFaultKind, SensorKind};
use std::collections::VecDeque;
use vehicle::dynamics::RigidBody;

/// One IMU sample: gyro (rad/s) and specific force (m/s^2), body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Angular rate.
    pub gyro: [f64; 3],
    /// Specific force.
    pub accel: [f64; 3],
}

/// One motion-capture sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapSample {
    /// When it was taken (ns of simulated time).
    pub sample_ns: u64,
    /// Position, ground frame.
    pub pos: [f64; 3],
    /// Attitude `[w, x, y, z]`, body to ground.
    pub quat: [f64; 4],
}

/// One range sample: `Some(distance)` for an echo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeSample {
    /// The distance (m), when there was an echo.
    pub distance: Option<f64>,
}

/// What the sensors deliver at one tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Readings {
    /// The IMU sample of the tick (none while a dropout lasts).
    pub imu: Option<ImuSample>,
    /// Motion-capture samples arriving at this tick (taken `latency` earlier).
    pub mocap: Vec<MocapSample>,
    /// The range sample, on its period.
    pub range: Option<RangeSample>,
}

fn normal3(rng: &mut Xoshiro256PlusPlus, sigma: f64) -> Vector3<f64> {
    let n: [f64; 3] = std::array::from_fn(|_| StandardNormal.sample(rng));
    Vector3::from(n) * sigma
}

/// The simulated sensors of one run.
pub struct Sensors {
    cfg: SensorConfig,
    faults: Vec<SensorFault>,
    mass_kg: f64,
    imu_rng: Xoshiro256PlusPlus,
    mocap_rng: Xoshiro256PlusPlus,
    range_rng: Xoshiro256PlusPlus,
    gyro_bias: Vector3<f64>,
    accel_bias: Vector3<f64>,
    in_flight: VecDeque<(u64, MocapSample)>,
    /// The last samples before a freeze, repeated while it lasts.
    frozen_imu: Option<ImuSample>,
    frozen_mocap: Option<MocapSample>,
    frozen_range: Option<RangeSample>,
}

impl Sensors {
    /// The sensors of a scenario, seeded from its seed.
    pub fn new(cfg: SensorConfig, faults: Vec<SensorFault>, seed: u64, mass_kg: f64) -> Self {
        let stream = |k: u64| Xoshiro256PlusPlus::seed_from_u64(seed ^ (0x9e37_79b9_7f4a_7c15 * k));
        Self {
            cfg,
            faults,
            mass_kg,
            imu_rng: stream(1),
            mocap_rng: stream(2),
            range_rng: stream(3),
            gyro_bias: Vector3::from(cfg.imu.gyro_bias_radps),
            accel_bias: Vector3::from(cfg.imu.accel_bias_mps2),
            in_flight: VecDeque::new(),
            frozen_imu: None,
            frozen_mocap: None,
            frozen_range: None,
        }
    }

    fn fault(&self, sensor: SensorKind, t_ns: u64) -> Option<SensorFaultKind> {
        self.faults
            .iter()
            .find(|f| f.sensor == sensor && f.active(t_ns))
            .map(|f| f.kind)
    }

    /// The gyro and accelerometer biases now (body frame).
    pub fn imu_biases(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.gyro_bias, self.accel_bias)
    }

    /// Samples the sensors at tick `t_ns`, from the body's state then and the rotor force
    /// (body frame) over the step that ended then.
    pub fn tick(&mut self, t_ns: u64, body: &RigidBody, force_b: &Vector3<f64>) -> Readings {
        let dt = TICK_NS as f64 * 1e-9;
        let imu = &self.cfg.imu;
        // The IMU, every tick.
        let gyro = body.omega_b + self.gyro_bias + normal3(&mut self.imu_rng, imu.gyro_noise_radps);
        let accel = force_b / self.mass_kg
            + self.accel_bias
            + normal3(&mut self.imu_rng, imu.accel_noise_mps2);
        self.gyro_bias += normal3(&mut self.imu_rng, imu.gyro_bias_walk * dt.sqrt());
        self.accel_bias += normal3(&mut self.imu_rng, imu.accel_bias_walk * dt.sqrt());
        let imu_sample = match self.fault(SensorKind::Imu, t_ns) {
            None => Some(ImuSample {
                gyro: gyro.into(),
                accel: accel.into(),
            }),
            Some(SensorFaultKind::Corrupt) => Some(ImuSample {
                gyro: [f64::NAN; 3],
                accel: [f64::NAN; 3],
            }),
            Some(SensorFaultKind::Dropout) => None,
            Some(SensorFaultKind::Freeze) => self.frozen_imu.or(Some(ImuSample {
                gyro: gyro.into(),
                accel: accel.into(),
            })),
        };
        if self.fault(SensorKind::Imu, t_ns) != Some(SensorFaultKind::Freeze) {
            self.frozen_imu = imu_sample;
        }

        // Motion capture, on its period, delivered after its latency.
        let m = &self.cfg.mocap;
        let period_ns = 1_000_000_000 / u64::from(m.rate_hz);
        if t_ns.is_multiple_of(period_ns) {
            let pos = body.pos_g + normal3(&mut self.mocap_rng, m.position_noise_m);
            let rot = UnitQuaternion::from_scaled_axis(normal3(
                &mut self.mocap_rng,
                m.attitude_noise_rad,
            ));
            let q = body.quat_gb * rot;
            let mut s = MocapSample {
                sample_ns: t_ns,
                pos: pos.into(),
                quat: [q.w, q.i, q.j, q.k],
            };
            match self.fault(SensorKind::Mocap, t_ns) {
                None => {
                    self.frozen_mocap = Some(s);
                    self.in_flight.push_back((t_ns + m.latency_ns, s));
                }
                // A stuck driver: the last sample again, its sample time too.
                Some(SensorFaultKind::Freeze) => {
                    let f = *self.frozen_mocap.get_or_insert(s);
                    self.in_flight.push_back((t_ns + m.latency_ns, f));
                }
                Some(SensorFaultKind::Corrupt) => {
                    s.pos = [f64::NAN; 3];
                    s.quat = [f64::NAN; 4];
                    self.in_flight.push_back((t_ns + m.latency_ns, s));
                }
                Some(SensorFaultKind::Dropout) => {}
            }
        }
        let mut mocap = Vec::new();
        while self.in_flight.front().is_some_and(|(due, _)| *due <= t_ns) {
            if let Some((_, s)) = self.in_flight.pop_front() {
                mocap.push(s);
            }
        }

        // Range, on its period.
        let r = &self.cfg.range;
        let range = t_ns
            .is_multiple_of(1_000_000_000 / u64::from(r.rate_hz))
            .then(|| {
                let noise: f64 = StandardNormal.sample(&mut self.range_rng);
                let lost = self.range_rng.random::<f64>() < r.dropout_probability;
                // The body z axis in the ground frame: its z component is cos(phi) cos(theta).
                let up = (body.quat_gb * Vector3::z()).z;
                let d = body.pos_g.z / up.max(1e-9) + r.noise_m * noise;
                let echo = up > 0.1 && (r.min_m..=r.max_m).contains(&d) && !lost;
                RangeSample {
                    distance: echo.then_some(d),
                }
            });
        let range = match self.fault(SensorKind::Range, t_ns) {
            None => range,
            Some(SensorFaultKind::Corrupt) => range.map(|_| RangeSample {
                distance: Some(f64::NAN),
            }),
            Some(SensorFaultKind::Dropout) => None,
            Some(SensorFaultKind::Freeze) => range.map(|r| *self.frozen_range.get_or_insert(r)),
        };
        if range.is_some() && self.fault(SensorKind::Range, t_ns) != Some(SensorFaultKind::Freeze) {
            self.frozen_range = range;
        }
        Readings {
            imu: imu_sample,
            mocap,
            range,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vehicle::tilt_quad::VehicleParams;

    fn hover_body() -> RigidBody {
        RigidBody::from_x(&[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    }

    fn quiet() -> SensorConfig {
        let mut c = SensorConfig::default();
        c.imu.gyro_noise_radps = 0.0;
        c.imu.accel_noise_mps2 = 0.0;
        c.imu.gyro_bias_walk = 0.0;
        c.imu.accel_bias_walk = 0.0;
        c.imu.gyro_bias_radps = [0.0; 3];
        c.imu.accel_bias_mps2 = [0.0; 3];
        c.mocap.position_noise_m = 0.0;
        c.mocap.attitude_noise_rad = 0.0;
        c.range.noise_m = 0.0;
        c.range.dropout_probability = 0.0;
        c
    }

    /// At hover the accelerometer reads +g along body z (the specific force), not gravity;
    /// in free fall it reads zero.
    #[test]
    fn accelerometer_measures_specific_force() {
        let p = VehicleParams::paper();
        let mut s = Sensors::new(quiet(), Vec::new(), 1, p.mass_kg);
        let hover = Vector3::new(0.0, 0.0, p.weight_n());
        let r = s.tick(0, &hover_body(), &hover);
        let a = r.imu.expect("imu").accel;
        assert!(
            (a[2] - p.gravity_mps2).abs() < 1e-12 && a[0].abs() < 1e-12,
            "{a:?}"
        );
        let r = s.tick(TICK_NS, &hover_body(), &Vector3::zeros());
        assert_eq!(r.imu.expect("imu").accel, [0.0; 3]);
    }

    #[test]
    fn rates_latency_and_range_geometry() {
        let p = VehicleParams::paper();
        let mut s = Sensors::new(quiet(), Vec::new(), 1, p.mass_kg);
        let mut body = hover_body();
        // Tilted by 0.3 rad about x: the range reads z / cos(0.3).
        body.quat_gb = UnitQuaternion::from_euler_angles(0.3, 0.0, 0.0);
        let (mut mocap, mut range) = (Vec::new(), Vec::new());
        for k in 0..100u64 {
            let r = s.tick(k * TICK_NS, &body, &Vector3::zeros());
            assert!(r.imu.is_some());
            for m in r.mocap {
                mocap.push((k * TICK_NS, m));
            }
            if let Some(x) = r.range {
                range.push(x);
            }
        }
        // 100 ms: mocap samples at 0, 10, ..., 80 ms arrive 10 ms later (90 ms is still in
        // flight); range at 0, 20, ..., 80 ms.
        assert_eq!(mocap.len(), 9);
        for (arrival, m) in &mocap {
            assert_eq!(*arrival - m.sample_ns, 10 * TICK_NS);
            assert!((m.pos[2] - 1.0).abs() < 1e-12);
        }
        assert_eq!(range.len(), 5);
        let d = range[0].distance.expect("echo");
        assert!((d - 1.0 / 0.3f64.cos()).abs() < 1e-9, "{d}");
    }

    #[test]
    fn faults_silence_or_corrupt_a_sensor_and_change_nothing_else() {
        let p = VehicleParams::paper();
        let cfg = SensorConfig::default();
        let fault = SensorFault {
            sensor: SensorKind::Mocap,
            kind: SensorFaultKind::Dropout,
            start_ns: 20_000_000,
            end_ns: Some(50_000_000),
        };
        let mut clean = Sensors::new(cfg, Vec::new(), 7, p.mass_kg);
        let mut faulted = Sensors::new(cfg, vec![fault], 7, p.mass_kg);
        let body = hover_body();
        let (mut n_clean, mut n_faulted) = (0, 0);
        for k in 0..100u64 {
            let a = clean.tick(k * TICK_NS, &body, &Vector3::zeros());
            let b = faulted.tick(k * TICK_NS, &body, &Vector3::zeros());
            assert_eq!(a.imu, b.imu);
            assert_eq!(a.range, b.range);
            n_clean += a.mocap.len();
            n_faulted += b.mocap.len();
            for m in &b.mocap {
                assert!(!(20..50).contains(&(m.sample_ns / TICK_NS)));
            }
        }
        assert_eq!(n_clean - n_faulted, 3);
        let corrupt = SensorFault {
            sensor: SensorKind::Range,
            kind: SensorFaultKind::Corrupt,
            start_ns: 0,
            end_ns: Some(1_000_000_000),
        };
        let mut s = Sensors::new(quiet(), vec![corrupt], 7, p.mass_kg);
        let r = s.tick(0, &body, &Vector3::zeros());
        assert!(r.range.and_then(|r| r.distance).is_some_and(f64::is_nan));
    }

    #[test]
    fn noise_has_its_configured_spread() {
        let p = VehicleParams::paper();
        let mut cfg = quiet();
        cfg.imu.gyro_noise_radps = 0.01;
        let mut s = Sensors::new(cfg, Vec::new(), 3, p.mass_kg);
        let n = 20_000;
        let mut sum2 = 0.0;
        for k in 0..n {
            let r = s.tick(k * TICK_NS, &hover_body(), &Vector3::zeros());
            sum2 += r.imu.expect("imu").gyro[0].powi(2);
        }
        let sigma = (sum2 / n as f64).sqrt();
        assert!((sigma - 0.01).abs() < 0.0005, "{sigma}");
    }
}
