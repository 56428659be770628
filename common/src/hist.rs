//! Latency histograms (nanoseconds in, microsecond percentiles out).

use serde::{Deserialize, Serialize};

/// p50, p99 and max of a latency distribution (us).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
    pub count: u64,
}

/// Largest latency recorded exactly (ns): 100 s; larger values are clamped.
const MAX_TRACKABLE_NS: u64 = 100_000_000_000;

/// An HDR histogram of nanosecond latencies, 3 significant digits.
#[derive(Debug, Clone)]
pub struct LatencyHist(hdrhistogram::Histogram<u64>);

impl Default for LatencyHist {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHist {
    pub fn new() -> Self {
        // bounds are constants inside the allowed range: this cannot fail
        LatencyHist(hdrhistogram::Histogram::new_with_bounds(1, MAX_TRACKABLE_NS, 3).expect("valid histogram bounds"))
    }

    pub fn record_ns(&mut self, ns: u64) {
        self.0.saturating_record(ns.max(1));
    }

    pub fn len(&self) -> u64 {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn percentiles_us(&self) -> Percentiles {
        if self.0.is_empty() {
            return Percentiles::default();
        }
        Percentiles {
            p50: self.0.value_at_quantile(0.50) as f64 / 1e3,
            p99: self.0.value_at_quantile(0.99) as f64 / 1e3,
            max: self.0.max() as f64 / 1e3,
            count: self.0.len(),
        }
    }

    /// The value at quantile `q` (0..=1) in us; 0 when empty.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.0.is_empty() { 0.0 } else { self.0.value_at_quantile(q) as f64 / 1e3 }
    }

    /// (bucket upper edge in us, count) pairs on a linear grid, for plotting.
    pub fn buckets_us(&self, width_us: f64) -> Vec<(f64, u64)> {
        let step = ((width_us * 1e3) as u64).max(1);
        self.0.iter_linear(step).map(|v| (v.value_iterated_to() as f64 / 1e3, v.count_since_last_iteration())).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_uniform_ramp() {
        let mut h = LatencyHist::new();
        for us in 1..=1000u64 {
            h.record_ns(us * 1000);
        }
        let p = h.percentiles_us();
        assert!((p.p50 - 500.0).abs() < 1.0, "{p:?}");
        assert!((p.p99 - 990.0).abs() < 1.5, "{p:?}");
        assert!((p.max - 1000.0).abs() < 1.0, "{p:?}");
    }
}
