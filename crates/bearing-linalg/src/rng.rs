//! A small deterministic random number generator: the same stream on every platform and
//! thread count, for the randomised starts of the eigen-solvers, the multigrid's test
//! vectors and the canonical problems.

/// xorshift64* generator.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed (any value; zero is mapped to a valid state).
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in `[-scale, scale)`.
    pub fn symmetric(&mut self, scale: f64) -> f64 {
        scale * (2.0 * self.uniform() - 1.0)
    }
    /// A `rows x cols` matrix with entries uniform in `[-1, 1)`.
    pub fn matrix(&mut self, rows: usize, cols: usize) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(rows, cols, |_, _| self.symmetric(1.0))
    }
    /// An integer uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
    /// A vector of `n` values uniform in `[-scale, scale)`.
    pub fn vec(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| self.symmetric(scale)).collect()
    }
}

/// SplitMix64's finaliser: a bijection of `u64` that mixes every input bit into every
/// output bit.
#[inline]
fn splitmix(z: u64) -> u64 {
    let z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    let z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A counter-based uniform draw in `[0, 1)`: a pure function of `seed` and `key`, so that
/// draws made on any thread, in any order, are the same. The hash is SplitMix64's
/// finaliser chained over the key, `h = mix(seed)`, then `h = mix(h ^ x)` for every `x` of
/// `key`; the draw is the top 53 bits of `h`.
pub fn keyed_uniform(seed: u64, key: &[u64]) -> f64 {
    let h = key.iter().fold(splitmix(seed), |h, &x| splitmix(h ^ x));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod keyed_tests {
    use super::keyed_uniform;

    #[test]
    fn keyed_draws_match_the_chain_computed_by_hand_and_are_uniform() {
        // mix(0) by hand: 0x9E3779B97F4A7C15 through the finaliser is SplitMix64's first
        // output from state 0, 0xE220A8397B1DCDAF (Vigna's published reference value)
        assert_eq!(
            keyed_uniform(0, &[]),
            (0xE220_A839_7B1D_CDAFu64 >> 11) as f64 / (1u64 << 53) as f64
        );
        // different keys give different draws, the same key the same one
        assert_eq!(keyed_uniform(7, &[1, 2, 3]), keyed_uniform(7, &[1, 2, 3]));
        assert_ne!(keyed_uniform(7, &[1, 2, 3]), keyed_uniform(7, &[1, 3, 2]));
        assert_ne!(keyed_uniform(7, &[1, 2, 3]), keyed_uniform(8, &[1, 2, 3]));
        // mean 1/2 and variance 1/12 over consecutive counters, within 5 standard errors
        let n = 200_000;
        let u: Vec<f64> = (0..n).map(|k| keyed_uniform(3, &[1, 5, 9, k])).collect();
        let mean = u.iter().sum::<f64>() / n as f64;
        let var = u.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(
            (mean - 0.5).abs() < 5.0 * (1.0 / 12.0 / n as f64).sqrt(),
            "{mean}"
        );
        assert!(
            (var - 1.0 / 12.0).abs() < 5.0 * (1.0 / 180.0 / n as f64).sqrt(),
            "{var}"
        );
    }
}
