//! The sky: constant radiance or a lat-long (equirectangular) radiance map, and its importance
//! sampler.
//!
//! # Mapping
//!
//! ```text
//! theta = acos(d.y)                    polar angle from +Y (up), in [0, pi]
//! phi   = atan2(d.z, d.x) - rotation   azimuth from +X towards +Z
//! u     = 0.5 + phi / (2 pi)  (mod 1)  so u = 0 (left column) is -X and u = 0.5 is +X
//! v     = theta / pi                   row 0 is the top (+Y), the last row the bottom (-Y)
//! ```
//!
//! This is the common equirectangular convention (u along the azimuth, v = 0 at the zenith).
//! `rotation_degrees` turns the map about +Y: a feature at azimuth `phi` in the image appears at
//! world azimuth `phi + rotation`. The radiance of a direction is the texel it falls in times
//! `intensity` (piecewise constant, so it matches the sampling density exactly).
//!
//! # Importance sampling
//!
//! Texel `(i, j)` is chosen with probability proportional to `luminance * sin(theta_j)` (its
//! solid angle), by a marginal CDF over rows and a conditional CDF per row; the direction is
//! uniform in `(u, v)` inside it. Its density per unit solid angle is
//!
//! ```text
//! pdf(d) = p(i, j) * W * H / (2 pi^2 sin(theta))
//! ```
//!
//! Why this representation? The piecewise-constant 2D distribution is exact for the
//! piecewise-constant radiance, inverts in closed form (the tests round-trip it), and costs two
//! binary searches. A constant sky is sampled uniformly over the sphere.
//!
//! Reference: Pharr, Jakob, Humphreys, *Physically Based Rendering*, 4th ed., 12.5 (image
//! infinite lights) and A.5 (piecewise-constant 2D distributions).

use std::f32::consts::{PI, TAU};

use glam::{Vec2, Vec3};

use crate::error::{Error, ErrorKind};
use crate::sampling::{ONE_MINUS_EPSILON, sample_cdf};

/// Largest accepted sky map side.
pub const MAX_SKY_SIDE: u32 = 16384;

/// Radiance arriving from infinitely far away, where a ray escapes the scene.
///
/// Serialized (serde) with the map's texels as little-endian bytes (`scene::bulk`): the `sky`
/// artifact of the import job.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Sky {
    /// The same linear RGB radiance from every direction (black: no sky).
    Constant([f32; 3]),
    /// A lat-long radiance map (see the module docs for the mapping).
    LatLong {
        /// Width in texels (azimuth).
        width: u32,
        /// Height in texels (polar angle).
        height: u32,
        /// Row-major linear RGB radiance, row 0 at the top (+Y).
        #[serde(with = "scene::bulk")]
        texels: Vec<[f32; 3]>,
        /// Turn about +Y, degrees.
        rotation_degrees: f32,
        /// Factor on every texel.
        intensity: f32,
    },
}

impl Default for Sky {
    fn default() -> Self {
        Sky::Constant([0.0; 3])
    }
}

impl Sky {
    /// The sky of the sidecar's `[sky]` table:
    /// - `radiance = [r, g, b]`: a constant sky (linear RGB radiance), or
    /// - `exr = "file.exr"`: a lat-long map, loaded by `load_exr` (the CLI resolves the path);
    /// - `intensity` (default 1): factor on either; `rotation_degrees` (default 0): for the map.
    ///
    /// No table, or a table with neither key, is a black sky (no sky light: interiors, or levels
    /// lit by their sun and lights only).
    pub fn from_stage_table(
        table: Option<&toml::Value>,
        load_exr: impl FnOnce(&str) -> Result<(u32, u32, Vec<[f32; 3]>), String>,
    ) -> Result<Sky, Error> {
        let Some(value) = table else {
            return Ok(Sky::default());
        };
        let t = value.as_table().ok_or_else(|| {
            Error::new(
                ErrorKind::InvalidSky,
                "[sky] must be a table: radiance = [r, g, b] or exr = \"file.exr\"",
            )
        })?;
        let number = |key: &str, default: f32| -> Result<f32, Error> {
            match t.get(key) {
                None => Ok(default),
                Some(v) => v
                    .as_float()
                    .or_else(|| v.as_integer().map(|i| i as f64))
                    .map(|f| f as f32)
                    .filter(|f| f.is_finite())
                    .ok_or_else(|| {
                        Error::new(
                            ErrorKind::InvalidSky,
                            format!("[sky] {key} = {v}: expected a finite number"),
                        )
                    }),
            }
        };
        for key in t.keys() {
            if !["radiance", "exr", "intensity", "rotation_degrees"].contains(&key.as_str()) {
                return Err(Error::new(
                    ErrorKind::InvalidSky,
                    format!(
                        "[sky] has an unknown key {key:?}; known: radiance, exr, intensity, \
                         rotation_degrees"
                    ),
                ));
            }
        }
        let intensity = number("intensity", 1.0)?;
        if intensity < 0.0 {
            return Err(Error::new(
                ErrorKind::InvalidSky,
                format!("[sky] intensity = {intensity} must be >= 0"),
            ));
        }
        let rotation_degrees = number("rotation_degrees", 0.0)?;
        match (t.get("radiance"), t.get("exr")) {
            (Some(_), Some(_)) => Err(Error::new(
                ErrorKind::InvalidSky,
                "[sky] sets both radiance and exr: keep one",
            )),
            (Some(r), None) => {
                let rgb: Option<Vec<f32>> = r.as_array().and_then(|a| {
                    a.iter()
                        .map(|v| {
                            v.as_float()
                                .or_else(|| v.as_integer().map(|i| i as f64))
                                .map(|f| f as f32)
                        })
                        .collect()
                });
                match rgb.as_deref() {
                    Some(&[r, g, b]) if [r, g, b].iter().all(|c| c.is_finite() && *c >= 0.0) => {
                        Ok(Sky::Constant([r, g, b].map(|c| c * intensity)))
                    }
                    _ => Err(Error::new(
                        ErrorKind::InvalidSky,
                        format!(
                            "[sky] radiance = {r}: expected three finite non-negative numbers \
                             [r, g, b]"
                        ),
                    )),
                }
            }
            (None, Some(file)) => {
                let name = file.as_str().ok_or_else(|| {
                    Error::new(
                        ErrorKind::InvalidSky,
                        format!("[sky] exr = {file}: expected a file name string"),
                    )
                })?;
                let (width, height, texels) = load_exr(name).map_err(|e| {
                    Error::new(
                        ErrorKind::SkyLoad,
                        format!("[sky] exr = {name:?} could not be loaded: {e}"),
                    )
                })?;
                let sky = Sky::LatLong {
                    width,
                    height,
                    texels,
                    rotation_degrees,
                    intensity,
                };
                sky.validate()
                    .map_err(|e| Error::new(e.kind(), format!("[sky] exr = {name:?}: {e}")))?;
                Ok(sky)
            }
            (None, None) => Ok(Sky::default()),
        }
    }

    /// Checks sizes, finiteness and non-negativity.
    pub fn validate(&self) -> Result<(), Error> {
        let bad_rgb = |c: &[f32; 3]| !c.iter().all(|v| v.is_finite() && *v >= 0.0);
        match self {
            Sky::Constant(c) => {
                if bad_rgb(c) {
                    return Err(Error::new(
                        ErrorKind::InvalidSky,
                        format!("sky radiance {c:?} must be finite and >= 0"),
                    ));
                }
            }
            Sky::LatLong {
                width,
                height,
                texels,
                rotation_degrees,
                intensity,
            } => {
                if *width == 0 || *height == 0 || *width > MAX_SKY_SIDE || *height > MAX_SKY_SIDE {
                    return Err(Error::new(
                        ErrorKind::InvalidSky,
                        format!("sky map is {width}x{height}; sides must be in 1..={MAX_SKY_SIDE}"),
                    ));
                }
                if texels.len() != *width as usize * *height as usize {
                    return Err(Error::new(
                        ErrorKind::InvalidSky,
                        format!("sky map of {width}x{height} has {} texels", texels.len()),
                    ));
                }
                if let Some(i) = texels.iter().position(bad_rgb) {
                    return Err(Error::new(
                        ErrorKind::InvalidSky,
                        format!(
                            "sky texel ({}, {}) = {:?} must be finite and >= 0",
                            i as u32 % width,
                            i as u32 / width,
                            texels[i]
                        ),
                    ));
                }
                if !(rotation_degrees.is_finite() && intensity.is_finite() && *intensity >= 0.0) {
                    return Err(Error::new(
                        ErrorKind::InvalidSky,
                        format!(
                            "sky rotation {rotation_degrees} and intensity {intensity} must be \
                             finite (intensity >= 0)"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The sky prepared for lookups and importance sampling.
#[derive(Debug, Clone)]
pub struct SkySampler {
    kind: SamplerKind,
}

#[derive(Debug, Clone)]
enum SamplerKind {
    Constant([f32; 3]),
    Map {
        width: u32,
        height: u32,
        /// Radiance times intensity.
        texels: Vec<[f32; 3]>,
        rotation: f32,
        /// `height + 1` entries.
        marginal: Vec<f64>,
        /// `height` rows of `width + 1` entries.
        conditional: Vec<f64>,
    },
}

impl SkySampler {
    /// Validates `sky` and builds its CDFs.
    pub fn new(sky: &Sky) -> Result<Self, Error> {
        sky.validate()?;
        let kind = match sky {
            Sky::Constant(c) => SamplerKind::Constant(*c),
            Sky::LatLong {
                width,
                height,
                texels,
                rotation_degrees,
                intensity,
            } => {
                let (w, h) = (*width as usize, *height as usize);
                let texels: Vec<[f32; 3]> =
                    texels.iter().map(|t| t.map(|c| c * intensity)).collect();
                let mut conditional = Vec::with_capacity(h * (w + 1));
                let mut row_sums = Vec::with_capacity(h);
                for j in 0..h {
                    let sin = ((j as f64 + 0.5) / h as f64 * std::f64::consts::PI).sin();
                    let start = conditional.len();
                    let mut acc = 0.0f64;
                    conditional.push(0.0);
                    for i in 0..w {
                        acc += sh::luminance(texels[j * w + i]).max(0.0) as f64 * sin;
                        conditional.push(acc);
                    }
                    normalize_cdf(&mut conditional[start..]);
                    row_sums.push(acc);
                }
                let mut marginal = Vec::with_capacity(h + 1);
                let mut acc = 0.0;
                marginal.push(0.0);
                for s in &row_sums {
                    acc += s;
                    marginal.push(acc);
                }
                normalize_cdf(&mut marginal);
                SamplerKind::Map {
                    width: *width,
                    height: *height,
                    texels,
                    rotation: rotation_degrees.to_radians(),
                    marginal,
                    conditional,
                }
            }
        };
        Ok(SkySampler { kind })
    }

    /// Whether the sky emits nothing (no sky rays need be counted).
    pub fn is_black(&self) -> bool {
        match &self.kind {
            SamplerKind::Constant(c) => c.iter().all(|&v| v == 0.0),
            SamplerKind::Map { marginal, .. } => marginal[marginal.len() - 1] == 0.0,
        }
    }

    /// Whether next-event estimation of the sky is worth it: a map with light in it. (A constant
    /// sky is found by cosine-sampled bounce rays just as well as by uniform sphere samples.)
    pub fn importance_sampled(&self) -> bool {
        matches!(self.kind, SamplerKind::Map { .. }) && !self.is_black()
    }

    /// The map coordinates `(u, v)` of a unit direction.
    pub fn direction_to_uv(&self, d: Vec3) -> Vec2 {
        let rotation = match &self.kind {
            SamplerKind::Map { rotation, .. } => *rotation,
            SamplerKind::Constant(_) => 0.0,
        };
        let theta = d.y.clamp(-1.0, 1.0).acos();
        let phi = d.z.atan2(d.x) - rotation;
        let u = 0.5 + phi / TAU;
        let u = u - u.floor();
        Vec2::new(
            u.min(ONE_MINUS_EPSILON),
            (theta / PI).min(ONE_MINUS_EPSILON),
        )
    }

    /// The unit direction of map coordinates `(u, v)`.
    pub fn uv_to_direction(&self, uv: Vec2) -> Vec3 {
        let rotation = match &self.kind {
            SamplerKind::Map { rotation, .. } => *rotation,
            SamplerKind::Constant(_) => 0.0,
        };
        let theta = uv.y * PI;
        let phi = (uv.x - 0.5) * TAU + rotation;
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        Vec3::new(st * cp, ct, st * sp)
    }

    /// Radiance arriving from unit direction `d` (travelling along `-d`).
    pub fn radiance(&self, d: Vec3) -> [f32; 3] {
        match &self.kind {
            SamplerKind::Constant(c) => *c,
            SamplerKind::Map {
                width,
                height,
                texels,
                ..
            } => {
                let uv = self.direction_to_uv(d);
                let i = ((uv.x * *width as f32) as u32).min(width - 1);
                let j = ((uv.y * *height as f32) as u32).min(height - 1);
                texels[(j * width + i) as usize]
            }
        }
    }

    /// A direction sampled by the importance distribution, from `u` in `[0, 1)^2`. A constant
    /// sky samples the sphere uniformly. `None` for a black map.
    pub fn sample(&self, u: Vec2) -> Option<Vec3> {
        match &self.kind {
            SamplerKind::Constant(_) => {
                let z = 1.0 - 2.0 * u.x;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let (s, c) = (TAU * u.y).sin_cos();
                Some(Vec3::new(r * c, r * s, z))
            }
            SamplerKind::Map {
                width,
                height,
                marginal,
                conditional,
                ..
            } => {
                if self.is_black() {
                    return None;
                }
                let (w, h) = (*width as usize, *height as usize);
                let (j, fv) = sample_cdf(marginal, u.y as f64);
                let row = &conditional[j * (w + 1)..(j + 1) * (w + 1)];
                let (i, fu) = sample_cdf(row, u.x as f64);
                let uv = Vec2::new(
                    ((i as f64 + fu) / w as f64) as f32,
                    ((j as f64 + fv) / h as f64) as f32,
                );
                Some(self.uv_to_direction(uv))
            }
        }
    }

    /// Density of [`SkySampler::sample`] per unit solid angle at unit direction `d`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        match &self.kind {
            SamplerKind::Constant(_) => 1.0 / (4.0 * PI),
            SamplerKind::Map {
                width,
                height,
                marginal,
                conditional,
                ..
            } => {
                if self.is_black() {
                    return 0.0;
                }
                let (w, h) = (*width as usize, *height as usize);
                let uv = self.direction_to_uv(d);
                let i = ((uv.x * w as f32) as usize).min(w - 1);
                let j = ((uv.y * h as f32) as usize).min(h - 1);
                let p_row = marginal[j + 1] - marginal[j];
                let row = &conditional[j * (w + 1)..(j + 1) * (w + 1)];
                let p_col = row[i + 1] - row[i];
                let sin = (1.0 - d.y * d.y).max(0.0).sqrt() as f64;
                if sin <= 0.0 {
                    return 0.0;
                }
                (p_row * p_col * (w * h) as f64 / (2.0 * std::f64::consts::PI.powi(2) * sin)) as f32
            }
        }
    }

    /// The `u` that [`SkySampler::sample`] maps to `d` (for a black map, `(0, 0)`).
    pub fn invert(&self, d: Vec3) -> Vec2 {
        match &self.kind {
            SamplerKind::Constant(_) => {
                let phi = d.y.atan2(d.x);
                let phi = if phi < 0.0 { phi + TAU } else { phi };
                Vec2::new((1.0 - d.z) / 2.0, (phi / TAU).min(ONE_MINUS_EPSILON))
            }
            SamplerKind::Map {
                width,
                height,
                marginal,
                conditional,
                ..
            } => {
                if self.is_black() {
                    return Vec2::ZERO;
                }
                let (w, h) = (*width as usize, *height as usize);
                let uv = self.direction_to_uv(d);
                let (x, y) = (uv.x as f64 * w as f64, uv.y as f64 * h as f64);
                let i = (x as usize).min(w - 1);
                let j = (y as usize).min(h - 1);
                let row = &conditional[j * (w + 1)..(j + 1) * (w + 1)];
                let u1 = row[i] + (x - i as f64) * (row[i + 1] - row[i]);
                let u2 = marginal[j] + (y - j as f64) * (marginal[j + 1] - marginal[j]);
                Vec2::new(u1 as f32, u2 as f32)
            }
        }
    }
}

/// Divides a running sum by its last entry (an all-zero sum becomes a uniform CDF for rows, and
/// stays zero for the marginal, which marks a black map).
fn normalize_cdf(cdf: &mut [f64]) {
    let n = cdf.len() - 1;
    let total = cdf[n];
    if total > 0.0 {
        for c in cdf.iter_mut() {
            *c /= total;
        }
        cdf[n] = 1.0;
    } else {
        for (k, c) in cdf.iter_mut().enumerate() {
            *c = k as f64 / n as f64;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn test_map() -> Sky {
        let (w, h) = (16u32, 8u32);
        let texels = (0..w * h)
            .map(|k| {
                let (i, j) = (k % w, k / w);
                // A bright blob at (3, 2), a dim gradient elsewhere, a black column.
                if i == 9 {
                    [0.0; 3]
                } else if (i, j) == (3, 2) {
                    [50.0, 40.0, 30.0]
                } else {
                    [0.1 + 0.01 * i as f32, 0.2, 0.3 + 0.02 * j as f32]
                }
            })
            .collect();
        Sky::LatLong {
            width: w,
            height: h,
            texels,
            rotation_degrees: 30.0,
            intensity: 2.0,
        }
    }

    proptest! {
        /// invert(sample(u)) = u, and sample(u) lands on a texel of non-zero density.
        #[test]
        fn map_round_trip(u1 in 0.0f32..0.999, u2 in 0.0f32..0.999) {
            let s = SkySampler::new(&test_map()).unwrap();
            let d = s.sample(Vec2::new(u1, u2)).unwrap();
            prop_assert!((d.length() - 1.0).abs() < 1e-4);
            prop_assert!(s.pdf(d) > 0.0);
            let back = s.invert(d);
            prop_assert!((back - Vec2::new(u1, u2)).abs().max_element() < 2e-3, "{back} vs {u1} {u2}");
        }

        /// direction -> uv -> direction is the identity.
        #[test]
        fn mapping_round_trip(x in -1.0f32..1.0, y in -0.99f32..0.99, z in -1.0f32..1.0) {
            let d = Vec3::new(x, y, z);
            prop_assume!(d.length() > 0.1);
            let d = d.normalize();
            let s = SkySampler::new(&test_map()).unwrap();
            prop_assert!((s.uv_to_direction(s.direction_to_uv(d)) - d).length() < 1e-3);
        }
    }

    /// The mapping conventions: +Y is row 0, u = 0 is -X, u = 0.5 is +X (no rotation).
    #[test]
    fn mapping_conventions() {
        let s = SkySampler::new(&Sky::Constant([1.0; 3])).unwrap();
        assert!(s.direction_to_uv(Vec3::Y).y < 1e-6);
        assert!((s.direction_to_uv(Vec3::NEG_Y).y - 1.0).abs() < 1e-6);
        let mx = s.direction_to_uv(Vec3::NEG_X).x;
        assert!(!(1e-6..1.0 - 1e-6).contains(&mx), "{mx}");
        assert!((s.direction_to_uv(Vec3::X).x - 0.5).abs() < 1e-6);
        assert!((s.direction_to_uv(Vec3::Z).x - 0.75).abs() < 1e-6);
    }

    /// The pdf integrates to 1 over the sphere, and radiance / pdf is constant in luminance
    /// (the importance function is exact): checked by a 256 x 128 midpoint rule in (u, v).
    #[test]
    fn pdf_is_normalized_and_proportional() {
        let s = SkySampler::new(&test_map()).unwrap();
        let (nu, nv) = (256, 128);
        let mut total = 0.0f64;
        let mut power = 0.0f64;
        for j in 0..nv {
            for i in 0..nu {
                let uv = Vec2::new((i as f32 + 0.5) / nu as f32, (j as f32 + 0.5) / nv as f32);
                let d = s.uv_to_direction(uv);
                let dw =
                    2.0 * std::f64::consts::PI.powi(2) * (uv.y as f64 * std::f64::consts::PI).sin()
                        / (nu * nv) as f64;
                total += s.pdf(d) as f64 * dw;
                power += sh::luminance(s.radiance(d)) as f64 * dw;
            }
        }
        assert!((total - 1.0).abs() < 0.01, "{total}");
        // At texel centres (where the sampling weight's sin(theta) is exact), L / pdf is the
        // total power, up to the 8-row midpoint rule that normalizes the distribution (~1%).
        for (i, j) in [(3u32, 2u32), (0, 5), (12, 7)] {
            let uv = Vec2::new((i as f32 + 0.5) / 16.0, (j as f32 + 0.5) / 8.0);
            let d = s.uv_to_direction(uv);
            let ratio = sh::luminance(s.radiance(d)) as f64 / s.pdf(d) as f64;
            assert!(
                (ratio / power - 1.0).abs() < 0.03,
                "({i}, {j}): {ratio} vs {power}"
            );
        }
    }

    /// The `[sky]` table: constant with intensity, exr through the loader, and errors.
    #[test]
    fn stage_table() {
        let no_exr = |_: &str| -> Result<(u32, u32, Vec<[f32; 3]>), String> { Err("none".into()) };
        let t: toml::Value = toml::from_str("radiance = [1, 0.5, 0.25]\nintensity = 2").unwrap();
        assert_eq!(
            Sky::from_stage_table(Some(&t), no_exr).unwrap(),
            Sky::Constant([2.0, 1.0, 0.5])
        );
        assert_eq!(
            Sky::from_stage_table(None, no_exr).unwrap(),
            Sky::Constant([0.0; 3])
        );
        let t: toml::Value = toml::from_str("exr = \"sky.exr\"\nrotation_degrees = 90").unwrap();
        let sky = Sky::from_stage_table(Some(&t), |name| {
            assert_eq!(name, "sky.exr");
            Ok((2, 1, vec![[1.0; 3], [2.0; 3]]))
        })
        .unwrap();
        assert!(
            matches!(sky, Sky::LatLong { width: 2, height: 1, rotation_degrees, .. } if rotation_degrees == 90.0)
        );
        let e = Sky::from_stage_table(Some(&t), no_exr).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::SkyLoad);
        let e = Sky::from_stage_table(Some(&t), |_| Ok((2, 2, vec![[1.0; 3]]))).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidSky);
        for bad in [
            "radiance = [1, 2]",
            "radiance = [1, 2, 3]\nexr = \"a\"",
            "radiance = [-1, 0, 0]",
            "colour = 1",
        ] {
            let t: toml::Value = toml::from_str(bad).unwrap();
            assert_eq!(
                Sky::from_stage_table(Some(&t), no_exr).unwrap_err().kind(),
                ErrorKind::InvalidSky,
                "{bad}"
            );
        }
    }
}
