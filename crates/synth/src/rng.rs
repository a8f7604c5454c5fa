//! Seeded random draws: one `ChaCha` stream per purpose, so that adding a draw to one
//! purpose (noise, say) does not change what another (the anatomy) gets.

use phalanx_core::math::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The generator for one purpose of one seed.
pub(crate) fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The draws the simulator makes.
pub(crate) trait Draw {
    /// Uniform in `[lo, hi)` (or `lo` when the range is empty).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64;
    /// A standard normal deviate.
    fn normal(&mut self) -> f64;
    /// `+1` or `−1` with equal odds.
    fn sign(&mut self) -> f64;
    /// A direction uniform on the sphere.
    fn unit_vector(&mut self) -> Vector3;
}

impl<R: Rng> Draw for R {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.random::<f64>()
    }

    fn normal(&mut self) -> f64 {
        self.sample(StandardNormal)
    }

    fn sign(&mut self) -> f64 {
        if self.random::<bool>() { 1.0 } else { -1.0 }
    }

    fn unit_vector(&mut self) -> Vector3 {
        loop {
            let v = Vector3::new(self.normal(), self.normal(), self.normal());
            let n = v.norm();
            if n > 1e-6 {
                return v / n;
            }
        }
    }
}
