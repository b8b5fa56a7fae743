//! Sample reuse across texels: a page's bake filtered within its charts, each texel averaged
//! with those neighbours whose difference its noise explains.
//!
//! A texel's neighbours in a chart see almost the same light, so their samples are evidence
//! about it too; where they do not (a shadow edge, a corner), the difference is far above what
//! the two texels' noise explains. Each valid texel `i` with `E_N` luminance `x_i` and the
//! variance `v_i` of that estimate (the batch-means variance of its rounds, divided by their
//! number: what adaptive sampling measures; within a texel's only round, that of its batches
//! of 4 samples) takes the weighted mean of the valid texels `j` of
//! its chart in the `(2r + 1)^2` window about it, with the non-local-means weight of a
//! one-texel patch (Rousselle, Knaus, Zwicker 2012, "Adaptive rendering with non-local means
//! filtering", eq. 7):
//!
//! ```text
//! d2_ij = ( (x_i - x_j)^2 - (v_i + min(v_i, v_j)) ) / ( eps + k^2 (v_i + v_j) )
//! w_ij  = exp(-max(d2_ij, 0)),       w_ii = 1
//! y_i   = sum_j w_ij x_j / sum_j w_ij          (every channel, the same weights)
//! ```
//!
//! `(x_i - x_j)^2` has expectation `(mu_i - mu_j)^2 + v_i + v_j` for independent estimates; the
//! subtraction takes the noise out (the `min` is the paper's guard against an under-estimated
//! `v_j`), so a neighbour with the same mean gets a weight near 1 and, for equal variances,
//! one whose difference is `m` times its standard deviation `sqrt(v_i + v_j)` gets
//! `exp(-(m^2 - 1) / k^2)`: with the default `k = 3` a difference of a few sigma is averaged
//! in (0.41 at 3 sigma), a real edge (a sun's shadow: tens of sigma) is not (1e-44 at 30
//! sigma). The variances are first pooled over 3 x 3 texels (see `pooled_variance`). Every
//! channel of the texel takes the
//! same weights (the SH's 27 coefficients, `E_N`, the dominant light's strength, and its
//! direction as the strength-weighted mean), so the linear relations between them hold after
//! the filter as before: the projection's anchor and its light split see consistent inputs.
//!
//! Where it is weakest: at a chart's border the window is one-sided, so a gradient there
//! shifts the mean by up to `r` texels' worth of it (under the noise, by the weight); a texel
//! whose variance estimate is too low (few rounds that happened to agree) rejects its
//! neighbours and keeps its own noise, never the reverse. A texel that saw no light has
//! variance 0 and mixes only with its equals. `eps` keeps a noiseless texel (variance 0 at
//! both ends) from mixing with any neighbour that differs at all.
//!
//! The filter reads only the page's baked values, in texel order: the same bytes on any
//! thread count and tiling, like the bake.

use texel::{PageRaster, UNCOVERED};

use crate::error::{Error, ErrorKind};
use crate::integrator::{IRRADIANCE_FLOATS, LIGHT_FLOATS, SH_FLOATS};

/// How the bake's pages are filtered (`[bake] denoise_radius`, `denoise_k`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DenoiseSettings {
    /// Window half-width `r` in texels; 0 turns the filter off.
    pub radius: u32,
    /// `k`: how many standard deviations of difference still count as "the same light".
    pub k: f32,
}

impl DenoiseSettings {
    /// The default: a 5 x 5 window, `k = 3`. Chosen on the scenes of `crates/bake/CYCLES.md`
    /// (`E_N` against Cycles at 256 and 1024 fixed samples, `cycles_compare curve`):
    ///
    /// | `r`, `k` | sun room | panel room | boxes under a sky |
    /// |---|---|---|---|
    /// | no filter | 4.94%, 2.58% | 2.24%, 1.21% | 0.45%, 0.22% |
    /// | 3, 0.45 (the paper's `k`), unpooled variances | 2.89%, 1.77% | 2.03%, 1.20% | 0.36%, 0.21% |
    /// | 3, 1, unpooled variances | 2.22%, 1.52% | 1.89%, 1.18% | 0.33%, 0.21% |
    /// | 3, 1 | 2.15%, 1.51% | 1.88%, 1.18% | 0.33%, 0.21% |
    /// | 1, 3 | 2.05%, 1.36% | 1.05%, 0.84% | 0.21%, 0.15% |
    /// | **2, 3** | 1.67%, 1.25% | 1.11%, 0.95% | 0.24%, 0.17% |
    /// | 2, 6 | 1.92%, 1.34% | 0.90%, 0.79% | 0.25%, 0.20% |
    /// | 3, 4 | 1.73%, 1.30% | 1.23%, 1.01% | 0.33%, 0.21% |
    ///
    /// (Each row: `cycles_compare curve scripts/cycles/ref sun_room panel_room boxes_sky
    /// --samples 256,1024 --bake 'denoise_radius = R' --bake 'denoise_k = K'`; "unpooled": a
    /// build before `pooled_variance`.) A small `k` rejects neighbours whose difference is
    /// noise; a large one, or a wide window, takes in neighbours that see other light (the panel
    /// room's light changes fast near the panel and the walls' corners).
    pub const DEFAULT: DenoiseSettings = DenoiseSettings { radius: 2, k: 3.0 };
    /// No filter.
    pub const OFF: DenoiseSettings = DenoiseSettings { radius: 0, k: 0.0 };
}

impl DenoiseSettings {
    /// `[bake] denoise_radius` (0 to 16; 0: off) and `denoise_k` (above 0, at most 16) from
    /// the sidecar's `[bake]` table (the other keys are [`crate::BakeSettings`]' and
    /// [`crate::TileSettings`]'), over `base`.
    pub fn from_stage_table(base: Self, table: Option<&toml::Value>) -> Result<Self, Error> {
        let mut s = base;
        let Some(t) = table else {
            return Ok(s);
        };
        if let Some(v) = t.get("denoise_radius") {
            match v.as_integer() {
                Some(i) if (0..=16).contains(&i) => s.radius = i as u32,
                _ => {
                    return Err(Error::new(
                        ErrorKind::InvalidSetting,
                        format!(
                            "[bake] denoise_radius = {v}: expected an integer in 0..=16 (texels; \
                             0 turns the filter off)"
                        ),
                    ));
                }
            }
        }
        if let Some(v) = t.get("denoise_k") {
            match v.as_float().or_else(|| v.as_integer().map(|i| i as f64)) {
                Some(k) if k > 0.0 && k <= 16.0 => s.k = k as f32,
                _ => {
                    return Err(Error::new(
                        ErrorKind::InvalidSetting,
                        format!("[bake] denoise_k = {v}: expected a number in (0, 16]"),
                    ));
                }
            }
        }
        Ok(s)
    }
}

impl Default for DenoiseSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The per-texel layers the filter reads and rewrites, as the page holds them.
pub(crate) struct Layers<'a> {
    pub sh: &'a mut [f32],
    pub irradiance: &'a mut [f32],
    pub light: &'a mut [f32],
    pub valid: &'a [bool],
    /// Variance of each texel's `E_N` luminance estimate (0 for texels not baked).
    pub variance: &'a [f32],
}

/// Filters `layers` of the page of `raster` in place (see the module doc). Returns how many
/// texels took a neighbour's samples (any weight above 1e-3).
pub(crate) fn denoise(raster: &PageRaster, layers: Layers<'_>, settings: &DenoiseSettings) -> u64 {
    let (w, h) = (raster.width as usize, raster.height as usize);
    let n = w * h;
    let r = settings.radius as i64;
    if r == 0
        || raster.chart.len() != n
        || layers.valid.len() != n
        || layers.variance.len() != n
        || layers.sh.len() != n * SH_FLOATS
        || layers.irradiance.len() != n * IRRADIANCE_FLOATS
        || layers.light.len() != n * LIGHT_FLOATS
    {
        return 0;
    }
    let lum = |e: &[f32]| {
        let c = sh::REC709_LUMINANCE;
        (c[0] * e[0] + c[1] * e[1] + c[2] * e[2]) as f64
    };
    let x: Vec<f64> = (0..n)
        .map(|t| lum(&layers.irradiance[t * 3..t * 3 + 3]))
        .collect();
    let variance = pooled_variance(raster, layers.valid, layers.variance);
    let sh = layers.sh.to_vec();
    let irradiance = layers.irradiance.to_vec();
    let light = layers.light.to_vec();
    let k2 = (settings.k as f64).powi(2);
    let mut mixed = 0u64;
    for t in 0..n {
        let chart = raster.chart[t];
        if chart == UNCOVERED || !layers.valid[t] {
            continue;
        }
        let (tx, ty) = ((t % w) as i64, (t / w) as i64);
        let vi = variance[t];
        let mut sum_w = 0.0f64;
        let mut acc_sh = [0.0f64; SH_FLOATS];
        let mut acc_e = [0.0f64; IRRADIANCE_FLOATS];
        let mut acc_s = [0.0f64; 3];
        let mut acc_d = glam::DVec3::ZERO;
        let mut took = false;
        for y in (ty - r).max(0)..=(ty + r).min(h as i64 - 1) {
            for xx in (tx - r).max(0)..=(tx + r).min(w as i64 - 1) {
                let j = y as usize * w + xx as usize;
                if raster.chart[j] != chart || !layers.valid[j] {
                    continue;
                }
                let weight = if j == t {
                    1.0
                } else {
                    let vj = variance[j];
                    let diff = x[t] - x[j];
                    let scale = x[t].abs().max(x[j].abs());
                    let eps = 1e-12 * scale * scale + f64::MIN_POSITIVE;
                    let d2 = (diff * diff - (vi + vi.min(vj))) / (eps + k2 * (vi + vj));
                    (-d2.max(0.0)).exp()
                };
                if weight <= 1e-6 {
                    continue;
                }
                took |= j != t && weight > 1e-3;
                sum_w += weight;
                for (a, v) in acc_sh
                    .iter_mut()
                    .zip(&sh[j * SH_FLOATS..(j + 1) * SH_FLOATS])
                {
                    *a += weight * *v as f64;
                }
                for (a, v) in acc_e
                    .iter_mut()
                    .zip(&irradiance[j * IRRADIANCE_FLOATS..(j + 1) * IRRADIANCE_FLOATS])
                {
                    *a += weight * *v as f64;
                }
                let l = &light[j * LIGHT_FLOATS..(j + 1) * LIGHT_FLOATS];
                for c in 0..3 {
                    acc_s[c] += weight * l[c] as f64;
                }
                let strength = lum(&l[..3]);
                acc_d +=
                    weight * strength * glam::DVec3::new(l[3] as f64, l[4] as f64, l[5] as f64);
            }
        }
        if !(took && sum_w > 0.0 && sum_w.is_finite()) {
            continue;
        }
        mixed += 1;
        let inv = 1.0 / sum_w;
        let finite = |v: f64| {
            let v = (v * inv) as f32;
            if v.is_finite() { v } else { 0.0 }
        };
        for (o, a) in layers.sh[t * SH_FLOATS..(t + 1) * SH_FLOATS]
            .iter_mut()
            .zip(acc_sh)
        {
            *o = finite(a);
        }
        for (o, a) in layers.irradiance[t * IRRADIANCE_FLOATS..(t + 1) * IRRADIANCE_FLOATS]
            .iter_mut()
            .zip(acc_e)
        {
            *o = finite(a);
        }
        let out = &mut layers.light[t * LIGHT_FLOATS..(t + 1) * LIGHT_FLOATS];
        match acc_d.try_normalize() {
            Some(d) if acc_s.iter().any(|&s| s > 0.0) => {
                for c in 0..3 {
                    out[c] = finite(acc_s[c]);
                }
                out[3..].copy_from_slice(&[d.x as f32, d.y as f32, d.z as f32]);
            }
            _ => out.fill(0.0),
        }
    }
    mixed
}

/// Each valid texel's variance estimate averaged over the valid texels of its chart in the
/// 3 x 3 window about it: a few rounds' batch-means variance is itself noisy (with 16 rounds,
/// its relative standard deviation is 35%), and one that happens to be low would make the
/// texel reject neighbours it shares its light with (as in SVGF, Schied et al. 2017, which
/// filters its variance estimate the same way before weighing by it).
fn pooled_variance(raster: &PageRaster, valid: &[bool], variance: &[f32]) -> Vec<f64> {
    let (w, h) = (raster.width as usize, raster.height as usize);
    (0..w * h)
        .map(|t| {
            if !valid[t] {
                return 0.0;
            }
            let (x, y) = (t % w, t / w);
            let (mut sum, mut count) = (0.0f64, 0u32);
            for yy in y.saturating_sub(1)..(y + 2).min(h) {
                for xx in x.saturating_sub(1)..(x + 2).min(w) {
                    let j = yy * w + xx;
                    if valid[j] && raster.chart[j] == raster.chart[t] {
                        sum += variance[j].max(0.0) as f64;
                        count += 1;
                    }
                }
            }
            sum / count.max(1) as f64
        })
        .collect()
}
