//! Seeded noise for tests: `rand_chacha`'s ChaCha8, whose stream a seed fixes on
//! every platform and release, so a test sees the same numbers everywhere.

use phalanx_core::math::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Uniform noise from a seeded generator.
#[derive(Debug, Clone)]
pub struct Noise(ChaCha8Rng);

impl Noise {
    /// The noise of `seed`.
    pub fn new(seed: u64) -> Self {
        Self(ChaCha8Rng::seed_from_u64(seed))
    }

    /// A value uniform in [−a, a] (`a` ≥ 0; 0 gives 0).
    pub fn uniform(&mut self, a: f64) -> f64 {
        self.0.random_range(-1.0..=1.0) * a
    }

    /// A vector of three independent [`Noise::uniform`] coordinates.
    pub fn vec(&mut self, a: f64) -> Vector3 {
        Vector3::new(self.uniform(a), self.uniform(a), self.uniform(a))
    }

    /// The generator itself, for any other distribution.
    pub fn rng(&mut self) -> &mut ChaCha8Rng {
        &mut self.0
    }
}
