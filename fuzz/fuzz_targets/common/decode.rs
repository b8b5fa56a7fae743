//! Shared by the DDS and KTX2 targets: decode what a texture parser accepted.

use formats::{Dimension, TextureFormat};

/// Largest texel count decoded per input (decoding allocates per texel).
const MAX_DECODED_TEXELS: u64 = 1 << 12;

/// Decodes small 2D block-compressed data with the `bcn` decoders, which must accept whatever
/// the parser accepted (the parser checked the length against the header's size).
pub fn decode(format: TextureFormat, dimension: Dimension, data: &[u8]) {
    let Dimension::D2 { width, height } = dimension else {
        return;
    };
    if u64::from(width) * u64::from(height) > MAX_DECODED_TEXELS {
        return;
    }
    let (w, h) = (width as usize, height as usize);
    let ok = match format {
        TextureFormat::Bc6hUf16 => {
            bcn::bc6h::decode_image(data, w, h, bcn::bc6h::Signedness::Unsigned).is_ok()
        }
        TextureFormat::Bc7Unorm => bcn::bc7::decode_bc7_image(data, w, h).is_ok(),
        TextureFormat::Bc5Unorm => {
            bcn::bc5::decode_bc5_image(data, w, h, bcn::bc5::Norm::Unorm).is_ok()
        }
        TextureFormat::R16Float | TextureFormat::Rgba16Float => true,
    };
    assert!(ok, "parsed {format:?} {w}x{h} does not decode");
}
