//! PNG previews: linear float radiance to 8-bit sRGB thumbnails for editors.
//!
//! Each channel goes through the same three steps:
//!
//! ```text
//! x  = max(0, v) * 2^exposure            (exposure in stops; NaN -> 0)
//! t  = tonemap(x)                        in [0, 1]
//!        Reinhard:  t = x / (1 + x)
//!        AcesFit:   t = clamp(x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14), 0, 1)
//!        Clamp:     t = clamp(x, 0, 1)
//! s  = 12.92 t                 if t <= 0.0031308
//!      1.055 t^(1/2.4) - 0.055 otherwise     (the sRGB transfer function)
//! u8 = round(255 s)
//! ```
//!
//! Why per channel and these curves? A thumbnail only has to show where light goes; per-channel
//! curves are monotone, cheap and keep black at 0 and mid-greys recognisable. ACES (Narkowicz's
//! fit) has the familiar filmic shoulder; Reinhard never clips.
//!
//! References: K. Narkowicz, "ACES Filmic Tone Mapping Curve" (2015); E. Reinhard et al.,
//! "Photographic Tone Reproduction for Digital Images" (SIGGRAPH 2002); IEC 61966-2-1 (sRGB).

use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::{Error, ErrorKind, Result};
use crate::image::Image;

/// The tone curve of a preview.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Tonemap {
    /// `x / (1 + x)`.
    Reinhard,
    /// Narkowicz's fit of the ACES filmic curve.
    #[default]
    AcesFit,
    /// Clip to [0, 1].
    Clamp,
}

impl Tonemap {
    /// Applies the curve to a non-negative linear value, giving a value in [0, 1].
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Self::Reinhard => x / (1.0 + x),
            Self::AcesFit => {
                ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)
            }
            Self::Clamp => x.clamp(0.0, 1.0),
        }
    }
}

/// Settings of a preview.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PreviewSettings {
    /// Exposure in stops: linear values are multiplied by `2^exposure` before the tone curve.
    pub exposure: f32,
    /// Tone curve.
    pub tonemap: Tonemap,
}

/// The sRGB transfer function (linear [0, 1] to encoded [0, 1]).
pub fn linear_to_srgb(t: f32) -> f32 {
    if t <= 0.003_130_8 {
        12.92 * t
    } else {
        1.055 * t.powf(1.0 / 2.4) - 0.055
    }
}

/// One linear sample to its 8-bit preview value.
pub fn preview_value(v: f32, settings: &PreviewSettings) -> u8 {
    let x = if v > 0.0 {
        v * settings.exposure.exp2()
    } else {
        0.0
    };
    let t = settings.tonemap.apply(x.min(f32::MAX));
    // t is in [0, 1] (NaN was mapped to 0 above, +inf is capped), so the cast cannot wrap.
    (linear_to_srgb(t) * 255.0).round().clamp(0.0, 255.0) as u8
}

/// Encodes a PNG preview of `image`: 8-bit sRGB RGB from three channels, or greyscale from one.
///
/// `channels` names the channels to show (`["R", "G", "B"]`, `["c0.R", "c0.G", "c0.B"]` or
/// `["Y"]`). Row 0 of the image is the PNG's top row.
pub fn png_preview_to_bytes(
    image: &Image,
    channels: &[&str],
    settings: &PreviewSettings,
) -> Result<Vec<u8>> {
    image.validate()?;
    let color = match channels.len() {
        1 => png::ColorType::Grayscale,
        3 => png::ColorType::Rgb,
        n => {
            return Err(Error::new(
                ErrorKind::InvalidInput,
                format!("a preview shows 1 or 3 channels, {n} were given"),
            ));
        }
    };
    let picks: Vec<usize> = channels
        .iter()
        .map(|name| {
            image.channel_index(name).ok_or_else(|| {
                Error::new(
                    ErrorKind::MissingChannel,
                    format!(
                        "channel '{name}' is not in the image (it has: {})",
                        image.channels.join(", ")
                    ),
                )
            })
        })
        .collect::<Result<_>>()?;
    let (width, height) = match (u32::try_from(image.width), u32::try_from(image.height)) {
        (Ok(w), Ok(h)) => (w, h),
        _ => {
            return Err(Error::new(
                ErrorKind::InvalidInput,
                "image too large for PNG",
            ));
        }
    };
    let n = image.channel_count();
    let mut pixels = Vec::with_capacity(image.width * image.height * picks.len());
    for texel in image.data.chunks_exact(n) {
        pixels.extend(picks.iter().map(|&c| preview_value(texel[c], settings)));
    }
    let mut out = Vec::new();
    let encode_err = |e: png::EncodingError| {
        Error::new(ErrorKind::Encode, format!("PNG encoding failed: {e}")).with_source(e)
    };
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(color);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = encoder.write_header().map_err(encode_err)?;
        writer.write_image_data(&pixels).map_err(encode_err)?;
        writer.finish().map_err(encode_err)?;
    }
    Ok(out)
}

/// Writes a PNG preview of `image` to `path`, atomically (see [`png_preview_to_bytes`]).
pub fn write_png_preview(
    path: impl AsRef<Path>,
    image: &Image,
    channels: &[&str],
    settings: &PreviewSettings,
) -> Result<()> {
    let path = path.as_ref();
    let bytes = png_preview_to_bytes(image, channels, settings).map_err(|e| e.at(path))?;
    write_atomic(path, &bytes)
}
