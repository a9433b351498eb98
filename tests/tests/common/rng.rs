//! The tests' random numbers: rand's `XorShiftRng` (its stream is fixed
//! for a seed, whatever the rand version), seeded per test, with the draws
//! the tests take.

use rand::{RngExt, SeedableRng};
use rand_xorshift::XorShiftRng;

/// A seeded generator.
pub struct Rng(XorShiftRng);

#[allow(dead_code)]
impl Rng {
    /// The generator of `seed`.
    pub fn new(seed: u64) -> Self {
        Rng(XorShiftRng::seed_from_u64(seed))
    }

    /// Uniform in [lo, hi) (`lo` if the two are equal).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.random::<f64>()
    }

    /// Uniform in 0..n.
    pub fn below(&mut self, n: usize) -> usize {
        self.0.random_range(0..n)
    }

    /// Uniform in [-1, 1).
    pub fn next(&mut self) -> f64 {
        self.uniform(-1.0, 1.0)
    }

    /// `K` values uniform in [-scale, scale).
    pub fn array<const K: usize>(&mut self, scale: f64) -> [f64; K] {
        core::array::from_fn(|_| scale * self.next())
    }
}
