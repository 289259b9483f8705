//! Integer hashing for decorrelating sample streams.

/// A 32-bit avalanche hash ("lowbias32", Chris Wellons' hash prospector): every input bit
/// affects every output bit, which is what per-pixel scrambling seeds need.
#[inline]
pub fn hash_u32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x21f0_aaad);
    x ^= x >> 15;
    x = x.wrapping_mul(0x735a_2d97);
    x ^= x >> 15;
    x
}

/// Hashes a sequence of words into one seed.
#[inline]
pub fn hash_words(words: &[u32]) -> u32 {
    let mut h = 0x9e37_79b9u32;
    for &w in words {
        h = hash_u32(
            h ^ w
                .wrapping_add(0x7f4a_7c15)
                .wrapping_add(h << 6)
                .wrapping_add(h >> 2),
        );
    }
    h
}
