//! A page of BC6H blocks as the pipeline stores it: its size, its blocks, and its decode.

use half::f16;

use crate::bc6h::Signedness;
use crate::error::{Error, ErrorKind, Result};

/// One page of BC6H UF16 blocks: `ceil(width / 4) x ceil(height / 4)` blocks, row-major, 16
/// bytes each (the layout [`crate::encode::encode_bc6h`] writes).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompressedPage {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// The blocks.
    pub blocks: Vec<u8>,
}

impl CompressedPage {
    /// Blocks per row.
    pub fn blocks_wide(&self) -> usize {
        (self.width as usize).div_ceil(4)
    }

    /// Blocks per column.
    pub fn blocks_high(&self) -> usize {
        (self.height as usize).div_ceil(4)
    }

    /// Checks that the sizes are non-zero and `blocks` holds exactly the blocks they need.
    pub fn validate(&self) -> Result<()> {
        let want = self.blocks_wide() * self.blocks_high() * 16;
        if self.width == 0 || self.height == 0 || self.blocks.len() != want {
            return Err(Error::new(
                ErrorKind::BlockBuffer,
                format!(
                    "compressed page is {}x{} with {} bytes of blocks; it needs both sizes \
                     non-zero and {want} bytes",
                    self.width,
                    self.height,
                    self.blocks.len()
                ),
            ));
        }
        Ok(())
    }

    /// Decodes to row-major RGB values.
    pub fn decode(&self) -> Result<Vec<[f32; 3]>> {
        self.validate()?;
        let h = crate::bc6h::decode_image(
            &self.blocks,
            self.width as usize,
            self.height as usize,
            Signedness::Unsigned,
        )?;
        Ok(h.iter()
            .map(|t| t.map(|h| f16::from_bits(h).to_f32()))
            .collect())
    }
}
