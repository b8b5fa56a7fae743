//! Re-stitching BC6H pages on the block endpoints ("Lighting Technology of The Last of Us",
//! SIGGRAPH 2013: "re-stitch the compressed texture by moving the anchor points").
//!
//! # Definition
//!
//! Stitching makes the uncompressed map continuous across every seam; block compression then
//! breaks it again, because the two sides of a seam land in different blocks with independent
//! compression errors. Here every block touched by a stitching point's bilinear footprint (a
//! *seam block*) keeps its mode, partition and indices, and its endpoints move.
//!
//! With indices fixed, texel `t` (region `r`, weight `w_t` out of 64) of a block decodes, per
//! channel, from the unquantized endpoints `a = u[r][0]`, `b = u[r][1]` (0..=0xFFFF) as
//!
//! ```text
//! h_t = finish(interpolate(a, b, w_t)) ~ (31/64) * ((64 - w_t) a + w_t b) / 64     (half bits, affine)
//! v_t = half(h_t)                                                                 (value, nonlinear)
//! ```
//!
//! `half` is piecewise linear in the bit pattern with slope `2^(E - 25)` in binade `E`; we use
//! the continuous interpolation of the half table between integer bit patterns, so
//! `v_t(a, b)` is a piecewise-linear function whose Jacobian is exact inside a binade. The
//! objective, per channel (channels are independent), over the seam blocks' endpoints:
//!
//! ```text
//! J = sum_points ((s_a - s_b) / m)^2                                     seam (as stitch's error)
//!   + lambda_e^2 sum_endpoints (ln(1 + v_e) - ln(1 + v_e^enc))^2           toward the encoder's endpoints
//!   + lambda_s^2 sum_seam-block texels (ln(1 + v_t) - ln(1 + src_t))^2      toward the source (RMSLE)
//! s = sum_i w_i v_i (bilinear, GPU convention),  m = mean footprint value of the source
//! ```
//!
//! Solved by Gauss-Newton: linearize every residual around the current endpoints, solve the
//! normal equations `(J^T J) dz = -J^T r` with faer's sparse Cholesky (AMD ordering, symbolic
//! factorization reused over channels and iterations), step, clamp to `0..=0xFFFF`, repeat
//! [`RestitchSettings::iterations`] times. Unknowns are scaled to "log value of the endpoint"
//! (`dz_k = dv_e/du_k / (1 + v_e) du_k`), so the endpoint penalty is the identity times
//! `lambda_e^2` and the system is well conditioned for dark and bright blocks alike.
//!
//! Then each block is quantized to its mode (`quantize` of the rounded solution, ranges and
//! transformed-delta limits enforced by [`FitPolicy::Nearest`]) and repacked. That solve keeps
//! the encoder's indices, and they are what limits it: a seam texel can only sit at one of the
//! 8 or 16 levels of its region's segment. So a refinement follows, in exact decoded arithmetic,
//! sweeping [`RestitchSettings::search_sweeps`] times over the seam blocks in order. Each block
//! gets several starts: its current block, the encoder's block and, with
//! [`RestitchSettings::reencode`], ISPC re-encodings (mode, partition and indices free) of a
//! seam-closing target, namely the source with every footprint texel moved toward closing its
//! points' seam differences against the other side's *current* decode:
//!
//! ```text
//! target_t = dec_t - share * sum_p w_pt sign_p (s_a - s_b) / sum_p w_pt,   share in {1/2, 1}
//! ```
//!
//! (`1/2` aims at the mean of the two sides, `1` at the other side). Each start is polished by
//! coordinate descent: every texel takes the index that minimizes the terms of `J` it touches,
//! then every endpoint integer is tried at `+-1`, repeated until nothing improves. The best
//! start is kept only when it lowers the block's local objective (the terms of `J` it touches,
//! neighbours as they currently are), so `J` never rises during the sweeps while the RMSLE
//! budget below holds; both sides of every seam are unknowns, and later sweeps see the other
//! side's new decode. Finally, if the whole map scores worse than plain compression, the plain
//! blocks are restored.
//!
//! # The RMSLE bound
//!
//! `J` weighs a texel's log error against seam error at a fixed rate `lambda_s`, so nothing in it
//! stops the trade where log errors are cheap: on a dark texel `ln(1 + v) ~ v`, and moving it by
//! `dv` costs `lambda_s^2 dv^2` while it can close a seam difference worth `(dv / m)^2`. On the
//! sun-lit cut cylinder of issue 12 (the layer that carries the sun, dark on the shadowed side,
//! the terminator on the cut; `tests/common::sun_lit_seam_scene`) that raised the page's RMSLE
//! 15.2% over plain BC6H, past the 10% bound, while the objective fell. So the refinement runs
//! under a budget ([`RestitchSettings::max_rmsle_rise`], default 5%): the pages' summed log
//! error `S = 3N RMSLE^2` may reach `B = (1 + max_rmsle_rise)^2 S_plain`, that is RMSLE at most
//! `1 + max_rmsle_rise` times plain. When block `i` is refined, the others as they are leave it
//! `S_i^max = B - (S - S_i)`, and every comparison of the refinement (index pass, endpoint
//! steps, choice among starts) scores a candidate by
//!
//! ```text
//! score = J_local + P max(0, S_i - S_i^max),   P = 1e6 (any step back under the budget wins)
//! ```
//!
//! which is exactly `J_local` while within budget: where the budget never binds, the bytes are
//! those of the objective alone. The continuous solve is not bounded (it is linearized and then
//! quantized anyway); the sweeps pull a page it left over budget back under, and a backstop
//! after them puts back to the encoder's block, largest rise of log error first, any changed
//! blocks until `S <= B`. The final check against plain `J` comes after, so re-stitching still
//! never scores worse than plain compression, and only seam blocks change.
//!
//! Why a budget and not a different objective? Raising `lambda_s` everywhere gives back seam
//! error on every page to protect the few where the trade goes wrong (`QUALITY.md`: RMSLE and
//! seam error against `lambda_s`); a relative (`1 / v^2`) weight toward the source measures
//! something other than RMSLE and over-protects near-black texels whose absolute error is
//! invisible; a revert-only pass (the backstop alone) undoes work that neighbours were fitted
//! against: on the sun-lit cylinder it left the seam at 0.41x plain, and with no sky at all in
//! the map it restored every block (the reverts raised `J` above plain). Under the budget the refinement finds other
//! blocks to close the seam with: seam error 0.18x plain with the bound against 0.24x without
//! it, RMSLE +1.9% against +15.2% (`QUALITY.md`, the sun-lit table).
//!
//! # Parallel sweeps
//!
//! Refining a block reads only the texels of its points' footprints and writes only its own, so
//! two blocks that no chain of stitching points links never see each other. The seam blocks fall
//! into such connected components (one per seam network: a level of separate pillars has one
//! per pillar), and each sweep runs them in lockstep: step `k` refines the `k`-th block of every
//! component, in parallel (rayon), with the ISPC starts of the whole step in one batch. Within a
//! component the order is the serial one above, so a component's result is that of the serial
//! sweep over it alone; the blocks of a step are written in component order, so the bytes do not
//! depend on the thread count. Each refinement works on a frozen copy of its neighbourhood
//! (`Neighbourhood`: the footprints with other blocks' texels as fixed values, its source texels'
//! logs), summing in the order the serial code did.
//!
//! The RMSLE budget is the one thing components share. With one component it is used as above;
//! with several, the slack `B - S` left after the continuous solve is split among them in
//! proportion to their blocks' log error under plain compression, and each component refines
//! under its own share (`S_c <= S_c^0 + share_c`), so the shares sum to the page set's budget
//! and the bound holds as before.
//!
//! Measured on the courtyard with 16 cut-cylinder pillars (`BENCH.md`): the same bytes as the
//! serial sweep there and on the six-pillar test page; the ISPC re-encodes cost the same per
//! block batched or not (the kernels do not gain from a full gang at this preset), so the gain
//! is the frozen neighbourhood (no page writes and re-decodes per candidate) and the threads.
//!
//! # Why this representation?
//!
//! The half bit pattern is where BC6H is affine, so the unknowns live there (as unquantized
//! endpoints), and only the half-to-value map is nonlinear. Linearizing it at the current decode
//! and iterating handles blocks that straddle a binade. Measured on the 64x64 cylinder seam
//! scene (`tests/restitch.rs`, dev build): seam error 0.0042 (stitched source), 0.0393 (plain
//! `basic`), 0.0048 (re-stitched), RMSLE 0.00971 -> 0.00982 (+1.1%), all 18 seam blocks
//! changed with new indices; the endpoint-only version this replaces reached 0.0267. Time and
//! error against block count and settings are in `QUALITY.md` (the `bcn_quality` example).
//!
//! Indices are discrete and, given the endpoints, each texel's index touches only its own source
//! term and its points' seam terms, so the exact per-texel minimum over the 8 or 16 levels is
//! cheap and never needs the linear model; the ISPC starts supply what descent from the
//! encoder's block cannot reach (another mode or partition). Working on log values instead
//! would make the seam term (a difference of bilinear *values*, what the GPU shows) nonlinear,
//! so we keep logs only in the two penalties, where they match the RMSLE measure.
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013 (seam stitching and
//!   re-stitching on compressed endpoints).
//! - Microsoft, "BC6H Format", Direct3D 11 documentation.

use std::collections::BTreeMap;
use std::time::Instant;

use faer::Side;
use faer::prelude::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use half::f16;
use rayon::prelude::*;

use crate::bc6h::{
    Bc6hBlock, Endpoints, FitPolicy, Signedness, TexelWeight, WEIGHTS3, WEIGHTS4, decode_block,
    finish_unquantize, interpolate, quantize,
};
use crate::encode::{HALF_MAX, Quality, encode_bc6h};
use crate::error::{Error, ErrorKind, Result};

/// One page of BC6H UF16 blocks: `ceil(width / 4) x ceil(height / 4)` blocks, row-major, 16
/// bytes each (the layout [`encode_bc6h`] writes).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CompressedPage {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// The blocks.
    pub blocks: Vec<u8>,
}

impl CompressedPage {
    /// Blocks per row.
    pub fn blocks_wide(&self) -> usize {
        (self.width as usize).div_ceil(4)
    }

    /// Blocks per column.
    pub fn blocks_high(&self) -> usize {
        (self.height as usize).div_ceil(4)
    }

    /// Checks that the sizes are non-zero and `blocks` holds exactly the blocks they need.
    pub fn validate(&self) -> Result<()> {
        let want = self.blocks_wide() * self.blocks_high() * 16;
        if self.width == 0 || self.height == 0 || self.blocks.len() != want {
            return Err(Error::new(
                ErrorKind::BlockBuffer,
                format!(
                    "compressed page is {}x{} with {} bytes of blocks; it needs both sizes \
                     non-zero and {want} bytes",
                    self.width,
                    self.height,
                    self.blocks.len()
                ),
            ));
        }
        Ok(())
    }

    /// Decodes to row-major RGB values.
    pub fn decode(&self) -> Result<Vec<[f32; 3]>> {
        self.validate()?;
        let h = crate::bc6h::decode_image(
            &self.blocks,
            self.width as usize,
            self.height as usize,
            Signedness::Unsigned,
        )?;
        Ok(h.iter().map(|t| t.map(half_to_f32)).collect())
    }
}

/// Settings of [`restitch_bc6h`]; the stitching points come from the [`stitch::StitchSettings`]
/// passed beside them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestitchSettings {
    /// `lambda_e`: weight of keeping each endpoint near the encoder's, in log value (default
    /// `0.01`).
    pub endpoint_weight: f64,
    /// `lambda_s`: weight of keeping each seam-block texel near the source, in log value
    /// (default `0.2`, near `stitch`'s `lambda = 0.1` on deviations over the mean, since a log
    /// deviation is about half the relative one at values near 1); keeps the RMSLE from
    /// growing. Measured (`QUALITY.md`, before [`Self::max_rmsle_rise`] existed): at `0.04` the
    /// Gauss-Newton step trades RMSLE for seam and RMSLE rose 33% to 76% over plain on 128x128
    /// to 512x512 pages, at `0.2` it rises about 1.5% with every seam within the issue's bound;
    /// the bound now caps the rise whatever this weight.
    pub source_weight: f64,
    /// Gauss-Newton iterations of the continuous solve (default `4`).
    pub iterations: u32,
    /// Sweeps of the exact block-local refinement (index and endpoint-integer descent) over all
    /// seam blocks (default `2`).
    pub search_sweeps: u32,
    /// Whether each sweep also starts every seam block from ISPC re-encodings of a seam-closing
    /// target (mode, partition and indices free; default `true`).
    pub reencode: bool,
    /// The ISPC preset of those re-encodings (default [`Quality::very_slow`]).
    pub reencode_quality: Quality,
    /// The most the page set's RMSLE may rise over plain compression, as a fraction (default
    /// `0.05`: at most 5% above plain, half the issue's 10%; `f64::INFINITY` turns the bound
    /// off). Enforced after the sweeps by reverting the changed blocks whose log error rose
    /// most (module docs, "The RMSLE bound").
    pub max_rmsle_rise: f64,
}

impl Default for RestitchSettings {
    fn default() -> Self {
        Self {
            endpoint_weight: 0.01,
            source_weight: 0.2,
            iterations: 4,
            search_sweeps: 2,
            reencode: true,
            reencode_quality: Quality::very_slow(),
            max_rmsle_rise: 0.05,
        }
    }
}

impl RestitchSettings {
    /// Checks that the weights are finite and positive and the counts at most 64.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("endpoint_weight", self.endpoint_weight),
            ("source_weight", self.source_weight),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::new(
                    ErrorKind::Settings,
                    format!("re-stitch {name} must be finite and > 0, got {v}"),
                ));
            }
        }
        if self.max_rmsle_rise.is_nan() || self.max_rmsle_rise < 0.0 {
            return Err(Error::new(
                ErrorKind::Settings,
                format!(
                    "re-stitch max_rmsle_rise must be >= 0 (a fraction of the plain RMSLE; \
                     infinity turns the bound off), got {}",
                    self.max_rmsle_rise
                ),
            ));
        }
        if self.iterations > 64 || self.search_sweeps > 64 {
            return Err(Error::new(
                ErrorKind::Settings,
                format!(
                    "re-stitch iterations ({}) and search_sweeps ({}) must be at most 64",
                    self.iterations, self.search_sweeps
                ),
            ));
        }
        Ok(())
    }
}

/// What [`restitch_bc6h`] did. Seam errors are RMS over stitching points and channels of the
/// two sides' bilinear difference, divided by the mean absolute value of the footprint texels
/// of the source (the definition of `stitch::StitchStats::error_before`), all with the same
/// divisor so they compare directly.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RestitchStats {
    /// Stitching points.
    pub points: usize,
    /// Blocks touched by a footprint.
    pub seam_blocks: usize,
    /// Unknowns per channel (endpoints of the seam blocks).
    pub unknowns: usize,
    /// Seam error of the (stitched) uncompressed source.
    pub seam_error_source: f64,
    /// Seam error after plain compression.
    pub seam_error_plain: f64,
    /// Seam error after re-stitching.
    pub seam_error_restitched: f64,
    /// RMSLE of the plain blocks against the source, all texels of all pages.
    pub rmsle_plain: f64,
    /// RMSLE of the re-stitched blocks against the source.
    pub rmsle_restitched: f64,
    /// The objective `J` (module docs) with the plain blocks.
    pub objective_plain: f64,
    /// The objective after re-stitching (never above `objective_plain`).
    pub objective_restitched: f64,
    /// Seam blocks whose bytes changed.
    pub blocks_changed: usize,
    /// Changed blocks with new indices (another mode, partition or texel weight than the
    /// encoder's: index descent or an ISPC re-encode start) rather than only moved endpoints.
    pub blocks_reencoded: usize,
    /// Seam blocks whose solved endpoints had to be clamped to the mode's range or delta bits.
    pub blocks_clamped: usize,
    /// Re-stitched blocks put back to the encoder's block to hold
    /// [`RestitchSettings::max_rmsle_rise`] (counted in neither `blocks_changed` nor
    /// `blocks_reencoded`).
    pub blocks_reverted: usize,
    /// Why the continuous solve was skipped, when it failed (a factorization that found the
    /// system not positive definite, or a non-finite step): the refinement then starts from
    /// the encoder's blocks, and the result is still never worse than plain compression.
    /// `None` when the solve ran.
    pub continuous_fallback: Option<String>,
    /// Wall time of the whole call, seconds.
    pub seconds: f64,
}

fn half_to_f32(h: u16) -> f32 {
    f16::from_bits(h).to_f32()
}

/// The encoder's sanitizing: NaN and negatives to 0, above 65504 to 65504.
fn sanitize(v: f32) -> f32 {
    if v.is_nan() || v < 0.0 {
        0.0
    } else {
        v.min(HALF_MAX)
    }
}

/// The continuous half map: value and slope at a fractional bit pattern `h` in `0..=0x7BFF`.
fn half_value(h: f64) -> (f64, f64) {
    let h = h.clamp(0.0, 31743.0);
    let i = (h.floor() as u16).min(31742);
    let v0 = f64::from(half_to_f32(i));
    let v1 = f64::from(half_to_f32(i + 1));
    (v0 + (h - f64::from(i)) * (v1 - v0), v1 - v0)
}

/// Fractional half bits of a texel blending `a, b` with weight `w` (the mean of the floors).
fn texel_bits(a: f64, b: f64, w: f64) -> f64 {
    (((64.0 - w) * a + w * b + 32.0) / 64.0 - 0.5) * (31.0 / 64.0) - 0.5
}

const DH_DU: f64 = 31.0 / 64.0;

/// One seam block: where it is, the encoder's block and the current one.
struct SeamBlock {
    page: usize,
    bx: usize,
    by: usize,
    original: Bc6hBlock,
    original_bytes: [u8; 16],
    current: Bc6hBlock,
    current_bytes: [u8; 16],
    weights: [TexelWeight; 16],
    /// The encoder's endpoints as decoded values, `[region][end][channel]`.
    original_values: [[[f64; 3]; 2]; 2],
    /// Points whose footprints touch this block.
    points: Vec<usize>,
    /// First unknown; the block has `2 * regions` per channel.
    first: usize,
    regions: usize,
    reencoded: bool,
    /// Whether the quantized solution needed range or delta clamping.
    clamped: bool,
}

/// Everything the local objective reads.
struct State<'a> {
    pages: Vec<PageState>,
    points: &'a [stitch::StitchPoint],
    norm: f64,
    le2: f64,
    ls2: f64,
}

struct PageState {
    width: usize,
    height: usize,
    bw: usize,
    src: Vec<[f32; 3]>,
    dec: Vec<[f32; 3]>,
}

impl State<'_> {
    fn sample(&self, page: usize, fp: &stitch::Footprint) -> [f64; 3] {
        let d = &self.pages[page].dec;
        let mut s = [0.0f64; 3];
        for &(t, w) in fp {
            for (c, sc) in s.iter_mut().enumerate() {
                *sc += w * f64::from(d[t as usize][c]);
            }
        }
        s
    }

    fn seam_term(&self, p: usize) -> f64 {
        let pt = &self.points[p];
        let a = self.sample(pt.page_a, &pt.a);
        let b = self.sample(pt.page_b, &pt.b);
        (0..3).map(|c| ((a[c] - b[c]) / self.norm).powi(2)).sum()
    }

    fn write_block(&mut self, page: usize, bx: usize, by: usize, bytes: &[u8; 16]) {
        let p = &mut self.pages[page];
        let texels = decode_block(bytes, Signedness::Unsigned);
        for (t, texel) in texels.iter().enumerate() {
            let (x, y) = (bx * 4 + t % 4, by * 4 + t / 4);
            if x < p.width && y < p.height {
                p.dec[y * p.width + x] = texel.map(half_to_f32);
            }
        }
    }

    /// The terms of `J` that depend on block `sb` when it holds `block` (already written).
    fn local(&self, sb: &SeamBlock, block: &Bc6hBlock) -> f64 {
        let mut j = 0.0f64;
        for &p in &sb.points {
            j += self.seam_term(p);
        }
        j += self.le2 * endpoint_term(block, sb);
        let p = &self.pages[sb.page];
        for t in 0..16 {
            let (x, y) = (sb.bx * 4 + t % 4, sb.by * 4 + t / 4);
            if x < p.width && y < p.height {
                let i = y * p.width + x;
                for c in 0..3 {
                    let d = f64::from(p.dec[i][c]).ln_1p() - f64::from(p.src[i][c]).ln_1p();
                    j += self.ls2 * d * d;
                }
            }
        }
        j
    }
}

fn endpoint_values(block: &Bc6hBlock) -> [[[f64; 3]; 2]; 2] {
    let u = block.unquantized_endpoints(Signedness::Unsigned);
    u.map(|r| {
        r.map(|e| e.map(|v| f64::from(half_to_f32(finish_unquantize(v, Signedness::Unsigned)))))
    })
}

/// `sum (ln(1 + v_e) - ln(1 + v_e^enc))^2` over the block's endpoints, each endpoint against the
/// nearest of the encoder's (the anchor rule may swap a region's endpoints when indices change,
/// and a re-encoded block's endpoints have no slot correspondence at all).
fn endpoint_term(block: &Bc6hBlock, sb: &SeamBlock) -> f64 {
    let v = endpoint_values(block);
    let o = &sb.original_values;
    let dist = |a: &[f64; 3], b: &[f64; 3]| -> f64 {
        (0..3).map(|c| (a[c].ln_1p() - b[c].ln_1p()).powi(2)).sum()
    };
    v.iter()
        .take(block.mode.regions())
        .flatten()
        .map(|ve| {
            o.iter()
                .take(sb.regions)
                .flatten()
                .map(|oe| dist(ve, oe))
                .fold(f64::INFINITY, f64::min)
        })
        .sum()
}

/// Re-stitches BC6H UF16 `pages` in place so that the seams of `seams` stay closed after
/// compression; `source[i]` is the stitched RGB map page `i` was compressed from (3 channels,
/// same size). Stitching points are placed as `stitch` places them (`points_per_texel`).
///
/// Non-finite, negative and too-large source values are sanitized as the encoder does (NaN and
/// negatives to 0, above 65504 to 65504). Returns an error when pages, sources and seams do not
/// match, when a setting is out of range, or when the sparse solve fails; the pages are then
/// unchanged.
// Index loops mirror the `[region][end][channel]` layout.
#[allow(clippy::needless_range_loop)]
pub fn restitch_bc6h(
    pages: &mut [CompressedPage],
    source: &[stitch::PageMap],
    seams: &stitch::Seams,
    stitch_settings: &stitch::StitchSettings,
    settings: &RestitchSettings,
) -> Result<RestitchStats> {
    let start = Instant::now();
    settings.validate()?;
    seams
        .validate()
        .map_err(|m| Error::new(ErrorKind::PageMismatch, format!("invalid seams: {m}")))?;
    if pages.len() != source.len() || pages.len() != seams.page_sizes.len() {
        return Err(Error::new(
            ErrorKind::PageMismatch,
            format!(
                "{} compressed pages, {} source maps and {} seam pages given; pass one of each \
                 per atlas page",
                pages.len(),
                source.len(),
                seams.page_sizes.len()
            ),
        ));
    }
    let mut states = Vec::with_capacity(pages.len());
    for (i, ((pg, src), size)) in pages.iter().zip(source).zip(&seams.page_sizes).enumerate() {
        pg.validate()?;
        let n = pg.width as usize * pg.height as usize;
        if [pg.width, pg.height] != *size
            || [src.width, src.height] != *size
            || src.channels != 3
            || src.data.len() != n * 3
        {
            return Err(Error::new(
                ErrorKind::PageMismatch,
                format!(
                    "page {i}: blocks are {}x{}, source is {}x{}x{} with {} values, seams expect \
                     {}x{}; the source must be the 3-channel map that was compressed",
                    pg.width,
                    pg.height,
                    src.width,
                    src.height,
                    src.channels,
                    src.data.len(),
                    size[0],
                    size[1]
                ),
            ));
        }
        let srcv: Vec<[f32; 3]> = src
            .data
            .chunks_exact(3)
            .map(|c| [sanitize(c[0]), sanitize(c[1]), sanitize(c[2])])
            .collect();
        states.push(PageState {
            width: pg.width as usize,
            height: pg.height as usize,
            bw: pg.blocks_wide(),
            src: srcv,
            dec: pg.decode()?,
        });
    }
    let points = stitch::stitching_points(seams, stitch_settings);
    let mut stats = RestitchStats {
        points: points.len(),
        ..Default::default()
    };
    let rmsle_all = |st: &[PageState]| -> f64 {
        let mut sum = 0.0f64;
        let mut n = 0usize;
        for p in st {
            sum += crate::stats::rmsle(&p.dec, &p.src).powi(2) * p.src.len() as f64;
            n += p.src.len();
        }
        (sum / n.max(1) as f64).sqrt()
    };
    stats.rmsle_plain = rmsle_all(&states);
    let plain_sle = log_error_all(&states);
    // Normalization: mean absolute source value over footprint texels.
    let mut abs_sum = 0.0f64;
    let mut abs_n = 0usize;
    for p in &points {
        for (page, fp) in [(p.page_a, &p.a), (p.page_b, &p.b)] {
            for &(t, _) in fp {
                for c in 0..3 {
                    abs_sum += f64::from(states[page].src[t as usize][c]);
                    abs_n += 1;
                }
            }
        }
    }
    let mean = abs_sum / abs_n.max(1) as f64;
    let norm = if mean > 0.0 { mean } else { 1.0 };
    let mut state = State {
        pages: states,
        points: &points,
        norm,
        le2: settings.endpoint_weight.powi(2),
        ls2: settings.source_weight.powi(2),
    };
    let seam_rms = |st: &State, use_src: bool| -> f64 {
        if points.is_empty() {
            return 0.0;
        }
        let mut s = 0.0f64;
        for p in &points {
            let samp = |page: usize, fp: &stitch::Footprint| -> [f64; 3] {
                let d = if use_src {
                    &st.pages[page].src
                } else {
                    &st.pages[page].dec
                };
                let mut v = [0.0f64; 3];
                for &(t, w) in fp {
                    for (c, vc) in v.iter_mut().enumerate() {
                        *vc += w * f64::from(d[t as usize][c]);
                    }
                }
                v
            };
            let (a, b) = (samp(p.page_a, &p.a), samp(p.page_b, &p.b));
            for c in 0..3 {
                s += (a[c] - b[c]).powi(2);
            }
        }
        (s / (points.len() * 3) as f64).sqrt() / norm
    };
    stats.seam_error_source = seam_rms(&state, true);
    stats.seam_error_plain = seam_rms(&state, false);

    // Seam blocks in first-touch order of the points (deterministic).
    let mut ids: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let mut blocks: Vec<SeamBlock> = Vec::new();
    let mut unknowns = 0usize;
    for (pi, p) in points.iter().enumerate() {
        for (page, fp) in [(p.page_a, &p.a), (p.page_b, &p.b)] {
            for &(t, _) in fp {
                let ps = &state.pages[page];
                let (x, y) = (t as usize % ps.width, t as usize / ps.width);
                let bi = (y / 4) * ps.bw + x / 4;
                let id = match ids.get(&(page, bi)) {
                    Some(&id) => id,
                    None => {
                        let bytes: [u8; 16] = pages[page].blocks[bi * 16..bi * 16 + 16]
                            .try_into()
                            .expect("16 bytes");
                        // Reserved-mode blocks (never written by the encoder) decode to zero and
                        // are left alone: they get no unknowns.
                        let Ok(block) = Bc6hBlock::parse(&bytes) else {
                            continue;
                        };
                        let regions = block.mode.regions();
                        blocks.push(SeamBlock {
                            page,
                            bx: x / 4,
                            by: y / 4,
                            original: block,
                            original_bytes: bytes,
                            current: block,
                            current_bytes: bytes,
                            weights: block.texel_weights(),
                            original_values: endpoint_values(&block),
                            points: Vec::new(),
                            first: unknowns,
                            regions,
                            reencoded: false,
                            clamped: false,
                        });
                        unknowns += 2 * regions;
                        ids.insert((page, bi), blocks.len() - 1);
                        blocks.len() - 1
                    }
                };
                if blocks[id].points.last() != Some(&pi) {
                    blocks[id].points.push(pi);
                }
            }
        }
    }
    stats.seam_blocks = blocks.len();
    stats.unknowns = unknowns;
    let plain_block_sle: Vec<f64> = blocks
        .iter()
        .map(|sb| block_log_error(&state, sb))
        .collect();
    let objective = |st: &State, blocks: &[SeamBlock]| -> f64 {
        let mut j: f64 = (0..points.len()).map(|p| st.seam_term(p)).sum();
        for sb in blocks {
            j +=
                st.local(sb, &sb.current) - sb.points.iter().map(|&p| st.seam_term(p)).sum::<f64>();
        }
        j
    };
    stats.objective_plain = objective(&state, &blocks);
    if blocks.is_empty() {
        stats.objective_restitched = stats.objective_plain;
        stats.seam_error_restitched = stats.seam_error_plain;
        stats.rmsle_restitched = stats.rmsle_plain;
        stats.seconds = start.elapsed().as_secs_f64();
        return Ok(stats);
    }

    // Continuous Gauss-Newton solve, per channel (independent), channels in parallel. A
    // numerical failure there degrades to the refinement alone, from the encoder's blocks.
    let u = match solve_continuous(&state, &blocks, &ids, unknowns, settings) {
        Ok(u) => Some(u),
        Err(e) => {
            stats.continuous_fallback = Some(e.to_string());
            None
        }
    };

    // Quantize every block to its solution.
    if let Some(u) = &u {
        for sb in &mut blocks {
            let p = sb.original.mode.precision();
            let mut e: Endpoints = [[[0; 3]; 2]; 2];
            for r in 0..sb.regions {
                for end in 0..2 {
                    for c in 0..3 {
                        let k = sb.first + 2 * r + end;
                        e[r][end][c] = quantize(u[c][k].round() as i32, p, Signedness::Unsigned);
                    }
                }
            }
            let exact = Bc6hBlock::from_endpoints(
                sb.original.mode,
                sb.original.partition,
                &e,
                &sb.original.indices,
                Signedness::Unsigned,
                FitPolicy::Error,
            );
            let block = match exact {
                Ok(b) => b,
                Err(_) => {
                    stats.blocks_clamped += 1;
                    sb.clamped = true;
                    match Bc6hBlock::from_endpoints(
                        sb.original.mode,
                        sb.original.partition,
                        &e,
                        &sb.original.indices,
                        Signedness::Unsigned,
                        FitPolicy::Nearest,
                    ) {
                        Ok(b) => b,
                        Err(_) => continue,
                    }
                }
            };
            if let Ok(bytes) = block.pack() {
                sb.current = block;
                sb.current_bytes = bytes;
                state.write_block(sb.page, sb.bx, sb.by, &bytes);
            }
        }
    }

    // Block-local refinement in exact decoded arithmetic, sweeping over all seam blocks: each
    // block starts from the best of its current block, the encoder's block and (with
    // `reencode`) ISPC re-encodings of a seam-closing target, and each start is polished by
    // coordinate descent over texel indices and endpoint integers. A block changes only when
    // its local objective drops, so `J` never rises.
    // With the RMSLE bound, each block is refined under the log error the others leave it
    // (`Neighbourhood::score`): `total` is the pages' summed log error as they are now.
    let budget = plain_sle * (1.0 + settings.max_rmsle_rise).powi(2);
    let total = log_error_all(&state.pages);
    let comps = components(&blocks, points.len());
    // The budget's slack as it is now (after the continuous solve), shared among the
    // components in proportion to their blocks' log error under plain compression; with one
    // component it is the whole budget, as in the module docs.
    let slack = budget - total;
    let plain_sum: f64 = plain_block_sle.iter().sum();
    let mut shares: Vec<Share> = comps
        .iter()
        .map(|comp| {
            if comps.len() == 1 {
                return Share {
                    total,
                    limit: budget,
                };
            }
            let now: f64 = comp
                .iter()
                .map(|&i| block_log_error(&state, &blocks[i]))
                .sum();
            let plain: f64 = comp.iter().map(|&i| plain_block_sle[i]).sum();
            let weight = if plain_sum > 0.0 {
                plain / plain_sum
            } else {
                1.0 / comps.len() as f64
            };
            Share {
                total: now,
                limit: now + slack * weight,
            }
        })
        .collect();
    let longest = comps.iter().map(Vec::len).max().unwrap_or(0);
    for _ in 0..settings.search_sweeps {
        for k in 0..longest {
            let step: Vec<(usize, usize)> = comps
                .iter()
                .enumerate()
                .filter_map(|(c, comp)| comp.get(k).map(|&i| (c, i)))
                .collect();
            refine_step(&mut state, &mut blocks, &step, &mut shares, settings);
        }
    }

    stats.blocks_reverted = hold_rmsle(&mut state, &mut blocks, budget);
    stats.objective_restitched = objective(&state, &blocks);
    if stats.objective_restitched > stats.objective_plain {
        // Never worse than plain compression as a whole.
        for sb in &mut blocks {
            sb.current = sb.original;
            sb.current_bytes = sb.original_bytes;
            sb.reencoded = false;
            state.write_block(sb.page, sb.bx, sb.by, &sb.original_bytes);
        }
        stats.objective_restitched = stats.objective_plain;
    }
    for sb in &blocks {
        if sb.current_bytes != sb.original_bytes {
            stats.blocks_changed += 1;
            stats.blocks_reencoded += usize::from(sb.reencoded);
            let bi = sb.by * state.pages[sb.page].bw + sb.bx;
            pages[sb.page].blocks[bi * 16..bi * 16 + 16].copy_from_slice(&sb.current_bytes);
        }
    }
    // Verify by decoding what was written.
    for (ps, pg) in state.pages.iter_mut().zip(pages.iter()) {
        ps.dec = pg.decode()?;
    }
    stats.seam_error_restitched = seam_rms(&state, false);
    stats.rmsle_restitched = rmsle_all(&state.pages);
    stats.seconds = start.elapsed().as_secs_f64();
    Ok(stats)
}

/// The seam blocks in connected components: two blocks are in one component when a chain of
/// stitching points links them (a point links the blocks its footprints touch). Each component
/// lists its blocks in order, and components are in the order of their first block. Refining a
/// block reads only the texels of its points' footprints and writes only its own, so components
/// never see each other's blocks (module docs, "Parallel sweeps").
fn components(blocks: &[SeamBlock], points: usize) -> Vec<Vec<usize>> {
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut parent: Vec<usize> = (0..blocks.len()).collect();
    let mut first_block = vec![usize::MAX; points];
    for (i, sb) in blocks.iter().enumerate() {
        for &p in &sb.points {
            if first_block[p] == usize::MAX {
                first_block[p] = i;
            } else {
                let (a, b) = (root(&mut parent, first_block[p]), root(&mut parent, i));
                // The smaller index is the root, so a root is its component's first block.
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut index_of = vec![usize::MAX; blocks.len()];
    let mut out: Vec<Vec<usize>> = Vec::new();
    for i in 0..blocks.len() {
        let r = root(&mut parent, i);
        if index_of[r] == usize::MAX {
            index_of[r] = out.len();
            out.push(Vec::new());
        }
        out[index_of[r]].push(i);
    }
    out
}

/// One component's share of the RMSLE budget: its blocks' summed log error now (`total`) and
/// the most it may reach (`limit`).
#[derive(Debug, Clone, Copy)]
struct Share {
    total: f64,
    limit: f64,
}

/// One step of the lockstep sweep: the next block of each component in `step` (component,
/// block) is refined and written. The blocks are in different components, so their ISPC
/// starts go to the kernels in one batch and their refinements run in parallel from one state;
/// each is exactly what refining it alone would give, and they are written in `step`'s order,
/// so the bytes do not depend on the thread count.
///
/// Starts, in order (ties to the earlier), as the module docs list them: the encoder's block,
/// the current block (skipped when equal to it: it would polish to the same candidate) and,
/// with [`RestitchSettings::reencode`], the two ISPC re-encodings of [`seam_target`].
fn refine_step(
    state: &mut State,
    blocks: &mut [SeamBlock],
    step: &[(usize, usize)],
    shares: &mut [Share],
    settings: &RestitchSettings,
) {
    let before: Vec<f64> = step
        .iter()
        .map(|&(_, i)| block_log_error(state, &blocks[i]))
        .collect();
    let frozen: &State = state;
    let shared: &[SeamBlock] = blocks;
    let hoods: Vec<Neighbourhood> = step
        .par_iter()
        .zip(&before)
        .map(|(&(c, i), &before)| {
            let share = shares[c];
            let limit = if share.limit.is_finite() {
                share.limit - (share.total - before)
            } else {
                f64::INFINITY
            };
            Neighbourhood::new(frozen, &shared[i], limit)
        })
        .collect();
    // The encoder's block and the current one (unless equal), polished, ties to the first.
    let first: Vec<Option<Candidate>> = hoods
        .par_iter()
        .map(|nb| {
            let sb = nb.sb;
            let plain = polish(nb, sb.original);
            if sb.current == sb.original {
                return plain;
            }
            match (plain, polish(nb, sb.current)) {
                (Some(p), Some(c)) if c.0 >= p.0 => Some(p),
                (p, None) => p,
                (_, c) => c,
            }
        })
        .collect();
    // Then the ISPC re-encodings of the seam-closing targets, one batch for the whole step.
    let best: Vec<Option<Candidate>> = if settings.reencode {
        let targets: Vec<[[f32; 3]; 16]> = hoods
            .iter()
            .flat_map(|nb| [0.5, 1.0].map(|share| seam_target(frozen, nb.sb, share)))
            .collect();
        let ispc = ispc_blocks(&targets, settings.reencode_quality);
        hoods
            .par_iter()
            .zip(first)
            .zip(ispc.par_chunks(2))
            .map(|((nb, mut best), starts)| {
                for start in starts.iter().flatten() {
                    if let Some(cand) = polish(nb, *start)
                        && best.as_ref().is_none_or(|b| cand.0 < b.0)
                    {
                        best = Some(cand);
                    }
                }
                best
            })
            .collect()
    } else {
        first
    };
    drop(hoods);
    for ((&(c, i), best), before) in step.iter().zip(best).zip(before) {
        let sb = &mut blocks[i];
        let (block, bytes) = best.map_or((sb.current, sb.current_bytes), |b| (b.1, b.2));
        sb.reencoded = block.mode != sb.original.mode
            || block.partition != sb.original.partition
            || block.texel_weights().map(|w| (w.region, w.weight))
                != sb.weights.map(|w| (w.region, w.weight));
        sb.current = block;
        sb.current_bytes = bytes;
        state.write_block(sb.page, sb.bx, sb.by, &bytes);
        shares[c].total += block_log_error(state, &blocks[i]) - before;
    }
}
/// `sum (ln(1 + dec) - ln(1 + src))^2` over the block's texels and channels, as decoded now.
fn block_log_error(state: &State, sb: &SeamBlock) -> f64 {
    let p = &state.pages[sb.page];
    let mut e = 0.0f64;
    for t in 0..16 {
        let (x, y) = (sb.bx * 4 + t % 4, sb.by * 4 + t / 4);
        if x < p.width && y < p.height {
            let i = y * p.width + x;
            for c in 0..3 {
                let d = f64::from(p.dec[i][c]).ln_1p() - f64::from(p.src[i][c]).ln_1p();
                e += d * d;
            }
        }
    }
    e
}

/// Weight of the summed log error above [`Neighbourhood::sle_limit`] in
/// [`Neighbourhood::score`]: large, so
/// that a step back under the limit wins over the objective's gains (a log-error excess of
/// `1e-8` weighs `1e-2`, about a seam block's seam terms under plain compression on the
/// cylinder scenes).
const SLE_PENALTY: f64 = 1e6;

/// `sum (ln(1 + dec) - ln(1 + src))^2` over all texels and channels of `pages` (in f64, texel
/// order).
fn log_error_all(pages: &[PageState]) -> f64 {
    pages
        .iter()
        .map(|p| crate::stats::rmsle(&p.dec, &p.src).powi(2) * 3.0 * p.src.len() as f64)
        .sum()
}

/// The backstop of the RMSLE bound (module docs): while the pages' summed log error exceeds
/// `budget` (`(1 + max_rmsle_rise)^2` times plain compression's), the changed block
/// whose log error rose most (ties to the first) is put back to the encoder's block. Returns how
/// many were reverted.
fn hold_rmsle(state: &mut State, blocks: &mut [SeamBlock], budget: f64) -> usize {
    if !budget.is_finite() {
        return 0;
    }
    let mut total = log_error_all(&state.pages);
    if total <= budget {
        return 0;
    }
    // Rise of each changed block's log error over the encoder's block.
    let mut rise: Vec<(usize, f64)> = Vec::new();
    for (i, sb) in blocks.iter().enumerate() {
        if sb.current_bytes == sb.original_bytes {
            continue;
        }
        let now = block_log_error(state, sb);
        state.write_block(sb.page, sb.bx, sb.by, &sb.original_bytes);
        let plain = block_log_error(state, sb);
        state.write_block(sb.page, sb.bx, sb.by, &sb.current_bytes);
        rise.push((i, now - plain));
    }
    // Largest rise first; the sort is stable, so ties keep block order.
    rise.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut reverted = 0;
    for (i, r) in rise {
        if total <= budget || r <= 0.0 {
            break;
        }
        let sb = &mut blocks[i];
        sb.current = sb.original;
        sb.current_bytes = sb.original_bytes;
        sb.reencoded = false;
        state.write_block(sb.page, sb.bx, sb.by, &sb.original_bytes);
        total -= r;
        reverted += 1;
    }
    reverted
}

/// The re-encode target of a seam block: the source texels, with every footprint texel moved
/// by `share` of the way that closes its points' seam differences (with the current decode):
/// a texel on side `a` of point `p` with bilinear weight `w` moves by `-share (s_a - s_b)`,
/// averaged over its points with weights `w`. `share = 0.5` aims at the mean of both sides,
/// `1` at the other side's decoded value.
fn seam_target(state: &State, sb: &SeamBlock, share: f64) -> [[f32; 3]; 16] {
    let ps = &state.pages[sb.page];
    let texel_of = |x: usize, y: usize| y * ps.width + x;
    let mut shift = [[0.0f64; 3]; 16];
    let mut wsum = [0.0f64; 16];
    for &p in &sb.points {
        let pt = &state.points[p];
        let a = state.sample(pt.page_a, &pt.a);
        let b = state.sample(pt.page_b, &pt.b);
        for (page, fp, sign) in [(pt.page_a, &pt.a, 1.0), (pt.page_b, &pt.b, -1.0)] {
            if page != sb.page {
                continue;
            }
            for &(t, w) in fp {
                let (x, y) = (t as usize % ps.width, t as usize / ps.width);
                if x / 4 != sb.bx || y / 4 != sb.by || w <= 0.0 {
                    continue;
                }
                let k = (y % 4) * 4 + x % 4;
                wsum[k] += w;
                for c in 0..3 {
                    shift[k][c] -= w * share * sign * (a[c] - b[c]);
                }
            }
        }
    }
    std::array::from_fn(|k| {
        let (x, y) = (sb.bx * 4 + k % 4, sb.by * 4 + k / 4);
        if x >= ps.width || y >= ps.height {
            return [0.0; 3];
        }
        let i = texel_of(x, y);
        std::array::from_fn(|c| {
            if wsum[k] > 0.0 {
                let v = f64::from(ps.dec[i][c]) + shift[k][c] / wsum[k];
                sanitize(v as f32)
            } else {
                ps.src[i][c]
            }
        })
    })
}

/// Blocks per ISPC kernel call in [`ispc_blocks`]: the kernels encode a gang of blocks at once
/// (one block per SIMD lane), so one call for a single block costs about what one for a whole
/// gang does; batches of this many also leave the calls to share over threads.
const ISPC_BATCH: usize = 32;

/// Every target of `targets` encoded with the ISPC preset `quality` (mode, partition and indices
/// all free), in order. Each block is encoded from its own 16 texels only (the kernels work per
/// block), so the result does not depend on how the targets are batched or on the thread
/// count; the targets are laid out side by side as 4-texel-high strips of [`ISPC_BATCH`] blocks.
fn ispc_blocks(targets: &[[[f32; 3]; 16]], quality: Quality) -> Vec<Option<Bc6hBlock>> {
    targets
        .par_chunks(ISPC_BATCH)
        .flat_map_iter(|batch| {
            let w = batch.len() * 4;
            let mut strip = vec![[0.0f32; 3]; w * 4];
            for (b, target) in batch.iter().enumerate() {
                for (t, texel) in target.iter().enumerate() {
                    strip[(t / 4) * w + b * 4 + t % 4] = *texel;
                }
            }
            let bytes = encode_bc6h(&strip, w, 4, quality)
                .map(|(bytes, _)| bytes)
                .ok();
            (0..batch.len()).map(move |b| {
                let block: [u8; 16] = bytes.as_ref()?.get(b * 16..b * 16 + 16)?.try_into().ok()?;
                Bc6hBlock::parse(&block).ok()
            })
        })
        .collect()
}

/// One footprint entry of a stitching point as the refinement of one block reads it: a texel of
/// the block (`0..16`, whose value changes with the candidate) or a texel outside it (whose value
/// is fixed while the block is refined), with its bilinear weight.
#[derive(Debug, Clone, Copy)]
enum Tap {
    Block(usize, f64),
    Fixed([f32; 3], f64),
}

/// A candidate's 16 decoded texels, as half bits and as values.
#[derive(Debug, Clone, Copy)]
struct Decoded {
    bits: [[u16; 3]; 16],
    value: [[f32; 3]; 16],
}

impl Decoded {
    fn of(block: &Bc6hBlock) -> Self {
        let bits = block.decode(Signedness::Unsigned);
        Self {
            bits,
            value: bits.map(|t| t.map(half_to_f32)),
        }
    }
}

/// `ln(1 + v)` of a decoded half (bits); the same value as `f64::from(half_to_f32(h)).ln_1p()`.
fn ln_1p_half(h: u16) -> f64 {
    match crate::encode::ln_1p_of_halves().get(usize::from(h)) {
        Some(&l) => l,
        None => f64::from(half_to_f32(h)).ln_1p(),
    }
}

/// Everything the refinement of one seam block reads, taken from the pages as they are when it
/// starts: the footprints of its points (texels of other blocks as fixed values), its source
/// texels' logs and the log-error limit. The refinement writes nothing else, so blocks that share
/// no point can be refined at the same time from one state (module docs, "Parallel sweeps"),
/// and its sums run in the order [`State::local`] and [`block_log_error`] use.
struct Neighbourhood<'a> {
    sb: &'a SeamBlock,
    /// Per point of `sb.points`, in that order: its footprints on side a and side b.
    taps: Vec<[Vec<Tap>; 2]>,
    /// Per block texel, the positions in `sb.points` of the points whose footprints hold it.
    texel_points: [Vec<usize>; 16],
    /// Whether the block texel lies on its page (edge blocks may hang over).
    inside: [bool; 16],
    /// `ln(1 + src)` of the block's texels.
    src_log: [[f64; 3]; 16],
    norm: f64,
    le2: f64,
    ls2: f64,
    /// The most the block may hold of summed log error before the page set's RMSLE passes its
    /// bound (infinite when unbounded); see [`Neighbourhood::score`].
    sle_limit: f64,
}

impl<'a> Neighbourhood<'a> {
    fn new(state: &State, sb: &'a SeamBlock, sle_limit: f64) -> Self {
        let ps = &state.pages[sb.page];
        let in_block = |page: usize, t: u32| -> Option<usize> {
            let (x, y) = (t as usize % ps.width, t as usize / ps.width);
            (page == sb.page && x / 4 == sb.bx && y / 4 == sb.by).then_some((y % 4) * 4 + x % 4)
        };
        let mut texel_points: [Vec<usize>; 16] = std::array::from_fn(|_| Vec::new());
        let mut taps = Vec::with_capacity(sb.points.len());
        for (lp, &p) in sb.points.iter().enumerate() {
            let pt = &state.points[p];
            let side = |page: usize, fp: &stitch::Footprint| -> Vec<Tap> {
                fp.iter()
                    .map(|&(t, w)| match in_block(page, t) {
                        Some(k) => Tap::Block(k, w),
                        None => Tap::Fixed(state.pages[page].dec[t as usize], w),
                    })
                    .collect()
            };
            taps.push([side(pt.page_a, &pt.a), side(pt.page_b, &pt.b)]);
            for (page, fp) in [(pt.page_a, &pt.a), (pt.page_b, &pt.b)] {
                for &(t, _) in fp {
                    if let Some(k) = in_block(page, t)
                        && texel_points[k].last() != Some(&lp)
                    {
                        texel_points[k].push(lp);
                    }
                }
            }
        }
        let mut inside = [false; 16];
        let mut src_log = [[0.0f64; 3]; 16];
        for t in 0..16 {
            let (x, y) = (sb.bx * 4 + t % 4, sb.by * 4 + t / 4);
            if x < ps.width && y < ps.height {
                inside[t] = true;
                src_log[t] = ps.src[y * ps.width + x].map(|v| f64::from(v).ln_1p());
            }
        }
        Self {
            sb,
            taps,
            texel_points,
            inside,
            src_log,
            norm: state.norm,
            le2: state.le2,
            ls2: state.ls2,
            sle_limit,
        }
    }

    /// The seam term of the block's `lp`-th point with the block decoded as `dec` (as
    /// [`State::seam_term`]).
    fn seam_term(&self, lp: usize, dec: &Decoded) -> f64 {
        let sample = |taps: &[Tap]| -> [f64; 3] {
            let mut s = [0.0f64; 3];
            for tap in taps {
                let (v, w) = match *tap {
                    Tap::Block(k, w) => (dec.value[k], w),
                    Tap::Fixed(v, w) => (v, w),
                };
                for (c, sc) in s.iter_mut().enumerate() {
                    *sc += w * f64::from(v[c]);
                }
            }
            s
        };
        let [ta, tb] = &self.taps[lp];
        let (a, b) = (sample(ta), sample(tb));
        (0..3).map(|c| ((a[c] - b[c]) / self.norm).powi(2)).sum()
    }

    /// The block's texel `t` log error against the source, channel `c`.
    fn log_diff(&self, dec: &Decoded, t: usize, c: usize) -> f64 {
        ln_1p_half(dec.bits[t][c]) - self.src_log[t][c]
    }

    /// The block's summed log error (as [`block_log_error`]).
    fn log_error(&self, dec: &Decoded) -> f64 {
        let mut e = 0.0f64;
        for t in (0..16).filter(|&t| self.inside[t]) {
            for c in 0..3 {
                let d = self.log_diff(dec, t, c);
                e += d * d;
            }
        }
        e
    }

    /// The terms of `J` that depend on the block when it holds `block`, decoded as `dec` (as
    /// [`State::local`]).
    fn local(&self, block: &Bc6hBlock, dec: &Decoded) -> f64 {
        let mut j = 0.0f64;
        for lp in 0..self.taps.len() {
            j += self.seam_term(lp, dec);
        }
        j += self.le2 * endpoint_term(block, self.sb);
        for t in (0..16).filter(|&t| self.inside[t]) {
            for c in 0..3 {
                let d = self.log_diff(dec, t, c);
                j += self.ls2 * d * d;
            }
        }
        j
    }

    /// What the refinement minimizes when the block holds `block`, decoded as `dec`: its local
    /// objective plus [`SLE_PENALTY`] times how far its summed log error is over `sle_limit`
    /// (exactly the local objective while within the limit).
    fn score(&self, block: &Bc6hBlock, dec: &Decoded) -> f64 {
        let sle = self.log_error(dec);
        let over = sle - self.sle_limit;
        let j = self.local(block, dec);
        if over > 0.0 {
            j + SLE_PENALTY * over
        } else {
            j
        }
    }
}

/// A refined candidate: its score, block, bytes and decode.
type Candidate = (f64, Bc6hBlock, [u8; 16], Decoded);

/// One pass of [`polish`] over the texel indices: each texel in turn takes the index that
/// minimizes the terms of `J` it touches (its source term and the seam terms of its points),
/// the others as they are. The block is rebuilt once at the end (the anchor rule may swap a
/// region's endpoints); when that fails (a swapped delta that does not fit) or the block's
/// objective does not drop, `best` is kept. Returns whether it improved.
fn index_pass(nb: &Neighbourhood, best: &mut Candidate) -> bool {
    let u = Signedness::Unsigned;
    let b = best.1;
    let mut dec = best.3;
    let ue = b.unquantized_endpoints(u);
    let two = b.mode.regions() == 2;
    let levels = 1usize << b.mode.index_bits();
    let mut idx = b.indices;
    let tw = b.texel_weights();
    for t in (0..16).filter(|&t| nb.inside[t]) {
        let [ea, eb] = ue[tw[t].region as usize];
        let cost = |dec: &Decoded| -> f64 {
            let mut j: f64 = nb.texel_points[t]
                .iter()
                .map(|&lp| nb.seam_term(lp, dec))
                .sum();
            for c in 0..3 {
                let d = nb.log_diff(dec, t, c);
                j += nb.ls2 * d * d;
            }
            j
        };
        let mut best_k = (cost(&dec), idx[t], dec.bits[t], dec.value[t]);
        for k in 0..levels {
            let w = if two { WEIGHTS3[k] } else { WEIGHTS4[k] };
            let h: [u16; 3] =
                std::array::from_fn(|c| finish_unquantize(interpolate(ea[c], eb[c], w), u));
            dec.bits[t] = h;
            dec.value[t] = h.map(half_to_f32);
            let j = cost(&dec);
            if j < best_k.0 {
                best_k = (j, k as u8, h, dec.value[t]);
            }
        }
        idx[t] = best_k.1;
        dec.bits[t] = best_k.2;
        dec.value[t] = best_k.3;
    }
    let e = b.endpoints(u);
    let rebuilt = Bc6hBlock::from_endpoints(b.mode, b.partition, &e, &idx, u, FitPolicy::Error)
        .ok()
        .and_then(|nb| nb.pack().ok().map(|bytes| (nb, bytes)));
    if let Some((block, bytes)) = rebuilt {
        let dec = Decoded::of(&block);
        let j = nb.score(&block, &dec);
        if j < best.0 {
            *best = (j, block, bytes, dec);
            return true;
        }
    }
    false
}

/// Passes of [`polish`] at most (each pass that improves nothing ends it early).
const POLISH_PASSES: usize = 6;

/// Coordinate descent on one block from `start`, in exact decoded arithmetic with the block's
/// mode and partition kept: every texel's index is tried at every value, then every endpoint
/// integer at `+-1`, and a change is kept when the block's local objective (neighbours as they
/// are) drops. Returns the best block with its objective, bytes and decode; `None` when `start`
/// does not pack.
fn polish(nb: &Neighbourhood, start: Bc6hBlock) -> Option<Candidate> {
    let bytes = start.pack().ok()?;
    let dec = Decoded::of(&start);
    let mut best = (nb.score(&start, &dec), start, bytes, dec);
    let u = Signedness::Unsigned;
    for _ in 0..POLISH_PASSES {
        let mut improved = false;
        improved |= index_pass(nb, &mut best);
        for r in 0..best.1.mode.regions() {
            for end in 0..2 {
                for c in 0..3 {
                    for step in [-1, 1] {
                        let b = best.1;
                        let mut e = b.endpoints(u);
                        e[r][end][c] += step;
                        let Ok(cand) = Bc6hBlock::from_endpoints(
                            b.mode,
                            b.partition,
                            &e,
                            &b.indices,
                            u,
                            FitPolicy::Error,
                        ) else {
                            continue;
                        };
                        let Ok(bytes) = cand.pack() else { continue };
                        let dec = Decoded::of(&cand);
                        let j = nb.score(&cand, &dec);
                        if j < best.0 {
                            best = (j, cand, bytes, dec);
                            improved = true;
                        }
                    }
                }
            }
        }
        if !improved {
            break;
        }
    }
    Some(best)
}

/// The Gauss-Newton solve of the module docs; returns the unquantized endpoints per channel,
/// indexed by unknown.
fn solve_continuous(
    state: &State,
    blocks: &[SeamBlock],
    ids: &BTreeMap<(usize, usize), usize>,
    n: usize,
    settings: &RestitchSettings,
) -> Result<[Vec<f64>; 3]> {
    let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; n]);
    for sb in blocks {
        let e = sb.original.unquantized_endpoints(Signedness::Unsigned);
        for r in 0..sb.regions {
            for end in 0..2 {
                for (c, uc) in u.iter_mut().enumerate() {
                    uc[sb.first + 2 * r + end] = f64::from(e[r][end][c]);
                }
            }
        }
    }
    // Which block and texel each footprint texel is.
    let locate = |page: usize, t: u32| -> Option<(usize, usize)> {
        let ps = &state.pages[page];
        let (x, y) = (t as usize % ps.width, t as usize / ps.width);
        ids.get(&(page, (y / 4) * ps.bw + x / 4))
            .map(|&id| (id, (y % 4) * 4 + x % 4))
    };
    // Sparsity pattern (lower triangle), the same for every channel and iteration.
    let mut pattern: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let add_pair = |pattern: &mut BTreeMap<(usize, usize), usize>, i: usize, j: usize| {
        let key = if i >= j { (i, j) } else { (j, i) };
        let len = pattern.len();
        pattern.entry(key).or_insert(len);
    };
    for sb in blocks {
        for a in 0..2 * sb.regions {
            for b in 0..2 * sb.regions {
                add_pair(&mut pattern, sb.first + a, sb.first + b);
            }
        }
    }
    for p in state.points {
        let mut ks: Vec<usize> = Vec::new();
        for (page, fp) in [(p.page_a, &p.a), (p.page_b, &p.b)] {
            for &(t, _) in fp {
                if let Some((id, tt)) = locate(page, t) {
                    let k = blocks[id].first + 2 * blocks[id].weights[tt].region as usize;
                    ks.extend([k, k + 1]);
                }
            }
        }
        for &a in &ks {
            for &b in &ks {
                add_pair(&mut pattern, a, b);
            }
        }
    }
    let keys: Vec<(usize, usize)> = pattern.keys().copied().collect();
    let slot: BTreeMap<(usize, usize), usize> =
        keys.iter().enumerate().map(|(s, &k)| (k, s)).collect();
    let solve_err = |what: &str, e: String| {
        Error::new(
            ErrorKind::Solve,
            format!("{what} of the {n}-unknown re-stitch system failed: {e}"),
        )
    };
    let build = |vals: &[f64]| -> Result<SparseColMat<usize, f64>> {
        let triplets: Vec<Triplet<usize, usize, f64>> = keys
            .iter()
            .zip(vals)
            .map(|(&(i, j), &v)| Triplet::new(i, j, v))
            .collect();
        SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
            .map_err(|e| solve_err("assembly", format!("{e:?}")))
    };
    let zero = build(&vec![1.0; keys.len()])?;
    let symbolic = SymbolicLlt::try_new(zero.symbolic(), Side::Lower)
        .map_err(|e| solve_err("symbolic factorization", format!("{e:?}")))?;
    let (le, ls) = (settings.endpoint_weight, settings.source_weight);
    for _ in 0..settings.iterations {
        let steps: Vec<Result<Vec<f64>>> = (0..3)
            .into_par_iter()
            .map(|c| {
                let uc = &u[c];
                // Unknown scaling g_k = d ln(1 + v_e) / du_k at the current endpoint.
                let mut g = vec![0.0f64; n];
                let mut ve = vec![0.0f64; n];
                for (k, (gk, vk)) in g.iter_mut().zip(ve.iter_mut()).enumerate() {
                    let (v, s) = half_value(uc[k] * DH_DU - 0.5);
                    *gk = (s * DH_DU / (1.0 + v)).max(1e-12);
                    *vk = v;
                }
                // Per seam-block texel: value and d v / d u for its two endpoints.
                let texel = |sb: &SeamBlock, t: usize| -> (f64, usize, f64, f64) {
                    let tw = sb.weights[t];
                    let w = f64::from(tw.weight);
                    let k = sb.first + 2 * tw.region as usize;
                    let (v, s) = half_value(texel_bits(uc[k], uc[k + 1], w));
                    let d = s * DH_DU / 64.0;
                    (v, k, d * (64.0 - w), d * w)
                };
                let mut vals = vec![0.0f64; keys.len()];
                let mut rhs = vec![0.0f64; n];
                let mut add_row = |coef: &[(usize, f64)], r: f64| {
                    for &(i, ci) in coef {
                        rhs[i] -= ci * r;
                        for &(j, cj) in coef {
                            if i >= j {
                                vals[slot[&(i, j)]] += ci * cj;
                            }
                        }
                    }
                };
                for p in state.points {
                    let mut coef: BTreeMap<usize, f64> = BTreeMap::new();
                    let mut diff = 0.0f64;
                    for (page, fp, sign) in [(p.page_a, &p.a, 1.0), (p.page_b, &p.b, -1.0)] {
                        for &(t, w) in fp {
                            match locate(page, t) {
                                Some((id, tt)) => {
                                    let (v, k, da, db) = texel(&blocks[id], tt);
                                    diff += sign * w * v;
                                    *coef.entry(k).or_insert(0.0) +=
                                        sign * w * da / g[k] / state.norm;
                                    *coef.entry(k + 1).or_insert(0.0) +=
                                        sign * w * db / g[k + 1] / state.norm;
                                }
                                None => {
                                    diff +=
                                        sign * w * f64::from(state.pages[page].dec[t as usize][c])
                                }
                            }
                        }
                    }
                    let coef: Vec<(usize, f64)> = coef.into_iter().collect();
                    add_row(&coef, diff / state.norm);
                }
                for sb in blocks {
                    for r in 0..sb.regions {
                        for end in 0..2 {
                            let k = sb.first + 2 * r + end;
                            let res = le * (ve[k].ln_1p() - sb.original_values[r][end][c].ln_1p());
                            add_row(&[(k, le)], res);
                        }
                    }
                    let ps = &state.pages[sb.page];
                    for t in 0..16 {
                        let (x, y) = (sb.bx * 4 + t % 4, sb.by * 4 + t / 4);
                        if x >= ps.width || y >= ps.height {
                            continue;
                        }
                        let src = f64::from(ps.src[y * ps.width + x][c]);
                        let (v, k, da, db) = texel(sb, t);
                        let res = ls * (v.ln_1p() - src.ln_1p());
                        let s = ls / (1.0 + v);
                        add_row(&[(k, s * da / g[k]), (k + 1, s * db / g[k + 1])], res);
                    }
                }
                let mat = build(&vals)?;
                let llt = Llt::try_new_with_symbolic(symbolic.clone(), mat.as_ref(), Side::Lower)
                    .map_err(|e| solve_err("Cholesky factorization", format!("{e:?}")))?;
                let mut x = faer::Mat::<f64>::from_fn(n, 1, |i, _| rhs[i]);
                llt.solve_in_place(x.as_mut());
                let mut out = uc.clone();
                for (k, o) in out.iter_mut().enumerate() {
                    let dz = x[(k, 0)];
                    if !dz.is_finite() {
                        return Err(solve_err("solve", "non-finite step".into()));
                    }
                    *o = (*o + dz / g[k]).clamp(0.0, 65535.0);
                }
                Ok(out)
            })
            .collect();
        for (c, s) in steps.into_iter().enumerate() {
            u[c] = s?;
        }
    }
    Ok(u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Exact decoded value of a texel blending unquantized endpoints `a, b` with weight `w`.
    fn exact(a: i32, b: i32, w: i32) -> f64 {
        f64::from(half_to_f32(finish_unquantize(
            interpolate(a, b, w),
            Signedness::Unsigned,
        )))
    }

    proptest! {
        /// The continuous model `half_value(texel_bits(a, b, w))` the solve linearizes stays
        /// within one half-float step of the exact integer decode (the model replaces two floors
        /// by their mean, so it is off by at most one bit pattern, i.e. one step `2^(E - 10)`
        /// of the value's binade).
        #[test]
        fn continuous_texel_model_matches_decode(
            a in 0i32..=0xFFFF, b in 0i32..=0xFFFF, k in 0usize..16,
        ) {
            let w = WEIGHTS4[k];
            let v = exact(a, b, w);
            let (m, slope) = half_value(texel_bits(f64::from(a), f64::from(b), f64::from(w)));
            // One bit pattern on either side, with the larger slope of the two binades.
            let step = slope.max(half_value(texel_bits(f64::from(a), f64::from(b), f64::from(w)) + 1.0).1);
            prop_assert!((m - v).abs() <= step * 1.0001 + 1e-12, "{m} vs {v}, step {step}");
        }

        /// The Jacobian the Gauss-Newton solve uses for a texel, `dv/da = s * (31/64) *
        /// (64 - w) / 64` and `dv/db = s * (31/64) * w / 64` (`s` the half map's slope), equals a
        /// central finite difference of the continuous model, wherever both sides of the
        /// difference stay in one binade (there the model is affine, so they agree to rounding).
        #[test]
        fn texel_jacobian_matches_finite_differences(
            a in 64.0f64..65_000.0, b in 64.0f64..65_000.0, k in 0usize..16,
        ) {
            let w = f64::from(WEIGHTS4[k]);
            let h = 1e-3;
            let bits = texel_bits(a, b, w);
            let (_, s) = half_value(bits);
            let model = |a: f64, b: f64| half_value(texel_bits(a, b, w)).0;
            // Same slope at both ends of the difference: one binade, one bit-pattern segment.
            let same = |da: f64, db: f64| {
                let lo = texel_bits(a - da, b - db, w);
                let hi = texel_bits(a + da, b + db, w);
                lo.floor() == hi.floor() && lo.floor() == bits.floor()
            };
            let d = s * DH_DU / 64.0;
            if same(h, 0.0) {
                let fd = (model(a + h, b) - model(a - h, b)) / (2.0 * h);
                prop_assert!((fd - d * (64.0 - w)).abs() <= 1e-6 * (1.0 + fd.abs()), "{fd} vs {}", d * (64.0 - w));
            }
            if same(0.0, h) {
                let fd = (model(a, b + h) - model(a, b - h)) / (2.0 * h);
                prop_assert!((fd - d * w).abs() <= 1e-6 * (1.0 + fd.abs()), "{fd} vs {}", d * w);
            }
        }
    }

    /// The ISPC kernels encode each block from its own texels: a batch of targets gives the same
    /// blocks as one call per target (what makes [`ispc_blocks`] independent of batching and of
    /// the thread count).
    #[test]
    fn ispc_blocks_do_not_depend_on_batching() {
        let targets: Vec<[[f32; 3]; 16]> = (0..70)
            .map(|b| {
                std::array::from_fn(|t| {
                    let x = (b * 16 + t) as f32;
                    [
                        0.05 + (x * 0.37).sin().abs() * 3.0,
                        0.2 + (x * 0.11).cos().abs(),
                        0.01 * (b % 7) as f32 + (t % 4) as f32 * 0.3,
                    ]
                })
            })
            .collect();
        let batched = ispc_blocks(&targets, Quality::very_slow());
        for (t, b) in targets.iter().zip(&batched) {
            assert_eq!(
                ispc_blocks(std::slice::from_ref(t), Quality::very_slow())[0],
                *b
            );
            assert!(b.is_some());
        }
    }

    /// The slope `half_value` reports is the difference of neighbouring half values: `2^-24`
    /// (the denormal step) at pattern 0, `2^-10` in the binade `[1, 2)` (pattern `0x3C00`), and
    /// `32` in the top binade `[32768, 65504]`.
    #[test]
    fn half_slope_is_the_binade_step() {
        assert_eq!(half_value(0.5).1, 2f64.powi(-24));
        assert_eq!(half_value(f64::from(0x3C00u16) + 0.5).1, 2f64.powi(-10));
        assert_eq!(half_value(f64::from(0x7800u16) + 0.5).1, 32.0);
        // Halfway between 1.0 and its successor.
        assert_eq!(
            half_value(f64::from(0x3C00u16) + 0.5).0,
            1.0 + 2f64.powi(-11)
        );
    }
}
