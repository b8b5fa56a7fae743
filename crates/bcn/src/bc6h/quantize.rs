//! BC6H quantization, the way back from decoding: [`Bc6hBlock::from_endpoints`] (absolute
//! endpoints into a mode, with the anchor rule and the delta transform), [`quantize`] (the nearest
//! inverse of [`unquantize`]) and [`unfinish`] (a target half back to the interpolation domain).

use super::block::{Bc6hBlock, Endpoints, FitPolicy, Signedness, mask, sign_extend};
use super::decode::unquantize;
use super::modes::{Mode, anchors, partition_region};
use crate::error::{Error, ErrorKind, Result};

impl Bc6hBlock {
    /// Builds a block from absolute endpoints at `mode`'s precision (`[region][end][channel]`,
    /// region 1 ignored for one-region modes) and texel indices.
    ///
    /// Applies the anchor rule (a region whose anchor index has its top bit set gets its two
    /// endpoints swapped and its indices inverted, which decodes identically because the weight
    /// tables are symmetric) and, in transformed modes, the delta transform. With
    /// [`FitPolicy::Nearest`], endpoints outside the mode's range and deltas that do not fit are
    /// clamped; with [`FitPolicy::Error`] they are errors.
    pub fn from_endpoints(
        mode: Mode,
        partition: u8,
        endpoints: &Endpoints,
        indices: &[u8; 16],
        signedness: Signedness,
        policy: FitPolicy,
    ) -> Result<Self> {
        let regions = mode.regions();
        if partition >= 32 || regions == 1 && partition != 0 {
            return Err(Error::new(
                ErrorKind::PartitionOutOfRange,
                format!(
                    "partition {partition} is invalid for BC6H mode {} (two-region modes take \
                     0..32, one-region modes 0)",
                    mode.number()
                ),
            ));
        }
        let ib = mode.index_bits();
        let max_index = (1u8 << ib) - 1;
        if let Some(t) = indices.iter().position(|&i| i > max_index) {
            return Err(Error::new(
                ErrorKind::IndexOutOfRange,
                format!(
                    "texel {t} has index {} but BC6H mode {} has {ib}-bit indices",
                    indices[t],
                    mode.number()
                ),
            ));
        }
        let p = mode.precision();
        let signed = signedness.signed();
        let (lo, hi) = if signed {
            (-(1 << (p - 1)), (1 << (p - 1)) - 1)
        } else {
            (0, mask(p))
        };
        let mut e = *endpoints;
        for (r, region) in e.iter_mut().enumerate().take(regions) {
            for (end, endpoint) in region.iter_mut().enumerate() {
                for (c, v) in endpoint.iter_mut().enumerate() {
                    if *v < lo || *v > hi {
                        if policy == FitPolicy::Error {
                            return Err(Error::new(
                                ErrorKind::EndpointOutOfRange,
                                format!(
                                    "region {r} endpoint {end} channel {} is {v} but BC6H mode \
                                     {} ({signedness:?}) stores {lo}..={hi}",
                                    ["R", "G", "B"][c],
                                    mode.number()
                                ),
                            ));
                        }
                        *v = (*v).clamp(lo, hi);
                    }
                }
            }
        }
        // Anchor rule.
        let mut indices = *indices;
        let anchor = anchors(mode, partition);
        for (r, &a) in anchor.iter().enumerate().take(regions) {
            if indices[a] > max_index >> 1 {
                e[r].swap(0, 1);
                for (t, index) in indices.iter_mut().enumerate() {
                    let region = if regions == 2 {
                        partition_region(partition, t)
                    } else {
                        0
                    };
                    if region == r {
                        *index = max_index - *index;
                    }
                }
            }
        }
        let flat = [e[0][0], e[0][1], e[1][0], e[1][1]];
        let mut stored = [[0u16; 3]; 4];
        for c in 0..3 {
            let w = flat[0][c];
            stored[0][c] = (w & mask(p)) as u16;
            let db = mode.delta_bits()[c];
            for f in 1..2 * regions {
                let target = flat[f][c];
                let value = if mode.transformed() {
                    // The decoder computes (w + sext(d)) mod 2^p, so any d congruent to the
                    // difference works; the unique candidate in the signed p-bit range is tried.
                    let wrapped = sign_extend((target - w) & mask(p), p);
                    let (dlo, dhi) = (-(1 << (db - 1)), (1 << (db - 1)) - 1);
                    if (dlo..=dhi).contains(&wrapped) {
                        wrapped
                    } else if policy == FitPolicy::Nearest {
                        (target - w).clamp(dlo, dhi)
                    } else {
                        return Err(Error::new(
                            ErrorKind::DeltaOutOfRange,
                            format!(
                                "field {} channel {} is {target}, {} from the base {w}, but BC6H \
                                 mode {} stores deltas in {dlo}..={dhi}; pick a mode with more \
                                 delta bits or use FitPolicy::Nearest",
                                ["w", "x", "y", "z"][f],
                                ["R", "G", "B"][c],
                                target - w,
                                mode.number()
                            ),
                        ));
                    }
                } else {
                    target
                };
                stored[f][c] = (value & mask(db)) as u16;
            }
        }
        let block = Self {
            mode,
            partition,
            stored,
            indices,
        };
        block.validate()?;
        Ok(block)
    }
}

/// The nearest inverse of [`unquantize`]: the `bits`-precision value whose unquantized value is
/// closest to `u`, clamped to the representable range. Ties (only at the signed extreme, where
/// `-2^(p-1)` and `-(2^(p-1) - 1)` both unquantize to `-0x7FFF`) go to the smaller magnitude.
pub fn quantize(u: i32, bits: u32, signedness: Signedness) -> i32 {
    let (lo, hi, guess) = match signedness {
        Signedness::Unsigned => (0, mask(bits), ((i64::from(u) << bits) >> 16) as i32),
        Signedness::Signed => (
            -(1 << (bits - 1)),
            (1 << (bits - 1)) - 1,
            ((i64::from(u) << (bits - 1)) >> 15) as i32,
        ),
    };
    let mut best = guess.clamp(lo, hi);
    let mut best_err = i64::MAX;
    for c in (guess - 2)..=(guess + 2) {
        let c = c.clamp(lo, hi);
        let err = (i64::from(unquantize(c, bits, signedness)) - i64::from(u)).abs();
        if err < best_err || err == best_err && c.abs() < best.abs() {
            best = c;
            best_err = err;
        }
    }
    best
}

/// The smallest interpolated value that [`finish_unquantize`](super::finish_unquantize) maps to
/// the half `bits`; the way from a target half value back to the interpolation domain.
pub const fn unfinish(half_bits: u16, signedness: Signedness) -> i32 {
    match signedness {
        Signedness::Unsigned => (half_bits as i32 * 64 + 30) / 31,
        Signedness::Signed => {
            let m = (half_bits & 0x7FFF) as i32;
            let u = (m * 32 + 30) / 31;
            if half_bits & 0x8000 != 0 { -u } else { u }
        }
    }
}
