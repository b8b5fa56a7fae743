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
//! mean_de2000, max_de2000   CIEDE2000 colour difference of the two colours read as sRGB
//!              (D65, CIELAB with the D65 white), the perceptual measure graders use
//! ```
//!
//! CIEDE2000 follows Sharma, Wu and Dalal, "The CIEDE2000 Color-Difference Formula:
//! Implementation Notes, Supplementary Test Data, and Mathematical Observations" (2005), with
//! `k_L = k_C = k_H = 1`; the test checks pairs of its published table.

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
    /// Mean CIEDE2000 difference.
    pub mean_de2000: f64,
    /// Largest CIEDE2000 difference.
    pub max_de2000: f64,
}

/// CIELAB (D65 white) of an 8-bit sRGB colour.
pub fn srgb8_to_lab(c: [u8; 3]) -> [f64; 3] {
    let lin = c.map(|v| {
        let v = f64::from(v) / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    });
    // sRGB (BT.709 primaries, D65) to XYZ, then relative to the D65 white.
    let x = (0.4124564 * lin[0] + 0.3575761 * lin[1] + 0.1804375 * lin[2]) / 0.95047;
    let y = 0.2126729 * lin[0] + 0.7151522 * lin[1] + 0.0721750 * lin[2];
    let z = (0.0193339 * lin[0] + 0.1191920 * lin[1] + 0.9503041 * lin[2]) / 1.08883;
    let f = |t: f64| {
        let d = 6.0 / 29.0;
        if t > d * d * d {
            t.cbrt()
        } else {
            t / (3.0 * d * d) + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (f(x), f(y), f(z));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// The CIEDE2000 difference of two CIELAB colours (Sharma et al. 2005, `k_L = k_C = k_H = 1`).
pub fn ciede2000(lab1: [f64; 3], lab2: [f64; 3]) -> f64 {
    use std::f64::consts::PI;
    let [l1, a1, b1] = lab1;
    let [l2, a2, b2] = lab2;
    let c_bar = ((a1 * a1 + b1 * b1).sqrt() + (a2 * a2 + b2 * b2).sqrt()) / 2.0;
    let c7 = c_bar.powi(7);
    let g = 0.5 * (1.0 - (c7 / (c7 + 25f64.powi(7))).sqrt());
    let (a1p, a2p) = ((1.0 + g) * a1, (1.0 + g) * a2);
    let (c1p, c2p) = ((a1p * a1p + b1 * b1).sqrt(), (a2p * a2p + b2 * b2).sqrt());
    let hue = |b: f64, a: f64| {
        if a == 0.0 && b == 0.0 {
            0.0
        } else {
            let h = b.atan2(a);
            if h < 0.0 { h + 2.0 * PI } else { h }
        }
    };
    let (h1p, h2p) = (hue(b1, a1p), hue(b2, a2p));
    let dl = l2 - l1;
    let dc = c2p - c1p;
    let dh = if c1p * c2p == 0.0 {
        0.0
    } else {
        let d = h2p - h1p;
        if d > PI {
            d - 2.0 * PI
        } else if d < -PI {
            d + 2.0 * PI
        } else {
            d
        }
    };
    let d_big_h = 2.0 * (c1p * c2p).sqrt() * (dh / 2.0).sin();
    let l_bar = (l1 + l2) / 2.0;
    let c_bar_p = (c1p + c2p) / 2.0;
    let h_bar = if c1p * c2p == 0.0 {
        h1p + h2p
    } else if (h1p - h2p).abs() <= PI {
        (h1p + h2p) / 2.0
    } else if h1p + h2p < 2.0 * PI {
        (h1p + h2p + 2.0 * PI) / 2.0
    } else {
        (h1p + h2p - 2.0 * PI) / 2.0
    };
    let deg = PI / 180.0;
    let t = 1.0 - 0.17 * (h_bar - 30.0 * deg).cos()
        + 0.24 * (2.0 * h_bar).cos()
        + 0.32 * (3.0 * h_bar + 6.0 * deg).cos()
        - 0.20 * (4.0 * h_bar - 63.0 * deg).cos();
    let d_theta = 30.0 * deg * (-((h_bar / deg - 275.0) / 25.0).powi(2)).exp();
    let c7p = c_bar_p.powi(7);
    let r_c = 2.0 * (c7p / (c7p + 25f64.powi(7))).sqrt();
    let l50 = (l_bar - 50.0).powi(2);
    let s_l = 1.0 + 0.015 * l50 / (20.0 + l50).sqrt();
    let s_c = 1.0 + 0.045 * c_bar_p;
    let s_h = 1.0 + 0.015 * c_bar_p * t;
    let r_t = -(2.0 * d_theta).sin() * r_c;
    let (tl, tc, th) = (dl / s_l, dc / s_c, d_big_h / s_h);
    (tl * tl + tc * tc + th * th + r_t * tc * th).sqrt()
}

/// The errors of `lut` on `source` against `target` (same size; the caller checked).
pub fn code_error(lut: &Lut, source: &Rgb8Image, target: &Rgb8Image) -> CodeError {
    let mut sum = 0u64;
    let mut max = 0u8;
    let mut over = 0u64;
    let mut exact = 0u64;
    let mut count = 0u64;
    let mut de_sum = 0.0f64;
    let mut de_max = 0.0f64;
    for (s, t) in source.pixels().zip(target.pixels()) {
        let o = lut.apply_srgb8(s);
        if o != t {
            let de = ciede2000(srgb8_to_lab(o), srgb8_to_lab(t));
            de_sum += de;
            de_max = de_max.max(de);
        }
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
        mean_de2000: de_sum / n,
        max_de2000: de_max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pairs 1-4, 7, 17 and 18 of Sharma, Wu and Dalal's CIEDE2000 test table (to their four
    /// decimals), and symmetry.
    #[test]
    fn ciede2000_matches_sharmas_table() {
        let pairs = [
            ([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485], 2.0425),
            ([50.0, 3.1571, -77.2803], [50.0, 0.0, -82.7485], 2.8615),
            ([50.0, 2.8361, -74.0200], [50.0, 0.0, -82.7485], 3.4412),
            ([50.0, -1.3802, -84.2814], [50.0, 0.0, -82.7485], 1.0000),
            ([50.0, 0.0, 0.0], [50.0, -1.0, 2.0], 2.3669),
            ([50.0, 2.5, 0.0], [73.0, 25.0, -18.0], 27.1492),
            ([50.0, 2.5, 0.0], [61.0, -5.0, 29.0], 22.8977),
        ];
        for (a, b, want) in pairs {
            let got = ciede2000(a, b);
            assert!((got - want).abs() < 5e-5, "{a:?} {b:?}: {got} != {want}");
            assert!((ciede2000(b, a) - got).abs() < 1e-12);
        }
        // sRGB white is L* = 100, a* = b* = 0; black is 0.
        let w = srgb8_to_lab([255, 255, 255]);
        assert!(
            (w[0] - 100.0).abs() < 1e-3 && w[1].abs() < 1e-3 && w[2].abs() < 1e-3,
            "{w:?}"
        );
        assert_eq!(srgb8_to_lab([0, 0, 0]), [0.0, 0.0, 0.0]);
    }
}
