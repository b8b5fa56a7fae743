//! The GLB container: a 12-byte header, a JSON chunk, an optional BIN chunk, other chunks ignored.
//!
//! Layout (glTF 2.0 spec, section 4.4, all integers little-endian `u32`):
//!
//! ```text
//! offset 0   magic   = 0x46546C67 ("glTF")
//! offset 4   version = 2
//! offset 8   length  = total length of the container in bytes
//! offset 12  chunk 0: chunkLength, chunkType = 0x4E4F534A ("JSON"), chunkData[chunkLength]
//!            chunk 1: chunkLength, chunkType = 0x004E4942 ("BIN\0"), chunkData[chunkLength]
//!            further chunks of other types, which a loader must ignore
//! ```
//!
//! Every chunk length is a multiple of 4 (the JSON chunk is padded with spaces, BIN with zeros).
//! What the spec makes an error is an [`ErrorKind::Malformed`] error here: a bad magic or version,
//! a declared length past the end of the file or under 20 bytes, a chunk that runs past the
//! container, an unaligned chunk length, a first chunk that is not JSON, an empty JSON chunk, a
//! second JSON or BIN chunk, a BIN chunk that is not the second chunk. Bytes after the declared
//! length and chunks of unknown type are ignored with a warning.

use std::path::Path;

use crate::error::{Error, ErrorKind, Warnings};

/// The size of the GLB header.
const HEADER: usize = 12;
/// The size of a chunk header (length and type).
const CHUNK_HEADER: usize = 8;
const JSON: &[u8; 4] = b"JSON";
const BIN: &[u8; 4] = b"BIN\0";

/// The chunks of a GLB container that a glTF loader reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Glb<'a> {
    /// The JSON chunk's bytes (padding spaces included).
    pub json: &'a [u8],
    /// The BIN chunk's bytes, when there is one.
    pub bin: Option<&'a [u8]>,
}

fn u32_at(bytes: &[u8], offset: usize) -> Option<u32> {
    let b = bytes.get(offset..offset.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits a GLB container into its JSON and BIN chunks, checking the header and chunk table.
pub(crate) fn split_glb<'a>(
    bytes: &'a [u8],
    path: &Path,
    warnings: &mut Warnings,
) -> Result<Glb<'a>, Error> {
    let err = |m: String| {
        Error::new(
            ErrorKind::Malformed,
            path,
            format!("invalid GLB container: {m}"),
        )
    };
    if bytes.len() < HEADER {
        return Err(err(format!(
            "the file has {} bytes and ends inside the 12-byte header",
            bytes.len()
        )));
    }
    if &bytes[..4] != b"glTF" {
        return Err(err("the file does not start with the magic \"glTF\"".into()));
    }
    let version = u32_at(bytes, 4).unwrap_or(0);
    if version != 2 {
        return Err(err(format!(
            "container version {version}; Kiln reads version 2 (glTF 2.0) only"
        )));
    }
    let length = u32_at(bytes, 8).unwrap_or(0) as usize;
    if length < HEADER + CHUNK_HEADER {
        return Err(err(format!(
            "the header declares a length of {length} bytes; a GLB with a JSON chunk needs at least 20"
        )));
    }
    if length > bytes.len() {
        return Err(err(format!(
            "the header declares {length} bytes but the file has {}: it is truncated",
            bytes.len()
        )));
    }
    if length < bytes.len() {
        warnings.push(
            "GLB header",
            format!(
                "{} bytes after the declared length of {length} are ignored",
                bytes.len() - length
            ),
        );
    }
    let mut json = None;
    let mut bin = None;
    let mut offset = HEADER;
    let mut index = 0usize;
    while offset < length {
        if length - offset < CHUNK_HEADER {
            return Err(err(format!(
                "chunk {index} header at byte {offset} is cut off by the end of the container"
            )));
        }
        let chunk_len = u32_at(bytes, offset).unwrap_or(0) as usize;
        let kind: [u8; 4] = bytes[offset + 4..offset + 8].try_into().unwrap_or([0; 4]);
        let start = offset + CHUNK_HEADER;
        if chunk_len > length - start {
            return Err(err(format!(
                "chunk {index} declares {chunk_len} bytes but only {} remain in the container",
                length - start
            )));
        }
        if !chunk_len.is_multiple_of(4) {
            return Err(err(format!(
                "chunk {index} has length {chunk_len}, which is not a multiple of 4"
            )));
        }
        let data = &bytes[start..start + chunk_len];
        match (&kind, index) {
            (JSON, 0) => {
                if chunk_len == 0 {
                    return Err(err("the JSON chunk is empty".into()));
                }
                json = Some(data);
            }
            (_, 0) => {
                return Err(err(format!(
                    "the first chunk has type {:?}; it must be JSON",
                    String::from_utf8_lossy(&kind)
                )));
            }
            (JSON, _) => return Err(err(format!("chunk {index} is a second JSON chunk"))),
            (BIN, 1) => bin = Some(data),
            (BIN, _) if bin.is_some() => {
                return Err(err(format!("chunk {index} is a second BIN chunk")));
            }
            (BIN, _) => {
                return Err(err(format!(
                    "chunk {index} is a BIN chunk; the BIN chunk must be the second chunk"
                )));
            }
            _ => warnings.push(
                format!("GLB chunk {index}"),
                format!(
                    "chunk of unknown type {:?} ({chunk_len} bytes) ignored",
                    String::from_utf8_lossy(&kind)
                ),
            ),
        }
        offset = start + chunk_len;
        index += 1;
    }
    let json = json.ok_or_else(|| err("the container has no JSON chunk".into()))?;
    Ok(Glb { json, bin })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Builds a GLB from chunks `(type, data)`; `extra` bytes follow the declared length.
    pub(crate) fn glb(chunks: &[(&[u8; 4], &[u8])], extra: &[u8]) -> Vec<u8> {
        let mut body = Vec::new();
        for (kind, data) in chunks {
            body.extend_from_slice(&(data.len() as u32).to_le_bytes());
            body.extend_from_slice(*kind);
            body.extend_from_slice(data);
        }
        let mut out = b"glTF".to_vec();
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&((12 + body.len()) as u32).to_le_bytes());
        out.extend_from_slice(&body);
        out.extend_from_slice(extra);
        out
    }

    fn split(bytes: &[u8]) -> (Result<Glb<'_>, Error>, Vec<String>) {
        let mut w = Warnings::default();
        let r = split_glb(bytes, Path::new("t.glb"), &mut w);
        (r, w.0.into_iter().map(|w| w.to_string()).collect())
    }

    const J: &[u8] = b"{\"asset\":{\"version\":\"2.0\"}}     ";

    #[test]
    fn json_and_bin_chunks_are_found() {
        // J is 32 bytes (padded to a multiple of 4), the BIN chunk 4 bytes.
        let bytes = glb(&[(JSON, J), (BIN, &[1, 2, 3, 4])], &[]);
        let (r, w) = split(&bytes);
        let g = r.unwrap();
        assert_eq!(g.json, J);
        assert_eq!(g.bin, Some(&[1u8, 2, 3, 4][..]));
        assert!(w.is_empty(), "{w:?}");
    }

    #[test]
    fn extra_data_and_unknown_chunks_are_warnings() {
        let bytes = glb(&[(JSON, J), (BIN, &[0; 4]), (b"XYZW", &[0; 8])], &[0; 5]);
        let (r, w) = split(&bytes);
        assert!(r.is_ok());
        // One warning for the 5 trailing bytes, one for the unknown chunk.
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].contains("5 bytes after"), "{w:?}");
        assert!(w[1].contains("XYZW"), "{w:?}");
    }

    #[test]
    fn broken_containers_are_errors() {
        let cases: Vec<(Vec<u8>, &str)> = vec![
            (b"glTF\x02\0\0".to_vec(), "header"),
            (
                {
                    let mut b = glb(&[(JSON, J)], &[]);
                    b[4] = 1;
                    b
                },
                "version 1",
            ),
            (
                {
                    let mut b = glb(&[(JSON, J)], &[]);
                    b[8] = 12;
                    b
                },
                "at least 20",
            ),
            (
                {
                    let mut b = glb(&[(JSON, J)], &[]);
                    b.truncate(30);
                    b
                },
                "truncated",
            ),
            (glb(&[(JSON, b"{}   ")], &[]), "multiple of 4"),
            (glb(&[(BIN, &[0; 4])], &[]), "must be JSON"),
            (glb(&[(JSON, b"")], &[]), "empty"),
            (glb(&[(JSON, J), (JSON, J)], &[]), "second JSON"),
            (
                glb(&[(JSON, J), (BIN, &[0; 4]), (BIN, &[0; 4])], &[]),
                "second BIN",
            ),
            (
                glb(&[(JSON, J), (b"XYZW", &[0; 4]), (BIN, &[0; 4])], &[]),
                "must be the second",
            ),
        ];
        for (bytes, expected) in cases {
            let (r, _) = split(&bytes);
            let e = r.expect_err(expected);
            assert_eq!(e.kind(), ErrorKind::Malformed);
            assert!(e.to_string().contains(expected), "{e} lacks {expected:?}");
            assert!(e.to_string().starts_with("t.glb"), "{e}");
        }
    }

    #[test]
    fn a_chunk_past_the_end_is_an_error() {
        let mut bytes = glb(&[(JSON, J)], &[]);
        // Declare the JSON chunk 4 bytes longer than the container holds.
        bytes[12..16].copy_from_slice(&((J.len() + 4) as u32).to_le_bytes());
        let e = split(&bytes).0.unwrap_err();
        assert!(e.message().contains("only 32 remain"), "{e}");
    }
}
