//! The LUT's files: Adobe `.cube`, and 3D DDS and KTX2 textures in the storage format.
//!
//! `.cube` (Adobe "Cube LUT Specification" 1.0):
//!
//! ```text
//! TITLE "kiln grade"
//! # comment lines
//! LUT_3D_SIZE N
//! DOMAIN_MIN 0 0 0
//! DOMAIN_MAX 1 1 1
//! r g b           N^3 lines, red fastest, then green, then blue
//! ```
//!
//! Values are written with Rust's shortest round-trip `f32` formatting, so a reader gets the
//! stored values back bit for bit. The shaper is not in the file: for [`crate::Shaper::Srgb8`]
//! the domain `[0, 1]` is the sRGB code / 255, as every `.cube` consumer assumes.
//!
//! Volume textures, one level, `N x N x N`, entry `(r, g, b)` at texel `(x, y, z) = (r, g, b)`
//! (so the texture's memory is the `.cube` order), alpha opaque:
//!
//! ```text
//! storage   DXGI_FORMAT                   VkFormat                        texel bytes
//! rgba8     28 R8G8B8A8_UNORM             37 R8G8B8A8_UNORM               R, G, B, A=255
//! rgb10a2   24 R10G10B10A2_UNORM          64 A2B10G10R10_UNORM_PACK32     u32 LE: R bits 0-9,
//!                                                                         G 10-19, B 20-29, A=3 30-31
//! rgba16f   10 R16G16B16A16_FLOAT         97 R16G16B16A16_SFLOAT          4 LE halves, A=1.0
//! ```
//!
//! `rgba16f` goes through `formats` (its DDS and KTX2 writers). `formats` has no 8-bit or
//! 10-bit UNORM format, so this module frames those two itself, with the same header layout as
//! `formats::dds` and `formats::ktx` (see their module docs); the KTX2 Data Format Descriptor is
//! RGBSDA, BT.709 primaries, transfer LINEAR (the LUT's values are data: the GPU must not
//! decode them), one sample per channel with `sampleUpper` = the UNORM maximum. Tests read both
//! back with the independent `ddsfile` and `ktx2` crates.

use std::fmt::Write as _;
use std::path::Path;

use formats::{Dimension, Texture, TextureFormat};

use crate::error::{Error, ErrorKind, Result};
use crate::model::{Lut, Storage};

/// The `.cube` text of `lut`; `comments` become `#` lines (one per item, newlines removed).
pub fn cube_to_string(lut: &Lut, comments: &[String]) -> String {
    let mut out = String::with_capacity(lut.entries().len() * 30 + 200);
    out.push_str("TITLE \"kiln grade\"\n");
    for c in comments {
        let _ = writeln!(out, "# {}", c.replace(['\n', '\r'], " "));
    }
    let _ = writeln!(out, "LUT_3D_SIZE {}", lut.size());
    out.push_str("DOMAIN_MIN 0.0 0.0 0.0\nDOMAIN_MAX 1.0 1.0 1.0\n");
    for e in lut.entries() {
        let _ = writeln!(out, "{:?} {:?} {:?}", e[0], e[1], e[2]);
    }
    out
}

/// Writes the `.cube` file atomically.
pub fn write_cube(path: impl AsRef<Path>, lut: &Lut, comments: &[String]) -> Result<()> {
    formats::write_atomic(path.as_ref(), cube_to_string(lut, comments).as_bytes())
        .map_err(Error::from)
}

/// Parses a 3D `.cube` file (keywords `TITLE`, `LUT_3D_SIZE`, `DOMAIN_MIN`, `DOMAIN_MAX`;
/// the domain must be `[0, 1]`; a 1D LUT is refused).
pub fn parse_cube(text: &str) -> Result<Lut> {
    let err = |line: usize, what: String| {
        Error::new(ErrorKind::Parse, format!("line {}: {what}", line + 1))
    };
    let mut size = None;
    let mut entries = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with("TITLE") {
            continue;
        }
        let mut words = line.split_whitespace();
        let first = words.next().unwrap_or_default();
        match first {
            "LUT_3D_SIZE" => {
                let n: usize = words
                    .next()
                    .and_then(|w| w.parse().ok())
                    .ok_or_else(|| err(i, "LUT_3D_SIZE needs an integer".into()))?;
                size = Some(n);
            }
            "LUT_1D_SIZE" => return Err(err(i, "a 1D LUT; kiln reads 3D LUTs".into())),
            "DOMAIN_MIN" | "DOMAIN_MAX" => {
                let want = if first == "DOMAIN_MIN" { 0.0 } else { 1.0 };
                let v: Vec<f32> = words.filter_map(|w| w.parse().ok()).collect();
                if v != [want; 3] {
                    return Err(err(i, format!("{first} must be {want} {want} {want}")));
                }
            }
            _ => {
                let v: Vec<f32> = line
                    .split_whitespace()
                    .map(|w| w.parse::<f32>())
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|_| err(i, format!("not three numbers: {line:?}")))?;
                if v.len() != 3 {
                    return Err(err(i, format!("not three numbers: {line:?}")));
                }
                entries.push([v[0], v[1], v[2]]);
            }
        }
    }
    let size = size.ok_or_else(|| Error::new(ErrorKind::Parse, "no LUT_3D_SIZE line"))?;
    Lut::from_entries(size, entries)
        .map_err(|e| Error::new(ErrorKind::Parse, e.message().to_string()))
}

/// Texel bytes of the LUT in `storage` (table in the module docs).
pub fn texels(lut: &Lut, storage: Storage) -> Vec<u8> {
    let mut out = Vec::with_capacity(lut.entries().len() * 8);
    for e in lut.entries() {
        let c = e.map(|v| storage.code(v));
        match storage {
            Storage::Rgba8 => out.extend_from_slice(&[c[0] as u8, c[1] as u8, c[2] as u8, 255]),
            Storage::Rgb10a2 => {
                let w = (c[0] as u32) | ((c[1] as u32) << 10) | ((c[2] as u32) << 20) | (3 << 30);
                out.extend_from_slice(&w.to_le_bytes());
            }
            Storage::Rgba16f => {
                for v in [e[0], e[1], e[2], 1.0] {
                    out.extend_from_slice(&half::f16::from_f32(storage.quantize(v)).to_le_bytes());
                }
            }
        }
    }
    out
}

const fn dxgi_format(storage: Storage) -> u32 {
    match storage {
        Storage::Rgba8 => 28,
        Storage::Rgb10a2 => 24,
        Storage::Rgba16f => 10,
    }
}

const fn vk_format(storage: Storage) -> u32 {
    match storage {
        Storage::Rgba8 => 37,
        Storage::Rgb10a2 => 64,
        Storage::Rgba16f => 97,
    }
}

/// A 3D DDS (DX10 header) of the LUT in `storage`.
pub fn dds_to_bytes(lut: &Lut, storage: Storage) -> Result<Vec<u8>> {
    let n = lut.size() as u32;
    let data = texels(lut, storage);
    if storage == Storage::Rgba16f {
        return formats::dds_to_bytes(&texture(n, &data)).map_err(Error::from);
    }
    let mut out = Vec::with_capacity(148 + data.len());
    out.extend_from_slice(b"DDS ");
    let mut h = [0u32; 31];
    h[0] = 124;
    // CAPS | HEIGHT | WIDTH | PITCH | PIXELFORMAT | MIPMAPCOUNT | DEPTH
    h[1] = 0x1 | 0x2 | 0x4 | 0x8 | 0x1000 | 0x2_0000 | 0x80_0000;
    h[2] = n;
    h[3] = n;
    h[4] = n * 4; // row pitch
    h[5] = n;
    h[6] = 1;
    h[18] = 32;
    h[19] = 0x4; // DDPF_FOURCC
    h[20] = u32::from_le_bytes(*b"DX10");
    h[26] = 0x1000 | 0x8; // TEXTURE | COMPLEX
    h[27] = 0x20_0000; // VOLUME
    h.iter()
        .for_each(|w| out.extend_from_slice(&w.to_le_bytes()));
    // dxgiFormat, TEXTURE3D, miscFlag, arraySize, miscFlags2
    for w in [dxgi_format(storage), 4, 0, 1, 0] {
        out.extend_from_slice(&w.to_le_bytes());
    }
    debug_assert_eq!(out.len(), 148);
    out.extend_from_slice(&data);
    Ok(out)
}

fn texture(n: u32, data: &[u8]) -> Texture<'_> {
    Texture {
        format: TextureFormat::Rgba16Float,
        dimension: Dimension::D3 {
            width: n,
            height: n,
            depth: n,
        },
        data,
    }
}

/// The KTX2 writer string.
pub const KTX_WRITER: &str = concat!("kiln grade ", env!("CARGO_PKG_VERSION"));

/// A 3D KTX2 of the LUT in `storage`.
pub fn ktx2_to_bytes(lut: &Lut, storage: Storage) -> Result<Vec<u8>> {
    let n = lut.size() as u32;
    let data = texels(lut, storage);
    if storage == Storage::Rgba16f {
        return formats::ktx2_to_bytes(&texture(n, &data)).map_err(Error::from);
    }
    // Samples: (bit offset, bit length, channel id, upper).
    let samples: [(u16, u8, u8, u32); 4] = match storage {
        Storage::Rgba8 => [
            (0, 8, 0, 255),
            (8, 8, 1, 255),
            (16, 8, 2, 255),
            (24, 8, 15, 255),
        ],
        _ => [
            (0, 10, 0, 1023),
            (10, 10, 1, 1023),
            (20, 10, 2, 1023),
            (30, 2, 15, 3),
        ],
    };
    let type_size: u32 = if storage == Storage::Rgba8 { 1 } else { 4 };
    let block_size = 24 + 16 * samples.len();
    let mut dfd = Vec::with_capacity(4 + block_size);
    dfd.extend_from_slice(&((4 + block_size) as u32).to_le_bytes()); // dfdTotalSize
    dfd.extend_from_slice(&0u32.to_le_bytes()); // vendorId 0, descriptorType 0
    dfd.extend_from_slice(&2u16.to_le_bytes()); // versionNumber
    dfd.extend_from_slice(&(block_size as u16).to_le_bytes());
    dfd.extend_from_slice(&[1, 1, 1, 0]); // RGBSDA, BT709, LINEAR, straight alpha
    dfd.extend_from_slice(&[0, 0, 0, 0]); // texel block 1x1x1x1
    dfd.extend_from_slice(&[4, 0, 0, 0, 0, 0, 0, 0]); // bytesPlane0 = 4
    for (offset, length, channel, upper) in samples {
        dfd.extend_from_slice(&offset.to_le_bytes());
        dfd.push(length - 1);
        dfd.push(channel); // no qualifiers: unsigned normalized
        dfd.extend_from_slice(&[0, 0, 0, 0]);
        dfd.extend_from_slice(&0u32.to_le_bytes());
        dfd.extend_from_slice(&upper.to_le_bytes());
    }
    const DFD_OFFSET: usize = 104;
    let kvd_offset = DFD_OFFSET + dfd.len();
    let mut kvd = Vec::new();
    let entry_len = "KTXwriter".len() + 1 + KTX_WRITER.len() + 1;
    kvd.extend_from_slice(&(entry_len as u32).to_le_bytes());
    kvd.extend_from_slice(b"KTXwriter\0");
    kvd.extend_from_slice(KTX_WRITER.as_bytes());
    kvd.push(0);
    kvd.resize(kvd.len().next_multiple_of(4), 0);
    let level_offset = (kvd_offset + kvd.len()).next_multiple_of(4);
    let level_len = data.len() as u64;

    let mut out = Vec::with_capacity(level_offset + data.len());
    out.extend_from_slice(&[
        0xAB, 0x4B, 0x54, 0x58, 0x20, 0x32, 0x30, 0xBB, 0x0D, 0x0A, 0x1A, 0x0A,
    ]);
    // vkFormat, typeSize, width, height, depth, layers 0, faces 1, levels 1, supercompression 0
    for w in [vk_format(storage), type_size, n, n, n, 0, 1, 1, 0] {
        out.extend_from_slice(&w.to_le_bytes());
    }
    for w in [DFD_OFFSET, dfd.len(), kvd_offset, kvd.len()] {
        out.extend_from_slice(&(w as u32).to_le_bytes());
    }
    out.extend_from_slice(&0u64.to_le_bytes());
    out.extend_from_slice(&0u64.to_le_bytes());
    for v in [level_offset as u64, level_len, level_len] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    debug_assert_eq!(out.len(), DFD_OFFSET);
    out.extend_from_slice(&dfd);
    out.extend_from_slice(&kvd);
    out.resize(level_offset, 0);
    out.extend_from_slice(&data);
    Ok(out)
}

/// The files [`write_all`] writes for an output stem.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Written {
    /// The `.cube` file.
    pub cube: std::path::PathBuf,
    /// The strip PNG.
    pub png: std::path::PathBuf,
    /// The 3D DDS.
    pub dds: std::path::PathBuf,
    /// The 3D KTX2.
    pub ktx2: std::path::PathBuf,
}

/// Writes `STEM.cube`, `STEM.png` (strip), `STEM.dds` and `STEM.ktx2`, each atomically, where
/// `STEM` is `cube` without its extension.
pub fn write_all(cube: &Path, lut: &Lut, storage: Storage, comments: &[String]) -> Result<Written> {
    let with = |ext: &str| cube.with_extension(ext);
    let written = Written {
        cube: cube.to_path_buf(),
        png: with("png"),
        dds: with("dds"),
        ktx2: with("ktx2"),
    };
    write_cube(&written.cube, lut, comments)?;
    let write = |path: &Path, bytes: Result<Vec<u8>>| -> Result<()> {
        let bytes = bytes.map_err(|e| e.at(path))?;
        formats::write_atomic(path, &bytes).map_err(Error::from)
    };
    write(&written.png, crate::image::strip_png_bytes(lut, storage))?;
    write(&written.dds, dds_to_bytes(lut, storage))?;
    write(&written.ktx2, ktx2_to_bytes(lut, storage))?;
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `.cube` text parses back to the same values bit for bit.
    #[test]
    fn cube_round_trips_exactly() {
        let lut = Lut::from_fn(5, |r, g, b| {
            [
                r as f32 / 7.0,
                (g as f32 / 4.0).powf(2.2),
                1.0 - b as f32 / 3.0,
            ]
        })
        .unwrap();
        let text = cube_to_string(&lut, &["a\nb".into()]);
        assert!(text.contains("LUT_3D_SIZE 5\n"));
        assert!(text.contains("# a b\n"));
        assert_eq!(parse_cube(&text).unwrap(), lut);
        assert!(parse_cube("LUT_3D_SIZE 2\n0 0 0\n").is_err());
    }
}
