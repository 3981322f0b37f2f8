//! The episode's random streams. Everything random comes from one u64 seed through
//! ChaCha8 (portable: the same numbers on every platform and run), split into
//! independent streams so that, e.g., changing the noise level never changes the
//! scenario draw.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Stream numbers of [`stream`].
pub const STREAM_SCENARIO: u64 = 0;
pub const STREAM_NN: u64 = 1;
pub const STREAM_NOISE: u64 = 2;

/// The ChaCha8 generator for `seed` on stream `k`.
pub fn stream(seed: u64, k: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(k);
    r
}

/// U[lo, hi) from the top 53 bits of one u64: stable across rand versions.
#[inline]
pub fn uniform<R: Rng + ?Sized>(rng: &mut R, lo: f64, hi: f64) -> f64 {
    let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    lo + (hi - lo) * u
}

/// A standard normal draw: rand_distr's ziggurat (a few ns; `ln`/`exp` only in the
/// rare tail), deterministic for a given stream. It draws sensor noise every physics
/// step, so it is on the hot path of every noisy scenario.
#[inline]
pub fn normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    use rand_distr::Distribution;
    rand_distr::StandardNormal.sample(rng)
}

/// An index in 0..n.
#[inline]
pub fn index<R: Rng + ?Sized>(rng: &mut R, n: usize) -> usize {
    ((uniform(rng, 0.0, 1.0) * n as f64) as usize).min(n - 1)
}
