//! The checks of validation: each names the file, the dotted key and the reason.

use crate::ScenarioError;
use std::path::Path;

/// Fails and checks values of one file.
pub(crate) struct Checker<'a> {
    /// The file the values come from.
    pub file: &'a Path,
}

impl Checker<'_> {
    /// An error on `key`.
    pub fn fail(&self, key: &str, reason: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.into(),
            key: key.into(),
            reason: reason.into(),
        }
    }

    /// Every value finite.
    pub fn finite(&self, key: &str, v: &[f64]) -> Result<(), ScenarioError> {
        match v.iter().find(|x| !x.is_finite()) {
            Some(x) => Err(self.fail(key, format!("must be finite, got {x:?}"))),
            None => Ok(()),
        }
    }

    /// Every value in the closed range [lo, hi]: the physical range of the key.
    pub fn within(&self, key: &str, v: &[f64], lo: f64, hi: f64) -> Result<(), ScenarioError> {
        self.finite(key, v)?;
        match v.iter().find(|x| !(lo..=hi).contains(*x)) {
            Some(x) => Err(self.fail(key, format!("must lie in [{lo}, {hi}], got {x:?}"))),
            None => Ok(()),
        }
    }

    /// Every value positive and at most `hi`.
    pub fn positive(&self, key: &str, v: &[f64], hi: f64) -> Result<(), ScenarioError> {
        self.finite(key, v)?;
        if let Some(x) = v.iter().find(|x| **x <= 0.0) {
            return Err(self.fail(key, format!("must be positive, got {x:?}")));
        }
        self.within(key, v, 0.0, hi)
    }

    /// Not negative, at most `hi`.
    pub fn non_negative(&self, key: &str, v: f64, hi: f64) -> Result<(), ScenarioError> {
        self.finite(key, &[v])?;
        if v < 0.0 {
            return Err(self.fail(key, format!("must not be negative, got {v:?}")));
        }
        self.within(key, &[v], 0.0, hi)
    }

    /// A whole number in [lo, hi].
    pub fn count<T: Into<u64> + Copy>(
        &self,
        key: &str,
        v: T,
        lo: u64,
        hi: u64,
    ) -> Result<(), ScenarioError> {
        let n: u64 = v.into();
        if !(lo..=hi).contains(&n) {
            return Err(self.fail(key, format!("must be {lo} to {hi}, got {n}")));
        }
        Ok(())
    }

    /// A duration (ns) that is a whole number of 1 ms ticks, in [lo, hi] ns.
    pub fn ticks(
        &self,
        key: &str,
        ns: u64,
        lo: u64,
        hi: u64,
        why: &str,
    ) -> Result<(), ScenarioError> {
        if !ns.is_multiple_of(ipc_types::TICK_NS) || !(lo..=hi).contains(&ns) {
            return Err(self.fail(
                key,
                format!(
                    "must be a whole number of 1 ms ticks from {} to {} s{why}, got {}",
                    crate::units::secs(lo),
                    crate::units::secs(hi),
                    crate::units::secs(ns)
                ),
            ));
        }
        Ok(())
    }
}
