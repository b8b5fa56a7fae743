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
}

impl Default for StitchSettings {
    fn default() -> Self {
        StitchSettings {
            enabled: true,
            strength: 0.1,
            normal_angle_degrees: 45.0,
            points_per_texel: 3,
        }
    }
}

impl StitchSettings {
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
                other => {
                    return Err(Error::new(
                        ErrorKind::Settings,
                        format!(
                            "[stitch] has unknown key `{other}` (known: enabled, strength, \
                             normal_angle_degrees, points_per_texel)"
                        ),
                    ));
                }
            }
        }
        s.validate()?;
        Ok(s)
    }

    /// Checks ranges: `strength` finite and positive, angle in `[0, 180]`, points at least 1.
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
        Ok(())
    }
}
