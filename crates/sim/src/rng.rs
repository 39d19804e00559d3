//! A named, portable random stream for initial states: ChaCha8 seeded from a `u64`, with our
//! own uniform and normal draws so a seed means the same episode in every pbrl version.

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

#[derive(Debug, Clone)]
pub struct SimRng {
    inner: ChaCha8Rng,
}

/// Everything that positions a [`SimRng`]: enough to continue the exact stream after a restart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RngState {
    pub seed: [u8; 32],
    pub stream: u64,
    pub word_pos: u128,
}

impl SimRng {
    pub fn state(&self) -> RngState {
        RngState {
            seed: self.inner.get_seed(),
            stream: self.inner.get_stream(),
            word_pos: self.inner.get_word_pos(),
        }
    }

    pub fn from_state(state: &RngState) -> Self {
        let mut inner = ChaCha8Rng::from_seed(state.seed);
        inner.set_stream(state.stream);
        inner.set_word_pos(state.word_pos);
        SimRng { inner }
    }

    /// An independent stream for another consumer, derived from a seed and a name, so adding a
    /// consumer never shifts the draws of the others.
    pub fn derived(seed: u64, name: &str) -> Self {
        // FNV-1a of the name, mixed into the ChaCha stream id.
        let stream = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
        });
        let mut inner = ChaCha8Rng::seed_from_u64(seed);
        inner.set_stream(stream);
        SimRng { inner }
    }

    pub fn seed_from(seed: u64) -> Self {
        SimRng {
            inner: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Uniform in [0, 1), 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.inner.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [low, high).
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.unit()
    }

    /// Standard normal (Box-Muller; one draw per call, the pair's second value is discarded to
    /// keep the stream position simple to reason about).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.unit(); // (0, 1]
        let u2 = self.unit();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Seed of the `index`-th item of kind `kind` (training or evaluation episodes, a network's
/// initialisation): a splitmix64 hash, so they do not depend on how many random numbers anything
/// else drew.
pub fn episode_seed(seed: u64, kind: u64, index: u64) -> u64 {
    let mut z =
        seed ^ kind.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ index.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_round_trip_continues_the_stream() {
        let mut a = SimRng::derived(3, "replay");
        for _ in 0..17 {
            a.normal();
        }
        let mut b = SimRng::from_state(&a.state());
        let xs: Vec<f64> = (0..100).map(|_| a.unit()).collect();
        let ys: Vec<f64> = (0..100).map(|_| b.unit()).collect();
        assert_eq!(xs, ys);
        assert_ne!(
            SimRng::derived(3, "replay").unit(),
            SimRng::derived(3, "actions").unit()
        );
    }

    #[test]
    fn same_seed_same_stream_and_moments_are_right() {
        let mut a = SimRng::seed_from(7);
        let mut b = SimRng::seed_from(7);
        let xs: Vec<f64> = (0..20_000).map(|_| a.normal()).collect();
        let ys: Vec<f64> = (0..20_000).map(|_| b.normal()).collect();
        assert_eq!(xs, ys);
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
        let mut c = SimRng::seed_from(8);
        let u: Vec<f64> = (0..10_000).map(|_| c.uniform(-2.0, 3.0)).collect();
        assert!(u.iter().all(|&x| (-2.0..3.0).contains(&x)));
        let mean_u = u.iter().sum::<f64>() / u.len() as f64;
        assert!((mean_u - 0.5).abs() < 0.05, "uniform mean {mean_u}");
    }
}
