//! BC4 and BC5: one and two channels of 3-bit-indexed 8-bit endpoints; the direction map's format.
//!
//! # Definition
//!
//! A BC4 block is 8 bytes: endpoint `c0` (byte 0), endpoint `c1` (byte 1), then 16 texel indices
//! of 3 bits each, little-endian, row-major. A BC5 block is two BC4 blocks (red, then green).
//! Values are UNORM (`c / 255`) or SNORM (`max(c as i8, -127) / 127`). The palette is
//!
//! ```text
//! c0 > c1:  p = [c0, c1, (6c0 + c1)/7, (5c0 + 2c1)/7, (4c0 + 3c1)/7, (3c0 + 4c1)/7, (2c0 + 5c1)/7, (c0 + 6c1)/7]
//! else:     p = [c0, c1, (4c0 + c1)/5, (3c0 + 2c1)/5, (2c0 + 3c1)/5, (c0 + 4c1)/5, min, max]
//! ```
//!
//! evaluated in `f32` on the normalized endpoints, as the D3D specification and `bcdec` do
//! (`min` and `max` are 0 and 1 for UNORM, -1 and 1 for SNORM).
//!
//! # Why this representation?
//!
//! BC5 was the candidate for the direction map in two-channel octahedral form (see
//! [`crate::direction`]): each channel has its own endpoints and eight levels. The measurement in
//! `QUALITY.md` found BC7 more accurate, so BC5 stays as the measured alternative, with a decoder
//! checked against `bcdec_rs`.
//!
//! # References
//!
//! - Microsoft, "Block Compression (Direct3D 10)", BC4 and BC5 sections.
//! - Khronos Data Format Specification 1.3, section "BC4" and "BC5".

use crate::error::{Error, ErrorKind, Result};

/// One BC5 block: 16 bytes, a BC4 block for red (bytes 0..8) then one for green (bytes 8..16).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(transparent)]
pub struct RawBc5Block(pub [u8; 16]);

const _: () = assert!(size_of::<RawBc5Block>() == 16);

/// Whether BC4/BC5 endpoints are read as UNORM or SNORM bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Norm {
    /// `c / 255`, in `[0, 1]`.
    Unorm,
    /// `max(c as i8, -127) / 127`, in `[-1, 1]`.
    Snorm,
}

/// Decodes one 8-byte BC4 block to 16 values, row-major.
pub fn decode_bc4_block(bytes: &[u8; 8], norm: Norm) -> [f32; 16] {
    let (a0, a1, min) = match norm {
        Norm::Unorm => (
            f32::from(bytes[0]) / 255.0,
            f32::from(bytes[1]) / 255.0,
            0.0,
        ),
        Norm::Snorm => (
            (f32::from(bytes[0] as i8) / 127.0).max(-1.0),
            (f32::from(bytes[1] as i8) / 127.0).max(-1.0),
            -1.0,
        ),
    };
    let palette = if a0 > a1 {
        [
            a0,
            a1,
            (6.0 * a0 + a1) / 7.0,
            (5.0 * a0 + 2.0 * a1) / 7.0,
            (4.0 * a0 + 3.0 * a1) / 7.0,
            (3.0 * a0 + 4.0 * a1) / 7.0,
            (2.0 * a0 + 5.0 * a1) / 7.0,
            (a0 + 6.0 * a1) / 7.0,
        ]
    } else {
        [
            a0,
            a1,
            (4.0 * a0 + a1) / 5.0,
            (3.0 * a0 + 2.0 * a1) / 5.0,
            (2.0 * a0 + 3.0 * a1) / 5.0,
            (a0 + 4.0 * a1) / 5.0,
            min,
            1.0,
        ]
    };
    let bits = u64::from_le_bytes(*bytes) >> 16;
    std::array::from_fn(|t| palette[((bits >> (3 * t)) & 7) as usize])
}

/// Decodes one BC5 block to 16 (red, green) pairs, row-major.
pub fn decode_bc5_block(bytes: &[u8; 16], norm: Norm) -> [[f32; 2]; 16] {
    let (lo, hi) = bytes.split_at(8);
    let red = decode_bc4_block(lo.try_into().expect("8 bytes"), norm);
    let green = decode_bc4_block(hi.try_into().expect("8 bytes"), norm);
    std::array::from_fn(|t| [red[t], green[t]])
}

/// Decodes a row-major grid of BC5 blocks covering `width x height` texels (edge blocks
/// cropped) to row-major pairs.
pub fn decode_bc5_image(
    blocks: &[u8],
    width: usize,
    height: usize,
    norm: Norm,
) -> Result<Vec<[f32; 2]>> {
    let (bw, bh) = (width.div_ceil(4), height.div_ceil(4));
    if blocks.len() != bw * bh * 16 {
        return Err(Error::new(
            ErrorKind::BlockBuffer,
            format!(
                "{} bytes of BC5 blocks for a {width}x{height} image, which needs {bw}x{bh} \
                 blocks = {} bytes",
                blocks.len(),
                bw * bh * 16
            ),
        ));
    }
    let mut out = vec![[0f32; 2]; width * height];
    for (i, chunk) in blocks.chunks_exact(16).enumerate() {
        let (bx, by) = (i % bw, i / bw);
        let texels = decode_bc5_block(chunk.try_into().expect("chunks of 16"), norm);
        for (t, texel) in texels.iter().enumerate() {
            let (x, y) = (bx * 4 + t % 4, by * 4 + t / 4);
            if x < width && y < height {
                out[y * width + x] = *texel;
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Index 0 and 1 select the endpoints themselves, and in the six-level palette index 2 is
    /// (6 c0 + c1) / 7: for c0 = 255, c1 = 0 that is 6/7.
    #[test]
    fn palette_matches_the_definition() {
        // Indices: texel 0 -> 0, texel 1 -> 1, texel 2 -> 2, the rest 0.
        let idx: u64 = 0b010_001_000;
        let mut b = [0u8; 8];
        b[0] = 255;
        b[1] = 0;
        b[2..8].copy_from_slice(&idx.to_le_bytes()[..6]);
        let v = decode_bc4_block(&b, Norm::Unorm);
        assert_eq!(v[0], 1.0);
        assert_eq!(v[1], 0.0);
        assert_eq!(v[2], 6.0 / 7.0);
        assert_eq!(v[3], 1.0);
    }
}
