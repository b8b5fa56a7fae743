//! Bake settings: sample counts, bounces, seed, adaptive-sampling target; presets and the
//! sidecar's `[bake]` section.

use crate::denoise::DenoiseSettings;
use crate::error::{Error, ErrorKind};

/// Samples are taken in rounds of this many per texel; adaptive sampling decides between rounds.
pub const ROUND: u32 = 16;

/// How a page is baked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BakeSettings {
    /// Samples per texel before adaptive sampling may stop a texel (rounded up to whole rounds of
    /// [`ROUND`], and at least two rounds, so the batch-means error estimate exists).
    pub min_samples: u32,
    /// Samples per texel never exceeded (at least 1).
    pub max_samples: u32,
    /// Diffuse bounces after the texel: 0 is direct light only.
    pub bounces: u32,
    /// Seed of every texel's random sequence.
    pub seed: u64,
    /// Relative standard error of a texel's `E_N` (luminance, at its normal; the 99% upper
    /// confidence bound of the batch-means estimate, see [`crate::integrator`]) under which it
    /// stops sampling. 0 disables adaptive sampling (every texel takes `max_samples`).
    pub error_target: f32,
    /// Paths are continued by Russian roulette after this many bounces.
    pub russian_roulette_after: u32,
    /// Whether a texel all of whose first `min_samples` samples are black stops there (when
    /// adaptive sampling is on) instead of sampling on to `max_samples`: on in
    /// [`BakeSettings::preview`] (after 32) and [`BakeSettings::final_quality`] (after 256),
    /// not in `draft` (after 64). Its cost and gain are in [`crate::integrator`], "Black
    /// texels".
    pub stop_black_texels: bool,
    /// How a baked page is filtered across texels ([`bake_page`](crate::bake_page) applies
    /// it; a tiled bake passes it to [`merge_tiles`](crate::merge_tiles)).
    pub denoise: DenoiseSettings,
}

impl BakeSettings {
    /// On-save preview: seconds, noisy.
    pub const fn preview() -> Self {
        BakeSettings {
            min_samples: 32,
            max_samples: 64,
            bounces: 2,
            seed: 0,
            error_target: 0.05,
            russian_roulette_after: 1,
            stop_black_texels: true,
            denoise: DenoiseSettings::DEFAULT,
        }
    }

    /// Iteration quality.
    pub const fn draft() -> Self {
        BakeSettings {
            min_samples: 64,
            max_samples: 256,
            bounces: 3,
            seed: 0,
            error_target: 0.02,
            russian_roulette_after: 2,
            stop_black_texels: false,
            denoise: DenoiseSettings::DEFAULT,
        }
    }

    /// Shipping quality.
    pub const fn final_quality() -> Self {
        BakeSettings {
            min_samples: 256,
            max_samples: 1024,
            bounces: 5,
            seed: 0,
            error_target: 0.01,
            russian_roulette_after: 3,
            stop_black_texels: true,
            denoise: DenoiseSettings::DEFAULT,
        }
    }

    /// Every preset with its name, for tests and tables.
    pub const fn all() -> [(&'static str, Self); 3] {
        [
            ("preview", Self::preview()),
            ("draft", Self::draft()),
            ("final", Self::final_quality()),
        ]
    }

    /// `base` overridden by the sidecar's `[bake]` table: `samples` (the maximum; the minimum
    /// becomes `samples / 4`, at least one round, unless `min_samples` is given too), `bounces`,
    /// `seed`, `error_target`, `russian_roulette_after`, `stop_black_texels`. Unknown keys are
    /// errors (a typo must not pass silently).
    pub fn from_stage_table(base: Self, table: Option<&toml::Value>) -> Result<Self, Error> {
        let Some(table) = table else {
            return Ok(base);
        };
        let t = table.as_table().ok_or_else(|| {
            Error::new(
                ErrorKind::InvalidSetting,
                "[bake] must be a table of settings (samples, bounces, seed, error_target)",
            )
        })?;
        let mut s = base;
        let mut min_given = false;
        for (key, value) in t {
            let int = |lo: i64, hi: i64| -> Result<i64, Error> {
                match value.as_integer() {
                    Some(v) if (lo..=hi).contains(&v) => Ok(v),
                    _ => Err(Error::new(
                        ErrorKind::InvalidSetting,
                        format!("[bake] {key} = {value}: expected an integer in {lo}..={hi}"),
                    )),
                }
            };
            match key.as_str() {
                "samples" => s.max_samples = int(1, 1 << 20)? as u32,
                "min_samples" => {
                    s.min_samples = int(1, 1 << 20)? as u32;
                    min_given = true;
                }
                "bounces" => s.bounces = int(0, 64)? as u32,
                "russian_roulette_after" => s.russian_roulette_after = int(0, 64)? as u32,
                "seed" => s.seed = int(0, i64::MAX)? as u64,
                "stop_black_texels" => {
                    s.stop_black_texels = value.as_bool().ok_or_else(|| {
                        Error::new(
                            ErrorKind::InvalidSetting,
                            format!("[bake] stop_black_texels = {value}: expected true or false"),
                        )
                    })?
                }
                // How the page is cut into jobs, not how a texel is baked: `TileSettings`; how
                // the baked page is filtered: `DenoiseSettings`.
                "tile_texels" | "denoise_radius" | "denoise_k" => {}
                "error_target" => {
                    let v = value
                        .as_float()
                        .or_else(|| value.as_integer().map(|i| i as f64));
                    match v {
                        Some(v) if v.is_finite() && (0.0..=1.0).contains(&v) => {
                            s.error_target = v as f32
                        }
                        _ => {
                            return Err(Error::new(
                                ErrorKind::InvalidSetting,
                                format!(
                                    "[bake] error_target = {value}: expected a number in [0, 1] \
                                     (a relative standard error, e.g. 0.02)"
                                ),
                            ));
                        }
                    }
                }
                other => {
                    return Err(Error::new(
                        ErrorKind::InvalidSetting,
                        format!(
                            "[bake] has an unknown key {other:?}; known: samples, min_samples, \
                             bounces, seed, error_target, russian_roulette_after, \
                             stop_black_texels, tile_texels, denoise_radius, denoise_k"
                        ),
                    ));
                }
            }
        }
        s.denoise = DenoiseSettings::from_stage_table(s.denoise, Some(table))?;
        if t.contains_key("samples") && !min_given {
            s.min_samples = (s.max_samples / 4).max(ROUND).min(s.max_samples);
        }
        s.validate()?;
        Ok(s)
    }

    /// Checks `1 <= min_samples <= max_samples` and a finite error target in `[0, 1]`.
    pub fn validate(&self) -> Result<(), Error> {
        if self.max_samples == 0 || self.min_samples == 0 || self.min_samples > self.max_samples {
            return Err(Error::new(
                ErrorKind::InvalidSetting,
                format!(
                    "bake samples: need 1 <= min_samples ({}) <= max_samples ({})",
                    self.min_samples, self.max_samples
                ),
            ));
        }
        if !(self.error_target.is_finite() && (0.0..=1.0).contains(&self.error_target)) {
            return Err(Error::new(
                ErrorKind::InvalidSetting,
                format!("bake error_target {} must be in [0, 1]", self.error_target),
            ));
        }
        Ok(())
    }

    /// The settings `bake_page` actually uses: sample counts clamped into a valid range, a
    /// non-finite error target treated as 0 (no adaptive stop).
    pub(crate) fn sanitized(&self) -> Self {
        let max = self.max_samples.max(1);
        let min = self.min_samples.clamp(1, max);
        let target = if self.error_target.is_finite() {
            self.error_target.clamp(0.0, 1.0)
        } else {
            0.0
        };
        BakeSettings {
            min_samples: min,
            max_samples: max,
            error_target: target,
            ..*self
        }
    }
}

impl Default for BakeSettings {
    fn default() -> Self {
        Self::draft()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every preset is valid, and quality grows from preview to final.
    #[test]
    fn presets_are_valid_and_ordered() {
        for (name, s) in BakeSettings::all() {
            s.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        let [p, d, f] = BakeSettings::all().map(|(_, s)| s);
        assert!(p.max_samples < d.max_samples && d.max_samples < f.max_samples);
        assert!(p.error_target > d.error_target && d.error_target > f.error_target);
    }

    /// `samples = 400` sets the maximum to 400 and the minimum to 100 (a quarter); other keys
    /// override; a typo or a bad value is an error naming the key.
    #[test]
    fn stage_table_overrides() {
        let t: toml::Value =
            toml::from_str("samples = 400\nbounces = 7\nseed = 9\nerror_target = 0.5").unwrap();
        let s = BakeSettings::from_stage_table(BakeSettings::preview(), Some(&t)).unwrap();
        assert_eq!(
            (s.max_samples, s.min_samples, s.bounces, s.seed),
            (400, 100, 7, 9)
        );
        assert_eq!(s.error_target, 0.5);
        assert!(s.stop_black_texels, "the preview's own");
        let t: toml::Value = toml::from_str("stop_black_texels = true").unwrap();
        let s = BakeSettings::from_stage_table(BakeSettings::draft(), Some(&t)).unwrap();
        assert!(s.stop_black_texels && !BakeSettings::draft().stop_black_texels);
        let t: toml::Value = toml::from_str("stop_black_texels = false").unwrap();
        let s = BakeSettings::from_stage_table(BakeSettings::final_quality(), Some(&t)).unwrap();
        assert!(!s.stop_black_texels && BakeSettings::final_quality().stop_black_texels);
        let none = BakeSettings::from_stage_table(BakeSettings::draft(), None).unwrap();
        assert_eq!(none, BakeSettings::draft());
        for bad in [
            "sampels = 3",
            "samples = -1",
            "error_target = \"x\"",
            "bounces = 1000",
            "stop_black_texels = 1",
        ] {
            let t: toml::Value = toml::from_str(bad).unwrap();
            let e = BakeSettings::from_stage_table(BakeSettings::draft(), Some(&t)).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::InvalidSetting);
            let key = bad.split(' ').next().unwrap();
            assert!(e.message().contains(key), "{bad}: {e}");
        }
    }
}
