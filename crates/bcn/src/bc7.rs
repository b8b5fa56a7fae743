//! BC7 decoding: the direction map's format (RGB = `xyz * 0.5 + 0.5`).
//!
//! # Definition
//!
//! A BC7 block is 128 bits, a little-endian bit stream. The mode is the number of zero bits
//! before the first one bit (mode 0: stream starts with `1`; a block starting with eight zeros is
//! reserved and decodes to zero in all four channels). Then, per mode:
//!
//! ```text
//! mode subsets partition rotation isb colour alpha p-bits        indices
//!  0    3       4         -        -   4     -     1 per endpoint 3
//!  1    2       6         -        -   6     -     1 per subset   3
//!  2    3       6         -        -   5     -     -              2
//!  3    2       6         -        -   7     -     1 per endpoint 2
//!  4    1       -         2        1   5     6     -              2 and 3 (alpha/colour by isb)
//!  5    1       -         2        -   7     8     -              2 and 2
//!  6    1       -         -        -   7     7     1 per endpoint 4
//!  7    2       6         -        -   5     5     1 per endpoint 2
//! ```
//!
//! Endpoint bits come channel by channel (all R, then all G, B, A), endpoint by endpoint within a
//! channel; then the p-bits; then the indices, texel-major, where each subset's anchor texel has
//! one bit less. An `n`-bit endpoint (p-bit appended as the new LSB) expands to 8 bits by
//! replicating its top bits: `(v << (8 - n)) | (v >> (2n - 8))`. Texels interpolate
//! `((64 - w) e0 + w e1 + 32) >> 6` with the 2-, 3- or 4-bit weight tables. Rotation 1, 2, 3
//! swaps alpha with R, G, B after interpolation.
//!
//! # Why this representation?
//!
//! The direction map needs three correlated channels with sharp edges between smooth regions;
//! BC7's partitions follow such edges, where BC5's two independent channels cannot (measured in
//! `QUALITY.md`: maximum angular error about 1.1 degrees in BC7 against 5.3 in octahedral BC5).
//! Only decoding lives here: encoding uses the ISPC kernels.
//!
//! # References
//!
//! - Microsoft, "BC7 Format", Direct3D 11 documentation.
//! - Khronos Data Format Specification 1.3, section "BC7".

use crate::error::{Error, ErrorKind, Result};

/// One BC7 block: 16 bytes, little-endian bit stream, mode bits first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(transparent)]
pub struct RawBc7Block(pub [u8; 16]);

const _: () = assert!(size_of::<RawBc7Block>() == 16);

/// Weights out of 64 for 2-bit indices.
pub const WEIGHTS2: [u32; 4] = [0, 21, 43, 64];
/// Weights out of 64 for 3-bit indices.
pub const WEIGHTS3: [u32; 8] = [0, 9, 18, 27, 37, 46, 55, 64];
/// Weights out of 64 for 4-bit indices.
pub const WEIGHTS4: [u32; 16] = [0, 4, 9, 13, 17, 21, 26, 30, 34, 38, 43, 47, 51, 55, 60, 64];

#[rustfmt::skip]
/// Regions of the 64 2-subset partitions: 2 bits per texel, texel `t` at bits `2t..2t+2`.
pub const PARTITIONS2: [u32; 64] = [0x50505050, 0x40404040, 0x54545454, 0x54505040, 0x50404000, 0x55545450, 0x55545040, 0x54504000, 0x50400000, 0x55555450, 0x55544000, 0x54400000, 0x55555440, 0x55550000, 0x55555500, 0x55000000, 0x55150100, 0x00004054, 0x15010000, 0x00405054, 0x00004050, 0x15050100, 0x05010000, 0x40505054, 0x00404050, 0x05010100, 0x14141414, 0x05141450, 0x01155440, 0x00555500, 0x15014054, 0x05414150, 0x44444444, 0x55005500, 0x11441144, 0x05055050, 0x05500550, 0x11114444, 0x41144114, 0x44111144, 0x15055054, 0x01055040, 0x05041050, 0x05455150, 0x14414114, 0x50050550, 0x41411414, 0x00141400, 0x00041504, 0x00105410, 0x10541000, 0x04150400, 0x50410514, 0x41051450, 0x05415014, 0x14054150, 0x41050514, 0x41505014, 0x40011554, 0x54150140, 0x50505500, 0x00555050, 0x15151010, 0x54540404];
/// Anchor texel of subset 1 for each 2-subset partition.
#[rustfmt::skip]
pub const ANCHORS2: [u8; 64] = [15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 15, 2, 8, 2, 2, 8, 8, 15, 2, 8, 2, 2, 8, 8, 2, 2, 15, 15, 6, 8, 2, 8, 15, 15, 2, 8, 2, 2, 2, 15, 15, 6, 6, 2, 6, 8, 15, 15, 2, 2, 15, 15, 15, 15, 15, 2, 2, 15];
/// Regions of the 64 3-subset partitions: 2 bits per texel, texel `t` at bits `2t..2t+2`.
#[rustfmt::skip]
pub const PARTITIONS3: [u32; 64] = [0xaa685050, 0x6a5a5040, 0x5a5a4200, 0x5450a0a8, 0xa5a50000, 0xa0a05050, 0x5555a0a0, 0x5a5a5050, 0xaa550000, 0xaa555500, 0xaaaa5500, 0x90909090, 0x94949494, 0xa4a4a4a4, 0xa9a59450, 0x2a0a4250, 0xa5945040, 0x0a425054, 0xa5a5a500, 0x55a0a0a0, 0xa8a85454, 0x6a6a4040, 0xa4a45000, 0x1a1a0500, 0x0050a4a4, 0xaaa59090, 0x14696914, 0x69691400, 0xa08585a0, 0xaa821414, 0x50a4a450, 0x6a5a0200, 0xa9a58000, 0x5090a0a8, 0xa8a09050, 0x24242424, 0x00aa5500, 0x24924924, 0x24499224, 0x50a50a50, 0x500aa550, 0xaaaa4444, 0x66660000, 0xa5a0a5a0, 0x50a050a0, 0x69286928, 0x44aaaa44, 0x66666600, 0xaa444444, 0x54a854a8, 0x95809580, 0x96969600, 0xa85454a8, 0x80959580, 0xaa141414, 0x96960000, 0xaaaa1414, 0xa05050a0, 0xa0a5a5a0, 0x96000000, 0x40804080, 0xa9a8a9a8, 0xaaaaaa44, 0x2a4a5254];
/// Anchor texels of subsets 1 and 2 for each 3-subset partition.
#[rustfmt::skip]
pub const ANCHORS3: [[u8; 2]; 64] = [[3, 15], [3, 8], [15, 8], [15, 3], [8, 15], [3, 15], [15, 3], [15, 8], [8, 15], [8, 15], [6, 15], [6, 15], [6, 15], [5, 15], [3, 15], [3, 8], [3, 15], [3, 8], [8, 15], [15, 3], [3, 15], [3, 8], [6, 15], [10, 8], [5, 3], [8, 15], [8, 6], [6, 10], [8, 15], [5, 15], [15, 10], [15, 8], [8, 15], [15, 3], [3, 15], [5, 10], [6, 10], [10, 8], [8, 9], [15, 10], [15, 6], [3, 15], [15, 8], [5, 15], [15, 3], [15, 6], [15, 6], [15, 8], [3, 15], [15, 3], [5, 15], [5, 15], [5, 15], [8, 15], [5, 15], [10, 15], [5, 15], [10, 15], [8, 15], [13, 15], [15, 3], [12, 15], [3, 15], [3, 8]];

/// Per-mode constants: subsets, partition bits, rotation bits, index-selection bits, colour
/// bits, alpha bits, p-bits per endpoint, shared p-bits per subset, index bits, second index bits.
struct Bc7Mode {
    subsets: u32,
    partition_bits: u32,
    rotation_bits: u32,
    isb_bits: u32,
    colour_bits: u32,
    alpha_bits: u32,
    endpoint_pbits: bool,
    shared_pbits: bool,
    index_bits: u32,
    index2_bits: u32,
}

// A row constructor for the table below: one argument per column of the mode table.
#[allow(clippy::too_many_arguments)]
const fn m(
    subsets: u32,
    partition_bits: u32,
    rotation_bits: u32,
    isb_bits: u32,
    colour_bits: u32,
    alpha_bits: u32,
    endpoint_pbits: bool,
    shared_pbits: bool,
    index_bits: u32,
    index2_bits: u32,
) -> Bc7Mode {
    Bc7Mode {
        subsets,
        partition_bits,
        rotation_bits,
        isb_bits,
        colour_bits,
        alpha_bits,
        endpoint_pbits,
        shared_pbits,
        index_bits,
        index2_bits,
    }
}

const MODES: [Bc7Mode; 8] = [
    m(3, 4, 0, 0, 4, 0, true, false, 3, 0),
    m(2, 6, 0, 0, 6, 0, false, true, 3, 0),
    m(3, 6, 0, 0, 5, 0, false, false, 2, 0),
    m(2, 6, 0, 0, 7, 0, true, false, 2, 0),
    m(1, 0, 2, 1, 5, 6, false, false, 2, 3),
    m(1, 0, 2, 0, 7, 8, false, false, 2, 2),
    m(1, 0, 0, 0, 7, 7, true, false, 4, 0),
    m(2, 6, 0, 0, 5, 5, true, false, 2, 0),
];

/// Reads consecutive bits of a 128-bit little-endian stream.
struct Bits {
    v: u128,
    pos: u32,
}

impl Bits {
    fn read(&mut self, n: u32) -> u32 {
        let r = ((self.v >> self.pos) & ((1u128 << n) - 1)) as u32;
        self.pos += n;
        r
    }
}

fn expand(v: u32, bits: u32) -> u32 {
    (v << (8 - bits)) | (v >> (2 * bits - 8))
}

fn weights(bits: u32) -> &'static [u32] {
    match bits {
        2 => &WEIGHTS2,
        3 => &WEIGHTS3,
        _ => &WEIGHTS4,
    }
}

/// Decodes one block to 16 RGBA8 texels, row-major; reserved blocks decode to all zeros.
pub fn decode_bc7_block(bytes: &[u8; 16]) -> [[u8; 4]; 16] {
    if bytes[0] == 0 {
        return [[0; 4]; 16];
    }
    let mode_number = bytes[0].trailing_zeros();
    let md = &MODES[mode_number as usize];
    let mut bits = Bits {
        v: u128::from_le_bytes(*bytes),
        pos: mode_number + 1,
    };
    let partition = bits.read(md.partition_bits) as usize;
    let rotation = bits.read(md.rotation_bits);
    let isb = bits.read(md.isb_bits);
    let ns = md.subsets as usize;
    // Endpoints [subset * 2 + end][channel], first at stored precision.
    let mut e = [[0u32; 4]; 6];
    for c in 0..3 {
        for ep in e.iter_mut().take(2 * ns) {
            ep[c] = bits.read(md.colour_bits);
        }
    }
    if md.alpha_bits > 0 {
        for ep in e.iter_mut().take(2 * ns) {
            ep[3] = bits.read(md.alpha_bits);
        }
    }
    let (mut cb, mut ab) = (md.colour_bits, md.alpha_bits);
    if md.endpoint_pbits || md.shared_pbits {
        let mut p = [0u32; 6];
        if md.endpoint_pbits {
            for pb in p.iter_mut().take(2 * ns) {
                *pb = bits.read(1);
            }
        } else {
            for s in 0..ns {
                let pb = bits.read(1);
                p[2 * s] = pb;
                p[2 * s + 1] = pb;
            }
        }
        for (ep, pb) in e.iter_mut().zip(p).take(2 * ns) {
            for (c, v) in ep.iter_mut().enumerate() {
                if c < 3 || md.alpha_bits > 0 {
                    *v = (*v << 1) | pb;
                }
            }
        }
        cb += 1;
        if ab > 0 {
            ab += 1;
        }
    }
    for ep in e.iter_mut().take(2 * ns) {
        for v in ep.iter_mut().take(3) {
            *v = expand(*v, cb);
        }
        ep[3] = if ab > 0 { expand(ep[3], ab) } else { 255 };
    }
    let subset_of = |t: usize| -> usize {
        match ns {
            2 => ((PARTITIONS2[partition] >> (2 * t)) & 3) as usize,
            3 => ((PARTITIONS3[partition] >> (2 * t)) & 3) as usize,
            _ => 0,
        }
    };
    let is_anchor = |t: usize| -> bool {
        t == 0
            || match ns {
                2 => t == ANCHORS2[partition] as usize,
                3 => ANCHORS3[partition].contains(&(t as u8)),
                _ => false,
            }
    };
    let mut idx = [0u32; 16];
    for (t, i) in idx.iter_mut().enumerate() {
        *i = bits.read(md.index_bits - u32::from(is_anchor(t)));
    }
    let mut idx2 = [0u32; 16];
    if md.index2_bits > 0 {
        for (t, i) in idx2.iter_mut().enumerate() {
            *i = bits.read(md.index2_bits - u32::from(t == 0));
        }
    }
    std::array::from_fn(|t| {
        let s = subset_of(t);
        let (e0, e1) = (e[2 * s], e[2 * s + 1]);
        let (cw, aw) = if md.index2_bits == 0 {
            let w = weights(md.index_bits)[idx[t] as usize];
            (w, w)
        } else if isb == 0 {
            (
                weights(md.index_bits)[idx[t] as usize],
                weights(md.index2_bits)[idx2[t] as usize],
            )
        } else {
            (
                weights(md.index2_bits)[idx2[t] as usize],
                weights(md.index_bits)[idx[t] as usize],
            )
        };
        let lerp = |a: u32, b: u32, w: u32| (((64 - w) * a + w * b + 32) >> 6) as u8;
        let mut px = [
            lerp(e0[0], e1[0], cw),
            lerp(e0[1], e1[1], cw),
            lerp(e0[2], e1[2], cw),
            lerp(e0[3], e1[3], aw),
        ];
        match rotation {
            1 => px.swap(0, 3),
            2 => px.swap(1, 3),
            3 => px.swap(2, 3),
            _ => {}
        }
        px
    })
}

/// Decodes a row-major grid of BC7 blocks covering `width x height` texels (edge blocks
/// cropped) to row-major RGBA8.
pub fn decode_bc7_image(blocks: &[u8], width: usize, height: usize) -> Result<Vec<[u8; 4]>> {
    let (bw, bh) = (width.div_ceil(4), height.div_ceil(4));
    if blocks.len() != bw * bh * 16 {
        return Err(Error::new(
            ErrorKind::BlockBuffer,
            format!(
                "{} bytes of BC7 blocks for a {width}x{height} image, which needs {bw}x{bh} \
                 blocks = {} bytes",
                blocks.len(),
                bw * bh * 16
            ),
        ));
    }
    let mut out = vec![[0u8; 4]; width * height];
    for (i, chunk) in blocks.chunks_exact(16).enumerate() {
        let (bx, by) = (i % bw, i / bw);
        let texels = decode_bc7_block(chunk.try_into().expect("chunks of 16"));
        for (t, texel) in texels.iter().enumerate() {
            let (x, y) = (bx * 4 + t % 4, by * 4 + t / 4);
            if x < width && y < height {
                out[y * width + x] = *texel;
            }
        }
    }
    Ok(out)
}
