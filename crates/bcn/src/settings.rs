//! The `[compress]` section of a level's sidecar.
//!
//! ```toml
//! [compress]
//! enabled = true        # compress the colour and direction maps at all
//! quality = "basic"     # BC6H preset: very_fast, fast, basic, slow, very_slow
//! restitch = true       # re-stitch the seams on the block endpoints
//! container = "both"    # "dds", "ktx2" or "both"
//! ```

use crate::encode::Quality;
use crate::error::{Error, ErrorKind, Result};

/// Which container files the compressed maps are written to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Container {
    /// DDS with the DX10 header only.
    Dds,
    /// KTX2 only.
    Ktx2,
    /// Both (the default).
    Both,
}

impl Container {
    /// Parses `"dds"`, `"ktx2"` or `"both"`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "dds" => Some(Self::Dds),
            "ktx2" => Some(Self::Ktx2),
            "both" => Some(Self::Both),
            _ => None,
        }
    }

    /// The sidecar name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Dds => "dds",
            Self::Ktx2 => "ktx2",
            Self::Both => "both",
        }
    }

    /// Whether DDS files are written.
    pub fn dds(self) -> bool {
        matches!(self, Self::Dds | Self::Both)
    }

    /// Whether KTX2 files are written.
    pub fn ktx2(self) -> bool {
        matches!(self, Self::Ktx2 | Self::Both)
    }
}

/// Compression settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CompressSettings {
    /// Whether to compress at all (default `true`); when off the step is not scheduled.
    pub enabled: bool,
    /// The BC6H preset (default [`Quality::basic`]: in `QUALITY.md` it is within 1% of the
    /// slowest preset's RMSLE at 3-4x its speed, and slower presets gain under 1%).
    pub quality: Quality,
    /// Whether to re-stitch the seams on the block endpoints (default `true`).
    pub restitch: bool,
    /// Container files to write (default [`Container::Both`]).
    pub container: Container,
}

impl Default for CompressSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The preset called `name` (as in [`Quality::name`]).
pub fn quality_by_name(name: &str) -> Option<Quality> {
    Quality::ALL.into_iter().find(|q| q.name == name)
}

impl CompressSettings {
    /// The defaults: compression and re-stitching on, the `basic` preset, both containers.
    pub const DEFAULT: Self = Self {
        enabled: true,
        quality: Quality::basic(),
        restitch: true,
        container: Container::Both,
    };

    /// The defaults with a different preset: for previews, e.g.
    /// `CompressSettings::with_quality(Quality::very_fast())`.
    pub const fn with_quality(quality: Quality) -> Self {
        Self {
            quality,
            ..Self::DEFAULT
        }
    }

    /// Preview bakes: the fastest preset (10x faster than `basic` through the wrapper, RMSLE
    /// about 10% higher in `QUALITY.md`), re-stitching still on since it is cheap.
    pub const fn preview() -> Self {
        Self::with_quality(Quality::very_fast())
    }

    /// Draft bakes: the defaults.
    pub const fn draft() -> Self {
        Self::DEFAULT
    }

    /// Final bakes: the defaults (slower presets gain under 1% of RMSLE, `QUALITY.md`).
    pub const fn final_quality() -> Self {
        Self::DEFAULT
    }

    /// Reads the sidecar's `[compress]` table over `base` (a preset); `None` gives `base` and
    /// missing keys keep its values. Unknown keys and wrong types are errors naming the key.
    pub fn from_stage_table(base: Self, table: Option<&toml::Value>) -> Result<Self> {
        let mut s = base;
        let Some(v) = table else { return Ok(s) };
        let t = v.as_table().ok_or_else(|| {
            Error::new(
                ErrorKind::Settings,
                "[compress] must be a table of settings",
            )
        })?;
        let boolean = |key: &str, val: &toml::Value| {
            val.as_bool().ok_or_else(|| {
                Error::new(
                    ErrorKind::Settings,
                    format!("[compress] {key} must be true or false, got {val}"),
                )
            })
        };
        for (key, val) in t {
            match key.as_str() {
                "enabled" => s.enabled = boolean(key, val)?,
                "restitch" => s.restitch = boolean(key, val)?,
                "quality" => {
                    s.quality = val.as_str().and_then(quality_by_name).ok_or_else(|| {
                        Error::new(
                            ErrorKind::Settings,
                            format!(
                                "[compress] quality must be one of \"very_fast\", \"fast\", \
                                 \"basic\", \"slow\", \"very_slow\"; got {val}"
                            ),
                        )
                    })?
                }
                "container" => {
                    s.container = val.as_str().and_then(Container::from_name).ok_or_else(|| {
                        Error::new(
                            ErrorKind::Settings,
                            format!(
                                "[compress] container must be \"dds\", \"ktx2\" or \"both\"; \
                                 got {val}"
                            ),
                        )
                    })?
                }
                other => {
                    return Err(Error::new(
                        ErrorKind::Settings,
                        format!(
                            "[compress] has unknown key `{other}` (known: enabled, quality, \
                             restitch, container)"
                        ),
                    ));
                }
            }
        }
        s.validate()?;
        Ok(s)
    }

    /// Checks that the preset is one of [`Quality::ALL`] (a hand-built preset is not
    /// reproducible from the sidecar).
    pub fn validate(&self) -> Result<()> {
        if !Quality::ALL.contains(&self.quality) {
            return Err(Error::new(
                ErrorKind::Settings,
                format!(
                    "[compress] quality `{}` is not one of the presets; use Quality::ALL",
                    self.quality.name
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<CompressSettings> {
        let v: toml::Value = toml::from_str(text).unwrap();
        CompressSettings::from_stage_table(CompressSettings::DEFAULT, v.get("compress"))
    }

    /// No table gives the defaults; every key is read; every preset name round-trips.
    #[test]
    fn reads_defaults_and_keys() {
        assert_eq!(
            CompressSettings::from_stage_table(CompressSettings::DEFAULT, None).unwrap(),
            CompressSettings::default()
        );
        let s = parse(
            "[compress]\nenabled = false\nquality = \"slow\"\nrestitch = false\ncontainer = \"dds\"",
        )
        .unwrap();
        assert!(!s.enabled && !s.restitch);
        assert_eq!(s.quality, Quality::slow());
        assert_eq!(s.container, Container::Dds);
        for q in Quality::ALL {
            assert_eq!(quality_by_name(q.name), Some(q));
            CompressSettings::with_quality(q).validate().unwrap();
        }
        assert_eq!(CompressSettings::preview().quality, Quality::very_fast());
    }

    /// Unknown keys, wrong types and bad names are errors that name the key.
    #[test]
    fn bad_tables_are_errors_naming_the_key() {
        for (text, key) in [
            ("[compress]\nspeed = 1", "speed"),
            ("[compress]\nenabled = 1", "enabled"),
            ("[compress]\nrestitch = \"yes\"", "restitch"),
            ("[compress]\nquality = \"ultra\"", "quality"),
            ("[compress]\nquality = 3", "quality"),
            ("[compress]\ncontainer = \"png\"", "container"),
        ] {
            let e = parse(text).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Settings);
            assert!(e.message().contains(key), "{text}: {}", e.message());
        }
        let v = toml::Value::Integer(3);
        assert!(CompressSettings::from_stage_table(CompressSettings::DEFAULT, Some(&v)).is_err());
        let mut q = Quality::basic();
        q.fast_skip_threshold = 7;
        assert!(CompressSettings::with_quality(q).validate().is_err());
    }
}
