//! Where an evaluation's wall time goes: the policy's calls and the simulator's steps, each as
//! a count, a sum and a log histogram that shards can add up (so `eval merge` reports the same
//! percentiles a single run would). Wall time never enters `chains.jsonl`, whose bytes must not
//! depend on the machine; it goes to `results.json` only.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Buckets per doubling of the duration, each an eighth of its octave wide: a percentile
/// (the middle of its bucket) is known within 6.25%.
const PER_OCTAVE: u32 = 8;
/// Buckets: durations from 1 ns to 2^64 ns.
const BUCKETS: usize = 64 * PER_OCTAVE as usize;

/// The bucket of a duration of `nanos` ns: `PER_OCTAVE` buckets per power of two.
fn bucket(nanos: u64) -> usize {
    let n = nanos.max(1);
    let octave = 63 - n.leading_zeros();
    let shift = PER_OCTAVE.trailing_zeros();
    // The `shift` bits below the leading one say where in its octave `n` lies.
    let sub = if octave >= shift {
        (n >> (octave - shift)) & u64::from(PER_OCTAVE - 1)
    } else {
        (n << (shift - octave)) & u64::from(PER_OCTAVE - 1)
    };
    octave as usize * PER_OCTAVE as usize + sub as usize
}

/// The bounds of bucket `b` in ns: bucket `8e + s` spans 2^e·(1 + s/8) to 2^e·(1 + (s+1)/8).
fn bucket_bounds(b: usize) -> (f64, f64) {
    let per = PER_OCTAVE as usize;
    let base = 2f64.powi((b / per) as i32);
    let s = (b % per) as f64 / per as f64;
    (base * (1.0 + s), base * (1.0 + s + 1.0 / per as f64))
}

/// The middle of bucket `b`, in seconds.
fn bucket_seconds(b: usize) -> f64 {
    let (lo, hi) = bucket_bounds(b);
    (lo + hi) * 0.5e-9
}

/// A count, a sum and a histogram of durations, added to from any thread.
#[derive(Debug)]
pub struct Timer {
    calls: AtomicU64,
    nanos: AtomicU64,
    buckets: Box<[AtomicU64]>,
}

impl Default for Timer {
    fn default() -> Timer {
        Timer {
            calls: AtomicU64::new(0),
            nanos: AtomicU64::new(0),
            buckets: (0..BUCKETS).map(|_| AtomicU64::new(0)).collect(),
        }
    }
}

impl Timer {
    /// Counts one duration.
    pub fn add(&self, took: Duration) {
        let nanos = u64::try_from(took.as_nanos()).unwrap_or(u64::MAX);
        self.calls.fetch_add(1, Ordering::Relaxed);
        self.nanos.fetch_add(nanos, Ordering::Relaxed);
        self.buckets[bucket(nanos)].fetch_add(1, Ordering::Relaxed);
    }

    /// Durations counted.
    pub fn calls(&self) -> u64 {
        self.calls.load(Ordering::Relaxed)
    }

    /// Their sum (s).
    pub fn seconds(&self) -> f64 {
        self.nanos.load(Ordering::Relaxed) as f64 * 1e-9
    }

    /// What `results.json` keeps of them.
    pub fn summary(&self) -> TimeSummary {
        let histogram = self
            .buckets
            .iter()
            .enumerate()
            .filter_map(|(b, c)| {
                let c = c.load(Ordering::Relaxed);
                (c > 0).then_some([b as u64, c])
            })
            .collect();
        TimeSummary::new(self.calls(), self.seconds(), histogram)
    }
}

/// Counted durations as `results.json` keeps them: count, sum, percentiles and the histogram
/// they come from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeSummary {
    /// Durations counted.
    pub calls: u64,
    /// Their sum (s).
    pub seconds: f64,
    /// Mean (s); 0 without calls.
    pub mean_seconds: f64,
    /// Median (s), within 6.25% (the histogram's resolution).
    pub p50_seconds: f64,
    /// 99th percentile (s), within 6.25%.
    pub p99_seconds: f64,
    /// `[bucket, count]` for the non-empty buckets of a log histogram: bucket `8e + s` holds
    /// the durations from 2^e·(1 + s/8) ns to 2^e·(1 + (s+1)/8) ns.
    pub histogram: Vec<[u64; 2]>,
}

impl TimeSummary {
    fn new(calls: u64, seconds: f64, histogram: Vec<[u64; 2]>) -> TimeSummary {
        let total: u64 = histogram.iter().map(|[_, c]| c).sum();
        let quantile = |q: f64| -> f64 {
            if total == 0 {
                return 0.0;
            }
            // The smallest bucket whose cumulative count reaches q of the total.
            let rank = ((q * total as f64).ceil() as u64).max(1);
            let mut seen = 0;
            for [b, c] in &histogram {
                seen += c;
                if seen >= rank {
                    return bucket_seconds(*b as usize);
                }
            }
            0.0
        };
        TimeSummary {
            calls,
            seconds,
            mean_seconds: if calls > 0 {
                seconds / calls as f64
            } else {
                0.0
            },
            p50_seconds: quantile(0.5),
            p99_seconds: quantile(0.99),
            histogram,
        }
    }

    /// Several summaries as one (the shards of a merged run).
    pub fn sum<'a>(parts: impl IntoIterator<Item = &'a TimeSummary>) -> TimeSummary {
        let mut calls = 0;
        let mut seconds = 0.0;
        let mut counts = std::collections::BTreeMap::new();
        for p in parts {
            calls += p.calls;
            seconds += p.seconds;
            for [b, c] in &p.histogram {
                *counts.entry(*b).or_insert(0) += c;
            }
        }
        TimeSummary::new(
            calls,
            seconds,
            counts.into_iter().map(|(b, c)| [b, c]).collect(),
        )
    }
}

/// The timers of an evaluation: the policy's calls (one per chunk it returns) and the
/// simulator's control steps (physics, cameras, task check), summed over the chains and
/// worker threads of a run.
#[derive(Debug, Default)]
pub struct PolicyClock {
    /// The policy's calls.
    pub policy: Timer,
    /// The simulator's control steps.
    pub simulator: Timer,
}

impl PolicyClock {
    /// Policy calls counted.
    pub fn calls(&self) -> u64 {
        self.policy.calls()
    }

    /// Wall seconds spent in them.
    pub fn seconds(&self) -> f64 {
        self.policy.seconds()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_grow_with_the_duration_and_hold_their_values() {
        let mut last = 0;
        for n in [1u64, 2, 3, 7, 8, 9, 100, 1_000, 123_456, 10_000_000_000] {
            let b = bucket(n);
            assert!(b >= last, "{n}");
            last = b;
            let (lower, upper) = bucket_bounds(b);
            assert!(
                n as f64 >= lower && (n as f64) < upper,
                "{n}: [{lower}, {upper})"
            );
        }
    }

    #[test]
    fn percentiles_come_from_the_histogram_and_survive_a_merge() {
        let fast = Timer::default();
        let slow = Timer::default();
        for _ in 0..98 {
            fast.add(Duration::from_micros(100));
        }
        for _ in 0..2 {
            slow.add(Duration::from_millis(50));
        }
        let one = {
            let t = Timer::default();
            for _ in 0..98 {
                t.add(Duration::from_micros(100));
            }
            for _ in 0..2 {
                t.add(Duration::from_millis(50));
            }
            t.summary()
        };
        let merged = TimeSummary::sum([&fast.summary(), &slow.summary()]);
        assert_eq!(merged.histogram, one.histogram);
        assert_eq!(
            (merged.p50_seconds, merged.p99_seconds),
            (one.p50_seconds, one.p99_seconds)
        );
        assert!((merged.seconds - one.seconds).abs() < 1e-12);
        assert_eq!(one.calls, 100);
        assert!(
            (one.p50_seconds / 100e-6 - 1.0).abs() < 0.0625,
            "{}",
            one.p50_seconds
        );
        assert!(
            (one.p99_seconds / 50e-3 - 1.0).abs() < 0.0625,
            "{}",
            one.p99_seconds
        );
        assert!((one.mean_seconds - (98.0 * 100e-6 + 2.0 * 50e-3) / 100.0).abs() < 1e-9);
        assert_eq!(TimeSummary::sum([]).p50_seconds, 0.0);
    }
}
