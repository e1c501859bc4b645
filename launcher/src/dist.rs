//! Distributions of durations (latencies, solve times), kept as HDR histograms: what
//! `launcher timing` and a run's summary give percentiles of.

use crate::summary::Percentiles5;

/// A distribution of durations kept as an HDR histogram of nanoseconds to 3 significant
/// digits (each value within 0.1 %): its memory is fixed however long the run, where a vector
/// of every sample grew by 8 bytes a sample (about 60 KB/s over the timing run's seven).
pub struct Dist {
    h: hdrhistogram::Histogram<u64>,
}

impl Default for Dist {
    fn default() -> Self {
        Self {
            // 1 ns to 100 s; `saturating_record` clamps what lies beyond.
            h: hdrhistogram::Histogram::new_with_bounds(1, 100_000_000_000, 3)
                .unwrap_or_else(|_| hdrhistogram::Histogram::new(3).expect("3 digits")),
        }
    }
}

impl Dist {
    /// Records a duration (negative ones count as 0).
    pub fn record_ns(&mut self, ns: i128) {
        self.h
            .saturating_record(ns.clamp(0, i128::from(u64::MAX)) as u64);
    }

    /// Samples recorded.
    pub fn len(&self) -> u64 {
        self.h.len()
    }

    /// The value at quantile `q` (us), plus `shift_us`; 0 when empty.
    pub fn at_us(&self, q: f64, shift_us: f64) -> f64 {
        if self.h.is_empty() {
            return 0.0;
        }
        self.h.value_at_quantile(q) as f64 * 1e-3 + shift_us
    }

    /// p50, p90, p99, p99.9 and max (us), each shifted by `shift_us`.
    pub fn percentiles_us(&self, shift_us: f64) -> Percentiles5 {
        if self.h.is_empty() {
            return Percentiles5::default();
        }
        Percentiles5 {
            p50: self.at_us(0.5, shift_us),
            p90: self.at_us(0.9, shift_us),
            p99: self.at_us(0.99, shift_us),
            p99_9: self.at_us(0.999, shift_us),
            max: self.h.max() as f64 * 1e-3 + shift_us,
        }
    }

    /// p50, p90, p99 and max in milliseconds.
    pub fn percentiles_ms(&self) -> crate::summary::Percentiles {
        let p = self.percentiles_us(0.0);
        crate::summary::Percentiles {
            p50: p.p50 * 1e-3,
            p90: p.p90 * 1e-3,
            p99: p.p99 * 1e-3,
            max: p.max * 1e-3,
        }
    }

    /// p50, p90, p99, p99.9 and max in milliseconds.
    pub fn percentiles5_ms(&self) -> Percentiles5 {
        let p = self.percentiles_us(0.0);
        Percentiles5 {
            p50: p.p50 * 1e-3,
            p90: p.p90 * 1e-3,
            p99: p.p99 * 1e-3,
            p99_9: p.p99_9 * 1e-3,
            max: p.max * 1e-3,
        }
    }

    /// Each recorded value (us) with its count, for a histogram plot.
    pub fn weighted_us(&self) -> Vec<(f64, u64)> {
        self.h
            .iter_recorded()
            .map(|v| (v.value_iterated_to() as f64 * 1e-3, v.count_at_value()))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The histogram's percentiles are the nearest-rank ones of the samples to 0.1 %.
    #[test]
    fn distributions_match_the_exact_percentiles() {
        let mut d = Dist::default();
        let mut v = Vec::new();
        let mut x = 12345u64;
        for _ in 0..100_000 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            // 5 us to ~1.3 ms, heavy-tailed.
            let ns = 5_000 + ((x >> 40) % 1000).pow(3) / 1000;
            d.record_ns(i128::from(ns));
            v.push(ns as f64 * 1e-3);
        }
        let exact = Percentiles5::of(&v);
        let got = d.percentiles_us(0.0);
        for (a, b) in [
            (exact.p50, got.p50),
            (exact.p90, got.p90),
            (exact.p99, got.p99),
            (exact.p99_9, got.p99_9),
            (exact.max, got.max),
        ] {
            assert!((a - b).abs() <= 1e-3 * a + 1e-3, "{a} vs {b}");
        }
    }
}
