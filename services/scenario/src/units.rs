//! Durations: seconds in a scenario file, whole nanoseconds of simulated time once read.
//!
//! Every duration is converted here and nowhere else: `(s * 1e9).round()`, refused unless
//! finite, not negative and at most [`LONGEST_S`]. [`secs`] gives the seconds back as the
//! nearest double, which is the file's own value for any decimal of up to nine places.

use serde::{Deserialize, Deserializer, de::Error};

/// The longest duration a scenario may state (s): a day.
pub const LONGEST_S: f64 = 86_400.0;

/// Seconds to whole nanoseconds.
pub fn ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

/// Whole nanoseconds to seconds.
pub fn secs(ns: u64) -> f64 {
    ns as f64 / 1e9
}

fn checked<E: Error>(s: f64) -> Result<u64, E> {
    if s < 0.0 {
        return Err(E::custom(format!(
            "a duration must not be negative, got {s:?} s"
        )));
    }
    if !s.is_finite() || s > LONGEST_S {
        return Err(E::custom(format!(
            "a duration must be finite and at most {LONGEST_S} s, got {s:?}"
        )));
    }
    Ok(ns(s))
}

/// `#[serde(with = "units::seconds")]`: a duration in seconds read as nanoseconds.
pub mod seconds {
    use super::*;

    /// Reads seconds, gives nanoseconds.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        checked(f64::deserialize(d)?)
    }
}

/// `#[serde(default, with = "units::opt_seconds")]`: an optional duration.
pub mod opt_seconds {
    use super::*;

    /// Reads seconds when present, gives nanoseconds.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
        Option::<f64>::deserialize(d)?.map(checked).transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The round trip gives the file's decimal back (the digests depend on it).
    #[test]
    fn decimals_survive_the_round_trip() {
        for s in [
            0.0, 0.001, 0.01, 0.02, 0.03, 0.1, 0.25, 0.5, 1.0, 2.0, 2.5, 15.0, 3600.0,
        ] {
            assert_eq!(secs(ns(s)), s, "{s}");
        }
        assert_eq!(ns(0.1), 100_000_000);
        assert_eq!(ns(1e-9), 1);
    }

    #[test]
    fn impossible_durations_are_refused() {
        for s in [f64::NAN, f64::INFINITY, -1.0, 1e308, LONGEST_S * 2.0] {
            assert!(checked::<serde::de::value::Error>(s).is_err(), "{s}");
        }
    }
}
