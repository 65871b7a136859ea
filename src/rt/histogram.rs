//! A fixed-bucket histogram of durations with atomic counts.
//!
//! Algorithm: bucket 0 holds values below 1 µs; bucket `k` (1 ≤ k < N−1)
//! holds `[2^(k−1), 2^k)` µs; the last bucket holds everything above. A
//! quantile is reported as the upper edge of the bucket that contains it, so
//! it over-estimates by at most a factor of two, never under-estimates.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

const BUCKETS: usize = 24;

/// Log2-spaced histogram of durations, recorded without locks.
#[derive(Debug)]
pub struct Histogram {
    counts: [AtomicU64; BUCKETS],
    max_ns: AtomicU64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

/// A copy of a histogram's counts at one moment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HistogramSnapshot {
    /// Count per bucket (see the module header for the edges).
    pub counts: [u64; BUCKETS],
    /// The largest value recorded, in nanoseconds.
    pub max_ns: u64,
}

impl Histogram {
    /// An empty histogram.
    pub const fn new() -> Self {
        Histogram {
            counts: [const { AtomicU64::new(0) }; BUCKETS],
            max_ns: AtomicU64::new(0),
        }
    }

    fn bucket(d: Duration) -> usize {
        let us = d.as_micros();
        if us == 0 {
            return 0;
        }
        // us in [2^(k-1), 2^k) -> k = bits(us)
        let k = (128 - us.leading_zeros()) as usize;
        k.min(BUCKETS - 1)
    }

    /// Upper edge of bucket `k`.
    fn upper_edge(k: usize) -> Duration {
        if k + 1 >= BUCKETS {
            Duration::MAX
        } else {
            Duration::from_micros(1u64 << k)
        }
    }

    /// Records one value.
    #[inline]
    pub fn record(&self, d: Duration) {
        self.counts[Self::bucket(d)].fetch_add(1, Ordering::Relaxed);
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.max_ns.fetch_max(ns, Ordering::Relaxed);
    }

    /// Copies the counts.
    pub fn snapshot(&self) -> HistogramSnapshot {
        let mut counts = [0u64; BUCKETS];
        for (c, a) in counts.iter_mut().zip(&self.counts) {
            *c = a.load(Ordering::Relaxed);
        }
        HistogramSnapshot {
            counts,
            max_ns: self.max_ns.load(Ordering::Relaxed),
        }
    }
}

impl HistogramSnapshot {
    /// Number of values recorded.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// An upper bound on the `q`-quantile (0 ≤ q ≤ 1): the upper edge of the
    /// bucket holding it, capped by the maximum seen. `None` when empty.
    pub fn quantile_upper(&self, q: f64) -> Option<Duration> {
        let total = self.total();
        if total == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (k, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Some(Histogram::upper_edge(k).min(Duration::from_nanos(self.max_ns)));
            }
        }
        Some(Duration::from_nanos(self.max_ns))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bucket_edges() {
        assert_eq!(Histogram::bucket(Duration::from_nanos(999)), 0);
        assert_eq!(Histogram::bucket(Duration::from_micros(1)), 1);
        assert_eq!(Histogram::bucket(Duration::from_micros(3)), 2);
        assert_eq!(Histogram::bucket(Duration::from_micros(4)), 3);
        assert_eq!(Histogram::bucket(Duration::from_secs(1_000)), BUCKETS - 1);
    }

    #[test]
    fn quantile_is_an_upper_bound_within_factor_two() {
        let h = Histogram::new();
        for us in 1..=1000u64 {
            h.record(Duration::from_micros(us));
        }
        let s = h.snapshot();
        assert_eq!(s.total(), 1000);
        let p99 = s.quantile_upper(0.99).unwrap();
        assert!(p99 >= Duration::from_micros(990), "{p99:?}");
        assert!(p99 <= Duration::from_micros(1000), "{p99:?} capped by max");
        let p50 = s.quantile_upper(0.5).unwrap();
        assert!(p50 >= Duration::from_micros(500) && p50 <= Duration::from_micros(1000));
        assert_eq!(Histogram::new().snapshot().quantile_upper(0.5), None);
    }
}
