//! Where a seam shows: the seam error per stitching point and per texel, for heat maps of a
//! map before and after stitching (and, by `restitch`'s caller, after compression).
//!
//! Definition: with `m` the mean absolute value over the footprint texels and channels of a
//! reference map ([`seam_norm`]; all four footprint entries of both sides, in point order),
//! a stitching point's error is
//!
//! ```text
//! e_p = sqrt( (1 / C) sum_c ((s_a,c - s_b,c) / m)^2 ),    s = sum_i w_i v_i (the bilinear filter)
//! ```
//!
//! so the RMS of `e_p` over the points is the seam error of [`crate::StitchStats`] up to the
//! normalization (the same rows, summed per footprint rather than per unknown; the stats divide
//! by the mean over the unknown texels of the map before stitching). A texel's error is the largest `e_p` of
//! the points whose footprints read it (weight > 0 on either side), 0 for texels no point
//! reads: the largest, because a seam shows where its worst point is, and because it does not
//! depend on how many points a texel is under. Normalizing every map of one layer by the same
//! `m` (the stitched map's) keeps the maps comparable: a texel that reads 0.1 before and 0.01
//! after stitching has a seam ten times fainter.

use crate::solve::{PageMap, StitchPoint};

/// The mean absolute value over the footprint texels and channels of `maps` (every entry of
/// both footprints, in point order), `1` where that is zero or there are no points. This is
/// the normalization of the seam errors of [`point_errors`] and of `restitch`'s stats.
pub fn seam_norm(points: &[StitchPoint], maps: &[PageMap]) -> f64 {
    seam_norm_with(points, |page, t| {
        maps.get(page).map_or(&[][..], |m| {
            let c = m.channels as usize;
            m.data
                .get(t as usize * c..(t as usize + 1) * c)
                .unwrap_or_default()
        })
    })
}

/// [`seam_norm`] of pages held in another form: `texel(page, t)` gives the channels of texel
/// `t` of page `page` (empty when there is none). The sums run in the same order.
pub fn seam_norm_with<'a>(points: &[StitchPoint], texel: impl Fn(usize, u32) -> &'a [f32]) -> f64 {
    let mut abs_sum = 0.0f64;
    let mut n = 0usize;
    for p in points {
        for (page, fp) in [(p.page_a, &p.a), (p.page_b, &p.b)] {
            for &(t, _) in fp {
                for v in texel(page, t) {
                    abs_sum += f64::from(v.abs());
                    n += 1;
                }
            }
        }
    }
    let mean = abs_sum / n.max(1) as f64;
    if mean > 0.0 { mean } else { 1.0 }
}

/// The error `e_p` of each stitching point on `maps` (module docs), relative to `norm`. A point
/// whose page is missing from `maps`, that reads past its map, or that reads a value that is
/// not finite, gets `NaN`.
pub fn point_errors(points: &[StitchPoint], maps: &[PageMap], norm: f64) -> Vec<f64> {
    points
        .iter()
        .map(|p| {
            let (Some(ma), Some(mb)) = (maps.get(p.page_a), maps.get(p.page_b)) else {
                return f64::NAN;
            };
            let channels = ma.channels.min(mb.channels) as usize;
            let filter = |m: &PageMap, fp: &[(u32, f64); 4], c: usize| -> f64 {
                let stride = m.channels as usize;
                fp.iter()
                    .map(|&(t, w)| {
                        let v = m.data.get(t as usize * stride + c).copied();
                        w * f64::from(v.unwrap_or(f32::NAN))
                    })
                    .sum()
            };
            let mut sum = 0.0f64;
            for c in 0..channels {
                let d = (filter(ma, &p.a, c) - filter(mb, &p.b, c)) / norm;
                sum += d * d;
            }
            (sum / channels.max(1) as f64).sqrt()
        })
        .collect()
}

/// Per page of `page_sizes`, the error of each texel (`y * width + x`): the largest of
/// `errors` (one per point, as [`point_errors`] gives) over the points whose footprints read
/// it, 0 where none does. A `NaN` error stays `NaN` on its texels.
pub fn texel_errors(
    points: &[StitchPoint],
    errors: &[f64],
    page_sizes: &[[u32; 2]],
) -> Vec<Vec<f32>> {
    let mut out: Vec<Vec<f32>> = page_sizes
        .iter()
        .map(|s| vec![0.0; s[0] as usize * s[1] as usize])
        .collect();
    for (p, &e) in points.iter().zip(errors) {
        let e = e as f32;
        for (page, fp) in [(p.page_a, &p.a), (p.page_b, &p.b)] {
            let Some(texels) = out.get_mut(page) else {
                continue;
            };
            for &(t, w) in fp {
                if w > 0.0
                    && let Some(v) = texels.get_mut(t as usize)
                {
                    *v = if v.is_nan() || e.is_nan() {
                        f32::NAN
                    } else {
                        v.max(e)
                    };
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two one-texel-wide pages joined by one point at their texel centres: the error is the
    /// closed form `|a - b| / m` with `m` the mean of both sides, on both texels.
    #[test]
    fn one_point_matches_closed_form() {
        let map = |v: f32| PageMap {
            width: 1,
            height: 1,
            channels: 1,
            data: vec![v],
        };
        let maps = [map(1.0), map(3.0)];
        let fp = [(0u32, 1.0f64), (0, 0.0), (0, 0.0), (0, 0.0)];
        let points = [StitchPoint {
            page_a: 0,
            a: fp,
            page_b: 1,
            b: fp,
        }];
        let norm = seam_norm(&points, &maps);
        // Both footprints list texel 0 four times: the mean is (4 * 1 + 4 * 3) / 8 = 2.
        assert_eq!(norm, 2.0);
        let e = point_errors(&points, &maps, norm);
        assert_eq!(e, vec![1.0]);
        let t = texel_errors(&points, &e, &[[1, 1], [1, 1]]);
        assert_eq!(t, vec![vec![1.0], vec![1.0]]);
        // A texel no point reads with weight > 0 stays 0.
        let t = texel_errors(&points, &e, &[[2, 1], [1, 1]]);
        assert_eq!(t[0], vec![1.0, 0.0]);
        // A point that reads a NaN: NaN on its texels, whatever the other points say.
        let nan = [map(f32::NAN), map(3.0)];
        let e = point_errors(&points, &nan, norm);
        assert!(e[0].is_nan());
        let both = [points[0].clone(), points[0].clone()];
        let t = texel_errors(&both, &[0.5, e[0]], &[[1, 1], [1, 1]]);
        assert!(t[0][0].is_nan() && t[1][0].is_nan());
    }
}
