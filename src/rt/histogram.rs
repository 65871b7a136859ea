//! A fixed-bucket histogram of durations with atomic counts.
//!
//! Algorithm: log-linear buckets over nanoseconds, HDR-style. Values below
//! 8 ns share bucket 0–7 exactly; above, each power of two is split into 8
//! equal sub-buckets, so a bucket is at most 12.5 % wide relative to its
//! lower edge. A quantile is reported as the upper edge of the bucket that
//! holds it (capped by the largest value seen): it over-estimates by at most
//! 12.5 %, never under-estimates. Values beyond ~2^40 ns (18 min) share the
//! last bucket.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

const SUB_BITS: u32 = 3;
const SUB: usize = 1 << SUB_BITS;
const OCTAVES: usize = 40;
const BUCKETS: usize = SUB + OCTAVES * SUB;

/// Log-linear histogram of durations, recorded without locks.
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
    counts: Vec<u64>,
    /// The largest value recorded, in nanoseconds.
    pub max_ns: u64,
}

/// Bucket of a value in ns.
fn bucket(ns: u64) -> usize {
    if ns < SUB as u64 {
        return ns as usize;
    }
    let octave = 63 - ns.leading_zeros(); // >= SUB_BITS
    let sub = ((ns >> (octave - SUB_BITS)) & (SUB as u64 - 1)) as usize;
    let idx = SUB + (octave - SUB_BITS) as usize * SUB + sub;
    idx.min(BUCKETS - 1)
}

/// Exclusive upper edge of bucket `k`, ns.
fn upper_edge_ns(k: usize) -> u64 {
    if k < SUB {
        return k as u64 + 1;
    }
    let octave = (k - SUB) / SUB + SUB_BITS as usize;
    let sub = ((k - SUB) % SUB) as u64;
    let width = 1u64 << (octave - SUB_BITS as usize);
    (1u64 << octave) + (sub + 1) * width
}

impl Histogram {
    /// An empty histogram.
    pub(crate) const fn new() -> Self {
        Histogram {
            counts: [const { AtomicU64::new(0) }; BUCKETS],
            max_ns: AtomicU64::new(0),
        }
    }

    /// Records one value.
    #[inline]
    pub(crate) fn record(&self, d: Duration) {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.counts[bucket(ns)].fetch_add(1, Ordering::Relaxed);
        self.max_ns.fetch_max(ns, Ordering::Relaxed);
    }

    /// Copies the counts (allocates: not for the real-time side).
    pub fn snapshot(&self) -> HistogramSnapshot {
        HistogramSnapshot {
            counts: self
                .counts
                .iter()
                .map(|a| a.load(Ordering::Relaxed))
                .collect(),
            max_ns: self.max_ns.load(Ordering::Relaxed),
        }
    }
}

impl HistogramSnapshot {
    /// Number of values recorded.
    pub(crate) fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// An upper bound on the `q`-quantile (0 ≤ q ≤ 1): the upper edge of the
    /// bucket holding it, capped by the maximum seen. `None` when empty.
    pub(crate) fn quantile_upper(&self, q: f64) -> Option<Duration> {
        let total = self.total();
        if total == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (k, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Some(Duration::from_nanos(upper_edge_ns(k).min(self.max_ns)));
            }
        }
        Some(Duration::from_nanos(self.max_ns))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_cover_values_and_are_at_most_an_eighth_wide() {
        for ns in (0..100_000u64).chain([1 << 20, (1 << 33) + 12345, u64::MAX / 4]) {
            let k = bucket(ns);
            let hi = upper_edge_ns(k);
            if k + 1 < BUCKETS {
                assert!(ns < hi, "{ns} not below the upper edge {hi} of {k}");
                let lo = if k == 0 { 0 } else { upper_edge_ns(k - 1) };
                assert!(ns >= lo, "{ns} below the lower edge {lo} of {k}");
                if ns >= 8 {
                    assert!((hi - lo) * 8 <= lo, "bucket {k} [{lo}, {hi}) too wide");
                }
            }
        }
    }

    #[test]
    fn quantile_is_an_upper_bound_within_an_eighth() {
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
        assert!(
            p50 >= Duration::from_micros(500) && p50 <= Duration::from_micros(563),
            "{p50:?}"
        );
        assert_eq!(Histogram::new().snapshot().quantile_upper(0.5), None);
    }
}
