//! BC6H: parse, pack, decode and re-quantize 16-byte HDR blocks.
//!
//! # Definition
//!
//! A BC6H block codes a 4x4 tile of RGB half floats in 128 bits, read as one little-endian bit
//! stream (bit `i` of the stream is bit `i % 8` of byte `i / 8`). The stream starts with the mode
//! bits, then the endpoint bits in a mode-specific interleaved order, then (two-region modes) the
//! 5-bit partition number, then the texel indices in row-major texel order.
//!
//! ```text
//! mode  bits (LSB first)  regions  precision  delta bits R,G,B  transformed  header  index bits
//!  1    00                 2        10         5,5,5             yes          82      46 (3 per texel)
//!  2    01                 2         7         6,6,6             yes          82      46
//!  3    00010              2        11         5,4,4             yes          82      46
//!  4    00110              2        11         4,5,4             yes          82      46
//!  5    01010              2        11         4,4,5             yes          82      46
//!  6    01110              2         9         5,5,5             yes          82      46
//!  7    10010              2         8         6,5,5             yes          82      46
//!  8    10110              2         8         5,6,5             yes          82      46
//!  9    11010              2         8         5,5,6             yes          82      46
//! 10    11110              2         6         6,6,6             no           82      46
//! 11    00011              1        10        10,10,10           no           65      63 (4 per texel)
//! 12    00111              1        11         9,9,9             yes          65      63
//! 13    01011              1        12         8,8,8             yes          65      63
//! 14    01111              1        16         4,4,4             yes          65      63
//! reserved: 10011 10111 11011 11111 (decode to zero in every channel)
//! ```
//!
//! The "bits" column is written in stream order: the first character is stream bit 0. As a
//! number (stream bit 0 = value bit 0) the 5-bit values are `0x02, 0x06, .., 0x1e` for modes 3..10
//! and `0x03, 0x07, 0x0b, 0x0f` for modes 11..14.
//!
//! Endpoint fields are named `w, x, y, z`: region 0 interpolates `w..x`, region 1 `y..z`. The base
//! `w` has `precision` bits; `x, y, z` are stored with the delta bits. In transformed modes they
//! are two's-complement deltas: `e = (w + sext(d)) mod 2^precision` (then sign-extended again for
//! signed blocks). The index of texel 0, and of the partition's anchor texel in region 1, is stored
//! with one bit less (its top bit is implicitly 0).
//!
//! Decoding follows the D3D11 functional specification exactly:
//!
//! ```text
//! unquantize (unsigned): q = 0 -> 0;  q = 2^p - 1 -> 0xFFFF;  else ((q << 16) + 0x8000) >> p
//! unquantize (signed):   |q| = 0 -> 0; |q| >= 2^(p-1) - 1 -> 0x7FFF; else ((|q| << 15) + 0x4000) >> (p-1), sign restored
//! interpolate:           c = (a * (64 - w) + b * w + 32) >> 6,  w from WEIGHTS3 or WEIGHTS4
//! finish (unsigned):     half = (c * 31) >> 6
//! finish (signed):       m = (|c| * 31) >> 5; half = m, with bit 15 set if c < 0 and m > 0
//! ```
//!
//! # Why this representation?
//!
//! [`Bc6hBlock`] keeps the fields exactly as stored (`stored`, with deltas still deltas), so that
//! [`Bc6hBlock::parse`] and [`Bc6hBlock::pack`] are bit-exact inverses for every valid block.
//! Everything a re-stitcher needs is derived from it: [`Bc6hBlock::endpoints`] (absolute
//! integers at the mode's precision), [`Bc6hBlock::unquantized_endpoints`] and
//! [`Bc6hBlock::texel_weights`], with which every decoded texel is
//! `finish(interpolate(e0, e1, w))`, affine in the unquantized endpoints up to the final rounding.
//! [`Bc6hBlock::from_endpoints`] goes back, re-applying the delta transform and the anchor rule.
//!
//! The per-mode endpoint bit order is table-driven ([`Segment`] lists, one per mode, transcribed
//! from the specification's mode table); the tables are checked at compile time to fill exactly
//! the header bits, and by test against the independent decoder `bcdec_rs`.
//!
//! # References
//!
//! - Microsoft, "BC6H Format", Direct3D 11 documentation (mode table, bit layouts, unquantize).
//! - Khronos Data Format Specification 1.3, section "BC6H".
//! - iOrange, `bcdec` (and its Rust port `bcdec_rs`), used here as the reference decoder.
//!
//! # Modules
//!
//! The mode tables (`modes`), the block and its bit stream (`block`), decoding (`decode`) and
//! quantization, the way back (`quantize`); every public item is re-exported here, so the paths
//! are `bcn::bc6h::*`.

mod block;
mod decode;
mod modes;
mod quantize;

pub use block::{Bc6hBlock, Endpoints, FitPolicy, RawBlock, Signedness, TexelWeight};
pub use decode::{decode_block, decode_image, finish_unquantize, interpolate, unquantize};
pub use modes::{
    ANCHORS2, Mode, PARTITIONS, Segment, WEIGHTS3, WEIGHTS4, anchors, partition_region,
};
pub use quantize::{quantize, unfinish};

#[cfg(test)]
use block::mask;

#[cfg(test)]
mod tests {
    use super::*;

    /// Every field bit of every mode is covered by exactly one layout run: the runs of a field
    /// partition its `0..width` bits.
    #[test]
    fn layouts_cover_each_field_bit_once() {
        for mode in Mode::ALL {
            let mut seen = [[0u32; 3]; 4];
            for sg in mode.layout() {
                for b in sg.lsb..sg.lsb + sg.len {
                    let bit = 1u32 << b;
                    assert_eq!(seen[sg.field as usize][sg.channel as usize] & bit, 0);
                    seen[sg.field as usize][sg.channel as usize] |= bit;
                }
            }
            for (f, field) in seen.iter().enumerate().take(2 * mode.regions()) {
                for (c, &bits) in field.iter().enumerate() {
                    assert_eq!(
                        bits,
                        mask(mode.field_bits(f, c)) as u32,
                        "mode {mode:?} f{f} c{c}"
                    );
                }
            }
        }
    }

    /// `quantize` inverts `unquantize` exactly on representable values, for every precision.
    #[test]
    fn quantize_inverts_unquantize() {
        for bits in [6u32, 7, 8, 9, 10, 11, 12, 16] {
            for q in 0..=mask(bits) {
                let u = unquantize(q, bits, Signedness::Unsigned);
                assert_eq!(
                    quantize(u, bits, Signedness::Unsigned),
                    q,
                    "bits {bits} q {q}"
                );
            }
            // Signed: -2^(p-1) and -(2^(p-1) - 1) both unquantize to -0x7FFF, so start above.
            for q in -(1 << (bits - 1)) + 1..(1 << (bits - 1)) {
                let u = unquantize(q, bits, Signedness::Signed);
                assert_eq!(
                    quantize(u, bits, Signedness::Signed),
                    q,
                    "bits {bits} q {q}"
                );
            }
        }
    }

    /// `unfinish` is a right inverse of `finish_unquantize` on every half value they can meet.
    #[test]
    fn unfinish_inverts_finish() {
        for h in 0..=0x7BFFu16 {
            assert_eq!(
                finish_unquantize(unfinish(h, Signedness::Unsigned), Signedness::Unsigned),
                h
            );
            for sh in [h, h | 0x8000] {
                if sh & 0x7FFF <= 0x7BFF {
                    let u = unfinish(sh, Signedness::Signed);
                    assert_eq!(
                        finish_unquantize(u, Signedness::Signed) & 0x7FFF,
                        sh & 0x7FFF
                    );
                }
            }
        }
    }

    /// The partition table agrees with the anchors: each region-1 anchor lies in region 1, and
    /// texel 0 is always in region 0 (so its index can drop a bit).
    #[test]
    fn anchors_lie_in_their_region() {
        for p in 0..32u8 {
            assert_eq!(partition_region(p, 0), 0);
            assert_eq!(partition_region(p, ANCHORS2[p as usize] as usize), 1);
        }
    }
}
