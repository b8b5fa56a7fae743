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

use crate::error::{Error, ErrorKind, Result};

/// One BC6H block: 16 bytes, little-endian bit stream, mode bits first.
///
/// Worked example: a mode-11 block (5-bit mode value `0b00011`) whose six 10-bit endpoints are
/// all 512 and whose indices are all 0 is the bytes below; every texel decodes to
/// `finish(unquantize(512)) = ((((512 << 16) + 0x8000) >> 10) * 31) >> 6 = 0x3E0F` (1.5146 as a
/// half float).
///
/// ```
/// use bcn::bc6h::{Bc6hBlock, Mode, RawBlock, Signedness};
/// let block = Bc6hBlock {
///     mode: Mode::new(11).unwrap(),
///     partition: 0,
///     stored: [[512; 3], [512; 3], [0; 3], [0; 3]],
///     indices: [0; 16],
/// };
/// let raw = RawBlock(block.pack().unwrap());
/// assert_eq!(raw.0, [0x03, 0x40, 0x00, 0x01, 0x04, 0x10, 0x40, 0x00, 0x01, 0, 0, 0, 0, 0, 0, 0]);
/// assert_eq!(Bc6hBlock::parse(&raw.0).unwrap(), block);
/// let texels = block.decode(Signedness::Unsigned);
/// assert!(texels.iter().all(|t| *t == [0x3E0F; 3]));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(transparent)]
pub struct RawBlock(pub [u8; 16]);

const _: () = assert!(size_of::<RawBlock>() == 16);

/// Whether a block is decoded as unsigned (`BC6H_UF16`) or signed (`BC6H_SF16`) half floats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Signedness {
    /// `DXGI_FORMAT_BC6H_UF16`: endpoints are unsigned, results are non-negative halves.
    Unsigned,
    /// `DXGI_FORMAT_BC6H_SF16`: endpoints are two's complement, results may be negative.
    Signed,
}

impl Signedness {
    const fn signed(self) -> bool {
        matches!(self, Signedness::Signed)
    }
}

/// Interpolation weights (out of 64) for 3-bit indices, two-region modes.
pub const WEIGHTS3: [i32; 8] = [0, 9, 18, 27, 37, 46, 55, 64];
/// Interpolation weights (out of 64) for 4-bit indices, one-region modes.
pub const WEIGHTS4: [i32; 16] = [0, 4, 9, 13, 17, 21, 26, 30, 34, 38, 43, 47, 51, 55, 60, 64];

/// The 32 two-region partitions shared with BC7: bit `t` set means texel `t` (row-major) is in
/// region 1.
pub const PARTITIONS: [u16; 32] = [
    0xcccc, 0x8888, 0xeeee, 0xecc8, 0xc880, 0xfeec, 0xfec8, 0xec80, 0xc800, 0xffec, 0xfe80, 0xe800,
    0xffe8, 0xff00, 0xfff0, 0xf000, 0xf710, 0x008e, 0x7100, 0x08ce, 0x008c, 0x7310, 0x3100, 0x8cce,
    0x088c, 0x3110, 0x6666, 0x366c, 0x17e8, 0x0ff0, 0x718e, 0x399c,
];

/// The anchor texel of region 1 for each two-region partition (region 0's anchor is texel 0).
pub const ANCHORS2: [u8; 32] = [
    15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 2, 8, 2, 2, 8, 8, 15, 2, 8,
    2, 2, 8, 8, 2, 2,
];

/// A run of endpoint bits in the stream: `len` bits of field `field` (0..4 = w, x, y, z),
/// channel `channel` (0..3 = R, G, B), starting at value bit `lsb`. With `reversed`, the first
/// stream bit is the most significant of the run (the specification's `rw[10:15]` notation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Segment {
    /// Endpoint field: 0 = w, 1 = x, 2 = y, 3 = z.
    pub field: u8,
    /// Colour channel: 0 = R, 1 = G, 2 = B.
    pub channel: u8,
    /// Lowest value bit that the run fills.
    pub lsb: u8,
    /// Number of bits in the run.
    pub len: u8,
    /// Whether the run is stored most significant bit first.
    pub reversed: bool,
}

const fn s(field: u8, channel: u8, lsb: u8, len: u8) -> Segment {
    Segment {
        field,
        channel,
        lsb,
        len,
        reversed: false,
    }
}

const fn r(field: u8, channel: u8, lsb: u8, len: u8) -> Segment {
    Segment {
        field,
        channel,
        lsb,
        len,
        reversed: true,
    }
}

// Field and channel names for readability of the tables below.
const W: u8 = 0;
const X: u8 = 1;
const Y: u8 = 2;
const Z: u8 = 3;
const RR: u8 = 0;
const GG: u8 = 1;
const BB: u8 = 2;

/// Mode 1: `gy[4] by[4] bz[4] rw[9:0] gw[9:0] bw[9:0] rx[4:0] gz[4] gy[3:0] gx[4:0] bz[0] gz[3:0]
/// bx[4:0] bz[1] by[3:0] ry[4:0] bz[2] rz[4:0] bz[3]`.
#[rustfmt::skip]
const L1: &[Segment] = &[
    s(Y, GG, 4, 1), s(Y, BB, 4, 1), s(Z, BB, 4, 1), s(W, RR, 0, 10), s(W, GG, 0, 10),
    s(W, BB, 0, 10), s(X, RR, 0, 5), s(Z, GG, 4, 1), s(Y, GG, 0, 4), s(X, GG, 0, 5),
    s(Z, BB, 0, 1), s(Z, GG, 0, 4), s(X, BB, 0, 5), s(Z, BB, 1, 1), s(Y, BB, 0, 4),
    s(Y, RR, 0, 5), s(Z, BB, 2, 1), s(Z, RR, 0, 5), s(Z, BB, 3, 1),
];
/// Mode 2: `gy[5] gz[4] gz[5] rw[6:0] bz[0] bz[1] by[4] gw[6:0] by[5] bz[2] gy[4] bw[6:0] bz[3]
/// bz[5] bz[4] rx[5:0] gy[3:0] gx[5:0] gz[3:0] bx[5:0] by[3:0] ry[5:0] rz[5:0]`.
#[rustfmt::skip]
const L2: &[Segment] = &[
    s(Y, GG, 5, 1), s(Z, GG, 4, 1), s(Z, GG, 5, 1), s(W, RR, 0, 7), s(Z, BB, 0, 1),
    s(Z, BB, 1, 1), s(Y, BB, 4, 1), s(W, GG, 0, 7), s(Y, BB, 5, 1), s(Z, BB, 2, 1),
    s(Y, GG, 4, 1), s(W, BB, 0, 7), s(Z, BB, 3, 1), s(Z, BB, 5, 1), s(Z, BB, 4, 1),
    s(X, RR, 0, 6), s(Y, GG, 0, 4), s(X, GG, 0, 6), s(Z, GG, 0, 4), s(X, BB, 0, 6),
    s(Y, BB, 0, 4), s(Y, RR, 0, 6), s(Z, RR, 0, 6),
];
/// Mode 3: `rw[9:0] gw[9:0] bw[9:0] rx[4:0] rw[10] gy[3:0] gx[3:0] gw[10] bz[0] gz[3:0] bx[3:0]
/// bw[10] bz[1] by[3:0] ry[4:0] bz[2] rz[4:0] bz[3]`.
#[rustfmt::skip]
const L3: &[Segment] = &[
    s(W, RR, 0, 10), s(W, GG, 0, 10), s(W, BB, 0, 10), s(X, RR, 0, 5), s(W, RR, 10, 1),
    s(Y, GG, 0, 4), s(X, GG, 0, 4), s(W, GG, 10, 1), s(Z, BB, 0, 1), s(Z, GG, 0, 4),
    s(X, BB, 0, 4), s(W, BB, 10, 1), s(Z, BB, 1, 1), s(Y, BB, 0, 4), s(Y, RR, 0, 5),
    s(Z, BB, 2, 1), s(Z, RR, 0, 5), s(Z, BB, 3, 1),
];
/// Mode 4: `rw[9:0] gw[9:0] bw[9:0] rx[3:0] rw[10] gz[4] gy[3:0] gx[4:0] gw[10] gz[3:0] bx[3:0]
/// bw[10] bz[1] by[3:0] ry[3:0] bz[0] bz[2] rz[3:0] gy[4] bz[3]`.
#[rustfmt::skip]
const L4: &[Segment] = &[
    s(W, RR, 0, 10), s(W, GG, 0, 10), s(W, BB, 0, 10), s(X, RR, 0, 4), s(W, RR, 10, 1),
    s(Z, GG, 4, 1), s(Y, GG, 0, 4), s(X, GG, 0, 5), s(W, GG, 10, 1), s(Z, GG, 0, 4),
    s(X, BB, 0, 4), s(W, BB, 10, 1), s(Z, BB, 1, 1), s(Y, BB, 0, 4), s(Y, RR, 0, 4),
    s(Z, BB, 0, 1), s(Z, BB, 2, 1), s(Z, RR, 0, 4), s(Y, GG, 4, 1), s(Z, BB, 3, 1),
];
/// Mode 5: `rw[9:0] gw[9:0] bw[9:0] rx[3:0] rw[10] by[4] gy[3:0] gx[3:0] gw[10] bz[0] gz[3:0]
/// bx[4:0] bw[10] by[3:0] ry[3:0] bz[1] bz[2] rz[3:0] bz[4] bz[3]`.
#[rustfmt::skip]
const L5: &[Segment] = &[
    s(W, RR, 0, 10), s(W, GG, 0, 10), s(W, BB, 0, 10), s(X, RR, 0, 4), s(W, RR, 10, 1),
    s(Y, BB, 4, 1), s(Y, GG, 0, 4), s(X, GG, 0, 4), s(W, GG, 10, 1), s(Z, BB, 0, 1),
    s(Z, GG, 0, 4), s(X, BB, 0, 5), s(W, BB, 10, 1), s(Y, BB, 0, 4), s(Y, RR, 0, 4),
    s(Z, BB, 1, 1), s(Z, BB, 2, 1), s(Z, RR, 0, 4), s(Z, BB, 4, 1), s(Z, BB, 3, 1),
];
/// Mode 6: `rw[8:0] by[4] gw[8:0] gy[4] bw[8:0] bz[4] rx[4:0] gz[4] gy[3:0] gx[4:0] bz[0]
/// gz[3:0] bx[4:0] bz[1] by[3:0] ry[4:0] bz[2] rz[4:0] bz[3]`.
#[rustfmt::skip]
const L6: &[Segment] = &[
    s(W, RR, 0, 9), s(Y, BB, 4, 1), s(W, GG, 0, 9), s(Y, GG, 4, 1), s(W, BB, 0, 9),
    s(Z, BB, 4, 1), s(X, RR, 0, 5), s(Z, GG, 4, 1), s(Y, GG, 0, 4), s(X, GG, 0, 5),
    s(Z, BB, 0, 1), s(Z, GG, 0, 4), s(X, BB, 0, 5), s(Z, BB, 1, 1), s(Y, BB, 0, 4),
    s(Y, RR, 0, 5), s(Z, BB, 2, 1), s(Z, RR, 0, 5), s(Z, BB, 3, 1),
];
/// Mode 7: `rw[7:0] gz[4] by[4] gw[7:0] bz[2] gy[4] bw[7:0] bz[3] bz[4] rx[5:0] gy[3:0] gx[4:0]
/// bz[0] gz[3:0] bx[4:0] bz[1] by[3:0] ry[5:0] rz[5:0]`.
#[rustfmt::skip]
const L7: &[Segment] = &[
    s(W, RR, 0, 8), s(Z, GG, 4, 1), s(Y, BB, 4, 1), s(W, GG, 0, 8), s(Z, BB, 2, 1),
    s(Y, GG, 4, 1), s(W, BB, 0, 8), s(Z, BB, 3, 1), s(Z, BB, 4, 1), s(X, RR, 0, 6),
    s(Y, GG, 0, 4), s(X, GG, 0, 5), s(Z, BB, 0, 1), s(Z, GG, 0, 4), s(X, BB, 0, 5),
    s(Z, BB, 1, 1), s(Y, BB, 0, 4), s(Y, RR, 0, 6), s(Z, RR, 0, 6),
];
/// Mode 8: `rw[7:0] bz[0] by[4] gw[7:0] gy[5] gy[4] bw[7:0] gz[5] bz[4] rx[4:0] gz[4] gy[3:0]
/// gx[5:0] gz[3:0] bx[4:0] bz[1] by[3:0] ry[4:0] bz[2] rz[4:0] bz[3]`.
#[rustfmt::skip]
const L8: &[Segment] = &[
    s(W, RR, 0, 8), s(Z, BB, 0, 1), s(Y, BB, 4, 1), s(W, GG, 0, 8), s(Y, GG, 5, 1),
    s(Y, GG, 4, 1), s(W, BB, 0, 8), s(Z, GG, 5, 1), s(Z, BB, 4, 1), s(X, RR, 0, 5),
    s(Z, GG, 4, 1), s(Y, GG, 0, 4), s(X, GG, 0, 6), s(Z, GG, 0, 4), s(X, BB, 0, 5),
    s(Z, BB, 1, 1), s(Y, BB, 0, 4), s(Y, RR, 0, 5), s(Z, BB, 2, 1), s(Z, RR, 0, 5),
    s(Z, BB, 3, 1),
];
/// Mode 9: `rw[7:0] bz[1] by[4] gw[7:0] by[5] gy[4] bw[7:0] bz[5] bz[4] rx[4:0] gz[4] gy[3:0]
/// gx[4:0] bz[0] gz[3:0] bx[5:0] by[3:0] ry[4:0] bz[2] rz[4:0] bz[3]`.
#[rustfmt::skip]
const L9: &[Segment] = &[
    s(W, RR, 0, 8), s(Z, BB, 1, 1), s(Y, BB, 4, 1), s(W, GG, 0, 8), s(Y, BB, 5, 1),
    s(Y, GG, 4, 1), s(W, BB, 0, 8), s(Z, BB, 5, 1), s(Z, BB, 4, 1), s(X, RR, 0, 5),
    s(Z, GG, 4, 1), s(Y, GG, 0, 4), s(X, GG, 0, 5), s(Z, BB, 0, 1), s(Z, GG, 0, 4),
    s(X, BB, 0, 6), s(Y, BB, 0, 4), s(Y, RR, 0, 5), s(Z, BB, 2, 1), s(Z, RR, 0, 5),
    s(Z, BB, 3, 1),
];
/// Mode 10: `rw[5:0] gz[4] bz[0] bz[1] by[4] gw[5:0] gy[5] by[5] bz[2] gy[4] bw[5:0] gz[5] bz[3]
/// bz[5] bz[4] rx[5:0] gy[3:0] gx[5:0] gz[3:0] bx[5:0] by[3:0] ry[5:0] rz[5:0]`.
#[rustfmt::skip]
const L10: &[Segment] = &[
    s(W, RR, 0, 6), s(Z, GG, 4, 1), s(Z, BB, 0, 1), s(Z, BB, 1, 1), s(Y, BB, 4, 1),
    s(W, GG, 0, 6), s(Y, GG, 5, 1), s(Y, BB, 5, 1), s(Z, BB, 2, 1), s(Y, GG, 4, 1),
    s(W, BB, 0, 6), s(Z, GG, 5, 1), s(Z, BB, 3, 1), s(Z, BB, 5, 1), s(Z, BB, 4, 1),
    s(X, RR, 0, 6), s(Y, GG, 0, 4), s(X, GG, 0, 6), s(Z, GG, 0, 4), s(X, BB, 0, 6),
    s(Y, BB, 0, 4), s(Y, RR, 0, 6), s(Z, RR, 0, 6),
];
/// Mode 11: `rw[9:0] gw[9:0] bw[9:0] rx[9:0] gx[9:0] bx[9:0]`.
#[rustfmt::skip]
const L11: &[Segment] = &[
    s(W, RR, 0, 10), s(W, GG, 0, 10), s(W, BB, 0, 10), s(X, RR, 0, 10), s(X, GG, 0, 10),
    s(X, BB, 0, 10),
];
/// Mode 12: `rw[9:0] gw[9:0] bw[9:0] rx[8:0] rw[10] gx[8:0] gw[10] bx[8:0] bw[10]`.
#[rustfmt::skip]
const L12: &[Segment] = &[
    s(W, RR, 0, 10), s(W, GG, 0, 10), s(W, BB, 0, 10), s(X, RR, 0, 9), s(W, RR, 10, 1),
    s(X, GG, 0, 9), s(W, GG, 10, 1), s(X, BB, 0, 9), s(W, BB, 10, 1),
];
/// Mode 13: `rw[9:0] gw[9:0] bw[9:0] rx[7:0] rw[10:11] gx[7:0] gw[10:11] bx[7:0] bw[10:11]`
/// (the two high bits stored reversed: `rw[11]` first).
#[rustfmt::skip]
const L13: &[Segment] = &[
    s(W, RR, 0, 10), s(W, GG, 0, 10), s(W, BB, 0, 10), s(X, RR, 0, 8), r(W, RR, 10, 2),
    s(X, GG, 0, 8), r(W, GG, 10, 2), s(X, BB, 0, 8), r(W, BB, 10, 2),
];
/// Mode 14: `rw[9:0] gw[9:0] bw[9:0] rx[3:0] rw[10:15] gx[3:0] gw[10:15] bx[3:0] bw[10:15]`
/// (the six high bits stored reversed: `rw[15]` first).
#[rustfmt::skip]
const L14: &[Segment] = &[
    s(W, RR, 0, 10), s(W, GG, 0, 10), s(W, BB, 0, 10), s(X, RR, 0, 4), r(W, RR, 10, 6),
    s(X, GG, 0, 4), r(W, GG, 10, 6), s(X, BB, 0, 4), r(W, BB, 10, 6),
];

/// Static description of one mode.
struct ModeInfo {
    value: u8,
    value_bits: u8,
    regions: u8,
    transformed: bool,
    precision: u8,
    delta: [u8; 3],
    layout: &'static [Segment],
}

const fn info(
    value: u8,
    value_bits: u8,
    regions: u8,
    transformed: bool,
    precision: u8,
    delta: [u8; 3],
    layout: &'static [Segment],
) -> ModeInfo {
    ModeInfo {
        value,
        value_bits,
        regions,
        transformed,
        precision,
        delta,
        layout,
    }
}

static MODES: [ModeInfo; 14] = [
    info(0x00, 2, 2, true, 10, [5, 5, 5], L1),
    info(0x01, 2, 2, true, 7, [6, 6, 6], L2),
    info(0x02, 5, 2, true, 11, [5, 4, 4], L3),
    info(0x06, 5, 2, true, 11, [4, 5, 4], L4),
    info(0x0a, 5, 2, true, 11, [4, 4, 5], L5),
    info(0x0e, 5, 2, true, 9, [5, 5, 5], L6),
    info(0x12, 5, 2, true, 8, [6, 5, 5], L7),
    info(0x16, 5, 2, true, 8, [5, 6, 5], L8),
    info(0x1a, 5, 2, true, 8, [5, 5, 6], L9),
    info(0x1e, 5, 2, false, 6, [6, 6, 6], L10),
    info(0x03, 5, 1, false, 10, [10, 10, 10], L11),
    info(0x07, 5, 1, true, 11, [9, 9, 9], L12),
    info(0x0b, 5, 1, true, 12, [8, 8, 8], L13),
    info(0x0f, 5, 1, true, 16, [4, 4, 4], L14),
];

/// Compile-time check of every layout: the mode bits, endpoint runs and partition bits fill the
/// header exactly (82 bits for two-region modes, 65 for one-region), and each run fits its field.
const fn check_layouts() -> bool {
    let mut m = 0;
    while m < 14 {
        let mi = &MODES[m];
        let mut bits = mi.value_bits as u32;
        let mut i = 0;
        while i < mi.layout.len() {
            let sg = mi.layout[i];
            let width = if sg.field == 0 {
                mi.precision
            } else {
                mi.delta[sg.channel as usize]
            };
            if sg.lsb + sg.len > width {
                return false;
            }
            if mi.regions == 1 && sg.field >= 2 {
                return false;
            }
            bits += sg.len as u32;
            i += 1;
        }
        if mi.regions == 2 {
            bits += 5;
        }
        let expected = if mi.regions == 2 { 82 } else { 65 };
        if bits != expected {
            return false;
        }
        m += 1;
    }
    true
}

const _: () = assert!(check_layouts());

/// A BC6H mode, numbered 1..=14 as in the D3D specification.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Mode(u8);

impl Mode {
    /// All fourteen modes in order.
    pub const ALL: [Mode; 14] = [
        Mode(1),
        Mode(2),
        Mode(3),
        Mode(4),
        Mode(5),
        Mode(6),
        Mode(7),
        Mode(8),
        Mode(9),
        Mode(10),
        Mode(11),
        Mode(12),
        Mode(13),
        Mode(14),
    ];

    /// The mode with specification number `number` (1..=14), or `None`.
    pub const fn new(number: u8) -> Option<Mode> {
        if number >= 1 && number <= 14 {
            Some(Mode(number))
        } else {
            None
        }
    }

    const fn info(self) -> &'static ModeInfo {
        &MODES[self.0 as usize - 1]
    }

    /// The specification's mode number, 1..=14.
    pub const fn number(self) -> u8 {
        self.0
    }

    /// The mode bits as a number (stream bit 0 is value bit 0) and how many there are (2 or 5).
    pub const fn mode_bits(self) -> (u8, u32) {
        (self.info().value, self.info().value_bits as u32)
    }

    /// Number of regions: 2 for modes 1..=10, 1 for 11..=14.
    pub const fn regions(self) -> usize {
        self.info().regions as usize
    }

    /// Whether `x, y, z` are stored as deltas from `w`.
    pub const fn transformed(self) -> bool {
        self.info().transformed
    }

    /// Endpoint precision in bits (the width of `w`, and of every reconstructed endpoint).
    pub const fn precision(self) -> u32 {
        self.info().precision as u32
    }

    /// Stored width in bits of the `x, y, z` fields, per channel R, G, B.
    pub const fn delta_bits(self) -> [u32; 3] {
        let d = self.info().delta;
        [d[0] as u32, d[1] as u32, d[2] as u32]
    }

    /// Bits per texel index: 3 for two-region modes, 4 for one-region modes.
    pub const fn index_bits(self) -> u32 {
        if self.regions() == 2 { 3 } else { 4 }
    }

    /// The endpoint bit runs of this mode in stream order, starting right after the mode bits.
    pub fn layout(self) -> &'static [Segment] {
        self.info().layout
    }

    /// Width in bits of stored field `field` (0..4 = w, x, y, z) in channel `channel`.
    pub const fn field_bits(self, field: usize, channel: usize) -> u32 {
        if field == 0 {
            self.precision()
        } else {
            self.delta_bits()[channel]
        }
    }

    /// The mode of a raw block, or `None` for the four reserved mode values.
    pub fn of_block(bytes: &[u8; 16]) -> Option<Mode> {
        let low2 = bytes[0] & 0b11;
        let value = if low2 < 2 { low2 } else { bytes[0] & 0x1f };
        MODES
            .iter()
            .position(|m| m.value == value)
            .map(|i| Mode(i as u8 + 1))
    }
}

/// Which region a texel (0..16, row-major) belongs to in a two-region `partition`.
pub const fn partition_region(partition: u8, texel: usize) -> usize {
    ((PARTITIONS[partition as usize & 31] >> texel) & 1) as usize
}

/// The texels whose index is stored with one bit less: texel 0 and, for two-region modes, the
/// partition's region-1 anchor.
pub const fn anchors(mode: Mode, partition: u8) -> [usize; 2] {
    if mode.regions() == 2 {
        [0, ANCHORS2[partition as usize & 31] as usize]
    } else {
        [0, 0]
    }
}

/// Per-texel interpolation data: the texel is `interpolate(e[region][0], e[region][1], weight)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct TexelWeight {
    /// Region (0 or 1) whose endpoints the texel interpolates.
    pub region: u8,
    /// The stored index.
    pub index: u8,
    /// The weight of the second endpoint, out of 64 (from [`WEIGHTS3`] or [`WEIGHTS4`]).
    pub weight: u8,
}

/// What [`Bc6hBlock::from_endpoints`] does with a value the mode cannot store.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FitPolicy {
    /// Return an error naming the field, channel and values.
    Error,
    /// Clamp each out-of-range endpoint, and each delta that does not fit, to the nearest
    /// representable value (component by component).
    Nearest,
}

/// Absolute endpoints at a mode's precision: `[region][end][channel]`.
pub type Endpoints = [[[i32; 3]; 2]; 2];

/// A parsed BC6H block, with every field as stored.
///
/// Invariants (checked by [`Bc6hBlock::validate`]): `stored[f][c]` fits the field's width
/// ([`Mode::field_bits`]); for one-region modes `partition == 0` and the `y, z` fields are zero;
/// each index fits [`Mode::index_bits`], and the anchors' indices fit one bit less.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Bc6hBlock {
    /// The mode.
    pub mode: Mode,
    /// The partition number, 0..32 (0 for one-region modes).
    pub partition: u8,
    /// Fields `w, x, y, z` per channel R, G, B, as stored (deltas in transformed modes, raw two's
    /// complement bits in signed blocks).
    pub stored: [[u16; 3]; 4],
    /// Texel indices, row-major.
    pub indices: [u8; 16],
}

fn get_bits(v: u128, pos: u32, len: u32) -> u32 {
    ((v >> pos) & ((1u128 << len) - 1)) as u32
}

fn reverse_bits(v: u32, len: u32) -> u32 {
    v.reverse_bits() >> (32 - len)
}

const fn sign_extend(v: i32, bits: u32) -> i32 {
    let shift = 32 - bits;
    (v << shift) >> shift
}

const fn mask(bits: u32) -> i32 {
    ((1u32 << bits) - 1) as i32
}

impl Bc6hBlock {
    /// Parses 16 bytes. Fails only for the four reserved mode values ([`ErrorKind::ReservedMode`]).
    pub fn parse(bytes: &[u8; 16]) -> Result<Self> {
        let mode = Mode::of_block(bytes).ok_or_else(|| {
            Error::new(
                ErrorKind::ReservedMode,
                format!(
                    "BC6H block starts with reserved mode bits {:#07b}; D3D decodes such blocks to \
                     zero and they carry no endpoints",
                    bytes[0] & 0x1f
                ),
            )
        })?;
        let v = u128::from_le_bytes(*bytes);
        let mut pos = mode.mode_bits().1;
        let mut stored = [[0u16; 3]; 4];
        for sg in mode.layout() {
            let len = sg.len as u32;
            let mut bits = get_bits(v, pos, len);
            if sg.reversed {
                bits = reverse_bits(bits, len);
            }
            stored[sg.field as usize][sg.channel as usize] |= (bits << sg.lsb) as u16;
            pos += len;
        }
        let mut partition = 0;
        if mode.regions() == 2 {
            partition = get_bits(v, pos, 5) as u8;
            pos += 5;
        }
        let ib = mode.index_bits();
        let anchors = anchors(mode, partition);
        let mut indices = [0u8; 16];
        for (t, index) in indices.iter_mut().enumerate() {
            let len = if anchors.contains(&t) { ib - 1 } else { ib };
            *index = get_bits(v, pos, len) as u8;
            pos += len;
        }
        debug_assert_eq!(pos, 128);
        Ok(Self {
            mode,
            partition,
            stored,
            indices,
        })
    }

    /// Checks the invariants listed on the type.
    pub fn validate(&self) -> Result<()> {
        let mode = self.mode;
        if mode.regions() == 1 && self.partition != 0 || self.partition >= 32 {
            return Err(Error::new(
                ErrorKind::PartitionOutOfRange,
                format!(
                    "partition {} is invalid for BC6H mode {} (two-region modes take 0..32, \
                     one-region modes 0)",
                    self.partition,
                    mode.number()
                ),
            ));
        }
        for (f, field) in self.stored.iter().enumerate() {
            for (c, &value) in field.iter().enumerate() {
                let used = f < 2 * mode.regions();
                let limit = if used { mask(mode.field_bits(f, c)) } else { 0 };
                if i32::from(value) > limit {
                    return Err(Error::new(
                        ErrorKind::EndpointOutOfRange,
                        format!(
                            "stored field {} channel {} is {value} but BC6H mode {} stores it \
                             in {} bits",
                            ["w", "x", "y", "z"][f],
                            ["R", "G", "B"][c],
                            mode.number(),
                            if used { mode.field_bits(f, c) } else { 0 }
                        ),
                    ));
                }
            }
        }
        let ib = mode.index_bits();
        let anchors = anchors(mode, self.partition);
        for (t, &index) in self.indices.iter().enumerate() {
            let len = if anchors.contains(&t) { ib - 1 } else { ib };
            if u32::from(index) >= 1 << len {
                return Err(Error::new(
                    ErrorKind::IndexOutOfRange,
                    format!(
                        "texel {t} has index {index} but BC6H mode {} partition {} stores it in \
                         {len} bits (anchor texels have one bit less: swap that region's \
                         endpoints and invert its indices, as from_endpoints does)",
                        mode.number(),
                        self.partition
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Packs back to 16 bytes; the exact inverse of [`Bc6hBlock::parse`] for valid blocks.
    pub fn pack(&self) -> Result<[u8; 16]> {
        self.validate()?;
        let mode = self.mode;
        let (value, value_bits) = mode.mode_bits();
        let mut v = u128::from(value);
        let mut pos = value_bits;
        for sg in mode.layout() {
            let len = sg.len as u32;
            let mut bits = (u32::from(self.stored[sg.field as usize][sg.channel as usize])
                >> sg.lsb)
                & mask(len) as u32;
            if sg.reversed {
                bits = reverse_bits(bits, len);
            }
            v |= u128::from(bits) << pos;
            pos += len;
        }
        if mode.regions() == 2 {
            v |= u128::from(self.partition) << pos;
            pos += 5;
        }
        let ib = mode.index_bits();
        let anchors = anchors(mode, self.partition);
        for (t, &index) in self.indices.iter().enumerate() {
            let len = if anchors.contains(&t) { ib - 1 } else { ib };
            v |= u128::from(index) << pos;
            pos += len;
        }
        debug_assert_eq!(pos, 128);
        Ok(v.to_le_bytes())
    }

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

/// The smallest interpolated value that [`finish_unquantize`] maps to the half `bits`; the way
/// from a target half value back to the interpolation domain.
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
