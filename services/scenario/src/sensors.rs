//! The simulated sensors, the estimator's filter and the sensor faults of a scenario.
//!
//! Noise figures are standard deviations per sample (white) or per square root of a second
//! (random walks); every generator is seeded from `[run] seed`, so a lockstep run is
//! deterministic. Each table reads straight into its typed struct; a key left out takes
//! the default of [`SensorConfig::default`] (or [`FilterConfig::default`]).

use serde::Deserialize;

/// `[sensors.imu]`: gyro and accelerometer, sampled every tick (1 kHz).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct ImuConfig {
    /// Gyro white noise per sample (rad/s).
    pub gyro_noise_radps: f64,
    /// Gyro bias at t = 0 (rad/s), body axes.
    pub gyro_bias_radps: [f64; 3],
    /// Gyro bias random walk (rad/s per sqrt s).
    pub gyro_bias_walk: f64,
    /// Accelerometer white noise per sample (m/s^2).
    pub accel_noise_mps2: f64,
    /// Accelerometer bias at t = 0 (m/s^2), body axes.
    pub accel_bias_mps2: [f64; 3],
    /// Accelerometer bias random walk (m/s^2 per sqrt s).
    pub accel_bias_walk: f64,
}

/// `[sensors.mocap]`: motion capture of position and attitude.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct MocapConfig {
    /// Samples per second; a divisor of 1000.
    pub rate_hz: u32,
    /// From the sample to its arrival (`latency-s`, read as ns), a multiple of the 1 ms
    /// tick.
    #[serde(rename = "latency-s", with = "crate::units::seconds")]
    pub latency_ns: u64,
    /// Position white noise per axis (m).
    pub position_noise_m: f64,
    /// Attitude white noise per axis, as a small rotation (rad).
    pub attitude_noise_rad: f64,
}

/// `[sensors.range]`: a downward range sensor for altitude (seed 003's ultrasonic sensor).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct RangeConfig {
    /// Samples per second; a divisor of 1000.
    pub rate_hz: u32,
    /// White noise (m).
    pub noise_m: f64,
    /// Shortest distance measured (m).
    pub min_m: f64,
    /// Longest distance measured (m).
    pub max_m: f64,
    /// Probability that a sample is lost (no echo).
    pub dropout_probability: f64,
}

/// `[sensors.battery]`: the pack's voltage, sampled at 100 Hz (`plant/battery`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct BatterySensorConfig {
    /// Voltage white noise per sample (V).
    pub noise_v: f64,
}

/// All simulated sensors.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct SensorConfig {
    /// The IMU.
    pub imu: ImuConfig,
    /// Motion capture.
    pub mocap: MocapConfig,
    /// The range sensor.
    pub range: RangeConfig,
    /// The battery's voltage sensor.
    pub battery: BatterySensorConfig,
}

impl Default for ImuConfig {
    fn default() -> Self {
        SensorConfig::default().imu
    }
}

impl Default for MocapConfig {
    fn default() -> Self {
        SensorConfig::default().mocap
    }
}

impl Default for BatterySensorConfig {
    fn default() -> Self {
        SensorConfig::default().battery
    }
}

impl Default for RangeConfig {
    fn default() -> Self {
        SensorConfig::default().range
    }
}

impl Default for SensorConfig {
    /// A small quadrotor's MEMS IMU, a motion-capture room, an ultrasonic range finder.
    fn default() -> Self {
        Self {
            imu: ImuConfig {
                gyro_noise_radps: 0.005,
                gyro_bias_radps: [0.01, -0.015, 0.005],
                gyro_bias_walk: 1e-4,
                accel_noise_mps2: 0.05,
                accel_bias_mps2: [0.05, -0.03, 0.08],
                accel_bias_walk: 1e-3,
            },
            mocap: MocapConfig {
                rate_hz: 100,
                latency_ns: 10_000_000,
                position_noise_m: 0.001,
                attitude_noise_rad: 0.0035,
            },
            range: RangeConfig {
                rate_hz: 50,
                noise_m: 0.01,
                min_m: 0.05,
                max_m: 4.0,
                dropout_probability: 0.02,
            },
            battery: BatterySensorConfig { noise_v: 0.005 },
        }
    }
}

/// `[estimator]` filter gains of the attitude complementary filter, continuous-time.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields, rename_all = "kebab-case")]
pub struct FilterConfig {
    /// Proportional gain k_P of the attitude correction (1/s).
    pub attitude_gain_per_s: f64,
    /// Integral gain k_I of the gyro-bias estimate (1/s^2).
    pub bias_gain_per_s2: f64,
    /// Innovation gate: a measurement whose normalised innovation squared exceeds this is
    /// rejected (chi-square; the default 16.3 is the 99.9% point with 3 degrees of freedom).
    pub gate_chi2: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            attitude_gain_per_s: 10.0,
            bias_gain_per_s2: 9.0,
            gate_chi2: 16.3,
        }
    }
}

/// A sensor a fault can act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorKind {
    /// `plant/imu`.
    Imu,
    /// `plant/mocap`.
    Mocap,
    /// `plant/range`.
    Range,
}

impl SensorKind {
    /// The name in scenario files.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Imu => "imu",
            Self::Mocap => "mocap",
            Self::Range => "range",
        }
    }
}

/// What a sensor fault does while it lasts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorFaultKind {
    /// The sensor publishes nothing.
    Dropout,
    /// The sensor publishes NaN in every value.
    Corrupt,
    /// The sensor repeats its last sample before the fault (values and sample time),
    /// stamped with the arrival time of each new one: a stuck driver.
    Freeze,
}

/// `[[faults]]` on a sensor: from `at_s` for `duration_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorFault {
    /// The sensor.
    pub sensor: SensorKind,
    /// What happens to it.
    pub kind: SensorFaultKind,
    /// Start (ns of simulated time).
    pub start_ns: u64,
    /// End (ns), `None`: to the end of the run.
    pub end_ns: Option<u64>,
}

impl SensorFault {
    /// Whether the fault is on at simulated time `t_ns`.
    pub fn active(&self, t_ns: u64) -> bool {
        t_ns >= self.start_ns && self.end_ns.is_none_or(|e| t_ns < e)
    }
}
