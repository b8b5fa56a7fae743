//! The BC6H block as stored: [`RawBlock`] bytes, the parsed [`Bc6hBlock`] with every field as
//! stored, and the bit stream between them ([`Bc6hBlock::parse`], [`Bc6hBlock::validate`],
//! [`Bc6hBlock::pack`]).

use super::modes::{Mode, anchors};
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
    pub(super) const fn signed(self) -> bool {
        matches!(self, Signedness::Signed)
    }
}

/// Per-texel interpolation data: the texel is `interpolate(e[region][0], e[region][1], weight)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct TexelWeight {
    /// Region (0 or 1) whose endpoints the texel interpolates.
    pub region: u8,
    /// The stored index.
    pub index: u8,
    /// The weight of the second endpoint, out of 64 (from [`WEIGHTS3`](super::WEIGHTS3) or
    /// [`WEIGHTS4`](super::WEIGHTS4)).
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

pub(super) fn get_bits(v: u128, pos: u32, len: u32) -> u32 {
    ((v >> pos) & ((1u128 << len) - 1)) as u32
}

pub(super) fn reverse_bits(v: u32, len: u32) -> u32 {
    v.reverse_bits() >> (32 - len)
}

pub(super) const fn sign_extend(v: i32, bits: u32) -> i32 {
    let shift = 32 - bits;
    (v << shift) >> shift
}

pub(super) const fn mask(bits: u32) -> i32 {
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
}
