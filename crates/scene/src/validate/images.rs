//! Images: a source, a supported type that matches the bytes, and an encoding that decodes
//! far enough to be trusted.

use serde_json::Value;

use super::{array, data_uri_mime, uint};
use crate::context::Context;
use crate::image::{check_encoded, image_bytes};

/// Images have one source, a MIME type Kiln or a declared extension knows, and decodable data.
pub(super) fn images(cx: &mut Context<'_>, value: &Value, used: &[&str]) {
    let views = array(value, "bufferViews");
    let mut known = vec!["image/png", "image/jpeg"];
    for (ext, mime) in [
        ("EXT_texture_webp", "image/webp"),
        ("KHR_texture_basisu", "image/ktx2"),
        ("EXT_texture_avif", "image/avif"),
    ] {
        if used.contains(&ext) {
            known.push(mime);
        }
    }
    for (i, img) in array(value, "images").iter().enumerate() {
        let p = format!("/images/{i}");
        let (uri, view) = (
            img.get("uri").and_then(Value::as_str),
            uint(img, "bufferView"),
        );
        if uri.is_some() == view.is_some() {
            cx.warnings.push(
                &p,
                "an image has exactly one of uri and bufferView: ignored",
            );
            continue;
        }
        let mut mime = img
            .get("mimeType")
            .and_then(Value::as_str)
            .map(str::to_owned);
        if let Some(v) = view {
            if mime.is_none() {
                cx.warnings
                    .push(&p, "an image in a buffer view needs a mimeType");
            }
            if views
                .get(v as usize)
                .is_some_and(|v| v.get("byteStride").is_some())
            {
                cx.warnings
                    .push(&p, "an image's buffer view must not have a byteStride");
            }
        }
        if let Some(rest) = uri.and_then(|u| u.strip_prefix("data:")) {
            match data_uri_mime(rest) {
                Ok(m) => mime = Some(m.to_owned()),
                Err(m) => cx.warnings.push(format!("{p}/uri"), m),
            }
        }
        let mime_known = mime.as_deref().is_none_or(|m| known.contains(&m));
        if !mime_known {
            cx.warnings.push(
                &p,
                format!("MIME type {mime:?} is not one of {known:?} (declare the extension that provides it)"),
            );
        }
        if cx.decoded_images.contains(&i) {
            continue;
        }
        let is_extension_format = mime
            .as_deref()
            .is_some_and(|m| m != "image/png" && m != "image/jpeg");
        match image_bytes(cx, i) {
            Ok((bytes, _)) if !is_extension_format => {
                // A WebP (or KTX2, AVIF) image is fine where its extension is declared.
                let by_extension = sniff(&bytes).is_some_and(|m| known.contains(&m));
                if let (false, Err(m)) = (by_extension, check_encoded(&bytes)) {
                    cx.warnings.push(
                        &p,
                        format!(
                            "the image cannot be decoded ({m}); no material Kiln bakes uses it"
                        ),
                    );
                }
            }
            Ok(_) => {}
            Err(e) => cx.warnings.push(
                &p,
                format!("{}; no material Kiln bakes uses this image", e.message()),
            ),
        }
    }
}

/// The MIME type of image data in a format an extension provides, by its signature.
pub(super) fn sniff(bytes: &[u8]) -> Option<&'static str> {
    if bytes.len() >= 12 && &bytes[..4] == b"RIFF" && &bytes[8..12] == b"WEBP" {
        Some("image/webp")
    } else if bytes.starts_with(b"\xABKTX 20\xBB") {
        Some("image/ktx2")
    } else if bytes.len() >= 12 && &bytes[4..12] == b"ftypavif" {
        Some("image/avif")
    } else {
        None
    }
}
