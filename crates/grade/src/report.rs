//! How far a LUT through the runtime model is from the graded images, in 8-bit codes.
//!
//! Per pair: every pixel of the source goes through [`Lut::apply_srgb8`] and is compared with
//! the graded target, channel by channel:
//!
//! ```text
//! mean_codes   mean over pixels and channels of |out - target|
//! max_codes    max over pixels and channels of |out - target|
//! off_by_more_than_one   share of pixels where some channel is off by 2 codes or more
//! exact        share of pixels equal in all three channels
//! ```

use crate::image::Rgb8Image;
use crate::model::Lut;

/// Errors of one LUT on one pair.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct CodeError {
    /// Mean absolute error per channel, in 8-bit codes.
    pub mean_codes: f64,
    /// Largest absolute error of any channel, in codes.
    pub max_codes: u8,
    /// Share of pixels with some channel off by more than one code.
    pub off_by_more_than_one: f64,
    /// Share of pixels reproduced exactly.
    pub exact: f64,
}

/// The errors of `lut` on `source` against `target` (same size; the caller checked).
pub fn code_error(lut: &Lut, source: &Rgb8Image, target: &Rgb8Image) -> CodeError {
    let mut sum = 0u64;
    let mut max = 0u8;
    let mut over = 0u64;
    let mut exact = 0u64;
    let mut count = 0u64;
    for (s, t) in source.pixels().zip(target.pixels()) {
        let o = lut.apply_srgb8(s);
        let d = [0, 1, 2].map(|c| o[c].abs_diff(t[c]));
        sum += d.iter().map(|&v| u64::from(v)).sum::<u64>();
        let m = d.into_iter().max().unwrap_or(0);
        max = max.max(m);
        over += u64::from(m > 1);
        exact += u64::from(m == 0);
        count += 1;
    }
    let n = count.max(1) as f64;
    CodeError {
        mean_codes: sum as f64 / (3.0 * n),
        max_codes: max,
        off_by_more_than_one: over as f64 / n,
        exact: exact as f64 / n,
    }
}
