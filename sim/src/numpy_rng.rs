//! numpy's legacy global generator (`np.random.seed`, `shuffle`, `uniform` of a
//! `RandomState`), as far as CALVIN's evaluation reset uses it (spec 6.5): CALVIN seeds it per
//! start state and draws the table slots' order and the blocks' yaws from it, so matching its
//! start states means matching these draws bit for bit. The Mersenne Twister itself is the
//! `rand_mt` crate; what is here is numpy's use of it (its seeding, its 53-bit doubles, its
//! bounded integers by masked rejection, its Fisher-Yates order).

use rand_mt::Mt;

/// numpy's `RandomState` after `np.random.seed(seed)` with a 32-bit integer seed.
#[derive(Debug, Clone)]
pub struct LegacyRandomState(Mt);

impl LegacyRandomState {
    /// `np.random.seed(seed)`: the reference MT19937 `init_genrand`.
    pub fn seed(seed: u32) -> Self {
        LegacyRandomState(Mt::new(seed))
    }

    /// The next raw 32-bit output.
    pub fn next_u32(&mut self) -> u32 {
        self.0.next_u32()
    }

    /// `random_sample()`: a double in [0, 1) from two outputs (27 + 26 bits).
    pub fn random_sample(&mut self) -> f64 {
        let a = f64::from(self.next_u32() >> 5);
        let b = f64::from(self.next_u32() >> 6);
        (a * 67_108_864.0 + b) / 9_007_199_254_740_992.0
    }

    /// `uniform(low, high)`: `low + (high - low) * random_sample()`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.random_sample()
    }

    /// An integer in `0..=max`, numpy's way: outputs masked to `max`'s bit width, redrawn
    /// while above `max`.
    pub fn interval(&mut self, max: u32) -> u32 {
        if max == 0 {
            return 0;
        }
        let mask = u32::MAX >> max.leading_zeros();
        loop {
            let v = self.next_u32() & mask;
            if v <= max {
                return v;
            }
        }
    }

    /// `shuffle(x)` of a sequence: from the last element down, swap each with one at or
    /// before it.
    pub fn shuffle<T>(&mut self, x: &mut [T]) {
        for i in (1..x.len()).rev() {
            let j = self.interval(i as u32) as usize;
            x.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The expected values were printed by numpy 2.x's legacy `np.random` (the same stream
    // numpy has kept for its `RandomState` since 1.x).
    #[test]
    fn draws_match_numpys_legacy_generator() {
        let mut r = LegacyRandomState::seed(0);
        assert_eq!(r.random_sample(), 0.548_813_503_927_324_8);
        let mut r = LegacyRandomState::seed(0);
        let mut x: Vec<u32> = (0..10).collect();
        r.shuffle(&mut x);
        assert_eq!(x, [2, 8, 4, 9, 1, 6, 7, 3, 0, 5]);
    }

    #[test]
    fn intervals_stay_in_range() {
        let mut r = LegacyRandomState::seed(7);
        for max in [0u32, 1, 2, 5, 255, 256, u32::MAX] {
            for _ in 0..50 {
                assert!(r.interval(max) <= max);
            }
        }
    }
}
