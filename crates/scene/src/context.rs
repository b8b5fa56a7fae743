//! The import's shared state: the [`Context`] of one import (the document, its lazily loaded
//! buffers, the decoded textures and the warnings so far) and the list of glTF extensions Kiln
//! supports. It sits below `import`: the lower modules (`parse`, `accessor`, `image`,
//! `validate`) take what they need from here, and `import` builds the context and drives them.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::error::{Error, ErrorKind, Warnings};
use crate::files::FileAccess;
use crate::model::Texture;

/// Extensions Kiln reads or that cannot change the baked lighting.
pub const SUPPORTED_EXTENSIONS: &[&str] = &[
    "EXT_mesh_gpu_instancing",
    "KHR_draco_mesh_compression",
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_mesh_quantization",
    "KHR_materials_unlit",
    "KHR_texture_transform",
];

/// Import state: the document, its lazily loaded buffers and images, and the output so far.
pub(crate) struct Context<'g> {
    pub(crate) path: PathBuf,
    pub(crate) doc: &'g gltf::Document,
    pub(crate) blob: Option<Vec<u8>>,
    pub(crate) buffers: Vec<Option<Vec<u8>>>,
    pub(crate) textures: BTreeMap<usize, Option<u32>>,
    pub(crate) out_textures: Vec<Texture>,
    /// Images decoded for a material, by index (the others are checked by `validate`).
    pub(crate) decoded_images: std::collections::BTreeSet<usize>,
    pub(crate) warnings: Warnings,
    /// Files read through relative URIs (buffers and images).
    pub(crate) files: std::cell::RefCell<std::collections::BTreeSet<PathBuf>>,
    /// Where those files may be.
    pub(crate) access: &'g FileAccess,
}

impl Context<'_> {
    /// The bytes of buffer `index`, loaded on first use and checked against `byteLength`.
    pub(crate) fn buffer(&mut self, index: usize) -> Result<&[u8], Error> {
        if self.buffers[index].is_none() {
            let buffer = self
                .doc
                .buffers()
                .nth(index)
                .expect("index from a validated document");
            let pointer = format!("/buffers/{index}");
            let data = match buffer.source() {
                // Only the first buffer may refer to the GLB BIN chunk (glTF 2.0, 4.4.3.3).
                gltf::buffer::Source::Bin if index > 0 => {
                    return Err(Error::new(
                        ErrorKind::Malformed,
                        &self.path,
                        "buffer has no uri, and only buffer 0 can refer to the GLB binary chunk: it has no data",
                    )
                    .at(pointer));
                }
                gltf::buffer::Source::Bin => self.blob.clone().ok_or_else(|| {
                    Error::new(
                        ErrorKind::Malformed,
                        &self.path,
                        "buffer refers to the GLB binary chunk, but the file has none",
                    )
                    .at(pointer.clone())
                })?,
                gltf::buffer::Source::Uri(uri) => self.load_uri(uri, &format!("{pointer}/uri"))?,
            };
            if data.len() < buffer.length() {
                return Err(Error::new(
                    ErrorKind::OutOfBounds,
                    &self.path,
                    format!(
                        "buffer declares {} bytes but its data has {}",
                        buffer.length(),
                        data.len()
                    ),
                )
                .at(pointer));
            }
            self.buffers[index] = Some(data);
        }
        Ok(self.buffers[index].as_deref().expect("loaded above"))
    }

    /// Whether every buffer behind `acc` has data: a buffer without `uri` refers to the GLB BIN
    /// chunk, and in a file without one it is a placeholder (allowed, e.g. by
    /// EXT_meshopt_compression's fallback buffers).
    pub(crate) fn has_data(&self, acc: &gltf::Accessor<'_>) -> bool {
        let ok = |v: gltf::buffer::View<'_>| {
            let b = v.buffer();
            !matches!(b.source(), gltf::buffer::Source::Bin)
                || (b.index() == 0 && self.blob.is_some())
        };
        acc.view().is_none_or(ok)
            && acc
                .sparse()
                .is_none_or(|s| ok(s.indices().view()) && ok(s.values().view()))
    }

    /// Loads a `data:` URI or a file relative to the scene.
    pub(crate) fn load_uri(&self, uri: &str, pointer: &str) -> Result<Vec<u8>, Error> {
        if let Some(rest) = uri.strip_prefix("data:") {
            let Some((header, payload)) = rest.split_once(',') else {
                return Err(
                    Error::new(ErrorKind::Malformed, &self.path, "data URI has no ','").at(pointer),
                );
            };
            if !header.ends_with(";base64") {
                // RFC 2397: without `;base64` the payload is percent-encoded bytes.
                return Ok(percent_encoding::percent_decode_str(payload).collect());
            }
            use base64::Engine as _;
            return base64::engine::general_purpose::STANDARD
                .decode(payload)
                .map_err(|e| {
                    Error::new(
                        ErrorKind::Malformed,
                        &self.path,
                        format!("data URI is not valid base64: {e}"),
                    )
                    .at(pointer)
                });
        }
        if uri.contains("://") {
            return Err(Error::new(
                ErrorKind::Io,
                &self.path,
                format!("URI {uri:?} is not a relative file path; Kiln reads local files only"),
            )
            .at(pointer));
        }
        let decoded = percent_encoding::percent_decode_str(uri)
            .decode_utf8()
            .map_err(|_| {
                Error::new(
                    ErrorKind::Malformed,
                    &self.path,
                    format!("URI {uri:?} is not valid percent-encoded UTF-8"),
                )
                .at(pointer)
            })?;
        let what = format!("URI {uri:?}");
        let file = self
            .access
            .resolve(&self.path, decoded.as_ref(), &what)
            .map_err(|e| e.at(pointer))?;
        self.files.borrow_mut().insert(file.clone());
        self.access
            .read(&file, &self.path, &what, false)
            .map_err(|e| e.at(pointer))
    }
}
