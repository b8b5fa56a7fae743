//! Buffers (they load, with as many bytes as they declare) and buffer views (inside their
//! buffer, with a valid stride and target).

use serde_json::Value;

use super::{array, data_uri_mime, uint};
use crate::context::Context;

/// Every buffer loads, has `byteLength >= 1` and as many bytes as it declares.
pub(super) fn buffers(cx: &mut Context<'_>, value: &Value) {
    for (i, b) in array(value, "buffers").iter().enumerate() {
        let p = format!("/buffers/{i}");
        let Some(declared) = uint(b, "byteLength") else {
            cx.warnings.push(&p, "buffer has no byteLength");
            continue;
        };
        if declared == 0 {
            cx.warnings
                .push(&p, "byteLength is 0; a buffer holds at least one byte");
        }
        if let Some(uri) = b.get("uri").and_then(Value::as_str)
            && let Some(rest) = uri.strip_prefix("data:")
        {
            let mime = data_uri_mime(rest).unwrap_or_else(|m| {
                cx.warnings.push(format!("{p}/uri"), m);
                "application/octet-stream"
            });
            if !matches!(mime, "application/octet-stream" | "application/gltf-buffer") {
                cx.warnings.push(
                        format!("{p}/uri"),
                        format!("data URI type {mime:?} is not application/octet-stream or application/gltf-buffer"),
                    );
            }
        }
        let loaded = cx.buffers[i].is_some();
        match cx.buffer(i) {
            Ok(data) => {
                let len = data.len() as u64;
                let glb = b.get("uri").is_none();
                // The BIN chunk may pad the buffer with up to 3 bytes.
                if (glb && len > declared + 3) || (!glb && len != declared) {
                    cx.warnings.push(
                        &p,
                        format!("byteLength is {declared} but the data has {len} bytes"),
                    );
                }
            }
            Err(e) if !loaded => cx.warnings.push(
                &p,
                format!("{}; nothing Kiln bakes reads from this buffer", e.message()),
            ),
            Err(_) => {}
        }
    }
}

/// Every buffer view fits in its buffer and has a legal `byteStride`.
pub(super) fn buffer_views(cx: &mut Context<'_>, value: &Value) {
    let buffers = array(value, "buffers");
    for (i, v) in array(value, "bufferViews").iter().enumerate() {
        let p = format!("/bufferViews/{i}");
        let (offset, length) = (uint(v, "byteOffset").unwrap_or(0), uint(v, "byteLength"));
        if length == Some(0) {
            cx.warnings
                .push(&p, "byteLength is 0; a buffer view holds at least one byte");
        }
        let buffer_len = uint(v, "buffer")
            .and_then(|b| buffers.get(b as usize))
            .and_then(|b| uint(b, "byteLength"));
        if let (Some(l), Some(bl)) = (length, buffer_len)
            && offset + l > bl
        {
            cx.warnings.push(
                &p,
                format!("{l} bytes at offset {offset} reach past the buffer's {bl} bytes"),
            );
        }
        if let Some(stride) = uint(v, "byteStride") {
            if stride % 4 != 0 || !(4..=252).contains(&stride) {
                cx.warnings.push(
                    format!("{p}/byteStride"),
                    format!("byteStride {stride} is not a multiple of 4 in 4..=252"),
                );
            }
            if length.is_some_and(|l| stride > l) {
                cx.warnings.push(
                    format!("{p}/byteStride"),
                    format!("byteStride {stride} is larger than the view's byteLength"),
                );
            }
            if uint(v, "target") == Some(34963) {
                cx.warnings.push(
                    format!("{p}/byteStride"),
                    "an index buffer view (target 34963) must not have a byteStride",
                );
            }
        }
    }
}
