//! Encoders: BC6H for colour maps and BC7 for the direction map, through the ISPC kernels of
//! `ctt-intel-texture-compressor`.
//!
//! # Why BC7 for directions?
//!
//! Measured on a smooth-plus-edges direction field (`QUALITY.md`): BC7 on `xyz * 0.5 + 0.5`
//! beats two-channel octahedral BC5 on both mean and maximum angular error (BC5's two
//! independent channels cannot follow an edge that splits a block; BC7's partitions can), at the
//! same 8 bits per texel. The BC5 path is kept ([`encode_directions_octahedral_bc5`]) so the
//! comparison stays reproducible.
//!
//! # Why this encoder?
//!
//! Measured on this project's synthetic lightmaps (`QUALITY.md`, CRATES.md): the ISPC kernels are
//! 8-11x faster than the pure-Rust port `block_compression` for nearly the same blocks and
//! error. `intel_tex_2` ships the same kernels but its binaries need libstdc++ linked by hand;
//! `ctt-intel-texture-compressor` wraps them and links cleanly, so it is the one used.
//!
//! # Determinism
//!
//! Every 4x4 block is encoded from its own 16 texels only. The image is cut into rows of blocks,
//! each row is encoded by one kernel call (in parallel with rayon), and each writes its own
//! slice of the output, so the bytes do not depend on the thread count.

use ctt_intel_texture_compressor as ctt;
use half::f16;
use rayon::prelude::*;
use std::sync::OnceLock;

use crate::bc5::{Norm, decode_bc5_image};
use crate::bc6h::{Bc6hBlock, FitPolicy, Mode, Signedness, decode_block, unfinish};
use crate::bc7::decode_bc7_image;
use crate::direction::{angle_degrees, octahedral_decode, octahedral_encode};
use crate::error::{Error, ErrorKind, Result};

/// The largest finite half float; larger inputs (and `+inf`) are clamped to it.
pub const HALF_MAX: f32 = 65504.0;

/// BC6H encoder settings; the presets are the ISPC kernel's own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Quality {
    /// Preset name, for tables and logs.
    pub name: &'static str,
    /// Try every partition and mode combination more exhaustively.
    pub slow_mode: bool,
    /// Skip most two-region partitions.
    pub fast_mode: bool,
    /// How many of the best-guess partitions to refine.
    pub fast_skip_threshold: u32,
    /// Endpoint refinement iterations for one-region modes.
    pub refine_iterations_1p: u32,
    /// Endpoint refinement iterations for two-region modes.
    pub refine_iterations_2p: u32,
}

impl Quality {
    /// Fastest: one-region search and no refinement.
    pub const fn very_fast() -> Self {
        Self {
            name: "very_fast",
            slow_mode: false,
            fast_mode: true,
            fast_skip_threshold: 0,
            refine_iterations_1p: 0,
            refine_iterations_2p: 0,
        }
    }

    /// Fast: a couple of partitions, one refinement.
    pub const fn fast() -> Self {
        Self {
            name: "fast",
            slow_mode: false,
            fast_mode: true,
            fast_skip_threshold: 2,
            refine_iterations_1p: 0,
            refine_iterations_2p: 1,
        }
    }

    /// Basic: the kernel's default balance.
    pub const fn basic() -> Self {
        Self {
            name: "basic",
            slow_mode: false,
            fast_mode: false,
            fast_skip_threshold: 4,
            refine_iterations_1p: 2,
            refine_iterations_2p: 2,
        }
    }

    /// Slow: more partitions, exhaustive mode search.
    pub const fn slow() -> Self {
        Self {
            name: "slow",
            slow_mode: true,
            fast_mode: false,
            fast_skip_threshold: 10,
            refine_iterations_1p: 2,
            refine_iterations_2p: 2,
        }
    }

    /// Very slow: every partition.
    pub const fn very_slow() -> Self {
        Self {
            name: "very_slow",
            slow_mode: true,
            fast_mode: false,
            fast_skip_threshold: 32,
            refine_iterations_1p: 2,
            refine_iterations_2p: 2,
        }
    }

    /// All presets, fastest first.
    pub const ALL: [Quality; 5] = [
        Quality::very_fast(),
        Quality::fast(),
        Quality::basic(),
        Quality::slow(),
        Quality::very_slow(),
    ];

    fn ctt(&self) -> ctt::bc6h::EncodeSettings {
        ctt::bc6h::EncodeSettings {
            slow_mode: self.slow_mode,
            fast_mode: self.fast_mode,
            fast_skip_threshold: self.fast_skip_threshold,
            refine_iterations_1p: self.refine_iterations_1p,
            refine_iterations_2p: self.refine_iterations_2p,
        }
    }
}

/// How many input values were replaced before encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ClampCounts {
    /// NaN channel values, replaced by 0.
    pub nan: u64,
    /// Negative values (including `-inf`), replaced by 0 (BC6H UF16 has no negatives).
    pub negative: u64,
    /// Values above 65504 (including `+inf`), replaced by 65504.
    pub too_large: u64,
}

impl ClampCounts {
    /// Total number of replaced channel values.
    pub fn total(&self) -> u64 {
        self.nan + self.negative + self.too_large
    }
}

/// What [`encode_bc6h`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct EncodeStats {
    /// Input values replaced before encoding.
    pub clamped: ClampCounts,
    /// RMSLE of the decoded blocks against the clamped source over the `width x height` texels,
    /// all three channels: `sqrt(mean (ln(1 + a) - ln(1 + b))^2)` (as [`crate::stats::rmsle`],
    /// summed per block row, rows in order).
    pub rmsle: f64,
    /// How many blocks use each mode: index `m - 1` for mode `m`.
    pub mode_counts: [u64; 14],
}

/// The sanitizing step: NaN and negatives to 0, above [`HALF_MAX`] to it.
fn sanitize(v: f32, counts: &mut ClampCounts) -> f32 {
    if v.is_nan() {
        counts.nan += 1;
        0.0
    } else if v < 0.0 {
        counts.negative += 1;
        0.0
    } else if v > HALF_MAX {
        counts.too_large += 1;
        HALF_MAX
    } else {
        v
    }
}

fn check_size(len: usize, width: usize, height: usize, what: &str) -> Result<()> {
    if width == 0 || height == 0 || width.checked_mul(height) != Some(len) {
        return Err(Error::new(
            ErrorKind::ImageSize,
            format!(
                "{what}: {len} texels given for a {width}x{height} image; pass width * height \
                 texels, row-major, with both dimensions non-zero"
            ),
        ));
    }
    if width > (i32::MAX / 8) as usize || height > (i32::MAX / 8) as usize {
        return Err(Error::new(
            ErrorKind::ImageSize,
            format!("{what}: a {width}x{height} image is larger than the encoder can address"),
        ));
    }
    Ok(())
}

/// Encodes `width x height` row-major RGB texels to BC6H UF16 blocks (row-major, 16 bytes each,
/// `ceil(width/4) x ceil(height/4)` of them; partial blocks are padded by repeating the edge).
///
/// Inputs are sanitized first (NaN and negatives to 0, above 65504 to 65504, counted in the
/// stats); denormals and zeros pass through the half conversion unchanged in meaning. Blocks
/// whose 16 texels round to the same half colour are written exactly ([`constant_block`]).
pub fn encode_bc6h(
    rgb: &[[f32; 3]],
    width: usize,
    height: usize,
    quality: Quality,
) -> Result<(Vec<u8>, EncodeStats)> {
    check_size(rgb.len(), width, height, "encode_bc6h")?;
    let mut clamped = ClampCounts::default();
    let clean: Vec<[f32; 3]> = rgb
        .iter()
        .map(|p| p.map(|v| sanitize(v, &mut clamped)))
        .collect();
    let (bw, bh) = (width.div_ceil(4), height.div_ceil(4));
    let pw = bw * 4;
    let settings = quality.ctt();
    let mut blocks = vec![0u8; bw * bh * 16];
    blocks
        .par_chunks_mut(bw * 16)
        .enumerate()
        .for_each(|(by, out)| {
            // One strip of 4 texel rows, padded by edge replication, as half bits and as the
            // RGBA f16 bytes the kernel reads.
            let mut halves = Vec::with_capacity(pw * 4);
            for row in 0..4 {
                let y = (by * 4 + row).min(height - 1);
                for x in 0..pw {
                    let p = clean[y * width + x.min(width - 1)];
                    halves.push(p.map(|v| f16::from_f32(v).to_bits()));
                }
            }
            let mut strip = Vec::with_capacity(pw * 4 * 8);
            for h in &halves {
                for v in [h[0], h[1], h[2], 0] {
                    strip.extend_from_slice(&v.to_le_bytes());
                }
            }
            let surface = ctt::RgbaF16Surface::new(&strip, pw as u32, 4, (pw * 8) as u32);
            ctt::bc6h::compress_blocks_into(&settings, &surface, out);
            for (bx, block) in out.chunks_exact_mut(16).enumerate() {
                let first = halves[bx * 4];
                let constant = (0..16).all(|t| halves[(t / 4) * pw + bx * 4 + t % 4] == first);
                if constant && let Some(exact) = constant_block(first) {
                    block.copy_from_slice(&exact);
                }
            }
        });
    // RMSLE against the clamped source: per block row in parallel, the row sums added in row
    // order afterwards, so the value does not depend on the thread count.
    let log_table = ln_1p_of_halves();
    let row_sums: Vec<f64> = blocks
        .par_chunks(bw * 16)
        .enumerate()
        .map(|(by, row)| {
            let mut sum = 0.0f64;
            for (bx, chunk) in row.chunks_exact(16).enumerate() {
                let texels = decode_block(
                    chunk.try_into().expect("chunks of 16"),
                    Signedness::Unsigned,
                );
                for (t, texel) in texels.iter().enumerate() {
                    let (x, y) = (bx * 4 + t % 4, by * 4 + t / 4);
                    if x < width && y < height {
                        let src = clean[y * width + x];
                        for c in 0..3 {
                            let d = f64::from(src[c]).ln_1p() - log_table[texel[c] as usize];
                            sum += d * d;
                        }
                    }
                }
            }
            sum
        })
        .collect();
    let rmsle = (row_sums.iter().sum::<f64>() / (3 * width * height) as f64).sqrt();
    let mut mode_counts = [0u64; 14];
    for chunk in blocks.chunks_exact(16) {
        if let Some(mode) = Mode::of_block(chunk.try_into().expect("chunks of 16")) {
            mode_counts[mode.number() as usize - 1] += 1;
        }
    }
    let stats = EncodeStats {
        clamped,
        rmsle,
        mode_counts,
    };
    Ok((blocks, stats))
}

/// The exact BC6H block for a constant colour of half bits `h` (each in 0..=0x7BFF): mode 14
/// (16-bit endpoints, where the final `* 31 / 64` scaling steps by less than one and so reaches
/// every half) with both endpoints `unfinish(h)` and all indices 0.
///
/// The ISPC kernels do not always find this block (their fast presets return 1.999 for a
/// constant 2.0), and flat regions of a lightmap should decode to exactly their value, so the
/// wrapper writes constant blocks itself.
pub fn constant_block(h: [u16; 3]) -> Option<[u8; 16]> {
    let q = h.map(|v| unfinish(v, Signedness::Unsigned));
    let e = [[q, q], [q, q]];
    let mode = Mode::new(14)?;
    Bc6hBlock::from_endpoints(
        mode,
        0,
        &e,
        &[0; 16],
        Signedness::Unsigned,
        FitPolicy::Error,
    )
    .and_then(|b| b.pack())
    .ok()
}

/// `ln(1 + h)` for every non-negative finite half `h` (bits 0..=0x7BFF), computed once: the
/// decoded side of the RMSLE without a conversion and a logarithm per channel value.
pub fn ln_1p_of_halves() -> &'static [f64] {
    static TABLE: OnceLock<Vec<f64>> = OnceLock::new();
    TABLE.get_or_init(|| {
        (0..=0x7BFFu16)
            .map(|h| f64::from(f16::from_bits(h).to_f32()).ln_1p())
            .collect()
    })
}

/// What [`encode_directions`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectionStats {
    /// Inputs that were not a usable direction (a NaN or infinite component, or zero length),
    /// replaced by +Z.
    pub invalid: u64,
    /// Mean angle between the (normalized) input and the decoded direction, in degrees.
    pub mean_degrees: f64,
    /// Largest such angle, in degrees.
    pub max_degrees: f64,
}

fn sanitize_direction(n: [f32; 3], invalid: &mut u64) -> [f32; 3] {
    let len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    if !len2.is_finite() || len2 < 1e-20 {
        *invalid += 1;
        [0.0, 0.0, 1.0]
    } else {
        let len = len2.sqrt();
        n.map(|v| v / len)
    }
}

/// Quantizes a coordinate in `[-1, 1]` to a UNORM byte: `round((v * 0.5 + 0.5) * 255)`.
fn to_unorm8(v: f32) -> u8 {
    ((v.clamp(-1.0, 1.0) * 0.5 + 0.5) * 255.0).round() as u8
}

/// The inverse of [`to_unorm8`], then normalized; a (never seen) zero vector decodes to +Z.
fn from_unorm8_xyz(p: [u8; 4]) -> [f32; 3] {
    let v = [0, 1, 2].map(|c| f32::from(p[c]) / 255.0 * 2.0 - 1.0);
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if len < 1e-6 {
        [0.0, 0.0, 1.0]
    } else {
        v.map(|c| c / len)
    }
}

/// Encodes rows of 4x4 blocks in parallel: `texel(x, y)` gives the `B` bytes of a texel, the
/// image is padded by edge replication, and `kernel(strip, padded_width, out)` encodes one strip
/// of 4 rows into its row of blocks.
fn encode_rows<const B: usize>(
    width: usize,
    height: usize,
    texel: impl Fn(usize, usize) -> [u8; B] + Sync,
    kernel: impl Fn(&[u8], usize, &mut [u8]) + Sync,
) -> Vec<u8> {
    let (bw, bh) = (width.div_ceil(4), height.div_ceil(4));
    let pw = bw * 4;
    let mut blocks = vec![0u8; bw * bh * 16];
    blocks
        .par_chunks_mut(bw * 16)
        .enumerate()
        .for_each(|(by, out)| {
            let mut strip = Vec::with_capacity(pw * 4 * B);
            for row in 0..4 {
                let y = (by * 4 + row).min(height - 1);
                for x in 0..pw {
                    strip.extend_from_slice(&texel(x.min(width - 1), y));
                }
            }
            kernel(&strip, pw, out);
        });
    blocks
}

/// Encodes a direction map (row-major vectors, any non-zero length) as BC7 UNORM with
/// RGB = `n * 0.5 + 0.5` and A = 255, with the ISPC kernel's "opaque fast" preset (the best
/// maximum error per time in `QUALITY.md`). Decode with [`decode_directions`].
pub fn encode_directions(
    dirs: &[[f32; 3]],
    width: usize,
    height: usize,
) -> Result<(Vec<u8>, DirectionStats)> {
    check_size(dirs.len(), width, height, "encode_directions")?;
    let mut invalid = 0;
    let clean: Vec<[f32; 3]> = dirs
        .iter()
        .map(|&n| sanitize_direction(n, &mut invalid))
        .collect();
    let settings = ctt::bc7::opaque_fast_settings();
    let blocks = encode_rows(
        width,
        height,
        |x, y| {
            let n = clean[y * width + x];
            [to_unorm8(n[0]), to_unorm8(n[1]), to_unorm8(n[2]), 255]
        },
        |strip, pw, out| {
            let surface = ctt::RgbaSurface::new(strip, pw as u32, 4, (pw * 4) as u32);
            ctt::bc7::compress_blocks_into(&settings, &surface, out);
        },
    );
    let decoded = decode_directions(&blocks, width, height)?;
    let (mean_degrees, max_degrees) = angular_error(&clean, &decoded);
    Ok((
        blocks,
        DirectionStats {
            invalid,
            mean_degrees,
            max_degrees,
        },
    ))
}

/// Decodes BC7 blocks written by [`encode_directions`] to unit vectors.
pub fn decode_directions(blocks: &[u8], width: usize, height: usize) -> Result<Vec<[f32; 3]>> {
    Ok(decode_bc7_image(blocks, width, height)?
        .into_iter()
        .map(from_unorm8_xyz)
        .collect())
}

/// The alternative measured against BC7 in `QUALITY.md`: octahedral coordinates
/// ([`octahedral_encode`]) `* 0.5 + 0.5` in the two channels of BC5 UNORM.
pub fn encode_directions_octahedral_bc5(
    dirs: &[[f32; 3]],
    width: usize,
    height: usize,
) -> Result<(Vec<u8>, DirectionStats)> {
    check_size(
        dirs.len(),
        width,
        height,
        "encode_directions_octahedral_bc5",
    )?;
    let mut invalid = 0;
    let clean: Vec<[f32; 3]> = dirs
        .iter()
        .map(|&n| sanitize_direction(n, &mut invalid))
        .collect();
    let blocks = encode_rows(
        width,
        height,
        |x, y| {
            let e = octahedral_encode(clean[y * width + x]);
            [to_unorm8(e[0]), to_unorm8(e[1])]
        },
        |strip, pw, out| {
            let surface = ctt::RgSurface::new(strip, pw as u32, 4, (pw * 2) as u32);
            ctt::bc5::compress_blocks_into(&surface, out);
        },
    );
    let decoded = decode_directions_octahedral_bc5(&blocks, width, height)?;
    let (mean_degrees, max_degrees) = angular_error(&clean, &decoded);
    Ok((
        blocks,
        DirectionStats {
            invalid,
            mean_degrees,
            max_degrees,
        },
    ))
}

/// Decodes blocks written by [`encode_directions_octahedral_bc5`] to unit vectors.
pub fn decode_directions_octahedral_bc5(
    blocks: &[u8],
    width: usize,
    height: usize,
) -> Result<Vec<[f32; 3]>> {
    let rg = decode_bc5_image(blocks, width, height, Norm::Unorm)?;
    Ok(rg
        .iter()
        .map(|&[u, v]| octahedral_decode([u * 2.0 - 1.0, v * 2.0 - 1.0]))
        .collect())
}

/// Mean and max angle in degrees between corresponding vectors (mean summed in f64, in order).
pub fn angular_error(a: &[[f32; 3]], b: &[[f32; 3]]) -> (f64, f64) {
    let mut sum = 0.0f64;
    let mut max = 0.0f64;
    for (x, y) in a.iter().zip(b) {
        let d = angle_degrees(*x, *y);
        sum += d;
        max = max.max(d);
    }
    (sum / a.len().max(1) as f64, max)
}
