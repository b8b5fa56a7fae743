//! The block-local refinement in exact decoded arithmetic (crate docs, after the continuous
//! solve): the sweeps over the seam blocks in lockstep per connected component, each block's
//! starts (its current block, the encoder's, ISPC re-encodes of a seam-closing target), the
//! coordinate descent that polishes them (`polish`), every comparison under the RMSLE budget
//! (`Neighbourhood::score`), and the backstop that holds the bound after the sweeps.

use bcn::bc6h::{
    Bc6hBlock, FitPolicy, Signedness, WEIGHTS3, WEIGHTS4, finish_unquantize, interpolate,
    unquantize,
};
use bcn::encode::{Quality, encode_bc6h};
use rayon::prelude::*;

use crate::settings::RestitchSettings;
use crate::stats::{block_log_error, log_error_all};
use crate::system::{SeamBlock, State, endpoint_term, half_to_f32, ln_1p_half, sanitize};

/// The sweeps of the refinement (crate docs, "The RMSLE bound" and "Parallel sweeps"): each
/// block is refined under the log error the others leave it, `budget` being the page set's;
/// `plain_block_sle` is each block's log error under plain compression.
pub(crate) fn sweep(
    state: &mut State,
    blocks: &mut [SeamBlock],
    plain_block_sle: &[f64],
    budget: f64,
    settings: &RestitchSettings,
) {
    // `total` is the pages' summed log error as they are now.
    let total = log_error_all(&state.pages);
    let comps = components(blocks, state.points.len());
    // The budget's slack as it is now (after the continuous solve), shared among the
    // components in proportion to their blocks' log error under plain compression; with one
    // component it is the whole budget, as in the crate docs.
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
                .map(|&i| block_log_error(state, &blocks[i]))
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
            refine_step(state, blocks, &step, &mut shares, settings);
        }
    }
}

/// The seam blocks in connected components: two blocks are in one component when a chain of
/// stitching points links them (a point links the blocks its footprints touch). Each component
/// lists its blocks in order, and components are in the order of their first block. Refining a
/// block reads only the texels of its points' footprints and writes only its own, so components
/// never see each other's blocks (crate docs, "Parallel sweeps").
pub(crate) fn components(blocks: &[SeamBlock], points: usize) -> Vec<Vec<usize>> {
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
/// Starts, in order (ties to the earlier), as the crate docs list them: the encoder's block,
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
                (Some(p), Some(c)) if c.score >= p.score => Some(p),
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
                        && best.as_ref().is_none_or(|b| cand.score < b.score)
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
        let (block, bytes) = best.map_or((sb.current, sb.current_bytes), |b| (b.block, b.bytes));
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

/// Weight of the summed log error above [`Neighbourhood::sle_limit`] in
/// [`Neighbourhood::score`]: large, so
/// that a step back under the limit wins over the objective's gains (a log-error excess of
/// `1e-8` weighs `1e-2`, about a seam block's seam terms under plain compression on the
/// cylinder scenes).
const SLE_PENALTY: f64 = 1e6;

/// The backstop of the RMSLE bound (crate docs): while the pages' summed log error exceeds
/// `budget` (`(1 + max_rmsle_rise)^2` times plain compression's), the changed block
/// whose log error rose most (ties to the first) is put back to the encoder's block. Returns how
/// many were reverted.
pub(crate) fn hold_rmsle(state: &mut State, blocks: &mut [SeamBlock], budget: f64) -> usize {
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
pub(crate) fn ispc_blocks(targets: &[[[f32; 3]; 16]], quality: Quality) -> Vec<Option<Bc6hBlock>> {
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

/// The bilinear sample of one footprint side over `taps`, the block's texels from `dec`,
/// summed in tap order.
fn sample(taps: &[Tap], dec: &Decoded) -> [f64; 3] {
    let mut acc = [0.0f64; 3];
    for tap in taps {
        let (v, w) = match *tap {
            Tap::Block(k, w) => (dec.value[k], w),
            Tap::Fixed(v, w) => (v, w),
        };
        for (c, sc) in acc.iter_mut().enumerate() {
            *sc += w * f64::from(v[c]);
        }
    }
    acc
}

/// [`sample`] of one footprint side with block texel `t` at each of the 16 `levels` (per
/// channel, per level), the other block texels from `dec`, into `sums`. The taps before `t`'s
/// first are summed once, the rest per level, in tap order: each level's sum is the one
/// [`sample`] gives with texel `t` decoded at that level, to the bit. (Written into the
/// caller's array: returned, the 384-byte array was copied twice per call, a `memcpy` that
/// took 4% of a re-stitch-heavy level's CPU.)
fn sample_by_level(
    taps: &[Tap],
    t: usize,
    dec: &Decoded,
    levels: &[[f32; 3]; 16],
    sums: &mut [[f64; 16]; 3],
) {
    let first = taps
        .iter()
        .position(|tap| matches!(*tap, Tap::Block(k, _) if k == t))
        .unwrap_or(taps.len());
    for (sc, s) in sums.iter_mut().zip(sample(&taps[..first], dec)) {
        *sc = [s; 16];
    }
    for tap in &taps[first..] {
        let (v, w) = match *tap {
            Tap::Block(k, w) if k == t => {
                for (c, sc) in sums.iter_mut().enumerate() {
                    for (s, v) in sc.iter_mut().zip(levels) {
                        *s += w * f64::from(v[c]);
                    }
                }
                continue;
            }
            Tap::Block(k, w) => (dec.value[k], w),
            Tap::Fixed(v, w) => (v, w),
        };
        for (c, sc) in sums.iter_mut().enumerate() {
            let add = w * f64::from(v[c]);
            for s in sc.iter_mut() {
                *s += add;
            }
        }
    }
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

/// Everything the refinement of one seam block reads, taken from the pages as they are when it
/// starts: the footprints of its points (texels of other blocks as fixed values), its source
/// texels' logs and the log-error limit. The refinement writes nothing else, so blocks that share
/// no point can be refined at the same time from one state (crate docs, "Parallel sweeps"),
/// and its sums run in the order [`State::local`] and [`block_log_error`] use.
struct Neighbourhood<'a> {
    sb: &'a SeamBlock,
    /// Per point of `sb.points`, in that order: its footprints on side a and side b.
    taps: Vec<[Vec<Tap>; 2]>,
    /// Per block texel, the positions in `sb.points` of the points whose footprints hold it.
    texel_points: [Vec<usize>; 16],
    /// Per point of `sb.points`, the block texels its footprints hold (bit `t` for texel `t`):
    /// its seam term changes only when one of them does.
    point_texels: Vec<u16>,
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
        let mut point_texels = vec![0u16; sb.points.len()];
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
                    if let Some(k) = in_block(page, t) {
                        point_texels[lp] |= 1 << k;
                        if texel_points[k].last() != Some(&lp) {
                            texel_points[k].push(lp);
                        }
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
            point_texels,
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
        let [ta, tb] = &self.taps[lp];
        let (a, b) = (sample(ta, dec), sample(tb, dec));
        (0..3).map(|c| ((a[c] - b[c]) / self.norm).powi(2)).sum()
    }

    /// The block's texel `t` log error against the source, channel `c`.
    fn log_diff(&self, dec: &Decoded, t: usize, c: usize) -> f64 {
        ln_1p_half(dec.bits[t][c]) - self.src_log[t][c]
    }

    /// Scores `block`, decoded as `dec`, and fills `terms` with its terms of `J`. Only the terms
    /// that read a texel whose decode differs from `from`'s are computed again; the others are
    /// `from`'s (each term is a function of the decoded texels it reads alone), and the sums run
    /// in the same order as with every term computed, so the score is the same to the bit.
    ///
    /// The score is what the refinement minimizes: the terms of `J` that depend on the block (as
    /// [`State::local`]) plus [`SLE_PENALTY`] times how far its summed log error (as
    /// [`block_log_error`]) is over `sle_limit`, so exactly the local objective while within the
    /// limit.
    fn score(
        &self,
        block: &Bc6hBlock,
        dec: &Decoded,
        from: Option<(&Decoded, &Terms)>,
        terms: &mut Terms,
    ) -> f64 {
        let changed = match from {
            Some((old, _)) => (0..16).fold(0u16, |m, t| {
                m | (u16::from(old.bits[t] != dec.bits[t]) << t)
            }),
            None => u16::MAX,
        };
        terms.seam.clear();
        for (lp, &mask) in self.point_texels.iter().enumerate() {
            terms.seam.push(match from {
                Some((_, old)) if mask & changed == 0 => old.seam[lp],
                _ => self.seam_term(lp, dec),
            });
        }
        for t in (0..16).filter(|&t| self.inside[t]) {
            terms.log_diff[t] = match from {
                Some((_, old)) if changed & (1 << t) == 0 => old.log_diff[t],
                _ => std::array::from_fn(|c| self.log_diff(dec, t, c)),
            };
        }
        let mut sle = 0.0f64;
        for t in (0..16).filter(|&t| self.inside[t]) {
            for d in terms.log_diff[t] {
                sle += d * d;
            }
        }
        let mut j = 0.0f64;
        for &term in &terms.seam {
            j += term;
        }
        j += self.le2 * endpoint_term(block, self.sb);
        for t in (0..16).filter(|&t| self.inside[t]) {
            for d in terms.log_diff[t] {
                j += self.ls2 * d * d;
            }
        }
        let over = sle - self.sle_limit;
        if over > 0.0 {
            j + SLE_PENALTY * over
        } else {
            j
        }
    }
}

/// A candidate's terms of `J` (crate docs, "Definition") as [`Neighbourhood::score`] sums them:
/// the seam term of each of the block's points, and each block texel's log error against the
/// source per channel (not read for texels off the page).
#[derive(Debug, Clone, Default)]
struct Terms {
    seam: Vec<f64>,
    log_diff: [[f64; 3]; 16],
}

/// A refined candidate: its score, block, bytes, decode and terms.
struct Candidate {
    score: f64,
    block: Bc6hBlock,
    bytes: [u8; 16],
    dec: Decoded,
    terms: Terms,
}

impl Candidate {
    /// Scores `block` against `nb`, reusing `from`'s terms where the decode did not change;
    /// `None` when the block does not pack. `spare` is taken as the terms' storage.
    fn new(
        nb: &Neighbourhood,
        block: Bc6hBlock,
        from: Option<&Candidate>,
        spare: Terms,
    ) -> Option<Self> {
        let bytes = block.pack().ok()?;
        Some(Self::scored_as(
            nb,
            block,
            bytes,
            Decoded::of(&block),
            from,
            spare,
        ))
    }

    /// `block` with its bytes and decode given, scored as [`Candidate::new`] scores it.
    fn scored_as(
        nb: &Neighbourhood,
        block: Bc6hBlock,
        bytes: [u8; 16],
        dec: Decoded,
        from: Option<&Candidate>,
        mut terms: Terms,
    ) -> Self {
        let score = nb.score(&block, &dec, from.map(|c| (&c.dec, &c.terms)), &mut terms);
        Self {
            score,
            block,
            bytes,
            dec,
            terms,
        }
    }
}

/// One pass of [`polish`] over the texel indices: each texel in turn takes the index that
/// minimizes the terms of `J` it touches (its source term and the seam terms of its points),
/// the others as they are. The block is rebuilt once at the end (the anchor rule may swap a
/// region's endpoints); when that fails (a swapped delta that does not fit) or the block's
/// objective does not drop, `best` is kept. Returns whether it improved; `spare` is scratch
/// storage for a candidate's terms.
///
/// The levels of each region are decoded once, and while one texel's index changes, each of its
/// points' footprint sides keeps the sum of its taps before the texel's first tap (the taps are
/// summed in order from there), so every cost is the one a whole recomputation gives, to the bit.
fn index_pass(nb: &Neighbourhood, best: &mut Candidate, spare: &mut Terms) -> bool {
    let u = Signedness::Unsigned;
    let b = best.block;
    let mut dec = best.dec;
    let ue = b.unquantized_endpoints(u);
    let two = b.mode.regions() == 2;
    let levels = 1usize << b.mode.index_bits();
    let mut idx = b.indices;
    let tw = b.texel_weights();
    // Every level of each region, as half bits and values.
    let mut level_bits = [[[0u16; 3]; 16]; 2];
    let mut level_values = [[[0f32; 3]; 16]; 2];
    for r in 0..b.mode.regions() {
        let [ea, eb] = ue[r];
        for k in 0..levels {
            let w = if two { WEIGHTS3[k] } else { WEIGHTS4[k] };
            let h: [u16; 3] =
                std::array::from_fn(|c| finish_unquantize(interpolate(ea[c], eb[c], w), u));
            level_bits[r][k] = h;
            level_values[r][k] = h.map(half_to_f32);
        }
    }
    let level_logs: [[[f64; 3]; 16]; 2] = level_bits.map(|r| r.map(|h| h.map(ln_1p_half)));
    for t in (0..16).filter(|&t| nb.inside[t]) {
        let r = tw[t].region as usize;
        // The texel's terms of `J` at every level at once (the others' indices as chosen so
        // far): its points' seam terms and its own source term, each level's sums in the order
        // of a direct evaluation. Each footprint side is summed as it is up to the texel's
        // first tap, from there per level.
        let mut cost = [0.0f64; 16];
        let (mut a, mut b) = ([[0.0f64; 16]; 3], [[0.0f64; 16]; 3]);
        for &lp in &nb.texel_points[t] {
            let [side_a, side_b] = &nb.taps[lp];
            sample_by_level(side_a, t, &dec, &level_values[r], &mut a);
            sample_by_level(side_b, t, &dec, &level_values[r], &mut b);
            for (k, j) in cost.iter_mut().enumerate() {
                let mut term = 0.0f64;
                for c in 0..3 {
                    term += ((a[c][k] - b[c][k]) / nb.norm).powi(2);
                }
                *j += term;
            }
        }
        for (j, logs) in cost.iter_mut().zip(&level_logs[r]) {
            for (l, s) in logs.iter().zip(&nb.src_log[t]) {
                let d = l - s;
                *j += nb.ls2 * d * d;
            }
        }
        // Debug builds check every level's cost against a direct evaluation.
        #[cfg(debug_assertions)]
        for (k, &j) in cost.iter().enumerate().take(levels) {
            let mut at = dec;
            at.bits[t] = level_bits[r][k];
            at.value[t] = level_values[r][k];
            let mut direct = 0.0f64;
            for &lp in &nb.texel_points[t] {
                direct += nb.seam_term(lp, &at);
            }
            for c in 0..3 {
                let d = nb.log_diff(&at, t, c);
                direct += nb.ls2 * d * d;
            }
            debug_assert_eq!(j.to_bits(), direct.to_bits(), "texel {t}, level {k}");
        }
        // Ties to the current index, then to the lower level.
        let mut best_k = (cost[usize::from(idx[t])], usize::from(idx[t]));
        for (k, &j) in cost.iter().enumerate().take(levels) {
            if j < best_k.0 {
                best_k = (j, k);
            }
        }
        idx[t] = best_k.1 as u8;
        dec.bits[t] = level_bits[r][best_k.1];
        dec.value[t] = level_values[r][best_k.1];
    }
    let e = b.endpoints(u);
    let Some(cand) = Bc6hBlock::from_endpoints(b.mode, b.partition, &e, &idx, u, FitPolicy::Error)
        .ok()
        .and_then(|block| Candidate::new(nb, block, Some(best), std::mem::take(spare)))
    else {
        return false;
    };
    if cand.score < best.score {
        *spare = std::mem::replace(best, cand).terms;
        return true;
    }
    *spare = cand.terms;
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
    let mut best = Candidate::new(nb, start, None, Terms::default())?;
    let mut spare = Terms::default();
    let u = Signedness::Unsigned;
    for _ in 0..POLISH_PASSES {
        let mut improved = false;
        improved |= index_pass(nb, &mut best, &mut spare);
        // The endpoint steps keep the indices, so the texel weights too.
        let tw = best.block.texel_weights();
        let precision = best.block.mode.precision();
        for r in 0..best.block.mode.regions() {
            for end in 0..2 {
                for c in 0..3 {
                    for step in [-1, 1] {
                        let b = best.block;
                        let mut e = b.endpoints(u);
                        e[r][end][c] += step;
                        let Ok(block) = Bc6hBlock::from_endpoints(
                            b.mode,
                            b.partition,
                            &e,
                            &b.indices,
                            u,
                            FitPolicy::Error,
                        ) else {
                            continue;
                        };
                        // Packed only when it wins: a block that does not pack is skipped
                        // either way.
                        // Built with `FitPolicy::Error`, the block holds `e` exactly (and the
                        // indices kept their anchors' top bits clear, so nothing was swapped):
                        // only channel `c` of region `r`'s texels decodes differently.
                        let mut dec = best.dec;
                        let [ua, ub] = e[r].map(|end| unquantize(end[c], precision, u));
                        for t in (0..16).filter(|&t| usize::from(tw[t].region) == r) {
                            let w = i32::from(tw[t].weight);
                            let h = finish_unquantize(interpolate(ua, ub, w), u);
                            dec.bits[t][c] = h;
                            dec.value[t][c] = half_to_f32(h);
                        }
                        debug_assert_eq!(dec.bits, Decoded::of(&block).bits);
                        let cand = Candidate::scored_as(
                            nb,
                            block,
                            [0; 16],
                            dec,
                            Some(&best),
                            std::mem::take(&mut spare),
                        );
                        if cand.score < best.score
                            && let Ok(bytes) = cand.block.pack()
                        {
                            let cand = Candidate { bytes, ..cand };
                            spare = std::mem::replace(&mut best, cand).terms;
                            improved = true;
                        } else {
                            spare = cand.terms;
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
