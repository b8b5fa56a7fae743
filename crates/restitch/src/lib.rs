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
//! normal equations `(J^T J) dz = -J^T r` with `lsq`'s sparse Cholesky (AMD ordering, symbolic
//! factorization reused over channels and iterations), step, clamp to `0..=0xFFFF`, repeat
//! [`RestitchSettings::iterations`] times. Unknowns are scaled to "log value of the endpoint"
//! (`dz_k = dv_e/du_k / (1 + v_e) du_k`), so the endpoint penalty is the identity times
//! `lambda_e^2` and the system is well conditioned for dark and bright blocks alike.
//!
//! Then each block is quantized to its mode (`quantize` of the rounded solution, ranges and
//! transformed-delta limits enforced by
//! [`FitPolicy::Nearest`](bcn::bc6h::FitPolicy::Nearest)) and repacked. That solve keeps the
//! encoder's indices, and they are what limits it: a seam texel can only sit at one of the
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
//! # Two starts
//!
//! Pulling a page back under the budget costs the sweeps what they would have spent closing
//! seams. On a level with hundreds of seam blocks (the Cornell box with its hard edges
//! stitched, `LEVELS.md`) the quantized continuous solution alone spends more than the budget,
//! and the refinement from it closed almost nothing (22 times the stitched seam error, where
//! the refinement from the encoder's blocks reaches 4.2). So when the continuous solution is
//! over the budget, or its refinement ends above plain `J`, the sweeps and the backstop run
//! again from the encoder's blocks and the lower `J` is kept ([`RestitchStats::start`] says
//! which). Where it triggers the refinement runs twice: side by side (rayon) when the
//! overspending is known before any refinement, after it when only the result is above plain.
//! Each start's bytes are those of its refinement alone, so the choice does not depend on the
//! thread count. Where the continuous solution fits the budget nothing changes.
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
//! # Scoring without recomputing
//!
//! A candidate keeps its terms of `J` (each point's seam term, each texel's log error), and the
//! next candidate of the polish recomputes only those that read a texel whose decode changed:
//! an endpoint step moves one channel of one region, whose texels are decoded directly. The
//! index pass decodes each region's levels once and costs all levels of a texel at once, each
//! footprint sum taken as it is up to the texel's first tap and per level from there. The sums
//! still run in the order of a full evaluation, and the pages keep the decode's half bits (a
//! table gives their `ln(1 + v)`), so every score and every byte is what the direct computation
//! gives (`BENCH.md`: the same digests, 45% of the instructions).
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
//!
//! # The crate
//!
//! Main items: [`restitch_bc6h`] (the whole stage on a set of pages), [`RestitchSettings`],
//! [`RestitchStats`], [`Error`]. Modules by concept: `system` (the pages, the seam blocks and
//! the terms of `J`), `continuous` (the Gauss-Newton solve and the quantization to it),
//! `refine` (the sweeps, ISPC restarts, polish and the RMSLE backstop), `stats`.
//!
//! ```
//! use bcn::CompressedPage;
//! use bcn::encode::{Quality, encode_bc6h};
//!
//! // One 8x8 page with no seams: nothing to re-stitch, the blocks stay as they are.
//! let rgb = vec![[0.25f32, 0.5, 1.0]; 64];
//! let (blocks, _) = encode_bc6h(&rgb, 8, 8, Quality::basic()).unwrap();
//! let mut pages = vec![CompressedPage { width: 8, height: 8, blocks: blocks.clone() }];
//! let source = vec![stitch::PageMap {
//!     width: 8,
//!     height: 8,
//!     channels: 3,
//!     data: rgb.iter().flatten().copied().collect(),
//! }];
//! let seams = stitch::Seams { page_sizes: vec![[8, 8]], ..Default::default() };
//! let settings = restitch::RestitchSettings::default();
//! let stats = restitch::restitch_bc6h(
//!     &mut pages, &source, &seams, &stitch::StitchSettings::default(), &settings,
//! )
//! .unwrap();
//! assert_eq!((stats.points, stats.blocks_changed), (0, 0));
//! assert_eq!(pages[0].blocks, blocks);
//! ```
//!
//! # The solver
//!
//! The continuous solve factorizes with `lsq::Symbolic` (the solver `stitch` and the grading
//! fit use): one symbolic factorization of the pattern, faer's AMD ordering, reused over three
//! channels and every iteration, each numeric factorization sequential, so the bytes do not
//! depend on the thread count. This replaced the crate's own faer `SymbolicLlt` (the lower
//! triangle, faer's global parallelism) and changed no number of `QUALITY.md`. The system is
//! small (the seam blocks' endpoints, a few thousand unknowns on a level); past
//! [`MAX_FACTOR_BYTES`] per channel, or when a factorization fails, the solve
//! gives up with the reason and the refinement runs alone
//! ([`RestitchStats::continuous_fallback`]); `lsq`'s CG fallback is not used (a Gauss-Newton
//! step is not worth an unbounded iteration).
//!
//! Why these dependencies: `bcn` (the BC6H codec whose blocks it moves: parse, pack, decode,
//! re-quantize, and the ISPC encoder for the restarts), `stitch` (the seams and their stitching
//! points, placed as the stitcher places them), `lsq` (the sparse Cholesky of the continuous
//! solve), `faer` (its sparse matrices), `rayon` (channels, components and ISPC batches in
//! parallel, with bytes independent of the thread count), `half` (the decoded values).

mod continuous;
mod error;
mod refine;
mod settings;
mod stats;
mod system;
#[cfg(test)]
mod tests;

use std::time::Instant;

use bcn::CompressedPage;

pub use continuous::MAX_FACTOR_BYTES;
pub use error::{Error, ErrorKind, Result};
pub use settings::RestitchSettings;
pub use stats::{RestitchStats, Start};

use crate::system::{SeamBlock, State};

/// Re-stitches BC6H UF16 `pages` in place so that the seams of `seams` stay closed after
/// compression; `source[i]` is the stitched RGB map page `i` was compressed from (3 channels,
/// same size). Stitching points are placed as `stitch` places them (`points_per_texel`).
///
/// Non-finite, negative and too-large source values are sanitized as the encoder does (NaN and
/// negatives to 0, above 65504 to 65504). Returns an error when pages, sources and seams do not
/// match, when a setting is out of range, or when the sparse solve fails; the pages are then
/// unchanged.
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
    let states = system::page_states(pages, source, seams)?;
    let points = stitch::stitching_points(seams, stitch_settings);
    let mut stats = RestitchStats {
        points: points.len(),
        ..Default::default()
    };
    stats.rmsle_plain = stats::rmsle_all(&states);
    let plain_sle = stats::log_error_all(&states);
    let norm = system::seam_norm(&points, &states);
    let mut state = State {
        pages: states,
        points: &points,
        norm,
        le2: settings.endpoint_weight.powi(2),
        ls2: settings.source_weight.powi(2),
    };
    stats.seam_error_source = stats::seam_rms(&state, true);
    stats.seam_error_plain = stats::seam_rms(&state, false);

    let (ids, mut blocks, unknowns) = system::seam_blocks(&state, pages);
    stats.seam_blocks = blocks.len();
    stats.unknowns = unknowns;
    let plain_block_sle: Vec<f64> = blocks
        .iter()
        .map(|sb| stats::block_log_error(&state, sb))
        .collect();
    stats.objective_plain = system::objective(&state, &blocks);
    if blocks.is_empty() {
        stats.objective_restitched = stats.objective_plain;
        stats.seam_error_restitched = stats.seam_error_plain;
        stats.rmsle_restitched = stats.rmsle_plain;
        stats.seconds = start.elapsed().as_secs_f64();
        return Ok(stats);
    }

    let budget = plain_sle * (1.0 + settings.max_rmsle_rise).powi(2);
    // The encoder's seam blocks, kept for a second start (below).
    let encoder_blocks = blocks.clone();

    // Continuous Gauss-Newton solve, per channel (independent), channels in parallel. A
    // numerical failure there degrades to the refinement alone, from the encoder's blocks.
    let mut over_budget = false;
    match continuous::solve_continuous(&state, &blocks, &ids, unknowns, settings) {
        // Quantize every block to its solution.
        Ok(u) => {
            stats.blocks_clamped += continuous::quantize_solution(&mut state, &mut blocks, &u);
            over_budget = stats::log_error_all(&state.pages) > budget;
        }
        Err(e) => stats.continuous_fallback = Some(e.to_string()),
    }

    // Block-local refinement in exact decoded arithmetic, sweeping over all seam blocks: each
    // block starts from the best of its current block, the encoder's block and (with
    // `reencode`) ISPC re-encodings of a seam-closing target, and each start is polished by
    // coordinate descent over texel indices and endpoint integers. A block changes only when
    // its local objective drops, so `J` never rises.
    // With the RMSLE bound, each block is refined under the log error the others leave it
    // (`Neighbourhood::score`).
    let refine = |state: &mut State, blocks: &mut [SeamBlock]| {
        refine::sweep(state, blocks, &plain_block_sle, budget, settings);
        refine::hold_rmsle(state, blocks, budget)
    };
    if stats.continuous_fallback.is_none() {
        stats.start = Start::Continuous;
    }
    // When the continuous solution alone spent more than the RMSLE budget, the refinement from
    // it has to take log error back before it can close seams (on levels with many seam blocks
    // it closed few): refine from the encoder's blocks too, at the same time, and keep the
    // lower `J`. The same, afterwards, when the refinement from the continuous solution ends
    // above plain compression.
    let mut second = None;
    if stats.continuous_fallback.is_none() && over_budget {
        let (mut alt, mut alt_blocks) = system::encoder_start(&state, &encoder_blocks);
        let (reverted, reverted_alt) = rayon::join(
            || refine(&mut state, &mut blocks),
            || refine(&mut alt, &mut alt_blocks),
        );
        stats.blocks_reverted = reverted;
        second = Some((alt, alt_blocks, reverted_alt));
    } else {
        stats.blocks_reverted = refine(&mut state, &mut blocks);
    }
    stats.objective_restitched = system::objective(&state, &blocks);
    if second.is_none()
        && stats.continuous_fallback.is_none()
        && stats.objective_restitched > stats.objective_plain
    {
        let (mut alt, mut alt_blocks) = system::encoder_start(&state, &encoder_blocks);
        let reverted_alt = refine(&mut alt, &mut alt_blocks);
        second = Some((alt, alt_blocks, reverted_alt));
    }
    if let Some((alt, alt_blocks, reverted)) = second {
        let objective = system::objective(&alt, &alt_blocks);
        stats.objective_other_start = Some(objective);
        if objective < stats.objective_restitched {
            (state, blocks) = (alt, alt_blocks);
            stats.objective_other_start = Some(stats.objective_restitched);
            stats.objective_restitched = objective;
            stats.blocks_reverted = reverted;
            stats.blocks_clamped = 0;
            stats.start = Start::Encoder;
        }
    }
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
        ps.set_decode(pg)?;
    }
    stats.seam_error_restitched = stats::seam_rms(&state, false);
    stats.rmsle_restitched = stats::rmsle_all(&state.pages);
    stats.seconds = start.elapsed().as_secs_f64();
    Ok(stats)
}
