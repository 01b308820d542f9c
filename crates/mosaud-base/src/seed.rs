//! Seeding: one master seed per run, independent named streams derived from it.
//!
//! Torch's generator and every environment RNG get different derived seeds, so e.g. the
//! evaluation env's noise never depends on how many network samples were drawn. Seeding
//! torch itself is `mosaud_core::torch_setup::seed_torch`.

/// SplitMix64 step: a fast, well-mixed bijection used to derive seeds.
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Seed of the stream `name` (e.g. `"torch"`, `"env/train"`, `"env/eval"`) under `master`.
/// Stable across platforms and releases: FNV-1a of the name, mixed with the master seed.
pub fn derive_seed(master: u64, name: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    splitmix64(master ^ splitmix64(h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_seeds_are_distinct_and_stable() {
        let a = derive_seed(1, "torch");
        let b = derive_seed(1, "env/train");
        let c = derive_seed(2, "torch");
        assert!(a != b && a != c && b != c);
        assert_eq!(a, derive_seed(1, "torch"));
    }
}
