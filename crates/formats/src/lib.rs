//! Kiln's file formats: what every stage writes its outputs as.
//!
//! - [`Image`]: a plain multi-channel `f32` image (named channels, interleaved, row 0 first = glTF
//!   v = 0) that the writers take and the EXR reader returns.
//! - OpenEXR ([`exr_to_bytes`], [`write_exr`], [`exr_from_bytes`], [`read_exr`],
//!   [`read_sky_rgb`], [`sky_rgb_from_bytes`]): any number of named channels, f32 or f16, chosen lossless compression,
//!   deterministic bytes; the reader maps channels by name and checks [`ReadLimits`] before it
//!   allocates.
//! - GPU textures ([`Texture`], [`TextureFormat`]): DDS with the DX10 header ([`dds_to_bytes`]) and
//!   KTX2 with a basic Data Format Descriptor ([`ktx2_to_bytes`]), 2D and 3D, BC6H, BC7, BC5,
//!   R16F and RGBA16F, one level; minimal bounded readers [`parse_dds`] and [`parse_ktx2`].
//! - PNG previews ([`png_preview_to_bytes`]): exposure, a tone curve, sRGB, 8 bits.
//!
//! Every `write_*` function goes through [`write_atomic`] (temporary file in the same folder,
//! then rename), so no reader ever sees a half-written file; every writer also has a `*_to_bytes`
//! twin for the content-addressed cache. Errors are [`Error`]s carrying an [`ErrorKind`], the file
//! and a message saying what to fix.
//!
//! ```
//! use formats::{exr_from_bytes, exr_to_bytes, Channels, ExrOptions, Image, ReadLimits};
//!
//! // A 2x1 RGBA image: a red pixel, then a half-transparent white one.
//! let image = Image::from_data(
//!     2, 1, &["R", "G", "B", "A"],
//!     vec![1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.5],
//! )?;
//! let bytes = exr_to_bytes(&image, &ExrOptions::f32())?;
//! // EXR stores channels sorted by name (A, B, G, R); ask for them back in any order.
//! let back = exr_from_bytes(&bytes, Channels::Named(&["A", "R"]), &ReadLimits::default())?;
//! assert_eq!(back.data, vec![1.0, 1.0, 0.5, 1.0]);
//! # Ok::<(), formats::Error>(())
//! ```
//!
//! Why these dependencies: `exr` (OpenEXR, prescribed), `png` (previews), `half` (f16 channels
//! and BC6H's half floats), `tempfile` (the temp file of `write_atomic`).

mod atomic;
pub mod dds;
mod error;
pub mod exr_io;
mod image;
pub mod ktx;
pub mod preview;
pub mod texture;

pub use atomic::write_atomic;
pub use dds::{DdsInfo, dds_to_bytes, parse_dds, write_dds};
pub use error::{Error, ErrorKind, Result};
pub use exr_io::{
    Channels, ExrCompression, ExrOptions, ExrPixel, ReadLimits, exr_from_bytes, exr_to_bytes,
    read_exr, read_sky_rgb, sky_rgb_from_bytes, write_exr,
};
pub use image::Image;
pub use ktx::{Ktx2Info, ktx2_to_bytes, parse_ktx2, write_ktx2};
pub use preview::{PreviewSettings, Tonemap, png_preview_to_bytes, write_png_preview};
pub use texture::{Dimension, Texture, TextureFormat, f16_to_le_bytes, f32_to_f16_le_bytes};
