//! The system the re-stitch works on: the pages as source and current decode, the seam
//! blocks (every block a stitching point's footprint touches) with their unknowns, and the terms
//! of the objective `J` (crate docs, "Definition") that a block's change touches.

use std::collections::BTreeMap;
use std::sync::{Arc, OnceLock};

use bcn::CompressedPage;
use bcn::bc6h::{Bc6hBlock, Signedness, TexelWeight, decode_block, finish_unquantize};
use bcn::encode::HALF_MAX;
use half::f16;

use crate::error::{Error, ErrorKind, Result};

/// A half's value; non-negative finite halves (all that unsigned BC6H decodes to) from a
/// table made once.
pub(crate) fn half_to_f32(h: u16) -> f32 {
    static TABLE: OnceLock<Vec<f32>> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..=0x7BFFu16)
            .map(|h| f16::from_bits(h).to_f32())
            .collect()
    });
    match table.get(usize::from(h)) {
        Some(&v) => v,
        None => f16::from_bits(h).to_f32(),
    }
}

/// The encoder's sanitizing: NaN and negatives to 0, above 65504 to 65504.
pub(crate) fn sanitize(v: f32) -> f32 {
    if v.is_nan() || v < 0.0 {
        0.0
    } else {
        v.min(HALF_MAX)
    }
}

/// The continuous half map: value and slope at a fractional bit pattern `h` in `0..=0x7BFF`.
pub(crate) fn half_value(h: f64) -> (f64, f64) {
    let h = h.clamp(0.0, 31743.0);
    let i = (h.floor() as u16).min(31742);
    let v0 = f64::from(half_to_f32(i));
    let v1 = f64::from(half_to_f32(i + 1));
    (v0 + (h - f64::from(i)) * (v1 - v0), v1 - v0)
}

/// Fractional half bits of a texel blending `a, b` with weight `w` (the mean of the floors).
pub(crate) fn texel_bits(a: f64, b: f64, w: f64) -> f64 {
    (((64.0 - w) * a + w * b + 32.0) / 64.0 - 0.5) * (31.0 / 64.0) - 0.5
}

pub(crate) const DH_DU: f64 = 31.0 / 64.0;

/// One seam block: where it is, the encoder's block and the current one.
#[derive(Clone)]
pub(crate) struct SeamBlock {
    pub(crate) page: usize,
    pub(crate) bx: usize,
    pub(crate) by: usize,
    pub(crate) original: Bc6hBlock,
    pub(crate) original_bytes: [u8; 16],
    pub(crate) current: Bc6hBlock,
    pub(crate) current_bytes: [u8; 16],
    pub(crate) weights: [TexelWeight; 16],
    /// `ln(1 + v)` of the encoder's endpoints as decoded values, `[region][end][channel]`: what
    /// [`endpoint_term`] and the continuous solve's endpoint rows compare with.
    pub(crate) original_logs: [[[f64; 3]; 2]; 2],
    /// Points whose footprints touch this block.
    pub(crate) points: Vec<usize>,
    /// First unknown; the block has `2 * regions` per channel.
    pub(crate) first: usize,
    pub(crate) regions: usize,
    pub(crate) reencoded: bool,
    /// Whether the quantized solution needed range or delta clamping.
    pub(crate) clamped: bool,
}

/// Everything the local objective reads.
pub(crate) struct State<'a> {
    pub(crate) pages: Vec<PageState>,
    pub(crate) points: &'a [stitch::StitchPoint],
    pub(crate) norm: f64,
    pub(crate) le2: f64,
    pub(crate) ls2: f64,
}

#[derive(Clone)]
pub(crate) struct PageState {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) bw: usize,
    /// The sanitized source, shared by the copies of a second start (it never changes).
    pub(crate) src: Arc<Vec<[f32; 3]>>,
    /// The current decode, as values and as half bits (whose `ln(1 + v)` is a table lookup,
    /// [`ln_1p_half`]; the source's logs are not kept, at 24 bytes a texel they would cost more
    /// memory than the page's source and decode together).
    pub(crate) dec: Vec<[f32; 3]>,
    pub(crate) dec_bits: Vec<[u16; 3]>,
}

impl PageState {
    /// Takes `page`'s decode as the current one.
    pub(crate) fn set_decode(&mut self, page: &CompressedPage) -> Result<()> {
        page.validate()?;
        self.dec_bits = bcn::bc6h::decode_image(
            &page.blocks,
            page.width as usize,
            page.height as usize,
            Signedness::Unsigned,
        )?;
        self.dec = self.dec_bits.iter().map(|t| t.map(half_to_f32)).collect();
        Ok(())
    }

    /// `sum (ln(1 + dec) - ln(1 + src))^2` of texel `i` over its channels, added to `sum` in
    /// channel order.
    pub(crate) fn add_log_error(&self, i: usize, sum: &mut f64) {
        for c in 0..3 {
            let d = ln_1p_half(self.dec_bits[i][c]) - f64::from(self.src[i][c]).ln_1p();
            *sum += d * d;
        }
    }

    /// The page's RMSLE as `bcn::stats::rmsle(dec, src)` computes it (the same sums in texel
    /// order; the decode's logs from the table).
    pub(crate) fn rmsle(&self) -> f64 {
        let n = self.src.len();
        if n == 0 {
            return 0.0;
        }
        let mut sum = 0.0f64;
        for i in 0..n {
            self.add_log_error(i, &mut sum);
        }
        (sum / (3 * n) as f64).sqrt()
    }
}

impl State<'_> {
    pub(crate) fn sample(&self, page: usize, fp: &stitch::Footprint) -> [f64; 3] {
        let d = &self.pages[page].dec;
        let mut s = [0.0f64; 3];
        for &(t, w) in fp {
            for (c, sc) in s.iter_mut().enumerate() {
                *sc += w * f64::from(d[t as usize][c]);
            }
        }
        s
    }

    pub(crate) fn seam_term(&self, p: usize) -> f64 {
        let pt = &self.points[p];
        let a = self.sample(pt.page_a, &pt.a);
        let b = self.sample(pt.page_b, &pt.b);
        (0..3).map(|c| ((a[c] - b[c]) / self.norm).powi(2)).sum()
    }

    pub(crate) fn write_block(&mut self, page: usize, bx: usize, by: usize, bytes: &[u8; 16]) {
        let p = &mut self.pages[page];
        let texels = decode_block(bytes, Signedness::Unsigned);
        for (t, texel) in texels.iter().enumerate() {
            let (x, y) = (bx * 4 + t % 4, by * 4 + t / 4);
            if x < p.width && y < p.height {
                p.dec[y * p.width + x] = texel.map(half_to_f32);
                p.dec_bits[y * p.width + x] = *texel;
            }
        }
    }

    /// The terms of `J` that depend on block `sb` when it holds `block` (already written).
    pub(crate) fn local(&self, sb: &SeamBlock, block: &Bc6hBlock) -> f64 {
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
                    let d = ln_1p_half(p.dec_bits[i][c]) - f64::from(p.src[i][c]).ln_1p();
                    j += self.ls2 * d * d;
                }
            }
        }
        j
    }
}

/// `ln(1 + v)` of the block's endpoints as decoded values, `[region][end][channel]`.
fn endpoint_logs(block: &Bc6hBlock) -> [[[f64; 3]; 2]; 2] {
    let u = block.unquantized_endpoints(Signedness::Unsigned);
    u.map(|r| r.map(|e| e.map(|v| ln_1p_half(finish_unquantize(v, Signedness::Unsigned)))))
}

/// `ln(1 + v)` of a decoded half (bits), from the table of every finite half; the same value
/// as `f64::from(half_to_f32(h)).ln_1p()`.
pub(crate) fn ln_1p_half(h: u16) -> f64 {
    match bcn::encode::ln_1p_of_halves().get(usize::from(h)) {
        Some(&l) => l,
        None => f64::from(half_to_f32(h)).ln_1p(),
    }
}

/// `sum (ln(1 + v_e) - ln(1 + v_e^enc))^2` over the block's endpoints, each endpoint against the
/// nearest of the encoder's (the anchor rule may swap a region's endpoints when indices change,
/// and a re-encoded block's endpoints have no slot correspondence at all).
pub(crate) fn endpoint_term(block: &Bc6hBlock, sb: &SeamBlock) -> f64 {
    let logs = endpoint_logs(block);
    let o = &sb.original_logs;
    let dist = |a: &[f64; 3], b: &[f64; 3]| -> f64 { (0..3).map(|c| (a[c] - b[c]).powi(2)).sum() };
    logs.iter()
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

/// The pages as the re-stitch reads them: each page's source (sanitized as the encoder does)
/// and its current decode. Checks that pages, sources and seams match, one of each per atlas
/// page.
pub(crate) fn page_states(
    pages: &[CompressedPage],
    source: &[stitch::PageMap],
    seams: &stitch::Seams,
) -> Result<Vec<PageState>> {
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
        let mut state = PageState {
            width: pg.width as usize,
            height: pg.height as usize,
            bw: pg.blocks_wide(),
            src: Arc::new(srcv),
            dec: Vec::new(),
            dec_bits: Vec::new(),
        };
        state.set_decode(pg)?;
        states.push(state);
    }
    Ok(states)
}

/// The encoder's start for a second refinement: a copy of `state` with the encoder's seam
/// blocks (`encoder_blocks`, as they were before the continuous solve) written back. Only seam
/// blocks ever change, so this restores the encoder's pages.
pub(crate) fn encoder_start<'a>(
    state: &State<'a>,
    encoder_blocks: &[SeamBlock],
) -> (State<'a>, Vec<SeamBlock>) {
    let mut alt = State {
        pages: state.pages.clone(),
        ..*state
    };
    for sb in encoder_blocks {
        alt.write_block(sb.page, sb.bx, sb.by, &sb.original_bytes);
    }
    (alt, encoder_blocks.to_vec())
}

/// The seam errors' normalization, `stitch::seam_norm` of the sanitized sources (the mean
/// absolute value over footprint texels, `1` where that is zero).
pub(crate) fn seam_norm(points: &[stitch::StitchPoint], states: &[PageState]) -> f64 {
    stitch::seam_norm_with(points, |page, t| {
        states
            .get(page)
            .and_then(|s| s.src.get(t as usize))
            .map_or(&[][..], |v| &v[..])
    })
}

/// The seam blocks in first-touch order of the points (deterministic): the map from
/// `(page, block index)` to seam block, the blocks, and the unknowns per channel.
pub(crate) fn seam_blocks(
    state: &State,
    pages: &[CompressedPage],
) -> (BTreeMap<(usize, usize), usize>, Vec<SeamBlock>, usize) {
    let mut ids: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let mut blocks: Vec<SeamBlock> = Vec::new();
    let mut unknowns = 0usize;
    for (pi, p) in state.points.iter().enumerate() {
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
                            original_logs: endpoint_logs(&block),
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
    (ids, blocks, unknowns)
}

/// The objective `J` of the pages as they are: every seam term once, plus each block's endpoint
/// and source terms.
pub(crate) fn objective(st: &State, blocks: &[SeamBlock]) -> f64 {
    let mut j: f64 = (0..st.points.len()).map(|p| st.seam_term(p)).sum();
    for sb in blocks {
        j += st.local(sb, &sb.current) - sb.points.iter().map(|&p| st.seam_term(p)).sum::<f64>();
    }
    j
}
