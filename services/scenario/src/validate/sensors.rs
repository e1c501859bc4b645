//! `[sensors]` and `[filter]`: the simulated sensors' rates, noises and faults, the filter's
//! gains.

use crate::ScenarioError;
use crate::check::Checker;
use crate::raw::{self};
use crate::sensors::{FilterConfig, SensorConfig};
use std::f64::consts::PI;

pub(super) fn filter(
    c: &Checker,
    e: &raw::RawEstimator,
    sensors: &SensorConfig,
) -> Result<FilterConfig, ScenarioError> {
    let d = FilterConfig::default();
    let f = FilterConfig {
        attitude_gain_per_s: e.attitude_gain_per_s.unwrap_or(d.attitude_gain_per_s),
        bias_gain_per_s2: e.bias_gain_per_s2.unwrap_or(d.bias_gain_per_s2),
        gate_chi2: e.gate_chi2.unwrap_or(d.gate_chi2),
    };
    c.positive(
        "estimator.attitude-gain-per-s",
        &[f.attitude_gain_per_s],
        1e3,
    )?;
    c.non_negative("estimator.bias-gain-per-s2", f.bias_gain_per_s2, 1e3)?;
    c.positive("estimator.gate-chi2", &[f.gate_chi2], 1e6)?;
    if f.attitude_gain_per_s / f64::from(sensors.mocap.rate_hz) >= 1.0 {
        return Err(c.fail(
            "estimator.attitude-gain-per-s",
            format!(
                "times the motion-capture period must stay below 1 (a stable correction), got {} at {} Hz",
                f.attitude_gain_per_s, sensors.mocap.rate_hz
            ),
        ));
    }
    Ok(f)
}

/// A rate that divides the 1 kHz tick.
pub(super) fn rate(c: &Checker, key: &str, hz: u32) -> Result<(), ScenarioError> {
    if hz == 0 || 1000 % hz != 0 {
        return Err(c.fail(
            key,
            format!("must divide 1000 (a whole number of ticks), got {hz}"),
        ));
    }
    Ok(())
}

pub(super) fn sensors(c: &Checker, s: SensorConfig) -> Result<SensorConfig, ScenarioError> {
    let (imu, mocap, range) = (&s.imu, &s.mocap, &s.range);
    c.non_negative("sensors.imu.gyro-noise-radps", imu.gyro_noise_radps, 10.0)?;
    c.within(
        "sensors.imu.gyro-bias-radps",
        &imu.gyro_bias_radps,
        -10.0,
        10.0,
    )?;
    c.non_negative("sensors.imu.gyro-bias-walk", imu.gyro_bias_walk, 10.0)?;
    c.non_negative("sensors.imu.accel-noise-mps2", imu.accel_noise_mps2, 100.0)?;
    c.within(
        "sensors.imu.accel-bias-mps2",
        &imu.accel_bias_mps2,
        -100.0,
        100.0,
    )?;
    c.non_negative("sensors.imu.accel-bias-walk", imu.accel_bias_walk, 100.0)?;
    rate(c, "sensors.mocap.rate-hz", mocap.rate_hz)?;
    c.ticks(
        "sensors.mocap.latency-s",
        mocap.latency_ns,
        0,
        49_000_000,
        " (the filter keeps 50 ms of history)",
    )?;
    c.non_negative(
        "sensors.mocap.position-noise-m",
        mocap.position_noise_m,
        10.0,
    )?;
    c.non_negative(
        "sensors.mocap.attitude-noise-rad",
        mocap.attitude_noise_rad,
        PI,
    )?;
    c.non_negative("sensors.battery.noise-v", s.battery.noise_v, 10.0)?;
    rate(c, "sensors.range.rate-hz", range.rate_hz)?;
    c.non_negative("sensors.range.noise-m", range.noise_m, 10.0)?;
    c.non_negative("sensors.range.min-m", range.min_m, 100.0)?;
    c.positive("sensors.range.max-m", &[range.max_m], 1e3)?;
    if range.max_m <= range.min_m {
        return Err(c.fail(
            "sensors.range.max-m",
            format!("must exceed min-m ({}), got {}", range.min_m, range.max_m),
        ));
    }
    if !(0.0..1.0).contains(&range.dropout_probability) {
        return Err(c.fail(
            "sensors.range.dropout-probability",
            format!("must lie in [0, 1), got {}", range.dropout_probability),
        ));
    }
    Ok(s)
}
