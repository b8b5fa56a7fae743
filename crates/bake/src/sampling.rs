//! Random sequences and the sampling routines of the integrator.
//!
//! # Random numbers
//!
//! Every random number of a texel is a pure function of
//! `(seed, page, texel, sample, dimension)`, so a texel's estimate does not depend on which
//! thread bakes it, in which order, or how the page is split:
//!
//! ```text
//! gather point of sample n:  (sobol_0(n) xor s1, sobol_1(n) xor s2) / 2^32
//!                            sobol_0(n) = bit-reversed n (van der Corput)
//!                            sobol_1(n) = n through the Pascal matrix mod 2 (Sobol' dim 2)
//!                            (s1, s2)   = hash(seed, page, texel, dimension 0 / 1)
//! every other dimension d:   hash(seed, page, texel, n, d) / 2^24 (high 24 bits)
//! ```
//!
//! The gather direction (the dimension pair that matters most for the texel's SH) follows the
//! first two dimensions of Sobol', a (0, 2)-sequence: every aligned block of `2^k` samples is
//! a (0, k, 2)-net, so each round of 16 samples stratifies the hemisphere in every 1D and 2D
//! elementary interval. A random digit scramble (XOR) per texel decorrelates texels and keeps
//! the net property exactly. (An earlier version used Roberts' R2 sequence; its first
//! coordinate steps by 0.7549 ~ 3/4, which clusters 16 points into four groups in cos(theta)
//! and left a 10% error in L1 at 16 samples.) The deeper path dimensions
//! (bounce directions, light choices, Russian roulette) are hashed independently per sample:
//! they see much less structure than the first bounce, and independence keeps the adaptive
//! sampler's batch-means error estimate honest.
//!
//! # Sampling routines
//!
//! The maps from random numbers to directions and points (uniform and cosine hemisphere, cone,
//! triangle, the power heuristic, CDF inversion) are the `sampling` crate's, in the integrator's
//! `f32` (`sampling::single`), re-exported here: one home for the sampling routines of the bake and
//! of `occlusion` (`sampling::double`).
//!
//! # Why uniform hemisphere sampling for the gather?
//!
//! The texel stores the SH coefficients of incoming radiance, `c_k = integral L(w) Y_k(w) dw`,
//! estimated by `L Y_k / pdf`. Cosine sampling would weight each sample by `pi / cos(theta)`,
//! unbounded at the horizon, and the coefficients with no cosine factor in their integrand
//! (L0, and every L1/L2 basis function that does not vanish at the horizon) would get an
//! estimator of infinite variance. Uniform sampling has the bounded weight `2 pi`: every
//! coefficient's estimator has finite variance, and L0 of a uniform sky is exact per sample.
//! Cosine sampling is used where it is the right importance function: the diffuse bounces.
//!
//! References: I. M. Sobol', "On the distribution of points in a cube" (1967); A. Kollig,
//! A. Keller, "Efficient Multidimensional Sampling" (2002) (digit scrambling);
//! M. Pharr, W. Jakob, G. Humphreys, *Physically Based Rendering*, 4th ed., ch. 8 and A.5;
//! T. Duff et al., "Building an Orthonormal Basis, Revisited", JCGT 6(1), 2017.

pub use ::sampling::single::*;

use glam::Vec2;

/// Stafford's mix13 finalizer of splitmix64: a bijective 64-bit mix.
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Hash of a list of keys (chained mixes with the splitmix64 increment).
pub fn hash(keys: &[u64]) -> u64 {
    let mut h = 0x6a09_e667_f3bc_c908u64;
    for &k in keys {
        h = mix64(h ^ k.wrapping_add(0x9e37_79b9_7f4a_7c15));
    }
    h
}

/// A uniform number in `[0, 1)` from the high 24 bits of a hash.
pub fn unit_float(h: u64) -> f32 {
    (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}

/// The random stream of one texel: see the module docs.
#[derive(Debug, Clone, Copy)]
pub struct TexelSequence {
    key: u64,
    scramble: [u32; 2],
}

/// Dimension 2 of Sobol' (`n` through the upper-triangular Pascal matrix mod 2), as 32 bits.
pub fn sobol_dim1(mut n: u32) -> u32 {
    let (mut x, mut v) = (0u32, 1u32 << 31);
    while n != 0 {
        if n & 1 != 0 {
            x ^= v;
        }
        n >>= 1;
        v ^= v >> 1;
    }
    x
}

impl TexelSequence {
    /// The stream of texel `texel` of page `page` under `seed`.
    pub fn new(seed: u64, page: u32, texel: u32) -> Self {
        let key = hash(&[seed, page as u64, texel as u64]);
        let scramble = [0u64, 1].map(|d| (hash(&[key, u64::MAX, d]) >> 32) as u32);
        TexelSequence { key, scramble }
    }

    /// The gather point of sample `n`: scrambled Sobol' (0, 2)-sequence.
    pub fn gather(&self, n: u32) -> Vec2 {
        let f =
            |bits: u32| ((bits >> 8) as f32 * (1.0 / (1u32 << 24) as f32)).min(ONE_MINUS_EPSILON);
        Vec2::new(
            f(n.reverse_bits() ^ self.scramble[0]),
            f(sobol_dim1(n) ^ self.scramble[1]),
        )
    }

    /// Dimension `dim` of sample `n`, in `[0, 1)`.
    pub fn get(&self, n: u32, dim: u32) -> f32 {
        unit_float(hash(&[self.key, n as u64, dim as u64]))
    }

    /// Two dimensions `dim`, `dim + 1` of sample `n`.
    pub fn get2(&self, n: u32, dim: u32) -> Vec2 {
        Vec2::new(self.get(n, dim), self.get(n, dim + 1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gather points form (0, k, 2)-nets: each aligned block of 16 puts exactly one point
    /// in every cell of a 4 x 4 grid and of a 16 x 1 and 1 x 16 grid; the first 64 exactly one
    /// in every cell of 8 x 8. (Scrambling by XOR keeps this exactly.)
    #[test]
    fn gather_points_are_well_spread() {
        let seq = TexelSequence::new(7, 1, 42);
        let mut cells = [0u32; 64];
        for n in 0..64 {
            let p = seq.gather(n);
            assert!((0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y));
            cells[(p.y * 8.0) as usize * 8 + (p.x * 8.0) as usize] += 1;
        }
        assert!(cells.iter().all(|&c| c == 1), "{cells:?}");
        for round in 0..4 {
            let (mut sq, mut cols, mut rows) = ([0u32; 16], [0u32; 16], [0u32; 16]);
            for n in 16 * round..16 * (round + 1) {
                let p = seq.gather(n);
                sq[(p.y * 4.0) as usize * 4 + (p.x * 4.0) as usize] += 1;
                cols[(p.x * 16.0) as usize] += 1;
                rows[(p.y * 16.0) as usize] += 1;
            }
            assert!(
                sq.iter().chain(&cols).chain(&rows).all(|&c| c == 1),
                "round {round}"
            );
        }
        // Pure function of the key: the same stream twice.
        assert_eq!(seq.get(5, 9), TexelSequence::new(7, 1, 42).get(5, 9));
        assert_ne!(seq.get(5, 9), TexelSequence::new(7, 1, 43).get(5, 9));
    }
}
