//! BC6H decoding: a block's absolute and unquantized endpoints and texel weights, the D3D
//! unquantize, interpolate and finish steps, and whole blocks and images to half-float bits.

use super::block::{Bc6hBlock, Endpoints, Signedness, TexelWeight, mask, sign_extend};
use super::modes::{WEIGHTS3, WEIGHTS4, partition_region};
use crate::error::{Error, ErrorKind, Result};

impl Bc6hBlock {
    /// The absolute endpoints at the mode's precision, `[region][end][channel]`: deltas undone,
    /// sign-extended for signed blocks. Region 1 is all zero for one-region modes.
    pub fn endpoints(&self, signedness: Signedness) -> Endpoints {
        let mode = self.mode;
        let signed = signedness.signed();
        let p = mode.precision();
        let mut e = [[0i32; 3]; 4];
        for c in 0..3 {
            let mut w = i32::from(self.stored[0][c]);
            if signed {
                w = sign_extend(w, p);
            }
            e[0][c] = w;
            for (f, ef) in e.iter_mut().enumerate().take(2 * mode.regions()).skip(1) {
                let mut d = i32::from(self.stored[f][c]);
                if mode.transformed() || signed {
                    d = sign_extend(d, mode.delta_bits()[c]);
                }
                if mode.transformed() {
                    d = (d + w) & mask(p);
                    if signed {
                        d = sign_extend(d, p);
                    }
                }
                ef[c] = d;
            }
        }
        [[e[0], e[1]], [e[2], e[3]]]
    }

    /// The endpoints after [`unquantize`], `[region][end][channel]`: the 17-bit-range integers
    /// that [`interpolate`] blends.
    pub fn unquantized_endpoints(&self, signedness: Signedness) -> Endpoints {
        let p = self.mode.precision();
        let mut e = self.endpoints(signedness);
        for v in e.iter_mut().flatten().flatten() {
            *v = unquantize(*v, p, signedness);
        }
        e
    }

    /// Per texel, the region and weight with which it blends that region's unquantized endpoints.
    pub fn texel_weights(&self) -> [TexelWeight; 16] {
        let two = self.mode.regions() == 2;
        std::array::from_fn(|t| {
            let index = self.indices[t];
            let (region, weight) = if two {
                (
                    partition_region(self.partition, t),
                    WEIGHTS3[index as usize & 7],
                )
            } else {
                (0, WEIGHTS4[index as usize & 15])
            };
            TexelWeight {
                region: region as u8,
                index,
                weight: weight as u8,
            }
        })
    }

    /// Decodes to 16 texels (row-major) of half-float bits.
    pub fn decode(&self, signedness: Signedness) -> [[u16; 3]; 16] {
        let e = self.unquantized_endpoints(signedness);
        let tw = self.texel_weights();
        std::array::from_fn(|t| {
            let TexelWeight { region, weight, .. } = tw[t];
            let [a, b] = e[region as usize];
            std::array::from_fn(|c| {
                finish_unquantize(interpolate(a[c], b[c], i32::from(weight)), signedness)
            })
        })
    }
}

/// The D3D unquantize step: an endpoint `q` of `bits` precision to the 16-bit (unsigned) or
/// signed 16-bit interpolation domain.
pub const fn unquantize(q: i32, bits: u32, signedness: Signedness) -> i32 {
    match signedness {
        Signedness::Unsigned => {
            if bits >= 15 || q == 0 {
                q
            } else if q == mask(bits) {
                0xFFFF
            } else {
                ((q << 16) + 0x8000) >> bits
            }
        }
        Signedness::Signed => {
            if bits >= 16 {
                return q;
            }
            let (negative, m) = if q < 0 { (true, -q) } else { (false, q) };
            let u = if m == 0 {
                0
            } else if m >= (1 << (bits - 1)) - 1 {
                0x7FFF
            } else {
                ((m << 15) + 0x4000) >> (bits - 1)
            };
            if negative { -u } else { u }
        }
    }
}

/// The D3D interpolation of two unquantized endpoints with a weight out of 64.
pub const fn interpolate(a: i32, b: i32, weight: i32) -> i32 {
    (a * (64 - weight) + b * weight + 32) >> 6
}

/// The final scaling to half-float bits: `* 31 / 64` (unsigned) or `* 31 / 32` on the magnitude
/// with the sign moved to bit 15 (signed).
pub const fn finish_unquantize(v: i32, signedness: Signedness) -> u16 {
    match signedness {
        Signedness::Unsigned => ((v * 31) >> 6) as u16,
        Signedness::Signed => {
            // The magnitude is scaled first; a negative value whose magnitude rounds to 0 gives
            // +0 (0x0000), not -0, as in the specification.
            let m = ((v.abs() * 31) >> 5) as u16;
            if v < 0 && m != 0 { 0x8000 | m } else { m }
        }
    }
}

/// Decodes one block to 16 texels of half bits; reserved modes decode to zero, as in D3D.
pub fn decode_block(bytes: &[u8; 16], signedness: Signedness) -> [[u16; 3]; 16] {
    match Bc6hBlock::parse(bytes) {
        Ok(block) => block.decode(signedness),
        Err(_) => [[0; 3]; 16],
    }
}

/// Decodes a row-major grid of blocks covering `width x height` texels (partial edge blocks are
/// cropped) to row-major half bits.
pub fn decode_image(
    blocks: &[u8],
    width: usize,
    height: usize,
    signedness: Signedness,
) -> Result<Vec<[u16; 3]>> {
    let (bw, bh) = (width.div_ceil(4), height.div_ceil(4));
    if blocks.len() != bw * bh * 16 {
        return Err(Error::new(
            ErrorKind::BlockBuffer,
            format!(
                "{} bytes of BC6H blocks for a {width}x{height} image, which needs {bw}x{bh} \
                 blocks = {} bytes",
                blocks.len(),
                bw * bh * 16
            ),
        ));
    }
    let mut out = vec![[0u16; 3]; width * height];
    for (i, chunk) in blocks.chunks_exact(16).enumerate() {
        let (bx, by) = (i % bw, i / bw);
        let texels = decode_block(chunk.try_into().expect("chunks of 16"), signedness);
        for (t, texel) in texels.iter().enumerate() {
            let (x, y) = (bx * 4 + t % 4, by * 4 + t / 4);
            if x < width && y < height {
                out[y * width + x] = *texel;
            }
        }
    }
    Ok(out)
}
