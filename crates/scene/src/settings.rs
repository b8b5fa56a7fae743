//! Level settings (the sidecar `<scene stem>.kiln.toml`) and per-node settings (`extras.kiln`).
//!
//! A missing sidecar means defaults. Sections owned by later pipeline stages (`[bake]`, `[sky]`,
//! `[project]`, `[stitch]`, `[compress]`, `[occlusion]`) are kept as parsed TOML for those stages
//! to read; an unknown section is a warning, so that a typo does not pass silently.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, ErrorKind, Warnings};
use crate::model::LightMode;

/// Sections of the sidecar that later stages own; kept raw in [`LevelSettings::stages`].
pub const STAGE_SECTIONS: &[&str] = &["bake", "sky", "project", "stitch", "compress", "occlusion"];

/// Sidecar sections whose values change the baked lighting, and so the level digest.
/// (`[project]`, `[stitch]`, `[compress]` only change later stages, which key on them themselves.)
pub const LIGHTING_SECTIONS: &[&str] = &["bake", "sky"];

/// Level-wide settings.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LevelSettings {
    /// `[import]`.
    pub import: ImportSettings,
    /// `[layout]`.
    pub layout: LayoutSettings,
    /// `[lights.NAME]`: per-light overrides by light or node name.
    pub lights: BTreeMap<String, LightOverride>,
    /// The sections of later stages, as parsed TOML, by section name.
    pub stages: BTreeMap<String, toml::Value>,
    /// `[limits]`: how much the level may read (not part of any digest: it changes no output).
    pub limits: LimitSettings,
}

/// `[limits]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitSettings {
    /// Bytes the level's files may hold together (scene, sidecar, buffers, images, sky),
    /// checked by size before each file is read.
    pub max_level_bytes: u64,
}

impl Default for LimitSettings {
    fn default() -> Self {
        LimitSettings {
            max_level_bytes: crate::files::DEFAULT_MAX_LEVEL_BYTES,
        }
    }
}

/// `[import]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImportSettings {
    /// Which `TEXCOORD_n` set holds the lightmap UVs.
    pub lightmap_uv_set: u32,
    /// When Kiln generates lightmap UVs ([`crate::unwrap`]).
    pub generate_lightmap_uvs: GenerateLightmapUvs,
}

impl Default for ImportSettings {
    fn default() -> Self {
        ImportSettings {
            lightmap_uv_set: 1,
            generate_lightmap_uvs: GenerateLightmapUvs::Missing,
        }
    }
}

/// `[import] generate_lightmap_uvs`: which receiving nodes get lightmap UVs generated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GenerateLightmapUvs {
    /// Nodes without usable lightmap UVs (no `TEXCOORD_n` set, or one with NaN or infinity).
    #[default]
    Missing,
    /// Every receiving node: the file's lightmap UVs are replaced.
    Always,
    /// None: a node without lightmap UVs casts light but is not baked (a warning says so).
    Never,
}

/// `[layout]` settings: how node regions are packed into atlas pages.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LayoutSettings {
    /// Largest page side in texels (a power of two); pages shrink to the powers of two that
    /// hold their regions. `max_page_size`, its name before, is still read.
    #[serde(alias = "max_page_size")]
    pub page_size: u32,
    /// Empty texels between two node regions.
    pub padding: u32,
    /// Texel density for nodes that set neither `resolution` nor `texels_per_unit`
    /// (texels per world unit along a side).
    pub texels_per_unit: f32,
    /// Smallest region side in texels.
    pub min_resolution: u32,
}

impl Default for LayoutSettings {
    fn default() -> Self {
        LayoutSettings {
            page_size: 1024,
            padding: 4,
            texels_per_unit: 16.0,
            min_resolution: 8,
        }
    }
}

/// `[lights.NAME]`: overrides for one light.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LightOverride {
    /// Baked (default) or indirect-only.
    pub mode: Option<LightMode>,
    /// Angular radius of a directional light's disc, in degrees (default 0.27, the sun's).
    pub angular_radius_degrees: Option<f32>,
    /// Factor on the file's intensity.
    pub intensity_scale: Option<f32>,
}

/// Per-node settings from `extras.kiln` in the glTF node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodeSettings {
    /// Texels along the side of this node's whole lightmap UV square (overrides
    /// `texels_per_unit`; its region is the part of the square its charts use).
    pub resolution: Option<u32>,
    /// Texel density in texels per world unit.
    pub texels_per_unit: Option<f32>,
    /// Name of an atlas page to place this node in (alone: the whole page; else shared).
    pub lightmap: Option<String>,
    /// Whether the node blocks and bounces light.
    pub cast: bool,
    /// Whether the node gets a lightmap.
    pub receive: bool,
    /// Whether an occlusion volume is precomputed for this node, and how.
    pub occlusion_volume: Option<OcclusionVolumeFlag>,
}

impl Default for NodeSettings {
    fn default() -> Self {
        NodeSettings {
            resolution: None,
            texels_per_unit: None,
            lightmap: None,
            cast: true,
            receive: true,
            occlusion_volume: None,
        }
    }
}

/// `extras.kiln.occlusion_volume`: `true` for defaults, or an object with the grid's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OcclusionVolumeFlag {
    /// `true` or `false`.
    Enabled(bool),
    /// `{ "resolution": N, "margin": M }`.
    Custom {
        /// Voxels along the longest side of the grid.
        #[serde(default = "default_volume_resolution")]
        resolution: u32,
        /// Margin around the node's bounds, as a fraction of its largest extent.
        #[serde(default = "default_volume_margin")]
        margin: f32,
    },
}

fn default_volume_resolution() -> u32 {
    16
}
fn default_volume_margin() -> f32 {
    0.5
}

/// The sidecar file for a scene: `<dir>/<stem>.kiln.toml`.
pub fn sidecar_path(scene: &Path) -> std::path::PathBuf {
    let stem = scene
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    scene.with_file_name(format!("{stem}.kiln.toml"))
}

impl LevelSettings {
    /// Reads the sidecar beside `scene` through `access` (confined, size-checked, not followed
    /// when it is a link the access refuses); a missing file gives the defaults.
    pub fn load_with(
        scene: &Path,
        access: &crate::files::FileAccess,
        warnings: &mut impl WarningSink,
    ) -> Result<Self, Error> {
        let path = sidecar_path(scene);
        if access.is_absent(&path) {
            return Ok(Self::default());
        }
        let bytes = access.read(&path, &path, "the sidecar", true)?;
        let text = String::from_utf8(bytes).map_err(|_| {
            Error::new(ErrorKind::Settings, &path, "the sidecar is not valid UTF-8")
        })?;
        Self::parse(&text, &path, warnings)
    }

    /// Parses sidecar text; `path` is used in messages.
    pub fn parse(text: &str, path: &Path, warnings: &mut impl WarningSink) -> Result<Self, Error> {
        let settings_error = |msg: String| Error::new(ErrorKind::Settings, path, msg);
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| settings_error(e.to_string()))?;
        let mut out = LevelSettings::default();
        for (key, value) in table {
            match key.as_str() {
                "import" => {
                    out.import = value
                        .try_into()
                        .map_err(|e| settings_error(format!("[import]: {e}")))?
                }
                "layout" => {
                    out.layout = value
                        .try_into()
                        .map_err(|e| settings_error(format!("[layout]: {e}")))?
                }
                "limits" => {
                    out.limits = value
                        .try_into()
                        .map_err(|e| settings_error(format!("[limits]: {e}")))?
                }
                "lights" => {
                    out.lights = value
                        .try_into()
                        .map_err(|e| settings_error(format!("[lights]: {e}")))?
                }
                k if STAGE_SECTIONS.contains(&k) => {
                    out.stages.insert(key, value);
                }
                _ => warnings.warn(
                    path.display().to_string(),
                    format!(
                        "unknown section [{key}] ignored (known: import, layout, lights, limits, {})",
                        STAGE_SECTIONS.join(", ")
                    ),
                ),
            }
        }
        out.validate().map_err(settings_error)?;
        Ok(out)
    }

    /// Checks value ranges; the message names the setting.
    pub fn validate(&self) -> Result<(), String> {
        let l = &self.layout;
        if !l.page_size.is_power_of_two() || !(16..=16384).contains(&l.page_size) {
            return Err(format!(
                "[layout] page_size = {} must be a power of two in 16..=16384",
                l.page_size
            ));
        }
        if l.padding > 64 {
            return Err(format!(
                "[layout] padding = {} is over 64 texels",
                l.padding
            ));
        }
        if !(l.texels_per_unit.is_finite() && l.texels_per_unit > 0.0) {
            return Err(format!(
                "[layout] texels_per_unit = {} must be positive",
                l.texels_per_unit
            ));
        }
        if l.min_resolution == 0 || l.min_resolution > l.page_size {
            return Err(format!(
                "[layout] min_resolution = {} must be in 1..=page_size",
                l.min_resolution
            ));
        }
        if self.import.lightmap_uv_set > 7 {
            return Err(format!(
                "[import] lightmap_uv_set = {} is not a TEXCOORD set Kiln reads (0..=7)",
                self.import.lightmap_uv_set
            ));
        }
        for (name, o) in &self.lights {
            if let Some(r) = o.angular_radius_degrees
                && !(r.is_finite() && (0.0..=45.0).contains(&r))
            {
                return Err(format!(
                    "[lights.\"{name}\"] angular_radius_degrees = {r} must be in 0..=45"
                ));
            }
            if let Some(s) = o.intensity_scale
                && !(s.is_finite() && s >= 0.0)
            {
                return Err(format!(
                    "[lights.\"{name}\"] intensity_scale = {s} must be >= 0"
                ));
            }
        }
        Ok(())
    }
}

/// Where settings parsing reports warnings.
pub trait WarningSink {
    /// Records one warning.
    fn warn(&mut self, subject: String, message: String);
}

impl WarningSink for Warnings {
    fn warn(&mut self, subject: String, message: String) {
        self.push(subject, message);
    }
}

impl WarningSink for Vec<crate::Warning> {
    fn warn(&mut self, subject: String, message: String) {
        self.push(crate::Warning { subject, message });
    }
}

impl NodeSettings {
    /// Parses a node's `extras` JSON text; only the `kiln` key is read.
    pub(crate) fn from_extras(
        extras: Option<&str>,
        file: &Path,
        pointer: &str,
    ) -> Result<Self, Error> {
        let Some(text) = extras else {
            return Ok(Self::default());
        };
        let err = |m: String| {
            Error::new(ErrorKind::Settings, file, m).at(format!("{pointer}/extras/kiln"))
        };
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| err(format!("extras are not JSON: {e}")))?;
        let Some(kiln) = value.get("kiln") else {
            return Ok(Self::default());
        };
        let s: NodeSettings =
            serde_json::from_value(kiln.clone()).map_err(|e| err(e.to_string()))?;
        if let Some(r) = s.resolution
            && !(1..=16384).contains(&r)
        {
            return Err(err(format!("resolution = {r} must be in 1..=16384")));
        }
        if let Some(t) = s.texels_per_unit
            && !(t.is_finite() && t > 0.0)
        {
            return Err(err(format!("texels_per_unit = {t} must be positive")));
        }
        if let Some(name) = &s.lightmap
            && (name.is_empty()
                || name.len() > 64
                || !name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-'))
        {
            return Err(err(format!(
                "lightmap = {name:?} must be 1 to 64 characters of A-Z, a-z, 0-9, '_' or '-' (it names a folder)"
            )));
        }
        if let Some(OcclusionVolumeFlag::Custom { resolution, margin }) = &s.occlusion_volume
            && !((1..=256).contains(resolution) && margin.is_finite() && *margin >= 0.0)
        {
            return Err(err(format!(
                "occlusion_volume resolution {resolution} must be in 1..=256 and margin {margin} >= 0"
            )));
        }
        Ok(s)
    }
}
