//! What a re-stitch reports, and the error measures it reports: seam error (as `stitch`
//! measures it), RMSLE (`bcn::stats::rmsle`) and the summed log error the RMSLE bound counts.

use crate::system::{PageState, SeamBlock, State};

/// What [`crate::restitch_bc6h`] did. Seam errors are RMS over stitching points and channels of the
/// two sides' bilinear difference, divided by the mean absolute value of the footprint texels
/// of the source (the definition of [`stitch::StitchStats::error_before`]), all with the same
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
    /// The objective `J` (crate docs) with the plain blocks.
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
    /// [`RestitchSettings::max_rmsle_rise`](crate::RestitchSettings::max_rmsle_rise) (counted
    /// in neither `blocks_changed` nor `blocks_reencoded`).
    pub blocks_reverted: usize,
    /// Why the continuous solve was skipped, when it failed (a factorization that found the
    /// system not positive definite, or a non-finite step): the refinement then starts from
    /// the encoder's blocks, and the result is still never worse than plain compression.
    /// `None` when the solve ran.
    pub continuous_fallback: Option<String>,
    /// Which start the kept blocks were refined from.
    pub start: Start,
    /// The objective `J` the other start's refinement reached, when both were refined (crate
    /// docs, "Two starts"); `None` when one start was refined.
    pub objective_other_start: Option<f64>,
    /// Wall time of the whole call, seconds.
    pub seconds: f64,
}

/// Where the block refinement that gave the kept blocks started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Start {
    /// The encoder's blocks: the continuous solve failed or was not needed (no seam blocks), or
    /// its solution spent more than the RMSLE budget or its refinement ended above plain
    /// compression, and refining from the encoder's blocks gave the lower objective.
    #[default]
    Encoder,
    /// The quantized continuous solution.
    Continuous,
}

impl Start {
    /// The name in the stats (`"encoder"`, `"continuous"`).
    pub const fn name(self) -> &'static str {
        match self {
            Start::Encoder => "encoder",
            Start::Continuous => "continuous",
        }
    }
}

/// The RMSLE of the current decode against the source over all texels of all pages.
pub(crate) fn rmsle_all(st: &[PageState]) -> f64 {
    let mut sum = 0.0f64;
    let mut n = 0usize;
    for p in st {
        sum += p.rmsle().powi(2) * p.src.len() as f64;
        n += p.src.len();
    }
    (sum / n.max(1) as f64).sqrt()
}

/// The seam error of [`RestitchStats`]: RMS over points and channels of the two sides'
/// bilinear difference over the normalization, of the source (`use_src`) or the current decode.
pub(crate) fn seam_rms(st: &State, use_src: bool) -> f64 {
    let points = st.points;
    if points.is_empty() {
        return 0.0;
    }
    let mut s = 0.0f64;
    for p in points {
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
    (s / (points.len() * 3) as f64).sqrt() / st.norm
}

/// `sum (ln(1 + dec) - ln(1 + src))^2` over the block's texels and channels, as decoded now.
pub(crate) fn block_log_error(state: &State, sb: &SeamBlock) -> f64 {
    let p = &state.pages[sb.page];
    let mut e = 0.0f64;
    for t in 0..16 {
        let (x, y) = (sb.bx * 4 + t % 4, sb.by * 4 + t / 4);
        if x < p.width && y < p.height {
            p.add_log_error(y * p.width + x, &mut e);
        }
    }
    e
}

/// `sum (ln(1 + dec) - ln(1 + src))^2` over all texels and channels of `pages` (in f64, texel
/// order).
pub(crate) fn log_error_all(pages: &[PageState]) -> f64 {
    pages
        .iter()
        .map(|p| p.rmsle().powi(2) * 3.0 * p.src.len() as f64)
        .sum()
}
