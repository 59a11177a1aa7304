//! Stable seed derivation: the same (config seed, plan id, agent index) gives the same sample
//! seed on every machine, run and worker count (no std hasher, whose output is not promised
//! to stay the same across Rust releases).

/// SplitMix64 finaliser: a bijective 64-bit mixer.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a over bytes, then mixed.
pub fn hash_str(s: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in s.as_bytes() {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    mix64(h)
}

/// The seed of one sample.
pub fn sample_seed(config_seed: u64, plan_id: &str, agent: usize) -> u64 {
    mix64(mix64(config_seed) ^ hash_str(plan_id) ^ mix64(agent as u64).rotate_left(17))
}

/// Independent sub-streams of one sample seed (simulator, policy, augmentation A, B, …).
pub fn sub_seed(seed: u64, stream: u64) -> u64 {
    mix64(seed ^ mix64(stream.wrapping_add(0x5EED)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_stable_and_distinct() {
        // Pinned values: changing the derivation would silently change every dataset.
        assert_eq!(hash_str(""), mix64(0xcbf2_9ce4_8422_2325));
        let s = sample_seed(1, "0004d52d1aeeb8ae6de39d6bd993e992", 0);
        assert_eq!(s, sample_seed(1, "0004d52d1aeeb8ae6de39d6bd993e992", 0));
        assert_ne!(s, sample_seed(2, "0004d52d1aeeb8ae6de39d6bd993e992", 0));
        assert_ne!(s, sample_seed(1, "0004d52d1aeeb8ae6de39d6bd993e993", 0));
        assert_ne!(s, sample_seed(1, "0004d52d1aeeb8ae6de39d6bd993e992", 1));
        assert_ne!(sub_seed(s, 0), sub_seed(s, 1));
        assert_eq!(mix64(0), 0xE220_A839_7B1D_CDAF);
    }
}
