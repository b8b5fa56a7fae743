//! 8-bit RGB images, PNG in and out, the identity strip and the straight extraction.
//!
//! The identity strip of size `N` is `N^2` pixels wide and `N` tall: `N` slices of `N x N` side
//! by side, blue constant per slice, red along a slice's rows, green down its columns:
//!
//! ```text
//! pixel (x, y) of the strip   r = x mod N,  g = y,  b = floor(x / N)
//! its colour                  code(i) = round(255 i / (N - 1)) for each of r, g, b
//! ```
//!
//! Straight extraction reads the graded strip back: entry `(r, g, b)` is the graded pixel's code
//! divided by 255. That is the classic workflow the fit is compared against; its errors are the
//! ones the fit removes: the strip's colours sit at 8-bit codes, not at the lattice points
//! `i / (N - 1)`, the graded strip is quantized to 8 bits and then again to the LUT's storage,
//! and nothing accounts for trilinear filtering between the lattice points.
//!
//! PNG input: 8-bit RGB, or grey (expanded to `r = g = b`), or palette (expanded), or with an
//! alpha channel that is 255 everywhere (ignored). A 16-bit PNG and a PNG with any alpha below
//! 255 are refused: the runtime model's input is an 8-bit sRGB colour, and an editor's translucent
//! pixel has no colour until it is composited over something this crate cannot know. The
//! colour-space chunks (`sRGB`, `gAMA`, `iCCP`) are ignored: codes are taken as sRGB.

use std::path::Path;

use crate::error::{Error, ErrorKind, Result};
use crate::model::{Lut, Storage, check_size};

/// The largest image side read (pixels).
pub const MAX_SIDE: u32 = 16384;
/// The most pixels one image may have (64 megapixels).
pub const MAX_PIXELS: u64 = 1 << 26;

/// An 8-bit RGB image, row 0 first, pixels interleaved `r, g, b`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rgb8Image {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

impl Rgb8Image {
    /// An image from interleaved RGB bytes; errors if the length is not `3 w h`.
    pub fn new(width: u32, height: u32, data: Vec<u8>) -> Result<Self> {
        if width as u64 * height as u64 * 3 != data.len() as u64 || width == 0 || height == 0 {
            return Err(Error::new(
                ErrorKind::InvalidSetting,
                format!(
                    "an RGB image of {width}x{height} needs {} bytes, got {}",
                    width as u64 * height as u64 * 3,
                    data.len()
                ),
            ));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// An image whose pixel `(x, y)` is `f(x, y)`.
    pub fn from_fn(width: u32, height: u32, mut f: impl FnMut(u32, u32) -> [u8; 3]) -> Self {
        let mut data = Vec::with_capacity(width as usize * height as usize * 3);
        for y in 0..height {
            for x in 0..width {
                data.extend_from_slice(&f(x, y));
            }
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// Pixels per row.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Interleaved RGB bytes.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// The pixels in order.
    pub fn pixels(&self) -> impl Iterator<Item = [u8; 3]> + '_ {
        self.data.chunks_exact(3).map(|p| [p[0], p[1], p[2]])
    }

    /// Pixel `(x, y)` (panics outside the image; callers check bounds).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Overwrites pixel `(x, y)`.
    pub fn set_pixel(&mut self, x: u32, y: u32, rgb: [u8; 3]) {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        self.data[i..i + 3].copy_from_slice(&rgb);
    }

    /// This image with every pixel through `lut` (the runtime model, [`Lut::apply_srgb8`]).
    pub fn graded(&self, lut: &Lut) -> Self {
        Self {
            width: self.width,
            height: self.height,
            data: self.pixels().flat_map(|p| lut.apply_srgb8(p)).collect(),
        }
    }

    /// Copies `other` into this image with its top-left corner at `(x, y)`.
    pub fn paste(&mut self, other: &Self, x: u32, y: u32) -> Result<()> {
        check_strip_bounds(self, other.width, other.height, x, y)?;
        for j in 0..other.height {
            for i in 0..other.width {
                self.set_pixel(x + i, y + j, other.pixel(i, j));
            }
        }
        Ok(())
    }
}

/// The code of lattice point `i` of `size`: `round(255 i / (N - 1))`.
pub fn lattice_code(i: usize, size: usize) -> u8 {
    let s = size - 1;
    ((i * 255 * 2 + s) / (2 * s)) as u8
}

/// The identity strip of `size` (see the module docs): `N^2` x `N` pixels.
pub fn identity_strip(size: usize) -> Result<Rgb8Image> {
    check_size(size)?;
    let n = size as u32;
    Ok(Rgb8Image::from_fn(n * n, n, |x, y| {
        [
            lattice_code((x % n) as usize, size),
            lattice_code(y as usize, size),
            lattice_code((x / n) as usize, size),
        ]
    }))
}

fn check_strip_bounds(image: &Rgb8Image, w: u32, h: u32, x: u32, y: u32) -> Result<()> {
    if u64::from(x) + u64::from(w) > u64::from(image.width)
        || u64::from(y) + u64::from(h) > u64::from(image.height)
    {
        return Err(Error::new(
            ErrorKind::StripOutOfBounds,
            format!(
                "the strip ({w}x{h} at {x},{y}) does not fit in the {}x{} image; give the \
                 strip's top-left corner with --strip X,Y and the LUT size it was made with",
                image.width, image.height
            ),
        ));
    }
    Ok(())
}

/// Straight extraction: the LUT read from a graded identity strip of `size` whose top-left
/// corner is at `(x, y)` in `image`; entry = graded code / 255 (see the module docs).
pub fn extract(image: &Rgb8Image, size: usize, x: u32, y: u32) -> Result<Lut> {
    check_size(size)?;
    let n = size as u32;
    check_strip_bounds(image, n * n, n, x, y)?;
    Lut::from_fn(size, |r, g, b| {
        image
            .pixel(x + b as u32 * n + r as u32, y + g as u32)
            .map(|c| f32::from(c) / 255.0)
    })
}

/// Decodes a PNG (see the module docs for what is accepted). `name` is only for messages.
pub fn png_from_bytes(bytes: &[u8]) -> Result<Rgb8Image> {
    let limits = png::Limits {
        bytes: MAX_PIXELS as usize * 4,
    };
    let mut decoder = png::Decoder::new_with_limits(std::io::Cursor::new(bytes), limits);
    decoder.set_transformations(png::Transformations::EXPAND);
    let decode = |e: png::DecodingError| {
        Error::new(
            ErrorKind::Decode,
            format!("not a PNG this reader can decode: {e}"),
        )
    };
    let mut reader = decoder.read_info().map_err(decode)?;
    let info = reader.info();
    let (w, h) = (info.width, info.height);
    if info.bit_depth == png::BitDepth::Sixteen {
        return Err(Error::new(
            ErrorKind::Unsupported,
            "16-bit PNG: the runtime model's input is an 8-bit sRGB colour; export the image \
             with 8 bits per channel",
        ));
    }
    if w > MAX_SIDE || h > MAX_SIDE || u64::from(w) * u64::from(h) > MAX_PIXELS {
        return Err(Error::new(
            ErrorKind::Unsupported,
            format!("{w}x{h} is over the limit of {MAX_SIDE} per side and {MAX_PIXELS} pixels"),
        ));
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| Error::new(ErrorKind::Unsupported, "image too large"))?;
    let mut buf = vec![0u8; size];
    let frame = reader.next_frame(&mut buf).map_err(decode)?;
    let data = &buf[..frame.buffer_size()];
    if frame.bit_depth != png::BitDepth::Eight {
        return Err(Error::new(
            ErrorKind::Unsupported,
            format!(
                "{:?}-bit samples after expansion; export 8 bits per channel",
                frame.bit_depth
            ),
        ));
    }
    let opaque = |alpha: u8, i: usize| -> Result<()> {
        if alpha == 255 {
            Ok(())
        } else {
            let (x, y) = (i as u64 % u64::from(w), i as u64 / u64::from(w));
            Err(Error::new(
                ErrorKind::Unsupported,
                format!(
                    "pixel ({x}, {y}) has alpha {alpha}: a translucent pixel has no colour until \
                     composited; flatten the image (alpha 255 everywhere) or export RGB"
                ),
            ))
        }
    };
    let rgb: Vec<u8> = match frame.color_type {
        png::ColorType::Rgb => data.to_vec(),
        png::ColorType::Rgba => {
            let mut out = Vec::with_capacity(data.len() / 4 * 3);
            for (i, p) in data.chunks_exact(4).enumerate() {
                opaque(p[3], i)?;
                out.extend_from_slice(&p[..3]);
            }
            out
        }
        png::ColorType::Grayscale => data.iter().flat_map(|&g| [g, g, g]).collect(),
        png::ColorType::GrayscaleAlpha => {
            let mut out = Vec::with_capacity(data.len() / 2 * 3);
            for (i, p) in data.chunks_exact(2).enumerate() {
                opaque(p[1], i)?;
                out.extend_from_slice(&[p[0]; 3]);
            }
            out
        }
        png::ColorType::Indexed => {
            return Err(Error::new(
                ErrorKind::Decode,
                "palette PNG was not expanded",
            ));
        }
    };
    Rgb8Image::new(w, h, rgb)
}

/// Reads a PNG file (see [`png_from_bytes`]); errors name the file.
pub fn read_png(path: impl AsRef<Path>) -> Result<Rgb8Image> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| {
        Error::new(ErrorKind::Io, format!("reading the image failed: {e}")).at(path)
    })?;
    png_from_bytes(&bytes).map_err(|e| e.at(path))
}

/// Encodes an 8-bit RGB PNG.
pub fn png_to_bytes(image: &Rgb8Image) -> Result<Vec<u8>> {
    encode_png(image.width, image.height, png::BitDepth::Eight, &image.data)
}

/// Writes an 8-bit RGB PNG atomically.
pub fn write_png(path: impl AsRef<Path>, image: &Rgb8Image) -> Result<()> {
    let path = path.as_ref();
    let bytes = png_to_bytes(image).map_err(|e| e.at(path))?;
    formats::write_atomic(path, &bytes).map_err(Error::from)
}

fn encode_png(width: u32, height: u32, depth: png::BitDepth, data: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let err =
        |e: png::EncodingError| Error::new(ErrorKind::Io, format!("PNG encoding failed: {e}"));
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(depth);
        encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = encoder.write_header().map_err(err)?;
        writer.write_image_data(data).map_err(err)?;
        writer.finish().map_err(err)?;
    }
    Ok(out)
}

/// The LUT as a strip PNG in the identity strip's layout, as an engine imports it: 8 bits per
/// channel for [`Storage::Rgba8`] (the codes exactly), 16 bits (big-endian, `round(65535 v)`,
/// clamped to `[0, 1]`) for the deeper storages.
pub fn strip_png_bytes(lut: &Lut, storage: Storage) -> Result<Vec<u8>> {
    let n = lut.size() as u32;
    let (w, h) = (n * n, n);
    let mut data = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let e = lut.get((x % n) as usize, y as usize, (x / n) as usize);
            for v in e {
                let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
                match storage {
                    Storage::Rgba8 => data.push((v * 255.0).round() as u8),
                    _ => data.extend_from_slice(&((v * 65535.0).round() as u16).to_be_bytes()),
                }
            }
        }
    }
    let depth = match storage {
        Storage::Rgba8 => png::BitDepth::Eight,
        _ => png::BitDepth::Sixteen,
    };
    encode_png(w, h, depth, &data)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The strip's corners are black, red, green and white, and extraction of an ungraded
    /// strip is the identity sampled at the lattice codes.
    #[test]
    fn strip_layout_and_extraction_round_trip() {
        let n = 17;
        let strip = identity_strip(n).unwrap();
        assert_eq!((strip.width(), strip.height()), (289, 17));
        assert_eq!(strip.pixel(0, 0), [0, 0, 0]);
        assert_eq!(strip.pixel(16, 0), [255, 0, 0]);
        assert_eq!(strip.pixel(0, 16), [0, 255, 0]);
        assert_eq!(strip.pixel(288, 16), [255, 255, 255]);
        let lut = extract(&strip, n, 0, 0).unwrap();
        assert_eq!(lut.get(1, 2, 3), [16.0 / 255.0, 32.0 / 255.0, 48.0 / 255.0]);
        let err = extract(&strip, n, 1, 0).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::StripOutOfBounds);
    }

    /// A PNG written here decodes to the same pixels.
    #[test]
    fn png_round_trip() {
        let img = Rgb8Image::from_fn(5, 3, |x, y| [x as u8 * 40, y as u8 * 80, 7]);
        let back = png_from_bytes(&png_to_bytes(&img).unwrap()).unwrap();
        assert_eq!(back, img);
    }
}
