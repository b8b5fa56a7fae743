//! Helpers shared by the integration tests.
#![allow(dead_code)]

/// Deterministic pseudo-random bytes (SplitMix64): incompressible test data without a `rand`
/// dependency; only test inputs come from it.
pub fn noise(len: usize, seed: u64) -> Vec<u8> {
    let mut state = seed;
    let mut out = Vec::with_capacity(len + 8);
    while out.len() < len {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        out.extend_from_slice(&(z ^ (z >> 31)).to_le_bytes());
    }
    out.truncate(len);
    out
}

/// Smooth f32 "lightmap" bytes: compressible like real bake output.
pub fn smooth_floats(count: usize) -> Vec<u8> {
    (0..count)
        .flat_map(|i| (1.0 + (i as f32 * 0.001).sin()).to_le_bytes())
        .collect()
}
