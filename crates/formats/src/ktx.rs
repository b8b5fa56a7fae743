//! KTX 2.0 files: one level of a 2D or 3D texture, no supercompression, with a basic Data
//! Format Descriptor.
//!
//! Layout (little-endian; offsets asserted at compile time):
//!
//! ```text
//! offset size  field
//!      0   12  identifier AB 4B 54 58 20 32 30 BB 0D 0A 1A 0A ("«KTX 20»\r\n\x1A\n")
//!     12   36  vkFormat, typeSize (1 for block formats, 2 for half formats), pixelWidth,
//!              pixelHeight, pixelDepth (0 for 2D), layerCount = 0, faceCount = 1,
//!              levelCount = 1, supercompressionScheme = 0            (9 x u32)
//!     48   32  index: dfdByteOffset, dfdByteLength, kvdByteOffset, kvdByteLength (u32),
//!              sgdByteOffset = 0, sgdByteLength = 0 (u64)
//!     80   24  level index, level 0: byteOffset, byteLength, uncompressedByteLength (u64)
//!    104    -  DFD: dfdTotalSize (u32), then one basic descriptor block:
//!                word 0  vendorId 0 (17 bits) | descriptorType 0 (15 bits)
//!                word 1  versionNumber 2 (16 bits) | descriptorBlockSize 24 + 16 n (16 bits)
//!                word 2  colorModel | colorPrimaries BT709 = 1 | transferFunction LINEAR = 1
//!                        | flags 0 (straight alpha)                   (one byte each)
//!                word 3  texelBlockDimension0..3 minus one: 3,3,0,0 (BC) or 0,0,0,0
//!                word 4-5 bytesPlane0..7: 16 (BC), 2 (R16F) or 8 (RGBA16F), rest 0
//!                n samples of 16 bytes: bitOffset (u16), bitLength - 1 (u8),
//!                        channelType (4 bits) | qualifiers (4 bits: LINEAR 1, EXPONENT 2,
//!                        SIGNED 4, FLOAT 8), samplePosition0..3 (u8), sampleLower, sampleUpper
//!      -    -  key/value data: one entry "KTXwriter" = "kiln formats <version>", padded to 4
//!      -    -  zero padding to a multiple of lcm(texel block bytes, 4), then level 0's bytes
//! ```
//!
//! Colour models and samples written:
//!
//! ```text
//! BC6H_UFLOAT (143)   model BC6H 133, one 128-bit sample, channel 0, FLOAT, lower 0, upper 1.0f
//! BC7_UNORM (145)     model BC7 134, one 128-bit sample, channel 0, lower 0, upper 0xFFFFFFFF
//! BC5_UNORM (141)     model BC5 132 (131 is BC4), samples red (bits 0..64) and green (64..128), unorm
//! R16_SFLOAT (76)     model RGBSDA 1, sample R: 16 bits, FLOAT|SIGNED, lower -1.0f, upper 1.0f
//! R16G16B16A16_SFLOAT (97)  RGBSDA, samples R, G, B, A (channel 15) at bits 0, 16, 32, 48
//! ```
//!
//! Why KTX2 beside DDS? glTF's `KHR_texture_basisu` ecosystem, Vulkan and WebGPU loaders read
//! KTX2 and its DFD says unambiguously how to interpret the bytes; DDS is what D3D engines load.
//!
//! References: Khronos, "KTX File Format Specification 2.0"
//! (<https://registry.khronos.org/KTX/specs/2.0/ktxspec.v2.html>); "Khronos Data Format
//! Specification 1.3", section 5 (basic descriptor block).

use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::{Error, ErrorKind, Result};
use crate::texture::{Dimension, Texture, TextureFormat};

/// The 12-byte KTX2 identifier.
pub const KTX2_IDENTIFIER: [u8; 12] = [
    0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A,
];
/// Offset of the index (after identifier and nine header words).
pub const KTX2_INDEX_OFFSET: usize = 12 + 9 * 4;
/// Offset of the level index.
pub const KTX2_LEVEL_INDEX_OFFSET: usize = KTX2_INDEX_OFFSET + 4 * 4 + 2 * 8;
/// Offset of the DFD for a one-level file.
pub const KTX2_DFD_OFFSET: usize = KTX2_LEVEL_INDEX_OFFSET + 3 * 8;
const _: () = assert!(KTX2_INDEX_OFFSET == 48 && KTX2_LEVEL_INDEX_OFFSET == 80);
const _: () = assert!(KTX2_DFD_OFFSET == 104);

/// The `KTXwriter` value this crate writes.
pub const KTX_WRITER: &str = concat!("kiln formats ", env!("CARGO_PKG_VERSION"));

const MODEL_RGBSDA: u8 = 1;
const MODEL_BC5: u8 = 132;
const MODEL_BC6H: u8 = 133;
const MODEL_BC7: u8 = 134;
const PRIMARIES_BT709: u8 = 1;
const TRANSFER_LINEAR: u8 = 1;
const QUALIFIER_SIGNED: u8 = 0x4;
const QUALIFIER_FLOAT: u8 = 0x8;
const F32_ONE: u32 = 0x3F80_0000;
const F32_MINUS_ONE: u32 = 0xBF80_0000;

/// One DFD sample: (bit offset, bit length, channel type, qualifiers, lower, upper).
type Sample = (u16, u8, u8, u8, u32, u32);

/// The basic DFD block for `format` (without the leading dfdTotalSize word).
fn basic_dfd(format: TextureFormat) -> Vec<u8> {
    let half = |channel: u8, offset: u16| -> Sample {
        (
            offset,
            16,
            channel,
            QUALIFIER_FLOAT | QUALIFIER_SIGNED,
            F32_MINUS_ONE,
            F32_ONE,
        )
    };
    let (model, samples): (u8, Vec<Sample>) = match format {
        TextureFormat::Bc6hUf16 => (MODEL_BC6H, vec![(0, 128, 0, QUALIFIER_FLOAT, 0, F32_ONE)]),
        TextureFormat::Bc7Unorm => (MODEL_BC7, vec![(0, 128, 0, 0, 0, u32::MAX)]),
        TextureFormat::Bc5Unorm => (
            MODEL_BC5,
            vec![(0, 64, 0, 0, 0, u32::MAX), (64, 64, 1, 0, 0, u32::MAX)],
        ),
        TextureFormat::R16Float => (MODEL_RGBSDA, vec![half(0, 0)]),
        TextureFormat::Rgba16Float => (
            MODEL_RGBSDA,
            vec![half(0, 0), half(1, 16), half(2, 32), half(15, 48)],
        ),
    };
    let block_size = 24 + 16 * samples.len();
    let mut out = Vec::with_capacity(block_size);
    out.extend_from_slice(&0u32.to_le_bytes()); // vendorId 0, descriptorType 0
    out.extend_from_slice(&2u16.to_le_bytes()); // versionNumber
    out.extend_from_slice(&(block_size as u16).to_le_bytes());
    out.extend_from_slice(&[model, PRIMARIES_BT709, TRANSFER_LINEAR, 0]);
    let dim = if format.is_block_compressed() { 3 } else { 0 };
    out.extend_from_slice(&[dim, dim, 0, 0]);
    let mut planes = [0u8; 8];
    planes[0] = format.block_bytes() as u8;
    out.extend_from_slice(&planes);
    for (offset, length, channel, qualifiers, lower, upper) in samples {
        out.extend_from_slice(&offset.to_le_bytes());
        out.push(length - 1);
        out.push(channel | (qualifiers << 4));
        out.extend_from_slice(&[0, 0, 0, 0]); // sample position: the block origin
        out.extend_from_slice(&lower.to_le_bytes());
        out.extend_from_slice(&upper.to_le_bytes());
    }
    debug_assert_eq!(out.len(), block_size);
    out
}

/// Encodes `texture` as a KTX2 file. See the module docs for the layout.
pub fn ktx2_to_bytes(texture: &Texture<'_>) -> Result<Vec<u8>> {
    texture.validate()?;
    let d = texture.dimension;
    let format = texture.format;
    let type_size: u32 = if format.is_block_compressed() { 1 } else { 2 };

    let block = basic_dfd(format);
    let dfd_len = 4 + block.len();
    let kvd_offset = KTX2_DFD_OFFSET + dfd_len;
    let mut kvd = Vec::new();
    let entry_len = "KTXwriter".len() + 1 + KTX_WRITER.len() + 1;
    kvd.extend_from_slice(&(entry_len as u32).to_le_bytes());
    kvd.extend_from_slice(b"KTXwriter\0");
    kvd.extend_from_slice(KTX_WRITER.as_bytes());
    kvd.push(0);
    kvd.resize(kvd.len().next_multiple_of(4), 0);
    let align = lcm(format.block_bytes() as usize, 4);
    let level_offset = (kvd_offset + kvd.len()).next_multiple_of(align);
    let level_len = texture.data.len() as u64;

    let mut out = Vec::with_capacity(level_offset + texture.data.len());
    out.extend_from_slice(&KTX2_IDENTIFIER);
    let depth = if d.is_3d() { d.depth() } else { 0 };
    let header = [
        format.vk_format(),
        type_size,
        d.width(),
        d.height(),
        depth,
        0,
        1,
        1,
        0,
    ];
    header
        .iter()
        .for_each(|w| out.extend_from_slice(&w.to_le_bytes()));
    let u32_field = |v: usize| {
        u32::try_from(v)
            .map_err(|_| Error::new(ErrorKind::InvalidInput, "KTX2 metadata over 4 GiB"))
    };
    for v in [KTX2_DFD_OFFSET, dfd_len, kvd_offset, kvd.len()] {
        out.extend_from_slice(&u32_field(v)?.to_le_bytes());
    }
    out.extend_from_slice(&0u64.to_le_bytes()); // sgdByteOffset
    out.extend_from_slice(&0u64.to_le_bytes()); // sgdByteLength
    for v in [level_offset as u64, level_len, level_len] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    debug_assert_eq!(out.len(), KTX2_DFD_OFFSET);
    out.extend_from_slice(&(dfd_len as u32).to_le_bytes());
    out.extend_from_slice(&block);
    out.extend_from_slice(&kvd);
    out.resize(level_offset, 0);
    out.extend_from_slice(texture.data);
    Ok(out)
}

/// Writes `texture` to `path` as KTX2, atomically.
pub fn write_ktx2(path: impl AsRef<Path>, texture: &Texture<'_>) -> Result<()> {
    let path = path.as_ref();
    let bytes = ktx2_to_bytes(texture).map_err(|e| e.at(path))?;
    write_atomic(path, &bytes)
}

/// What [`parse_ktx2`] found in a one-level KTX2 file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ktx2Info<'a> {
    /// Format from `vkFormat`.
    pub format: TextureFormat,
    /// Size; 3D when `pixelDepth` is non-zero.
    pub dimension: Dimension,
    /// `typeSize`.
    pub type_size: u32,
    /// The basic DFD block (after `dfdTotalSize`), borrowed.
    pub dfd_block: &'a [u8],
    /// Level 0's bytes, borrowed, exactly `Texture::expected_len` long.
    pub data: &'a [u8],
}

/// Parses a one-level, non-supercompressed KTX2 file in one of the [`TextureFormat`]s.
///
/// A minimal reader: offsets and lengths are checked against the file length before any slice
/// is taken, nothing is allocated, so declared sizes cannot cause large allocations.
pub fn parse_ktx2(bytes: &[u8]) -> Result<Ktx2Info<'_>> {
    if bytes.len() < 12 || bytes[..12] != KTX2_IDENTIFIER {
        return Err(Error::new(
            ErrorKind::BadMagic,
            "not a KTX2 file: the identifier is missing",
        ));
    }
    if bytes.len() < KTX2_DFD_OFFSET {
        return Err(Error::new(
            ErrorKind::Truncated,
            format!(
                "{} bytes is too short for the KTX2 header ({KTX2_DFD_OFFSET})",
                bytes.len()
            ),
        ));
    }
    let u32_at =
        |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let u64_at = |i: usize| u64::from(u32_at(i)) | (u64::from(u32_at(i + 4)) << 32);
    let vk = u32_at(12);
    let format = TextureFormat::ALL
        .into_iter()
        .find(|f| f.vk_format() == vk)
        .ok_or_else(|| Error::new(ErrorKind::Unsupported, format!("vkFormat {vk} is not read")))?;
    let (type_size, width, height, depth) = (u32_at(16), u32_at(20), u32_at(24), u32_at(28));
    let (layers, faces, levels, scheme) = (u32_at(32), u32_at(36), u32_at(40), u32_at(44));
    if layers > 1 || faces != 1 || levels > 1 || scheme != 0 {
        return Err(Error::new(
            ErrorKind::Unsupported,
            "only one level, one face, no array and no supercompression are read",
        ));
    }
    let dimension = if depth == 0 {
        Dimension::D2 { width, height }
    } else {
        Dimension::D3 {
            width,
            height,
            depth,
        }
    };
    let slice = |offset: u64, len: u64, what: &str| -> Result<&[u8]> {
        let end = offset
            .checked_add(len)
            .filter(|&e| e <= bytes.len() as u64)
            .ok_or_else(|| {
                Error::new(
                    ErrorKind::Truncated,
                    format!(
                        "{what} at {offset}+{len} lies past the end of the file ({})",
                        bytes.len()
                    ),
                )
            })?;
        Ok(&bytes[offset as usize..end as usize])
    };
    let dfd = slice(u64::from(u32_at(48)), u64::from(u32_at(52)), "the DFD")?;
    if dfd.len() < 4 + 24 {
        return Err(Error::new(
            ErrorKind::Malformed,
            "the DFD is shorter than one basic block",
        ));
    }
    if !u32_at(48).is_multiple_of(4) {
        return Err(Error::new(
            ErrorKind::Malformed,
            "the DFD offset is not 4-byte aligned",
        ));
    }
    let data = slice(u64_at(80), u64_at(88), "level 0")?;
    let expected = Texture::expected_len(format, dimension)
        .ok_or_else(|| Error::new(ErrorKind::Malformed, "declared texture size overflows"))?;
    if data.len() as u64 != expected {
        return Err(Error::new(
            ErrorKind::Malformed,
            format!(
                "level 0 has {} bytes, the header's size needs {expected}",
                data.len()
            ),
        ));
    }
    Texture {
        format,
        dimension,
        data,
    }
    .validate()?;
    Ok(Ktx2Info {
        format,
        dimension,
        type_size,
        dfd_block: &dfd[4..],
        data,
    })
}

const fn lcm(a: usize, b: usize) -> usize {
    let (mut x, mut y) = (a, b);
    while y != 0 {
        (x, y) = (y, x % y);
    }
    a / x * b
}
