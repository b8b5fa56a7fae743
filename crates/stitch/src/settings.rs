//! The `[stitch]` section of a level's sidecar.

use crate::{Error, ErrorKind};

/// Seam stitching settings.
#[derive(Debug, Clone, PartialEq)]
pub struct StitchSettings {
    /// Whether to stitch at all (default `true`).
    pub enabled: bool,
    /// `lambda`, the weight of keeping each texel near its baked value relative to one stitching
    /// point's agreement (default `0.1`). The objective is
    /// `sum (s_a - s_b)^2 + lambda^2 sum (x - x0)^2`; with 3 points per texel a texel is pulled
    /// by the seam terms about `3 / lambda^2 = 300` times harder than it is held, so seams close
    /// to well under 5% of their error while the problem stays well conditioned.
    pub strength: f64,
    /// Two sides of an edge are a seam only when the shading normals at both ends agree within
    /// this angle (default `45` degrees): hard edges (a box's 90 degrees) are left alone, smooth
    /// tessellated surfaces (a few degrees) are stitched.
    pub normal_angle_degrees: f64,
    /// Stitching points per texel along the longer side of each seam edge (default `3`).
    pub points_per_texel: u32,
    /// Memory budget for one component's Cholesky factor, in bytes (default 2 GiB). Estimated
    /// exactly after the symbolic factorization; a component over it is solved by conjugate
    /// gradient instead.
    pub max_factor_bytes: u64,
    /// Relative residual `|b - N x| / |b|` at which the CG fallback stops (default `1e-10`).
    pub cg_tolerance: f64,
    /// Iteration cap of the CG fallback per channel (default `20000`); not converging by then
    /// is an error.
    pub cg_max_iterations: u32,
}

impl Default for StitchSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl StitchSettings {
    /// The defaults of every field's doc, the same at every quality preset: the solve is exact
    /// (a direct factorization, or CG to `1e-10`), so there is no quality to trade for time.
    pub const DEFAULT: Self = StitchSettings {
        enabled: true,
        strength: 0.1,
        normal_angle_degrees: 45.0,
        points_per_texel: 3,
        max_factor_bytes: 2 << 30,
        cg_tolerance: 1e-10,
        cg_max_iterations: 20_000,
    };

    /// Reads the sidecar's `[stitch]` table; `None` gives the defaults, missing keys keep theirs.
    pub fn from_stage_table(table: Option<&toml::Value>) -> Result<Self, Error> {
        let mut s = StitchSettings::default();
        let Some(v) = table else { return Ok(s) };
        let t = v.as_table().ok_or_else(|| {
            Error::new(ErrorKind::Settings, "[stitch] must be a table of settings")
        })?;
        let num = |key: &str, val: &toml::Value| -> Result<f64, Error> {
            val.as_float()
                .or_else(|| val.as_integer().map(|i| i as f64))
                .ok_or_else(|| {
                    Error::new(
                        ErrorKind::Settings,
                        format!("[stitch] {key} must be a number"),
                    )
                })
        };
        for (key, val) in t {
            match key.as_str() {
                "enabled" => {
                    s.enabled = val.as_bool().ok_or_else(|| {
                        Error::new(
                            ErrorKind::Settings,
                            "[stitch] enabled must be true or false",
                        )
                    })?
                }
                "strength" => s.strength = num(key, val)?,
                "normal_angle_degrees" => s.normal_angle_degrees = num(key, val)?,
                "points_per_texel" => {
                    let p = val.as_integer().filter(|p| (1..=64).contains(p));
                    s.points_per_texel = p.ok_or_else(|| {
                        Error::new(
                            ErrorKind::Settings,
                            "[stitch] points_per_texel must be an integer in 1..=64",
                        )
                    })? as u32;
                }
                "max_factor_bytes" => {
                    let b = val.as_integer().filter(|b| *b >= 0);
                    s.max_factor_bytes = b.ok_or_else(|| {
                        Error::new(
                            ErrorKind::Settings,
                            "[stitch] max_factor_bytes must be a non-negative integer (bytes)",
                        )
                    })? as u64;
                }
                "cg_tolerance" => s.cg_tolerance = num(key, val)?,
                "cg_max_iterations" => {
                    let b = val
                        .as_integer()
                        .filter(|b| (1..=u32::MAX as i64).contains(b));
                    s.cg_max_iterations = b.ok_or_else(|| {
                        Error::new(
                            ErrorKind::Settings,
                            "[stitch] cg_max_iterations must be a positive integer",
                        )
                    })? as u32;
                }
                other => {
                    return Err(Error::new(
                        ErrorKind::Settings,
                        format!(
                            "[stitch] has unknown key `{other}` (known: enabled, strength, \
                             normal_angle_degrees, points_per_texel, \
                             max_factor_bytes, cg_tolerance, cg_max_iterations)"
                        ),
                    ));
                }
            }
        }
        s.validate()?;
        Ok(s)
    }

    /// Checks ranges: `strength` finite and positive, angle in `[0, 180]`, points at least 1,
    /// `cg_tolerance` in `(0, 1)`, `cg_max_iterations` at least 1.
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.strength.is_finite() && self.strength > 0.0) {
            return Err(Error::new(
                ErrorKind::Settings,
                format!(
                    "[stitch] strength must be finite and > 0, got {}",
                    self.strength
                ),
            ));
        }
        if !(0.0..=180.0).contains(&self.normal_angle_degrees) {
            return Err(Error::new(
                ErrorKind::Settings,
                format!(
                    "[stitch] normal_angle_degrees must be in [0, 180], got {}",
                    self.normal_angle_degrees
                ),
            ));
        }
        if self.points_per_texel == 0 {
            return Err(Error::new(
                ErrorKind::Settings,
                "[stitch] points_per_texel must be >= 1",
            ));
        }
        if !(self.cg_tolerance > 0.0 && self.cg_tolerance < 1.0) {
            return Err(Error::new(
                ErrorKind::Settings,
                format!(
                    "[stitch] cg_tolerance must be in (0, 1), got {}",
                    self.cg_tolerance
                ),
            ));
        }
        if self.cg_max_iterations == 0 {
            return Err(Error::new(
                ErrorKind::Settings,
                "[stitch] cg_max_iterations must be >= 1",
            ));
        }
        Ok(())
    }
}
