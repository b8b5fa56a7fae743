//! GPU texture descriptions shared by the DDS and KTX2 writers.
//!
//! A [`Texture`] is one mip level of a 2D or 3D (volume) texture whose bytes are already in the
//! GPU layout of its [`TextureFormat`]:
//!
//! ```text
//! block formats (BC5, BC6H, BC7): 16-byte 4x4 blocks, row of blocks after row of blocks, top row
//!     first; a volume stores depth slices one after another, each slice blocked in 2D (4x4x1);
//!     size = ceil(w/4) * ceil(h/4) * depth * 16
//! R16_FLOAT:          one little-endian half per texel, row-major, size = w * h * depth * 2
//! R16G16B16A16_FLOAT: four little-endian halves (R, G, B, A) per texel, size = w * h * depth * 8
//! ```
//!
//! Why raw bytes? The block codecs live in the `bcn` crate and emit blocks; this crate only
//! frames them, so it takes the bytes as they go to the GPU and checks their length.

use half::f16;

use crate::error::{Error, ErrorKind, Result};

/// The texel formats the writers support.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TextureFormat {
    /// BC6H unsigned half-float RGB, 16-byte 4x4 blocks (colour lightmaps).
    Bc6hUf16,
    /// BC7 RGBA unorm (linear), 16-byte 4x4 blocks.
    Bc7Unorm,
    /// BC5 two-channel unorm, 16-byte 4x4 blocks (two 8-byte BC4 halves: red then green).
    Bc5Unorm,
    /// One 16-bit float channel per texel (2 bytes).
    R16Float,
    /// Four 16-bit float channels per texel (8 bytes).
    Rgba16Float,
}

impl TextureFormat {
    /// All formats, for tests that loop over them.
    pub const ALL: [Self; 5] = [
        Self::Bc6hUf16,
        Self::Bc7Unorm,
        Self::Bc5Unorm,
        Self::R16Float,
        Self::Rgba16Float,
    ];

    /// Whether texels are stored in 4x4 blocks.
    pub const fn is_block_compressed(self) -> bool {
        matches!(self, Self::Bc6hUf16 | Self::Bc7Unorm | Self::Bc5Unorm)
    }

    /// Bytes per block (block formats) or per texel (uncompressed formats).
    pub const fn block_bytes(self) -> u32 {
        match self {
            Self::Bc6hUf16 | Self::Bc7Unorm | Self::Bc5Unorm => 16,
            Self::R16Float => 2,
            Self::Rgba16Float => 8,
        }
    }

    /// Texels per block side: 4 for block formats, 1 otherwise.
    pub const fn block_side(self) -> u32 {
        if self.is_block_compressed() { 4 } else { 1 }
    }

    /// The `DXGI_FORMAT` value written in a DDS DX10 header.
    pub const fn dxgi_format(self) -> u32 {
        match self {
            Self::Bc6hUf16 => 95,
            Self::Bc7Unorm => 98,
            Self::Bc5Unorm => 83,
            Self::R16Float => 54,
            Self::Rgba16Float => 10,
        }
    }

    /// The `VkFormat` value written in a KTX2 header.
    ///
    /// BC6H unsigned is `VK_FORMAT_BC6H_UFLOAT_BLOCK` = 143 (144 is `BC6H_SFLOAT`, the signed
    /// variant; Vulkan orders them BC5_UNORM 141, BC5_SNORM 142, BC6H_UFLOAT 143, BC6H_SFLOAT
    /// 144, BC7_UNORM 145).
    pub const fn vk_format(self) -> u32 {
        match self {
            Self::Bc6hUf16 => 143,
            Self::Bc7Unorm => 145,
            Self::Bc5Unorm => 141,
            Self::R16Float => 76,
            Self::Rgba16Float => 97,
        }
    }
}

/// Width, height and depth of a texture; depth 1 with [`Dimension::D2`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Dimension {
    /// A 2D texture.
    D2 {
        /// Texels per row.
        width: u32,
        /// Rows.
        height: u32,
    },
    /// A 3D (volume) texture.
    D3 {
        /// Texels per row.
        width: u32,
        /// Rows per slice.
        height: u32,
        /// Slices.
        depth: u32,
    },
}

impl Dimension {
    /// Texels per row.
    pub const fn width(self) -> u32 {
        match self {
            Self::D2 { width, .. } | Self::D3 { width, .. } => width,
        }
    }

    /// Rows.
    pub const fn height(self) -> u32 {
        match self {
            Self::D2 { height, .. } | Self::D3 { height, .. } => height,
        }
    }

    /// Slices (1 for 2D).
    pub const fn depth(self) -> u32 {
        match self {
            Self::D2 { .. } => 1,
            Self::D3 { depth, .. } => depth,
        }
    }

    /// Whether this is a volume.
    pub const fn is_3d(self) -> bool {
        matches!(self, Self::D3 { .. })
    }
}

/// One mip level of a 2D or 3D texture, bytes in GPU layout (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Texture<'a> {
    /// Texel format of `data`.
    pub format: TextureFormat,
    /// Size.
    pub dimension: Dimension,
    /// The texels or blocks, [`Texture::expected_len`] bytes.
    pub data: &'a [u8],
}

impl Texture<'_> {
    /// Bytes the data must have: blocks (or texels) per slice times depth times block bytes.
    /// `None` when that overflows `u64`.
    pub fn expected_len(format: TextureFormat, dimension: Dimension) -> Option<u64> {
        let side = u64::from(format.block_side());
        let bx = u64::from(dimension.width()).div_ceil(side);
        let by = u64::from(dimension.height()).div_ceil(side);
        bx.checked_mul(by)?
            .checked_mul(u64::from(dimension.depth()))?
            .checked_mul(u64::from(format.block_bytes()))
    }

    /// Bytes of one row of blocks (or texels) of one slice.
    pub fn row_pitch(&self) -> u64 {
        let side = u64::from(self.format.block_side());
        u64::from(self.dimension.width()).div_ceil(side) * u64::from(self.format.block_bytes())
    }

    /// Checks non-zero sizes and the data length.
    pub fn validate(&self) -> Result<()> {
        let d = self.dimension;
        if d.width() == 0 || d.height() == 0 || d.depth() == 0 {
            return Err(Error::new(
                ErrorKind::InvalidInput,
                format!(
                    "texture is {}x{}x{}; every size must be at least 1",
                    d.width(),
                    d.height(),
                    d.depth()
                ),
            ));
        }
        let expected = Self::expected_len(self.format, d).ok_or_else(|| {
            Error::new(
                ErrorKind::InvalidInput,
                "texture size overflows 64-bit byte counts",
            )
        })?;
        if self.data.len() as u64 != expected {
            return Err(Error::new(
                ErrorKind::InvalidInput,
                format!(
                    "{:?} texture of {}x{}x{} needs {expected} bytes of data, got {}",
                    self.format,
                    d.width(),
                    d.height(),
                    d.depth(),
                    self.data.len()
                ),
            ));
        }
        Ok(())
    }
}

/// Little-endian bytes of half floats, the layout of `R16_FLOAT` and `R16G16B16A16_FLOAT` data.
pub fn f16_to_le_bytes(values: &[f16]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Little-endian half bytes of `f32` values (rounded to nearest even).
pub fn f32_to_f16_le_bytes(values: &[f32]) -> Vec<u8> {
    values
        .iter()
        .flat_map(|&v| f16::from_f32(v).to_le_bytes())
        .collect()
}
