//! Deterministic seeds.
//!
//! Every random thing in purkinje draws from a [`ChaCha8Rng`] seeded explicitly (a portable
//! generator: `StdRng` is not reproducible across versions). Sub-streams derive their seed
//! from a master seed, a label and an index with [`derive_seed`], so adding a module, a run
//! or a condition never changes the numbers drawn by the existing ones, and results are the
//! same whatever the thread count.

use rand::SeedableRng;
pub use rand_chacha::ChaCha8Rng;

/// SplitMix64 finaliser: a bijective 64-bit mixer.
const fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a hash of a label (stable across platforms and versions).
const fn fnv1a(label: &str) -> u64 {
    let bytes = label.as_bytes();
    let mut h: u64 = 0xCBF2_9CE4_8422_2325;
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
        i += 1;
    }
    h
}

/// The seed of sub-stream `index` of stream `label` under `master`.
///
/// `derive_seed(s, "reservoir.module", k)` is the seed of reservoir module k; it depends on
/// nothing but these three values.
pub fn derive_seed(master: u64, label: &str, index: u64) -> u64 {
    mix64(mix64(master ^ fnv1a(label)).wrapping_add(mix64(index.wrapping_add(0x5851_F42D))))
}

/// A ChaCha8 generator seeded with `seed`.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A ChaCha8 generator for sub-stream `index` of `label` under `master`.
pub fn rng_for(master: u64, label: &str, index: u64) -> ChaCha8Rng {
    rng(derive_seed(master, label, index))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt as _;

    #[test]
    fn derived_seeds_differ_by_label_and_index() {
        let a = derive_seed(1, "a", 0);
        assert_ne!(a, derive_seed(1, "a", 1));
        assert_ne!(a, derive_seed(1, "b", 0));
        assert_ne!(a, derive_seed(2, "a", 0));
        assert_eq!(a, derive_seed(1, "a", 0));
    }

    #[test]
    fn rng_is_reproducible() {
        let x: f64 = rng(7).random();
        let y: f64 = rng(7).random();
        assert_eq!(x.to_bits(), y.to_bits());
    }
}
