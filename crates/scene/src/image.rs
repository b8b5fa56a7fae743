//! Decoding of material textures (PNG and JPEG) to linear RGBA.
//!
//! Colour textures in glTF (base colour, emissive) are sRGB-encoded; they are decoded to linear
//! here once, so that the bake samples linear values. Alpha is linear. Sizes are checked from the
//! image header before any pixel buffer is allocated, and textures larger than
//! [`MAX_TEXTURE_SIDE`] are box-filtered down by powers of two (global illumination needs albedo,
//! not detail).

use crate::context::Context;
use crate::error::{Error, ErrorKind};
use crate::model::{Texture, Wrap};

/// The largest image side Kiln decodes at all.
pub const MAX_DECODE_SIDE: u32 = 16384;

/// The largest texture side kept after import; larger ones are halved until they fit.
pub const MAX_TEXTURE_SIDE: u32 = 2048;

/// sRGB transfer function, decoded: `c <= 0.04045 ? c / 12.92 : ((c + 0.055) / 1.055)^2.4`.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The encoded bytes of image `index` and its declared MIME type, read from the JSON (the `gltf`
/// wrapper unwraps a missing `mimeType` or `uri`).
pub(crate) fn image_bytes(
    cx: &mut Context<'_>,
    index: usize,
) -> Result<(Vec<u8>, Option<String>), Error> {
    let doc = cx.doc;
    let json = &doc.as_json().images[index];
    let ip = format!("/images/{index}");
    let mime = json.mime_type.as_ref().map(|m| m.0.clone());
    if let Some(view) = json.buffer_view.and_then(|v| doc.views().nth(v.value())) {
        let path = cx.path.clone();
        let buffer = cx.buffer(view.buffer().index())?;
        let end = view
            .offset()
            .checked_add(view.length())
            .filter(|&e| e <= buffer.len())
            .ok_or_else(|| {
                Error::new(
                    ErrorKind::OutOfBounds,
                    &path,
                    "image buffer view reaches past the end of its buffer",
                )
                .at(format!("/bufferViews/{}", view.index()))
            })?;
        return Ok((buffer[view.offset()..end].to_vec(), mime));
    }
    match &json.uri {
        Some(uri) => Ok((cx.load_uri(uri, &format!("{ip}/uri"))?, mime)),
        None => Err(Error::new(
            ErrorKind::Malformed,
            &cx.path,
            "image has neither a uri nor a bufferView",
        )
        .at(ip)),
    }
}

/// Checks that `bytes` are a complete PNG or JPEG without decoding the pixels: the PNG chunk
/// sequence up to `IEND` and the header, or the JPEG headers.
pub(crate) fn check_encoded(bytes: &[u8]) -> Result<(), String> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        let mut at = 8usize;
        loop {
            let len = bytes
                .get(at..at + 4)
                .map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize)
                .ok_or_else(|| format!("PNG data ends at byte {at}, before its IEND chunk"))?;
            let kind = bytes
                .get(at + 4..at + 8)
                .ok_or("PNG chunk header is cut off")?;
            let end = at + 12 + len;
            if end > bytes.len() {
                return Err(format!(
                    "PNG chunk at byte {at} runs past the end of the data"
                ));
            }
            if kind == b"IEND" {
                break;
            }
            at = end;
        }
        let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        let reader = decoder.read_info().map_err(|e| e.to_string())?;
        check_size(reader.info().width, reader.info().height)
    } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        let mut decoder = zune_jpeg::JpegDecoder::new(bytes);
        decoder.decode_headers().map_err(|e| format!("{e:?}"))?;
        let info = decoder.info().ok_or("no JPEG header")?;
        check_size(info.width as u32, info.height as u32)
    } else {
        Err("the data is neither PNG nor JPEG".into())
    }
}

pub(crate) fn load_texture(
    cx: &mut Context<'_>,
    texture: &gltf::Texture<'_>,
    pointer: &str,
) -> Result<Option<Texture>, Error> {
    let doc = cx.doc;
    let source = doc.as_json().textures[texture.index()].source.value();
    let Some(image) = doc.images().nth(source) else {
        cx.warnings.push(
            pointer,
            format!(
                "texture /textures/{} has no image Kiln can read (its source is missing or given by an extension): the material's factor is used alone",
                texture.index()
            ),
        );
        return Ok(None);
    };
    let ip = format!("/images/{}", image.index());
    cx.decoded_images.insert(image.index());
    let (bytes, mime) = image_bytes(cx, image.index())?;
    let decoded = if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        decode_png(&bytes)
    } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        decode_jpeg(&bytes)
    } else {
        let what = mime.unwrap_or_else(|| "an unknown format".into());
        cx.warnings.push(pointer, format!("image {ip} is {what}, which Kiln does not decode (PNG, JPEG): the material's factor is used alone"));
        return Ok(None);
    };
    let (width, height, rgba8) = decoded.map_err(|m| {
        Error::new(
            ErrorKind::Malformed,
            &cx.path,
            format!("cannot decode image: {m}"),
        )
        .at(ip.clone())
    })?;
    let lut: Vec<f32> = (0..=255)
        .map(|i| srgb_to_linear(i as f32 / 255.0))
        .collect();
    let mut texels: Vec<[f32; 4]> = rgba8
        .chunks_exact(4)
        .map(|p| {
            [
                lut[p[0] as usize],
                lut[p[1] as usize],
                lut[p[2] as usize],
                p[3] as f32 / 255.0,
            ]
        })
        .collect();
    let (mut w, mut h) = (width, height);
    while w > MAX_TEXTURE_SIDE || h > MAX_TEXTURE_SIDE {
        (texels, w, h) = halve(&texels, w, h);
    }
    let wrap = |m: gltf::texture::WrappingMode| match m {
        gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
        gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
        gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
    };
    let sampler = texture.sampler();
    Ok(Some(Texture {
        width: w,
        height: h,
        texels,
        wrap: [wrap(sampler.wrap_s()), wrap(sampler.wrap_t())],
    }))
}

/// 2x2 box filter (odd sides keep their last row or column).
fn halve(t: &[[f32; 4]], w: u32, h: u32) -> (Vec<[f32; 4]>, u32, u32) {
    let (nw, nh) = (w.div_ceil(2), h.div_ceil(2));
    let mut out = Vec::with_capacity((nw * nh) as usize);
    for y in 0..nh {
        for x in 0..nw {
            let mut acc = [0.0f32; 4];
            let mut n = 0.0;
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (sx, sy) = (2 * x + dx, 2 * y + dy);
                if sx < w && sy < h {
                    let p = t[(sy * w + sx) as usize];
                    for i in 0..4 {
                        acc[i] += p[i];
                    }
                    n += 1.0;
                }
            }
            out.push(acc.map(|v| v / n));
        }
    }
    (out, nw, nh)
}

fn check_size(w: u32, h: u32) -> Result<(), String> {
    if w == 0 || h == 0 || w > MAX_DECODE_SIDE || h > MAX_DECODE_SIDE {
        return Err(format!("{w}x{h} is outside 1..={MAX_DECODE_SIDE} per side"));
    }
    Ok(())
}

fn decode_png(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>), String> {
    let limits = png::Limits {
        bytes: (MAX_DECODE_SIDE as usize).pow(2) * 8,
    };
    let mut decoder = png::Decoder::new_with_limits(std::io::Cursor::new(bytes), limits);
    decoder.set_transformations(
        png::Transformations::EXPAND | png::Transformations::STRIP_16 | png::Transformations::ALPHA,
    );
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let (w, h) = (reader.info().width, reader.info().height);
    check_size(w, h)?;
    let size = reader.output_buffer_size().ok_or("image too large")?;
    let mut buf = vec![0u8; size];
    let frame = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    let data = &buf[..frame.buffer_size()];
    let rgba = match frame.color_type {
        png::ColorType::Rgba => data.to_vec(),
        png::ColorType::Rgb => data
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect(),
        png::ColorType::GrayscaleAlpha => data
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0], p[1]])
            .collect(),
        png::ColorType::Grayscale => data.iter().flat_map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::Indexed => return Err("indexed PNG was not expanded".into()),
    };
    if rgba.len() != (w * h * 4) as usize {
        return Err(format!("decoded {} bytes for {w}x{h} RGBA", rgba.len()));
    }
    Ok((w, h, rgba))
}

fn decode_jpeg(bytes: &[u8]) -> Result<(u32, u32, Vec<u8>), String> {
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let options = DecoderOptions::default()
        .jpeg_set_out_colorspace(ColorSpace::RGBA)
        .set_max_width(MAX_DECODE_SIDE as usize)
        .set_max_height(MAX_DECODE_SIDE as usize);
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(bytes, options);
    decoder.decode_headers().map_err(|e| format!("{e:?}"))?;
    let info = decoder.info().ok_or("no JPEG header")?;
    let (w, h) = (info.width as u32, info.height as u32);
    check_size(w, h)?;
    let data = decoder.decode().map_err(|e| format!("{e:?}"))?;
    if data.len() != (w * h * 4) as usize {
        return Err(format!("decoded {} bytes for {w}x{h} RGBA", data.len()));
    }
    Ok((w, h, data))
}
