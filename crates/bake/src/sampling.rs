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
//! The maps from random numbers to directions and points (uniform, cosine and mixture
//! hemisphere, cone, triangle, the power heuristic, CDF inversion) are the `sampling` crate's,
//! in the integrator's `f32` (`sampling::single`), re-exported here: one home for the sampling
//! routines of the bake and of `occlusion` (`sampling::double`).
//!
//! # The gather's directions: a defensive mixture of cosine and uniform
//!
//! The texel stores the SH coefficients of incoming radiance, `c_k = integral L(w) Y_k(w) dw`,
//! and `E_N = integral L(w) max(N . w, 0) dw`, both estimated from the same directions `w_i`
//! of density `p`: `L Y_k / p` and `L cos / p`. Cosine sampling (`p = cos(theta) / pi`) is the
//! ideal importance function of `E_N` (no variance under uniform radiance) but weights the SH's
//! samples by `pi / cos(theta)`, unbounded at the horizon: L0, and every L1/L2 basis function
//! that does not vanish at the horizon, would get an estimator of infinite variance. Uniform
//! sampling (`p = 1 / 2 pi`) bounds the weight at `2 pi` and makes L0 of a uniform sky exact per
//! sample, but spends half its samples where `cos(theta) < 1/2`, which is where `E_N` (and the
//! adaptive stop, and the pair anchored to it) gets least.
//!
//! So the gather draws from the defensive mixture (Hesterberg 1995)
//!
//! ```text
//! p(w) = (1 - a) / (2 pi) + a cos(theta) / pi,      a = integrator::GATHER_COSINE_WEIGHT = 1/2
//! ```
//!
//! whose weight `1 / p <= 2 pi / (1 - a) = 4 pi` keeps every coefficient's variance finite.
//! Under uniform radiance the relative variance per sample of `E_N` is
//! `4 integral_0^1 z^2 / (1 - a + 2 a z) dz - 1 = ln 3 - 1 = 0.099` against uniform sampling's
//! `1/3` (3.4 times less), and L0's rises from 0 to the same `0.099`. The mixture is one
//! monotone map of the gather point ([`sample_mixture_hemisphere`]), so the Sobol' net's
//! stratification carries over. Cosine sampling alone is used where it is the right
//! importance function: the diffuse bounces.
//!
//! References: I. M. Sobol', "On the distribution of points in a cube" (1967); T. Hesterberg,
//! "Weighted average importance sampling and defensive mixture distributions" (1995); A. Kollig,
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
    /// Digit scrambles of the gather's two dimensions, then of the footprint's.
    scramble: [u32; 4],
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
        let scramble = [0u64, 1, 2, 3].map(|d| (hash(&[key, u64::MAX, d]) >> 32) as u32);
        TexelSequence { key, scramble }
    }

    /// The gather point of sample `n`: scrambled Sobol' (0, 2)-sequence.
    pub fn gather(&self, n: u32) -> Vec2 {
        Vec2::new(
            Self::unit(n.reverse_bits() ^ self.scramble[0]),
            Self::unit(sobol_dim1(n) ^ self.scramble[1]),
        )
    }

    /// Point `m` of the footprint's sequence in the texel's unit square: the same (0, 2)-sequence
    /// as [`TexelSequence::gather`] under scrambles of its own. Sample `n` takes point
    /// `m = permutation(n)` of [`TexelSequence::round_permutation`], so the two nets are paired at
    /// random within each round (with `m = n` the two would be one XOR apart: the start point a
    /// function of the direction).
    pub fn jitter(&self, m: u32) -> Vec2 {
        Vec2::new(
            Self::unit(m.reverse_bits() ^ self.scramble[2]),
            Self::unit(sobol_dim1(m) ^ self.scramble[3]),
        )
    }

    /// A uniform random permutation of the 16 samples of round `round` (Fisher-Yates on hashed
    /// numbers): sample `16 round + i` takes footprint point `16 round + p[i]`.
    pub fn round_permutation(&self, round: u32) -> [u8; 16] {
        let mut p: [u8; 16] = std::array::from_fn(|i| i as u8);
        for i in (1..16usize).rev() {
            let h = hash(&[self.key, u64::MAX - 1, round as u64, i as u64]);
            p.swap(i, ((h >> 32) % (i as u64 + 1)) as usize);
        }
        p
    }

    /// 32 bits of a net coordinate as a float in `[0, 1)` (the high 24).
    fn unit(bits: u32) -> f32 {
        ((bits >> 8) as f32 * (1.0 / (1u32 << 24) as f32)).min(ONE_MINUS_EPSILON)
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
