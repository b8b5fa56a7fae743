//! DDS files with the DX10 extension header, for 2D and 3D textures with one mip level.
//!
//! Layout (all fields little-endian `u32`; sizes asserted at compile time):
//!
//! ```text
//! offset size  field
//!      0    4  magic "DDS "
//!      4  124  DDS_HEADER
//!                0 dwSize = 124
//!                4 dwFlags = CAPS|HEIGHT|WIDTH|PIXELFORMAT|MIPMAPCOUNT (0x2_1007)
//!                          | LINEARSIZE 0x8_0000 (block formats) or PITCH 0x8 (uncompressed)
//!                          | DEPTH 0x80_0000 (volumes)
//!                8 dwHeight     12 dwWidth
//!               16 dwPitchOrLinearSize: bytes of one slice (block formats) or of one row
//!               20 dwDepth (volumes; 0 otherwise)     24 dwMipMapCount = 1
//!               28 dwReserved1[11] = 0
//!               72 DDS_PIXELFORMAT (32 bytes): dwSize = 32, dwFlags = FOURCC (0x4),
//!                  dwFourCC = "DX10", bit counts and masks 0
//!              104 dwCaps = TEXTURE 0x1000 (| COMPLEX 0x8 for volumes)
//!              108 dwCaps2 = VOLUME 0x20_0000 for volumes
//!              112 dwCaps3, dwCaps4, dwReserved2 = 0
//!    128   20  DDS_HEADER_DXT10: dxgiFormat, resourceDimension (3 = 2D, 4 = 3D),
//!              miscFlag = 0, arraySize = 1, miscFlags2 = 0 (alpha mode unknown)
//!    148    -  data: Texture::expected_len bytes (see crate::texture)
//! ```
//!
//! Why always DX10? BC6H, BC7 and the half formats have no legacy FourCC that every reader
//! agrees on; the DX10 header names them exactly by `DXGI_FORMAT`.
//!
//! References: Microsoft, "DDS_HEADER structure", "DDS_HEADER_DXT10 structure"
//! (<https://learn.microsoft.com/windows/win32/direct3ddds/dds-header>).

use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::{Error, ErrorKind, Result};
use crate::texture::{Dimension, Texture, TextureFormat};

/// The magic bytes, "DDS ".
pub const DDS_MAGIC: [u8; 4] = *b"DDS ";
/// Size of `DDS_HEADER` (its `dwSize` field).
pub const DDS_HEADER_LEN: usize = 124;
/// Size of `DDS_HEADER_DXT10`.
pub const DDS_DX10_HEADER_LEN: usize = 20;
/// Offset of the texel data: magic + header + DX10 header.
pub const DDS_DATA_OFFSET: usize = 4 + DDS_HEADER_LEN + DDS_DX10_HEADER_LEN;
const _: () = assert!(DDS_DATA_OFFSET == 148);
const PIXEL_FORMAT_OFFSET: usize = 4 + 72;
const _: () = assert!(PIXEL_FORMAT_OFFSET + 32 + 20 == 4 + DDS_HEADER_LEN);

const DDSD_CAPS: u32 = 0x1;
const DDSD_HEIGHT: u32 = 0x2;
const DDSD_WIDTH: u32 = 0x4;
const DDSD_PITCH: u32 = 0x8;
const DDSD_PIXELFORMAT: u32 = 0x1000;
const DDSD_MIPMAPCOUNT: u32 = 0x2_0000;
const DDSD_LINEARSIZE: u32 = 0x8_0000;
const DDSD_DEPTH: u32 = 0x80_0000;
const DDPF_FOURCC: u32 = 0x4;
const DDSCAPS_COMPLEX: u32 = 0x8;
const DDSCAPS_TEXTURE: u32 = 0x1000;
const DDSCAPS2_VOLUME: u32 = 0x20_0000;
const DIMENSION_TEXTURE2D: u32 = 3;
const DIMENSION_TEXTURE3D: u32 = 4;

/// Encodes `texture` as a DDS file with a DX10 header. See the module docs for the layout.
pub fn dds_to_bytes(texture: &Texture<'_>) -> Result<Vec<u8>> {
    texture.validate()?;
    let d = texture.dimension;
    let block = texture.format.is_block_compressed();
    let pitch_or_linear = if block {
        texture.row_pitch() * u64::from(d.height()).div_ceil(4)
    } else {
        texture.row_pitch()
    };
    let pitch_or_linear = u32::try_from(pitch_or_linear).map_err(|_| {
        Error::new(
            ErrorKind::InvalidInput,
            "a texture slice over 4 GiB does not fit a DDS header",
        )
    })?;
    let mut flags = DDSD_CAPS | DDSD_HEIGHT | DDSD_WIDTH | DDSD_PIXELFORMAT | DDSD_MIPMAPCOUNT;
    flags |= if block { DDSD_LINEARSIZE } else { DDSD_PITCH };
    let (depth, caps, caps2, dimension) = if d.is_3d() {
        (
            d.depth(),
            DDSCAPS_TEXTURE | DDSCAPS_COMPLEX,
            DDSCAPS2_VOLUME,
            DIMENSION_TEXTURE3D,
        )
    } else {
        (0, DDSCAPS_TEXTURE, 0, DIMENSION_TEXTURE2D)
    };
    if d.is_3d() {
        flags |= DDSD_DEPTH;
    }

    let mut out = Vec::with_capacity(DDS_DATA_OFFSET + texture.data.len());
    out.extend_from_slice(&DDS_MAGIC);
    let header: [u32; 31] = {
        let mut h = [0u32; 31];
        h[0] = DDS_HEADER_LEN as u32;
        h[1] = flags;
        h[2] = d.height();
        h[3] = d.width();
        h[4] = pitch_or_linear;
        h[5] = depth;
        h[6] = 1; // mip count
        // h[7..18]: reserved
        h[18] = 32; // DDS_PIXELFORMAT.dwSize
        h[19] = DDPF_FOURCC;
        h[20] = u32::from_le_bytes(*b"DX10");
        // h[21..26]: bit count and masks
        h[26] = caps;
        h[27] = caps2;
        h
    };
    header
        .iter()
        .for_each(|w| out.extend_from_slice(&w.to_le_bytes()));
    let dx10 = [texture.format.dxgi_format(), dimension, 0, 1, 0];
    dx10.iter()
        .for_each(|w| out.extend_from_slice(&w.to_le_bytes()));
    debug_assert_eq!(out.len(), DDS_DATA_OFFSET);
    out.extend_from_slice(texture.data);
    Ok(out)
}

/// Writes `texture` to `path` as DDS, atomically.
pub fn write_dds(path: impl AsRef<Path>, texture: &Texture<'_>) -> Result<()> {
    let path = path.as_ref();
    let bytes = dds_to_bytes(texture).map_err(|e| e.at(path))?;
    write_atomic(path, &bytes)
}

/// What [`parse_dds`] found in a DX10 DDS file written by this crate (or compatible).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DdsInfo<'a> {
    /// The texel format from the DX10 header.
    pub format: TextureFormat,
    /// Size, 3D when the DX10 resource dimension says so.
    pub dimension: Dimension,
    /// `dwFlags` of the main header.
    pub flags: u32,
    /// `dwPitchOrLinearSize`.
    pub pitch_or_linear_size: u32,
    /// `dwMipMapCount`.
    pub mip_count: u32,
    /// The texel data (borrowed, never copied), exactly `Texture::expected_len` bytes.
    pub data: &'a [u8],
}

/// Parses a single-level DX10 DDS file in one of the [`TextureFormat`]s.
///
/// A minimal reader: it checks the magic, header sizes, FourCC, format, dimension and that the
/// file holds exactly the bytes the header declares; it borrows the data, so a header declaring
/// a huge size costs nothing and is answered with [`ErrorKind::Truncated`].
pub fn parse_dds(bytes: &[u8]) -> Result<DdsInfo<'_>> {
    if bytes.len() < 4 || bytes[..4] != DDS_MAGIC {
        return Err(Error::new(
            ErrorKind::BadMagic,
            "not a DDS file: it does not start with 'DDS '",
        ));
    }
    if bytes.len() < DDS_DATA_OFFSET {
        return Err(Error::new(
            ErrorKind::Truncated,
            format!(
                "{} bytes is too short for DDS headers ({DDS_DATA_OFFSET})",
                bytes.len()
            ),
        ));
    }
    let word = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let malformed = |m: String| Error::new(ErrorKind::Malformed, m);
    if word(4) != DDS_HEADER_LEN as u32 || word(PIXEL_FORMAT_OFFSET) != 32 {
        return Err(malformed(
            "DDS header size fields are not 124 and 32".into(),
        ));
    }
    if word(PIXEL_FORMAT_OFFSET + 8) != u32::from_le_bytes(*b"DX10") {
        return Err(Error::new(
            ErrorKind::Unsupported,
            "DDS file has no DX10 header",
        ));
    }
    let (flags, height, width, pitch, depth, mips) =
        (word(8), word(12), word(16), word(20), word(24), word(28));
    let dx = 4 + DDS_HEADER_LEN;
    let dxgi = word(dx);
    let format = TextureFormat::ALL
        .into_iter()
        .find(|f| f.dxgi_format() == dxgi)
        .ok_or_else(|| {
            Error::new(
                ErrorKind::Unsupported,
                format!("DXGI format {dxgi} is not read"),
            )
        })?;
    let dimension = match word(dx + 4) {
        DIMENSION_TEXTURE2D => Dimension::D2 { width, height },
        DIMENSION_TEXTURE3D => Dimension::D3 {
            width,
            height,
            depth,
        },
        other => {
            return Err(Error::new(
                ErrorKind::Unsupported,
                format!("resource dimension {other}"),
            ));
        }
    };
    if word(dx + 12) != 1 || mips > 1 {
        return Err(Error::new(
            ErrorKind::Unsupported,
            "only one array layer and one mip level are read",
        ));
    }
    let expected = Texture::expected_len(format, dimension)
        .ok_or_else(|| malformed("declared texture size overflows".into()))?;
    let available = (bytes.len() - DDS_DATA_OFFSET) as u64;
    if available < expected {
        return Err(Error::new(
            ErrorKind::Truncated,
            format!("the header declares {expected} bytes of data, the file has {available}"),
        ));
    }
    if available > expected {
        return Err(malformed(format!(
            "{} bytes after the declared data",
            available - expected
        )));
    }
    let texture = Texture {
        format,
        dimension,
        data: &bytes[DDS_DATA_OFFSET..],
    };
    texture.validate()?;
    Ok(DdsInfo {
        format,
        dimension,
        flags,
        pitch_or_linear_size: pitch,
        mip_count: mips,
        data: texture.data,
    })
}
