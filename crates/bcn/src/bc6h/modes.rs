//! The BC6H mode tables: interpolation weights, the 32 two-region partitions and their anchors,
//! and per mode its header (mode bits, regions, precision, delta widths) and the bit layout of its
//! endpoints ([`Segment`] runs transcribed from the specification), checked at compile time.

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
