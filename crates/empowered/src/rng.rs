//! Deterministic random streams.
//!
//! Every random number in `empowered` comes from a ChaCha8 stream derived from the
//! experiment seed and a tuple of indices (iteration, sample, ...). Streams are
//! independent of thread scheduling, so results are bit-identical for any thread count.

use rand::SeedableRng;

pub use rand::rngs::ChaCha8Rng;

/// One step of SplitMix64, a well-mixed 64-bit hash used to combine seeds and indices.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Derives a 64-bit seed from a base seed and a path of indices.
///
/// ```
/// use empowered::rng::derive_seed;
/// assert_eq!(derive_seed(7, &[1, 2]), derive_seed(7, &[1, 2]));
/// assert_ne!(derive_seed(7, &[1, 2]), derive_seed(7, &[2, 1]));
/// ```
pub fn derive_seed(seed: u64, path: &[u64]) -> u64 {
    let mut h = splitmix64(seed);
    for &p in path {
        h = splitmix64(h ^ splitmix64(p.wrapping_add(0x632B_E59B_D9B4_E019)));
    }
    h
}

/// A ChaCha8 generator for the stream `(seed, path...)`.
///
/// ```
/// use empowered::rng::stream;
/// use rand::RngExt;
/// let a: f64 = stream(1, &[0, 3]).random();
/// let b: f64 = stream(1, &[0, 3]).random();
/// assert_eq!(a, b);
/// ```
pub fn stream(seed: u64, path: &[u64]) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(derive_seed(seed, path))
}

/// Domain tags keep the streams of different consumers apart.
pub mod domain {
    /// Parameter samples drawn by `ask`.
    pub const ASK: u64 = 1;
    /// Random choices inside `tell` (RBF centres, ...).
    pub const TELL: u64 = 2;
    /// Rollout noise inside a task.
    pub const ROLLOUT: u64 = 3;
    /// Skill choices of a higher-level policy (`selector`).
    pub const SELECT: u64 = 4;
}
