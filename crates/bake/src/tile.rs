//! Bake tiles: a page's bake split into independent jobs over bands of its texels, and merged.
//!
//! A tile is the range of texel indices `[start, end)` of one page (in practice whole rows,
//! `start = y0 * width`, `end = y1 * width` with `y0`, `y1` multiples of 4, so a tile is also a
//! band of 4x4 compression blocks). [`bake_tile`] bakes its covered texels into a [`TileBake`];
//! [`merge_tiles`] checks that a page's tiles cover it exactly once and assembles the page's
//! layers, dilation and stats exactly as [`crate::bake_page`] does. Every texel's random
//! sequence depends on `(seed, page, texel, sample, dimension)` only (see [`crate::sampling`]),
//! so **any tiling gives the same page, byte for byte.**
//!
//! How a page is cut is [`plan_tiles`]: by an estimate of each tile's cost, covered texels times
//! samples, from the layout's regions (known when the graph is planned, before anything is
//! rasterized), against a target of [`TileSettings::tile_texels`] covered texels at
//! [`REFERENCE_SAMPLES`] samples each.
//!
//! # The tile blob (`kiln.bake-tile`, version 2)
//!
//! What a tile job writes, little-endian throughout:
//!
//! ```text
//! magic    8 bytes   "KILNTILE"
//! version  u32       2
//! page     u32       page index (the random sequence's `page`)
//! width    u32       page width in texels
//! height   u32       page height in texels
//! start    u32       first texel index of the range
//! end      u32       one past the last
//! count    u32       covered texels in the range, then `count` records of 168 bytes:
//!   texel    u32         index, increasing, in [start, end)
//!   samples  u32
//!   rays     u64
//!   valid    u32         0 or 1
//!   sh       27 x f32    coefficient-major, then RGB
//!   E_N      3 x f32     RGB
//!   light    6 x f32     strength RGB, direction XYZ
//!   variance f32         of the E_N luminance estimate (version 2)
//! ```
//!
//! Floats are stored bit for bit, so a merge of decoded tiles equals the bake that made them.
//! Decoding checks every size and index against the bytes there and the page it is merged
//! into: a damaged or foreign blob is an error, never a panic or a wrong page.

use std::ops::Range;

use texel::PageRaster;

use crate::error::{Error, ErrorKind};
use crate::integrator::{self, TexelBake};
use crate::{
    BakeScene, BakeSettings, DenoiseSettings, IRRADIANCE_FLOATS, LIGHT_FLOATS, PageBake, SH_FLOATS,
};

/// The tile blob's magic bytes.
pub const TILE_MAGIC: [u8; 8] = *b"KILNTILE";
/// The tile blob's format version.
pub const TILE_FORMAT_VERSION: u32 = 2;
/// Bytes of one texel record in the tile blob.
const RECORD_BYTES: usize = 4 + 4 + 8 + 4 + 4 * (SH_FLOATS + IRRADIANCE_FLOATS + LIGHT_FLOATS + 1);
/// Bytes of the header.
const HEADER_BYTES: usize = 8 + 4 * 7;

/// The sample count at which [`TileSettings::tile_texels`] is the number of covered texels per
/// tile: a bake of `s` samples per texel gets tiles of `tile_texels * 256 / s` texels.
pub const REFERENCE_SAMPLES: u64 = 256;

/// How a page's bake is cut into tiles (`[bake] tile_texels`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TileSettings {
    /// Target covered texels per tile at [`REFERENCE_SAMPLES`] samples (the cost of a tile is
    /// its covered texels times the bake's samples). 0 means one tile per page.
    pub tile_texels: u32,
}

impl TileSettings {
    /// The default target: 65536 covered texels at 256 samples, about 17 million texel
    /// samples, about 20 CPU-seconds of bake on the example Cornell box. Small enough that a
    /// 1024-squared page at `final` is 16 to 64 tiles for the farm, large enough that a tile's
    /// own cost (its key, its cache record, its blob: about 0.01 CPU-s) is 0.05% of its bake
    /// (measured in `services/kiln/BENCH.md`, "Bake tiles").
    pub const DEFAULT_TILE_TEXELS: u32 = 65536;

    /// `[bake] tile_texels` from the sidecar's `[bake]` table (the other keys are
    /// [`BakeSettings`]'), or the default.
    pub fn from_stage_table(table: Option<&toml::Value>) -> Result<Self, Error> {
        let mut s = TileSettings::default();
        if let Some(v) = table.and_then(|t| t.get("tile_texels")) {
            match v.as_integer() {
                Some(i) if (0..=1 << 30).contains(&i) => s.tile_texels = i as u32,
                _ => {
                    return Err(Error::new(
                        ErrorKind::InvalidSetting,
                        format!(
                            "[bake] tile_texels = {v}: expected an integer in [0, 2^30] (covered \
                             texels per tile at 256 samples; 0 for one tile per page)"
                        ),
                    ));
                }
            }
        }
        Ok(s)
    }
}

impl Default for TileSettings {
    fn default() -> Self {
        TileSettings {
            tile_texels: Self::DEFAULT_TILE_TEXELS,
        }
    }
}

/// The tiles of a `width` x `height` page whose charts lie in the rectangles `regions` `(x, y,
/// w, h)` (the layout's), for a bake of `samples` samples per texel: bands of whole rows, cut at
/// multiples of 4 rows, each holding about `tile_texels * 256 / samples` texels of regions (an
/// upper bound of its covered texels). Rows above the first region and below the last join the
/// first and last band; the bands cover `[0, width * height)` in order, at least one.
pub fn plan_tiles(
    width: u32,
    height: u32,
    regions: impl IntoIterator<Item = (u32, u32, u32, u32)>,
    samples: u32,
    settings: &TileSettings,
) -> Vec<Range<u32>> {
    let whole_page = 0..width.saturating_mul(height);
    if settings.tile_texels == 0 || width == 0 || height == 0 {
        return vec![whole_page];
    }
    // Texels of regions per row.
    let mut rows = vec![0u64; height as usize];
    for (x, y, w, h) in regions {
        let w = u64::from(w.min(width.saturating_sub(x)));
        for r in rows
            .iter_mut()
            .take(y.saturating_add(h).min(height) as usize)
            .skip(y as usize)
        {
            *r += w;
        }
    }
    let target =
        (u64::from(settings.tile_texels) * REFERENCE_SAMPLES / u64::from(samples.max(1))).max(16);
    let mut cuts = vec![0u32];
    let mut acc = 0u64;
    // Texels of regions below the current row: a band is cut only where some remain.
    let mut rest: u64 = rows.iter().sum();
    for y in 0..height {
        acc += rows[y as usize];
        rest -= rows[y as usize];
        let at_block_end = (y + 1) % 4 == 0;
        if at_block_end && acc >= target && rest > 0 {
            cuts.push(y + 1);
            acc = 0;
        }
    }
    cuts.push(height);
    cuts.windows(2)
        .map(|c| c[0] * width..c[1] * width)
        .collect()
}

/// One tile's bake: its range and the results of the covered texels in it.
#[derive(Debug, Clone, PartialEq)]
pub struct TileBake {
    /// The page index.
    pub page: u32,
    /// The page's width in texels.
    pub width: u32,
    /// The page's height in texels.
    pub height: u32,
    /// The texel range this tile was asked for.
    pub range: Range<u32>,
    /// The covered texels of the range, in increasing texel order.
    pub texels: Vec<TexelBake>,
}

/// Bakes the covered texels of `range` of page `page_index` (see [`crate::bake_page`] for the
/// threads, `progress` and cancellation; progress counts this tile's covered texels).
pub fn bake_tile(
    scene: &BakeScene,
    raster: &PageRaster,
    page_index: u32,
    settings: &BakeSettings,
    range: Range<u32>,
    progress: &(dyn Fn(u64, u64) + Sync),
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Option<TileBake> {
    let texels = integrator::bake_texels(
        scene,
        raster,
        page_index,
        settings,
        range.clone(),
        progress,
        cancelled,
    )?;
    Some(TileBake {
        page: page_index,
        width: raster.width,
        height: raster.height,
        range,
        texels,
    })
}

/// The page of `raster` from its tiles, in any order, filtered by `denoise`: exactly
/// [`crate::bake_page`]'s result for settings with that `denoise` (but `stats.bake_seconds`, 0
/// here). An error, naming the tile, when the tiles are of another page or size, overlap, leave
/// texels out, or miss a covered texel.
pub fn merge_tiles(
    raster: &PageRaster,
    page_index: u32,
    tiles: &[TileBake],
    denoise: &DenoiseSettings,
) -> Result<PageBake, Error> {
    let bad = |m: String| Error::new(ErrorKind::InvalidTile, m);
    let n = raster.width.saturating_mul(raster.height);
    let mut order: Vec<&TileBake> = tiles.iter().collect();
    order.sort_by_key(|t| (t.range.start, t.range.end));
    let mut next = 0u32;
    for t in &order {
        let what = format!("tile {}..{}", t.range.start, t.range.end);
        if (t.page, t.width, t.height) != (page_index, raster.width, raster.height) {
            return Err(bad(format!(
                "{what} is of page {} ({} x {}), merged into page {page_index} ({} x {})",
                t.page, t.width, t.height, raster.width, raster.height
            )));
        }
        if t.range.start != next || t.range.end < t.range.start || t.range.end > n {
            return Err(bad(format!(
                "{what} does not continue the tiles before it at texel {next} within the page's \
                 {n} texels"
            )));
        }
        let covered = (t.range.start..t.range.end)
            .filter(|&i| !integrator::texel_points(raster, i).is_empty())
            .count();
        let mut last = None;
        for r in &t.texels {
            if !t.range.contains(&r.texel) || last.is_some_and(|l| r.texel <= l) {
                return Err(bad(format!(
                    "{what}: texel {} is out of its range or order",
                    r.texel
                )));
            }
            if integrator::texel_points(raster, r.texel).is_empty() {
                return Err(bad(format!("{what}: texel {} is not covered", r.texel)));
            }
            last = Some(r.texel);
        }
        if t.texels.len() != covered {
            return Err(bad(format!(
                "{what} holds {} texels of the {covered} covered in its range",
                t.texels.len()
            )));
        }
        next = t.range.end;
    }
    if next != n {
        return Err(bad(format!(
            "the tiles end at texel {next} of the page's {n}"
        )));
    }
    let texels: Vec<TexelBake> = order
        .iter()
        .flat_map(|t| t.texels.iter().copied())
        .collect();
    Ok(integrator::assemble(raster, &texels, denoise))
}

impl TileBake {
    /// The tile blob (module doc).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(HEADER_BYTES + self.texels.len() * RECORD_BYTES);
        b.extend_from_slice(&TILE_MAGIC);
        for v in [
            TILE_FORMAT_VERSION,
            self.page,
            self.width,
            self.height,
            self.range.start,
            self.range.end,
            self.texels.len() as u32,
        ] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for r in &self.texels {
            b.extend_from_slice(&r.texel.to_le_bytes());
            b.extend_from_slice(&r.samples.to_le_bytes());
            b.extend_from_slice(&r.rays.to_le_bytes());
            b.extend_from_slice(&u32::from(r.valid).to_le_bytes());
            for f in r.sh.iter().chain(&r.irradiance).chain(&r.light) {
                b.extend_from_slice(&f.to_le_bytes());
            }
            b.extend_from_slice(&r.variance.to_le_bytes());
        }
        b
    }

    /// Decodes a tile blob; an error says what is wrong with it.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, Error> {
        let bad = |m: &str| Error::new(ErrorKind::InvalidTile, format!("bake tile blob: {m}"));
        if bytes.len() < HEADER_BYTES || bytes[..8] != TILE_MAGIC {
            return Err(bad("no KILNTILE header"));
        }
        let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().expect("4 bytes"));
        let h: Vec<u32> = (0..7).map(|i| u32_at(8 + 4 * i)).collect();
        if h[0] != TILE_FORMAT_VERSION {
            return Err(bad(&format!(
                "format version {} (this build reads {TILE_FORMAT_VERSION})",
                h[0]
            )));
        }
        let count = h[6] as usize;
        if (bytes.len() - HEADER_BYTES) != count.saturating_mul(RECORD_BYTES) {
            return Err(bad(&format!(
                "{} bytes for {count} texels of {RECORD_BYTES} bytes",
                bytes.len() - HEADER_BYTES
            )));
        }
        let f32_at = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().expect("4 bytes"));
        let mut texels = Vec::with_capacity(count);
        for i in 0..count {
            let o = HEADER_BYTES + i * RECORD_BYTES;
            let valid = match u32_at(o + 16) {
                0 => false,
                1 => true,
                v => return Err(bad(&format!("texel record {i}: valid = {v}"))),
            };
            let mut floats =
                (0..SH_FLOATS + IRRADIANCE_FLOATS + LIGHT_FLOATS).map(|k| f32_at(o + 20 + 4 * k));
            texels.push(TexelBake {
                texel: u32_at(o),
                samples: u32_at(o + 4),
                rays: u64::from_le_bytes(bytes[o + 8..o + 16].try_into().expect("8 bytes")),
                valid,
                sh: std::array::from_fn(|_| floats.next().unwrap_or(0.0)),
                irradiance: std::array::from_fn(|_| floats.next().unwrap_or(0.0)),
                light: std::array::from_fn(|_| floats.next().unwrap_or(0.0)),
                variance: f32_at(o + RECORD_BYTES - 4),
            });
        }
        Ok(TileBake {
            page: h[1],
            width: h[2],
            height: h[3],
            range: h[4]..h[5],
            texels,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bands are whole multiples of 4 rows, cover the page in order, follow the target, and
    /// collapse to one band for a zero target or an empty page.
    #[test]
    fn plan_tiles_bands() {
        let s = TileSettings { tile_texels: 64 };
        // One 32-square region at (0, 0) on a 32 x 64 page: 32 texels a row; target at 256
        // samples is 64 texels = 2 rows, cut at 4.
        let t = plan_tiles(32, 64, [(0, 0, 32, 32)], 256, &s);
        assert_eq!(t.first().map(|r| r.start), Some(0));
        assert_eq!(t.last().map(|r| r.end), Some(32 * 64));
        for w in t.windows(2) {
            assert_eq!(w[0].end, w[1].start);
        }
        for r in &t[..t.len() - 1] {
            assert_eq!(r.end % (32 * 4), 0, "{r:?}");
        }
        assert_eq!(t.len(), 8, "{t:?}"); // 32 region rows / 4; the empty rows join the last
        // Four times the samples: no smaller than one block row per band.
        assert_eq!(plan_tiles(32, 64, [(0, 0, 32, 32)], 1024, &s).len(), 8);
        // A quarter of the samples: 8 rows per band.
        assert_eq!(plan_tiles(32, 64, [(0, 0, 32, 32)], 64, &s).len(), 4);
        let one = TileSettings { tile_texels: 0 };
        assert_eq!(
            plan_tiles(32, 64, [(0, 0, 32, 32)], 256, &one),
            vec![0..32 * 64]
        );
        assert_eq!(plan_tiles(32, 64, [], 256, &s), vec![0..32 * 64]);
    }

    /// A blob survives the round trip bit for bit; truncation, a bad magic, a foreign version
    /// and a bad flag are errors.
    #[test]
    fn blob_round_trip_and_damage() {
        let t = TileBake {
            page: 3,
            width: 8,
            height: 4,
            range: 8..24,
            texels: vec![TexelBake {
                texel: 9,
                sh: std::array::from_fn(|k| k as f32 * 0.5 - 3.0),
                irradiance: [1.0, f32::MIN_POSITIVE, -0.0],
                light: [0.1; LIGHT_FLOATS],
                valid: true,
                samples: 64,
                rays: 1 << 40,
                variance: 0.25,
            }],
        };
        let b = t.to_bytes();
        assert_eq!(b.len(), HEADER_BYTES + RECORD_BYTES);
        let back = TileBake::from_bytes(&b).unwrap();
        assert_eq!(back.to_bytes(), b);
        assert_eq!(back.texels[0].irradiance[2].to_bits(), (-0.0f32).to_bits());
        for cut in [0, 10, HEADER_BYTES, b.len() - 1] {
            assert!(TileBake::from_bytes(&b[..cut]).is_err(), "cut at {cut}");
        }
        let mut m = b.clone();
        m[0] = b'X';
        assert!(TileBake::from_bytes(&m).is_err());
        let mut v = b.clone();
        v[8] = 1;
        assert!(
            TileBake::from_bytes(&v)
                .unwrap_err()
                .message()
                .contains("version 1")
        );
        let mut f = b;
        f[HEADER_BYTES + 16] = 7;
        assert!(TileBake::from_bytes(&f).is_err());
    }
}
