//! OpenEXR writing and reading of [`Image`]s with any number of named channels.
//!
//! Written files are single-part scanline images, one pixel type for all channels (32-bit float
//! or 16-bit half), lines in increasing y order, so the file's first scanline is the image's row 0
//! (v = 0 in glTF). The OpenEXR file stores channels sorted by name (`A, B, G, R`; `c0.B, c0.G,
//! c0.R, c1.B, ...`), whatever order the [`Image`] lists them in: the reader therefore maps
//! channels by name, and returns them in the order the caller asks for.
//!
//! ```text
//! file    = magic 76 2f 31 01 | version 2, flags | header attributes ... 00
//!         | offset table (one u64 per chunk) | chunks (y, byte count, compressed lines)
//! chunk   = 1 (none, RLE, ZIPS), 16 (ZIP) or 32 (PIZ) scanlines, channels sorted by name,
//!           each channel's samples for one line contiguous
//! ```
//!
//! Why ZIP by default? It is lossless for half and float data, decoded by every OpenEXR reader
//! in use (OpenEXR, tinyexr, three.js `EXRLoader`, Blender, Nuke), compresses far better than
//! RLE, and reads much faster than PIZ: 2.5x faster on a 2048^2 RGBA half map and 5x on a
//! 27-channel float SH map (`QUALITY.md`). Stage outputs are written once and read by several
//! later stages and by editors, so read time counts more than write time. PIZ writes 2.7x faster
//! and gives smaller files (35% against 39% of raw for half, 69% against 93% for noisy float
//! data); choose it per file with [`ExrCompression::Piz`] where writing or storage dominates.
//!
//! Determinism: the exr crate compresses chunks in parallel but, with increasing line order,
//! writes them in order, and writes no time stamps, so the same image gives the same bytes on any
//! thread count (tested).
//!
//! Reading is bounded: the header is parsed first and the declared pixel and sample counts are
//! checked against [`ReadLimits`] before any pixel buffer is allocated.
//!
//! References: OpenEXR file layout, <https://openexr.com/en/latest/OpenEXRFileLayout.html>;
//! the `exr` crate, <https://docs.rs/exr>.

use std::io::Cursor;
use std::path::Path;

use exr::prelude as x;
use exr::prelude::traits::*;
use half::f16;

use crate::atomic::write_atomic;
use crate::error::{Error, ErrorKind, Result};
use crate::image::Image;

/// The four bytes every OpenEXR file starts with.
pub const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// How the pixel data of a written EXR is compressed. All are lossless.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ExrCompression {
    /// No compression: largest files, fastest to write and read.
    None,
    /// Run-length encoding, one line per chunk: fast, weak on noisy data.
    Rle,
    /// Deflate over 16-line chunks (OpenEXR `ZIP_COMPRESSION`): the default, see the module docs.
    #[default]
    Zip,
    /// Wavelet plus Huffman over 32-line chunks (OpenEXR `PIZ_COMPRESSION`): best on half data.
    Piz,
}

impl ExrCompression {
    /// All variants, for tests and benchmarks that loop over them.
    pub const ALL: [Self; 4] = [Self::None, Self::Rle, Self::Zip, Self::Piz];

    fn to_exr(self) -> x::Compression {
        match self {
            Self::None => x::Compression::Uncompressed,
            Self::Rle => x::Compression::RLE,
            Self::Zip => x::Compression::ZIP16,
            Self::Piz => x::Compression::PIZ,
        }
    }
}

/// The sample type of every channel of a written EXR.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ExrPixel {
    /// 32-bit IEEE float: exact.
    #[default]
    F32,
    /// 16-bit IEEE half: round to nearest even, 11 significant bits (relative error at most
    /// 2^-11), magnitudes above 65504 become infinity.
    F16,
}

/// Options of an EXR write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ExrOptions {
    /// Sample type of all channels.
    pub pixel: ExrPixel,
    /// Compression of the pixel data.
    pub compression: ExrCompression,
}

impl ExrOptions {
    /// 32-bit float, ZIP.
    pub const fn f32() -> Self {
        Self {
            pixel: ExrPixel::F32,
            compression: ExrCompression::Zip,
        }
    }

    /// 16-bit half, ZIP.
    pub const fn f16() -> Self {
        Self {
            pixel: ExrPixel::F16,
            compression: ExrCompression::Zip,
        }
    }

    /// The same options with another compression.
    pub const fn with_compression(mut self, compression: ExrCompression) -> Self {
        self.compression = compression;
        self
    }
}

/// Upper bounds a reader checks a file's header against before allocating pixel buffers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ReadLimits {
    /// Most pixels (width x height) a file may declare.
    pub max_pixels: u64,
    /// Most samples (pixels x channels read) a file may declare.
    pub max_samples: u64,
}

impl Default for ReadLimits {
    /// 2^26 pixels (8192^2) and 2^28 samples (1 GiB of `f32`).
    fn default() -> Self {
        Self {
            max_pixels: 1 << 26,
            max_samples: 1 << 28,
        }
    }
}

/// Which channels a read returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channels<'a> {
    /// Every channel, in the file's order (sorted by name).
    All,
    /// These channels, in this order; a missing one is an [`ErrorKind::MissingChannel`] error.
    Named(&'a [&'a str]),
}

/// Encodes `image` as an OpenEXR file in memory. See the module docs for the layout.
pub fn exr_to_bytes(image: &Image, options: &ExrOptions) -> Result<Vec<u8>> {
    encode(image, options, true)
}

/// [`exr_to_bytes`], compressing chunks on exr's thread pool or on the calling thread only.
fn encode(image: &Image, options: &ExrOptions, parallel: bool) -> Result<Vec<u8>> {
    image.validate()?;
    let n = image.channel_count();
    let mut list: x::SmallVec<[x::AnyChannel<x::FlatSamples>; 4]> = x::SmallVec::new();
    for (c, name) in image.channels.iter().enumerate() {
        let text = x::Text::new_or_none(name).ok_or_else(|| {
            Error::new(
                ErrorKind::InvalidInput,
                format!(
                    "channel name '{name}' has characters outside Latin-1; EXR cannot store it"
                ),
            )
        })?;
        let plane = image.data.iter().skip(c).step_by(n);
        let samples = match options.pixel {
            ExrPixel::F32 => x::FlatSamples::F32(plane.copied().collect()),
            ExrPixel::F16 => x::FlatSamples::F16(plane.map(|&v| f16::from_f32(v)).collect()),
        };
        list.push(x::AnyChannel::new(text, samples));
    }
    let encoding = x::Encoding {
        compression: options.compression.to_exr(),
        blocks: x::Blocks::ScanLines,
        line_order: x::LineOrder::Increasing,
    };
    let layer = x::Layer::new(
        (image.width, image.height),
        x::LayerAttributes::default(),
        encoding,
        x::AnyChannels::sort(list),
    );
    let mut bytes = Vec::new();
    let image = x::Image::from_layer(layer);
    let writer = image.write();
    let written = if parallel {
        writer.to_buffered(Cursor::new(&mut bytes))
    } else {
        writer.non_parallel().to_buffered(Cursor::new(&mut bytes))
    };
    written.map_err(|e| {
        Error::new(ErrorKind::Encode, format!("EXR encoding failed: {e}")).with_source(e)
    })?;
    Ok(bytes)
}

/// Writes `image` to `path` as OpenEXR, atomically (see [`write_atomic`]).
pub fn write_exr(path: impl AsRef<Path>, image: &Image, options: &ExrOptions) -> Result<()> {
    let path = path.as_ref();
    let bytes = exr_to_bytes(image, options).map_err(|e| e.at(path))?;
    write_atomic(path, &bytes)
}

/// Decodes an OpenEXR file held in memory, returning the selected channels as `f32`.
///
/// Half and float channels convert exactly; 32-bit unsigned integer channels convert to the
/// nearest `f32`. Row 0 of the result is the file's first scanline (the top of the data window).
pub fn exr_from_bytes(bytes: &[u8], channels: Channels<'_>, limits: &ReadLimits) -> Result<Image> {
    if bytes.len() < 8 {
        return Err(Error::new(
            ErrorKind::Truncated,
            format!(
                "{} bytes is too short for an EXR header (at least 8)",
                bytes.len()
            ),
        ));
    }
    if bytes[..4] != EXR_MAGIC {
        return Err(Error::new(
            ErrorKind::BadMagic,
            format!(
                "not an OpenEXR file: starts with {:02x?}, expected 76 2f 31 01",
                &bytes[..4]
            ),
        ));
    }
    let meta = x::MetaData::read_from_buffered(Cursor::new(bytes), false).map_err(map_exr)?;
    let [header] = meta.headers.as_slice() else {
        return Err(Error::new(
            ErrorKind::Unsupported,
            format!(
                "the file has {} parts; only single-part EXR files are read",
                meta.headers.len()
            ),
        ));
    };
    if header.deep {
        return Err(Error::new(
            ErrorKind::Unsupported,
            "deep EXR data is not supported",
        ));
    }
    let file_names: Vec<String> = header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    // Index into the file's (sorted) channel list for each output channel.
    let picks: Vec<usize> = match channels {
        Channels::All => (0..file_names.len()).collect(),
        Channels::Named(names) => names
            .iter()
            .map(|name| {
                file_names.iter().position(|f| f == name).ok_or_else(|| {
                    Error::new(
                        ErrorKind::MissingChannel,
                        format!(
                            "channel '{name}' is not in the file (it has: {})",
                            file_names.join(", ")
                        ),
                    )
                })
            })
            .collect::<Result<_>>()?,
    };
    let (width, height) = (header.layer_size.0, header.layer_size.1);
    let pixels = (width as u64).saturating_mul(height as u64);
    let samples = pixels.saturating_mul(file_names.len() as u64);
    if pixels > limits.max_pixels || samples > limits.max_samples {
        return Err(Error::new(
            ErrorKind::TooLarge,
            format!(
                "the file declares {width}x{height} pixels with {} channels, over the read limits \
                 ({} pixels, {} samples); raise ReadLimits if this file is genuine",
                file_names.len(),
                limits.max_pixels,
                limits.max_samples
            ),
        ));
    }
    if let Some(c) = header
        .channels
        .list
        .iter()
        .find(|c| c.sampling != x::Vec2(1, 1))
    {
        return Err(Error::new(
            ErrorKind::Unsupported,
            format!(
                "channel '{}' is subsampled; only full-resolution channels are read",
                c.name
            ),
        ));
    }

    let image = x::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(map_exr)?;
    let layer = &image.layer_data;
    let (width, height) = (layer.size.0, layer.size.1);
    let list = &layer.channel_data.list;
    let mut out_names = Vec::with_capacity(picks.len());
    let mut sources = Vec::with_capacity(picks.len());
    for &p in &picks {
        let wanted = &file_names[p];
        let channel = list
            .iter()
            .find(|c| c.name == *wanted.as_str())
            .ok_or_else(|| {
                Error::new(
                    ErrorKind::Malformed,
                    format!("channel '{wanted}' has no pixel data"),
                )
            })?;
        if channel.sample_data.len() != width * height {
            return Err(Error::new(
                ErrorKind::Malformed,
                format!("channel '{wanted}' decoded to the wrong number of samples"),
            ));
        }
        out_names.push(wanted.clone());
        sources.push(&channel.sample_data);
    }
    let n = sources.len();
    let mut data = vec![0.0f32; width * height * n];
    for (c, source) in sources.iter().enumerate() {
        let dst = data.iter_mut().skip(c).step_by(n);
        match source {
            x::FlatSamples::F16(v) => dst.zip(v.iter()).for_each(|(d, s)| *d = s.to_f32()),
            x::FlatSamples::F32(v) => dst.zip(v.iter()).for_each(|(d, &s)| *d = s),
            x::FlatSamples::U32(v) => dst.zip(v.iter()).for_each(|(d, &s)| *d = s as f32),
        }
    }
    let names: Vec<&str> = out_names.iter().map(String::as_str).collect();
    Image::from_data(width, height, &names, data)
}

/// Reads the selected channels of the OpenEXR file at `path` (see [`exr_from_bytes`]).
///
/// The file is read whole; its length is bounded by `limits.max_samples * 4` plus 64 MiB of
/// headers and tables, anything longer is refused as [`ErrorKind::TooLarge`].
pub fn read_exr(
    path: impl AsRef<Path>,
    channels: Channels<'_>,
    limits: &ReadLimits,
) -> Result<Image> {
    let path = path.as_ref();
    let bytes = read_bounded(
        path,
        limits
            .max_samples
            .saturating_mul(4)
            .saturating_add(64 << 20),
    )?;
    exr_from_bytes(&bytes, channels, limits).map_err(|e| e.at(path))
}

/// Reads a lat-long sky (or any RGB(A) EXR) as an image with channels `R, G, B`.
///
/// Negative samples become 0 (lossy codecs such as DWAB ring to large negative values around
/// the sun; that is an artefact of the codec, not radiance). NaN and infinite samples are kept
/// as they are, for the sky's validation to refuse with the texel's position: no value stands
/// in for a broken pixel (an infinity read as `f32::MAX` once drove baked SH to 3e34).
pub fn read_sky_rgb(path: impl AsRef<Path>, limits: &ReadLimits) -> Result<Image> {
    Ok(clamp_sky(read_exr(
        path,
        Channels::Named(&["R", "G", "B"]),
        limits,
    )?))
}

/// [`read_sky_rgb`] on the bytes of an EXR file already read (by a confined reader).
pub fn sky_rgb_from_bytes(bytes: &[u8], limits: &ReadLimits) -> Result<Image> {
    Ok(clamp_sky(exr_from_bytes(
        bytes,
        Channels::Named(&["R", "G", "B"]),
        limits,
    )?))
}

fn clamp_sky(mut image: Image) -> Image {
    for v in &mut image.data {
        if v.is_finite() && *v <= 0.0 {
            *v = 0.0;
        }
    }
    image
}

/// Reads a whole file, refusing files longer than `max_len` bytes before reading them.
pub(crate) fn read_bounded(path: &Path, max_len: u64) -> Result<Vec<u8>> {
    let len = std::fs::metadata(path)
        .map_err(|e| Error::io("reading file metadata", path, e))?
        .len();
    if len > max_len {
        return Err(Error::new(
            ErrorKind::TooLarge,
            format!("the file is {len} bytes, over the read limit of {max_len} bytes"),
        )
        .at(path));
    }
    std::fs::read(path).map_err(|e| Error::io("reading the file", path, e))
}

fn map_exr(e: exr::error::Error) -> Error {
    let (kind, message) = match &e {
        exr::error::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            (ErrorKind::Truncated, "the EXR file ends early".to_owned())
        }
        exr::error::Error::Io(io) => (ErrorKind::Io, format!("EXR read failed: {io}")),
        exr::error::Error::Invalid(m)
            if m.contains("reference to missing bytes") || m.contains("eof") =>
        {
            (
                ErrorKind::Truncated,
                format!("the EXR file is truncated or damaged: {m}"),
            )
        }
        exr::error::Error::Invalid(m) => (ErrorKind::Malformed, format!("invalid EXR file: {m}")),
        exr::error::Error::NotSupported(m) => (
            ErrorKind::Unsupported,
            format!("unsupported EXR feature: {m}"),
        ),
        exr::error::Error::Aborted => (ErrorKind::Malformed, "EXR decoding aborted".to_owned()),
    };
    Error::new(kind, message).with_source(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Compressing chunks on exr's thread pool (one thread per core) gives the same bytes as
    /// compressing them one after another on one thread, for every compression and pixel type:
    /// the file does not depend on the thread count.
    #[test]
    fn parallel_and_single_thread_bytes_match() {
        let names: Vec<String> = (0..27)
            .map(|c| format!("c{}.{}", c / 3, ["R", "G", "B"][c % 3]))
            .collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let (w, h) = (40, 70);
        let data = (0..w * h * 27)
            .map(|i| ((i * 7919) % 1013) as f32 * 0.37 - 50.0)
            .collect();
        let image = Image::from_data(w, h, &names, data).unwrap();
        for compression in ExrCompression::ALL {
            for pixel in [ExrPixel::F32, ExrPixel::F16] {
                let options = ExrOptions { pixel, compression };
                let parallel = encode(&image, &options, true).unwrap();
                let single = encode(&image, &options, false).unwrap();
                assert_eq!(parallel, single, "{options:?}");
            }
        }
    }
}
