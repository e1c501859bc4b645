//! Seed 003's calibration "before the real-time scheduler starts ... for computing of sensors
//! offsets": on a ground start the IMU is averaged at rest for `[estimator] calibration-s`,
//! then its mean is taken off every later sample. At rest on level ground the gyro should
//! read 0 and the accelerometer g up (0, 0, g) in the body frame, so the offsets are the
//! gyro's mean and the accelerometer's mean less (0, 0, g).
//!
//! What is left: the averaging's own error, the noise's standard deviation over the square
//! root of the samples (1 kHz for 2 s: 2000 samples, a 45th of one sample's noise); the
//! offsets' walk after the calibration (a random walk grows as the square root of the
//! time: the filter has no bias estimate to follow it); and a ground that is not level,
//! whose tilt the accelerometer's mean takes for an offset (the mean cannot tell a tilted
//! vehicle from a biased sensor).

use nalgebra::Vector3;

/// Where the calibration stands after a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// Averaging (or no calibration asked for): the sample is used as it is.
    Averaging,
    /// This sample ended it: the offsets are known from now on.
    Done,
    /// Done before: the sample is corrected.
    Calibrated,
}

/// The running calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    until_ns: u64,
    gravity: f64,
    gyro_sum: Vector3<f64>,
    accel_sum: Vector3<f64>,
    samples: u64,
    /// The offsets, once known.
    pub offsets: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl Calibration {
    /// A calibration over the samples before `until_ns` (0: none), under gravity `g`.
    pub fn new(until_ns: u64, gravity: f64) -> Self {
        Self {
            until_ns,
            gravity,
            gyro_sum: Vector3::zeros(),
            accel_sum: Vector3::zeros(),
            samples: 0,
            offsets: None,
        }
    }

    /// One IMU sample at `t_ns`.
    pub fn sample(&mut self, t_ns: u64, gyro: &Vector3<f64>, accel: &Vector3<f64>) -> Step {
        if self.offsets.is_some() {
            return Step::Calibrated;
        }
        if self.until_ns == 0 {
            return Step::Averaging;
        }
        if t_ns < self.until_ns {
            self.gyro_sum += gyro;
            self.accel_sum += accel;
            self.samples += 1;
            return Step::Averaging;
        }
        let n = self.samples.max(1) as f64;
        self.offsets = Some((
            self.gyro_sum / n,
            self.accel_sum / n - Vector3::new(0.0, 0.0, self.gravity),
        ));
        Step::Done
    }

    /// A sample less the offsets (as it is before they are known).
    pub fn correct(
        &self,
        gyro: &Vector3<f64>,
        accel: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        match self.offsets {
            Some((g, a)) => (gyro - g, accel - a),
            None => (*gyro, *accel),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Offsets worked by hand: samples of a sensor at rest, gyro (0.01, -0.02, 0.005) and
    /// accelerometer (0.1, -0.2, 9.81 + 0.3), each with a +-1 alternating noise that the mean
    /// of an even count cancels: the offsets come out exactly, from the first sample at the
    /// calibration's end, and are taken off from then on.
    #[test]
    fn the_offsets_are_the_means_at_rest() {
        let mut c = Calibration::new(1_000_000, 9.81);
        let (gb, ab) = (
            Vector3::new(0.01, -0.02, 0.005),
            Vector3::new(0.1, -0.2, 0.3),
        );
        for k in 0..1000u64 {
            let s = if k % 2 == 0 { 1.0 } else { -1.0 };
            let g = gb + Vector3::repeat(s * 0.1);
            let a = ab + Vector3::new(0.0, 0.0, 9.81) + Vector3::repeat(s);
            assert_eq!(c.sample(k * 1000, &g, &a), Step::Averaging);
            assert_eq!(
                c.correct(&g, &a),
                (g, a),
                "nothing taken off before the end"
            );
        }
        let level = Vector3::new(0.0, 0.0, 9.81);
        assert_eq!(c.sample(1_000_000, &gb, &(ab + level)), Step::Done);
        let (g0, a0) = c.offsets.expect("known");
        assert!(
            (g0 - gb).norm() < 1e-12 && (a0 - ab).norm() < 1e-12,
            "{g0} {a0}"
        );
        assert_eq!(c.sample(1_001_000, &gb, &(ab + level)), Step::Calibrated);
        let (g, a) = c.correct(&gb, &(ab + level));
        assert!(g.norm() < 1e-12 && (a - level).norm() < 1e-12);
        // None asked for: samples pass as they are, forever.
        let mut none = Calibration::new(0, 9.81);
        assert_eq!(none.sample(5_000_000_000, &gb, &ab), Step::Averaging);
        assert_eq!(none.correct(&gb, &ab), (gb, ab));
    }
}
