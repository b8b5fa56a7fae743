//! Settings of the filter + projection stage, and their sidecar `[project]` table.
//!
//! ```toml
//! [project]
//! domain = "hemisphere"     # or "sphere": where the fit measures its error
//! filter_radius = 2.0       # texels; 0 = no direction filtering
//! refine_direction = false  # pattern-search the direction after filtering
//! anchor = "normal"         # or "none": hold the baked irradiance at the normal exactly
//! lights = "exact"          # or "sh": keep the dominant baked light exact in the pair
//! ```
//!
//! Every key is optional (missing keys keep [`ProjectSettings::default_settings`]); unknown keys
//! are errors that name the key, so a typo never silently falls back to a default.

use crate::error::{Error, ErrorKind};
use sh::FitDomain;

/// The largest accepted filter radius, in texels. The filter visits (2 floor(r) + 1)^2 texels per
/// texel, so 32 texels (4225 taps) is already far beyond what a lightmap needs (the talk's
/// filtering only has to steady directions across a shadow edge a few texels wide).
pub const MAX_FILTER_RADIUS: f32 = 32.0;

/// Whether the fit holds the texel's irradiance at its normal (see `project`, "Anchored at the
/// normal").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Anchor {
    /// `C_amb + C_dir max(N . L, 0) = E_N` exactly at the texel's normal, E_N the bake's
    /// `irradiance` layer; the hemisphere error is the least that equality allows (the default).
    #[default]
    Normal,
    /// The plain hemisphere (or sphere) least-squares fit of the SH, as before issue 12.
    None,
}

impl Anchor {
    /// The sidecar spelling: `"normal"` or `"none"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Anchor::Normal => "normal",
            Anchor::None => "none",
        }
    }
}

/// How the pair treats a texel's dominant `baked` directional or punctual light (see `project`,
/// "Baked lights kept exact").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Lights {
    /// Where one baked light carries most of the texel's irradiance at the normal, the
    /// directional term lies on it (its direction, its visible strength, not band-limited) and
    /// the ambient term carries the rest; blended into the filtered direction below that (the
    /// default).
    #[default]
    Exact,
    /// The lights are part of the SH like every other source, as before issue 12, step 2.
    Sh,
}

impl Lights {
    /// The sidecar spelling: `"exact"` or `"sh"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Lights::Exact => "exact",
            Lights::Sh => "sh",
        }
    }
}

/// Settings of [`crate::project()`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectSettings {
    /// Where the fit measures its error (see `sh::fit`).
    pub domain: FitDomain,
    /// Radius of the direction filter in texels, in `[0, MAX_FILTER_RADIUS]`; 0 = no filtering
    /// (see `filter`).
    pub filter_radius: f32,
    /// Refine the filtered direction with `sh`'s pattern search ([`sh::Refinement::standard`])
    /// before the final fit.
    pub refine_direction: bool,
    /// Hold the value at the normal ([`Anchor::Normal`]) where the caller gives the bake's
    /// irradiance at the normal ([`crate::project_with_irradiance`]).
    pub anchor: Anchor,
    /// Keep the dominant baked light exact ([`Lights::Exact`]) where the caller gives the bake's
    /// `light` layer ([`crate::project_with_lights`]).
    pub lights: Lights,
}

impl Default for ProjectSettings {
    fn default() -> Self {
        Self::default_settings()
    }
}

impl ProjectSettings {
    /// The defaults: the hemisphere domain (the normals a surface can show, where errors are
    /// visible), a filter radius of 2 texels (a Gaussian of sigma 1 texel: steadies directions
    /// over a shadow edge a couple of texels wide while keeping the chart's large-scale
    /// variation), and no refinement: it costs about 48 fits per texel (some 20x slower), gains
    /// only 3-5% of relative error on clean input, and on noisy input walks from the filtered
    /// direction back towards each texel's own noisy optimum, undoing the filter (QUALITY.md).
    /// The anchor is on: the value a flat surface shows is then the bake's unbiased E_N, not the
    /// L2 band limit's (7 to 8% low on a sun at 60 degrees) spread over the hemisphere by the fit.
    /// Baked lights are exact: a sun's direction and strength are known, so the pair need not
    /// guess them from the band-limited, filtered SH.
    pub const fn default_settings() -> Self {
        Self {
            domain: FitDomain::Hemisphere,
            filter_radius: 2.0,
            refine_direction: false,
            anchor: Anchor::Normal,
            lights: Lights::Exact,
        }
    }

    /// Settings from the sidecar's `[project]` table (`None`: the defaults). See the module docs
    /// for the keys; unknown keys and wrong types are errors naming the key.
    pub fn from_stage_table(table: Option<&toml::Value>) -> Result<Self, Error> {
        let mut s = Self::default_settings();
        let Some(value) = table else {
            return Ok(s);
        };
        let Some(table) = value.as_table() else {
            return Err(Error::new(
                ErrorKind::InvalidSetting,
                format!(
                    "[project] must be a table of settings, found a {}",
                    value.type_str()
                ),
            ));
        };
        for (key, v) in table {
            match key.as_str() {
                "domain" => {
                    s.domain = match v.as_str() {
                        Some("hemisphere") => FitDomain::Hemisphere,
                        Some("sphere") => FitDomain::Sphere,
                        _ => {
                            return Err(Error::new(
                                ErrorKind::InvalidSetting,
                                format!("[project] domain = {v}: use \"hemisphere\" or \"sphere\""),
                            ));
                        }
                    }
                }
                "filter_radius" => {
                    let r = match v {
                        toml::Value::Float(f) => *f,
                        toml::Value::Integer(i) => *i as f64,
                        _ => {
                            return Err(Error::new(
                                ErrorKind::InvalidSetting,
                                format!(
                                    "[project] filter_radius = {v}: use a number of texels in \
                                     [0, {MAX_FILTER_RADIUS}]"
                                ),
                            ));
                        }
                    };
                    s.filter_radius = r as f32;
                    if !(0.0..=MAX_FILTER_RADIUS as f64).contains(&r) {
                        return Err(radius_error(r as f32));
                    }
                }
                "refine_direction" => {
                    s.refine_direction = v.as_bool().ok_or_else(|| {
                        Error::new(
                            ErrorKind::InvalidSetting,
                            format!("[project] refine_direction = {v}: use true or false"),
                        )
                    })?;
                }
                "anchor" => {
                    s.anchor = match v.as_str() {
                        Some("normal") => Anchor::Normal,
                        Some("none") => Anchor::None,
                        _ => {
                            return Err(Error::new(
                                ErrorKind::InvalidSetting,
                                format!("[project] anchor = {v}: use \"normal\" or \"none\""),
                            ));
                        }
                    }
                }
                "lights" => {
                    s.lights = match v.as_str() {
                        Some("exact") => Lights::Exact,
                        Some("sh") => Lights::Sh,
                        _ => {
                            return Err(Error::new(
                                ErrorKind::InvalidSetting,
                                format!("[project] lights = {v}: use \"exact\" or \"sh\""),
                            ));
                        }
                    }
                }
                other => {
                    return Err(Error::new(
                        ErrorKind::UnknownSetting,
                        format!(
                            "[project] has an unknown key `{other}`: the known keys are domain, \
                             filter_radius, refine_direction, anchor and lights"
                        ),
                    ));
                }
            }
        }
        Ok(s)
    }

    /// Checks the ranges: `filter_radius` finite and in `[0, MAX_FILTER_RADIUS]`.
    pub fn validate(&self) -> Result<(), Error> {
        if !(0.0..=MAX_FILTER_RADIUS).contains(&self.filter_radius) {
            return Err(radius_error(self.filter_radius));
        }
        Ok(())
    }
}

fn radius_error(r: f32) -> Error {
    Error::new(
        ErrorKind::InvalidSetting,
        format!(
            "[project] filter_radius = {r}: use a number of texels in [0, {MAX_FILTER_RADIUS}]"
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(src: &str) -> Result<ProjectSettings, Error> {
        let v: toml::Value = toml::from_str(src).unwrap();
        ProjectSettings::from_stage_table(v.get("project"))
    }

    /// No table gives the documented defaults; each key overrides its field; integers are accepted
    /// as radii.
    #[test]
    fn keys_override_defaults() {
        assert_eq!(
            ProjectSettings::from_stage_table(None).unwrap(),
            ProjectSettings::default_settings()
        );
        let s = parse(
            "[project]\ndomain = \"sphere\"\nfilter_radius = 3\nrefine_direction = true\n\
             anchor = \"none\"\nlights = \"sh\"",
        )
        .unwrap();
        assert_eq!(
            s,
            ProjectSettings {
                domain: FitDomain::Sphere,
                filter_radius: 3.0,
                refine_direction: true,
                anchor: Anchor::None,
                lights: Lights::Sh,
            }
        );
        assert_eq!(ProjectSettings::default_settings().lights, Lights::Exact);
        assert_eq!(
            parse("[project]\nanchor = \"normal\"").unwrap().anchor,
            Anchor::Normal
        );
        assert_eq!(ProjectSettings::default_settings().anchor, Anchor::Normal);
        assert_eq!(
            parse("[project]\nfilter_radius = 0.5")
                .unwrap()
                .filter_radius,
            0.5
        );
        ProjectSettings::default_settings().validate().unwrap();
    }

    /// Unknown keys, wrong types and out-of-range radii are errors naming the key.
    #[test]
    fn bad_tables_are_errors() {
        let e = parse("[project]\nfilter_radus = 2").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::UnknownSetting);
        assert!(e.message().contains("filter_radus"));
        for (src, key) in [
            ("[project]\ndomain = \"cube\"", "domain"),
            ("[project]\nfilter_radius = -1", "filter_radius"),
            ("[project]\nfilter_radius = 1e9", "filter_radius"),
            ("[project]\nfilter_radius = nan", "filter_radius"),
            ("[project]\nfilter_radius = \"2\"", "filter_radius"),
            ("[project]\nrefine_direction = 1", "refine_direction"),
            ("[project]\nanchor = \"Normal\"", "anchor"),
            ("[project]\nanchor = true", "anchor"),
            ("[project]\nlights = \"Exact\"", "lights"),
            ("[project]\nlights = 1", "lights"),
            ("project = 3", "[project]"),
        ] {
            let e = parse(src).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::InvalidSetting, "{src}");
            assert!(e.message().contains(key), "{src}: {}", e.message());
        }
        let mut s = ProjectSettings::default_settings();
        s.filter_radius = f32::INFINITY;
        assert!(s.validate().is_err());
    }
}
