//! The on-disk layout of a store folder and the binary layout of one blob file.
//!
//! # Folder
//!
//! ```text
//! <root>/
//!   LAYOUT                      "kiln-cas layout 1\n": the layout version of everything below
//!   objects/ab/<64 hex>         one blob per file, named by its digest, sharded by the first
//!                               two hex digits (256 folders, so no folder grows past ~1/256 of
//!                               the store)
//!   actions/ab/<64 hex>.json    one action record per job key, same sharding
//!   tmp/<random>                files being written; renamed into place when complete
//!   quarantine/<name>.<ms>.<pid>  blobs and records that failed verification, kept for
//!                               inspection; never read by the store
//! ```
//!
//! A later layout bumps the number in `LAYOUT`; a build that meets a number it does not know
//! refuses the folder with [`ErrorKind::UnsupportedLayout`](crate::ErrorKind::UnsupportedLayout)
//! rather than misreading it.
//!
//! # One blob file (layout 1)
//!
//! ```text
//! offset size field
//!      0    4 0x184D2A5B  zstd skippable-frame magic, little-endian
//!      4    4 16          skippable-frame payload size, little-endian u32
//!      8    4 b"kcas"     tag
//!     12    4 1           blob format version, little-endian u32
//!     16    8 n           uncompressed length in bytes, little-endian u64
//!     24    . one zstd frame holding the n uncompressed bytes
//! ```
//!
//! Worked example: the empty blob is the 24 header bytes
//! `5B 2A 4D 18 10 00 00 00 6B 63 61 73 01 00 00 00 00 00 00 00 00 00 00 00` followed by the zstd
//! frame of zero bytes.
//!
//! # Why this representation?
//!
//! The header is a zstd *skippable frame*, so the whole file is still a valid zstd stream: `zstd
//! -d` decodes it, and the HTTP layer can send it as-is with `Content-Encoding: zstd`. The length
//! in the header is written after compression (the temp file is seekable), so streaming writes of
//! unknown size still get it, and `len_of` and `stats` read 24 bytes instead of decompressing.
//! Temp files live in `tmp/` inside the root rather than in the shard folder because a streaming
//! write does not know its digest, hence its shard, until the end; `tmp/` is on the same file
//! system as `objects/`, which is what makes the final `rename` atomic.

use std::path::{Path, PathBuf};

use crate::Digest;

/// Name of the layout version file at the root of a store.
pub const LAYOUT_FILE: &str = "LAYOUT";
/// The layout version this build reads and writes.
pub const LAYOUT_VERSION: u32 = 1;
/// Text prefix of the layout file, followed by the version number.
pub(crate) const LAYOUT_PREFIX: &str = "kiln-cas layout ";

/// Size of the blob header in bytes.
pub const BLOB_HEADER_LEN: usize = 24;
/// zstd skippable-frame magic used for the header (range 0x184D2A50..=0x184D2A5F).
pub(crate) const SKIPPABLE_MAGIC: u32 = 0x184D_2A5B;
const PAYLOAD_LEN: u32 = 16;
const TAG: [u8; 4] = *b"kcas";
/// Version of the blob file format inside layout 1.
pub(crate) const BLOB_FORMAT: u32 = 1;

const _: () = assert!(BLOB_HEADER_LEN == 8 + PAYLOAD_LEN as usize);

/// Encodes the header of a blob of `len` uncompressed bytes.
pub(crate) fn encode_header(len: u64) -> [u8; BLOB_HEADER_LEN] {
    let mut h = [0u8; BLOB_HEADER_LEN];
    h[0..4].copy_from_slice(&SKIPPABLE_MAGIC.to_le_bytes());
    h[4..8].copy_from_slice(&PAYLOAD_LEN.to_le_bytes());
    h[8..12].copy_from_slice(&TAG);
    h[12..16].copy_from_slice(&BLOB_FORMAT.to_le_bytes());
    h[16..24].copy_from_slice(&len.to_le_bytes());
    h
}

/// Decodes a blob header, returning the uncompressed length, or a reason it is not one.
pub(crate) fn decode_header(h: &[u8; BLOB_HEADER_LEN]) -> Result<u64, String> {
    let word = |i: usize| u32::from_le_bytes([h[i], h[i + 1], h[i + 2], h[i + 3]]);
    if word(0) != SKIPPABLE_MAGIC || word(4) != PAYLOAD_LEN || h[8..12] != TAG {
        return Err("the file does not start with a kiln-cas blob header".into());
    }
    let version = word(12);
    if version != BLOB_FORMAT {
        return Err(format!("blob format {version} is not {BLOB_FORMAT}"));
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&h[16..24]);
    Ok(u64::from_le_bytes(len))
}

/// Paths inside a store root.
#[derive(Debug, Clone)]
pub(crate) struct Paths {
    pub root: PathBuf,
    pub objects: PathBuf,
    pub actions: PathBuf,
    pub tmp: PathBuf,
    pub quarantine: PathBuf,
}

impl Paths {
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
            objects: root.join("objects"),
            actions: root.join("actions"),
            tmp: root.join("tmp"),
            quarantine: root.join("quarantine"),
        }
    }

    pub fn blob(&self, d: &Digest) -> PathBuf {
        let hex = d.to_hex();
        self.objects.join(&hex[..2]).join(hex)
    }

    pub fn action(&self, key: &Digest) -> PathBuf {
        let hex = key.to_hex();
        self.actions.join(&hex[..2]).join(format!("{hex}.json"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_matches_the_documented_worked_example() {
        let expected = [
            0x5B, 0x2A, 0x4D, 0x18, 0x10, 0, 0, 0, 0x6B, 0x63, 0x61, 0x73, 1, 0, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0,
        ];
        assert_eq!(encode_header(0), expected);
        assert_eq!(decode_header(&expected), Ok(0));
    }

    #[test]
    fn header_round_trips_lengths_and_rejects_other_bytes() {
        for len in [1u64, 4096, u64::from(u32::MAX) + 7, u64::MAX] {
            assert_eq!(decode_header(&encode_header(len)), Ok(len));
        }
        let mut h = encode_header(5);
        h[9] ^= 1;
        assert!(decode_header(&h).is_err());
        let mut h = encode_header(5);
        h[12] = 2;
        assert!(decode_header(&h).unwrap_err().contains("format 2"));
    }

    #[test]
    fn header_is_a_skippable_frame_that_zstd_itself_skips() {
        // The whole blob file must stay a valid zstd stream: header + frame decodes to the data.
        let data = b"lightmap texels".repeat(100);
        let mut file = encode_header(data.len() as u64).to_vec();
        file.extend(zstd::encode_all(&data[..], 3).unwrap());
        assert_eq!(zstd::decode_all(&file[..]).unwrap(), data);
    }

    #[test]
    fn blob_paths_are_sharded_by_the_first_two_hex_digits() {
        let p = Paths::new(Path::new("/c"));
        let d = Digest::of(b"");
        assert_eq!(
            p.blob(&d),
            Path::new("/c/objects/af")
                .join("af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262")
        );
        assert!(p.action(&d).to_string_lossy().ends_with(
            "/actions/af/af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262.json"
        ));
    }
}
