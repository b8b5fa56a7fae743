//! The re-stitch's settings and their presets: the kiln binary chooses one by its quality
//! preset (`services/kiln`, `preset.rs`), and the restitch job's parameters carry them.

use bcn::encode::Quality;

use crate::error::{Error, ErrorKind, Result};

/// Settings of [`crate::restitch_bc6h`]; the stitching points come from the [`stitch::StitchSettings`]
/// passed beside them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestitchSettings {
    /// `lambda_e`: weight of keeping each endpoint near the encoder's, in log value (default
    /// `0.01`).
    pub endpoint_weight: f64,
    /// `lambda_s`: weight of keeping each seam-block texel near the source, in log value
    /// (default `0.2`, near `stitch`'s `lambda = 0.1` on deviations over the mean, since a log
    /// deviation is about half the relative one at values near 1); keeps the RMSLE from
    /// growing. Measured (`QUALITY.md`, before [`Self::max_rmsle_rise`] existed): at `0.04` the
    /// Gauss-Newton step trades RMSLE for seam and RMSLE rose 33% to 76% over plain on 128x128
    /// to 512x512 pages, at `0.2` it rises about 1.5% with every seam within the bound;
    /// the bound now caps the rise whatever this weight.
    pub source_weight: f64,
    /// Gauss-Newton iterations of the continuous solve (default `4`).
    pub iterations: u32,
    /// Sweeps of the exact block-local refinement (index and endpoint-integer descent) over all
    /// seam blocks (default `2`).
    pub search_sweeps: u32,
    /// Whether each sweep also starts every seam block from ISPC re-encodings of a seam-closing
    /// target (mode, partition and indices free; default `true`).
    pub reencode: bool,
    /// The ISPC preset of those re-encodings (default [`Quality::very_slow`]).
    pub reencode_quality: Quality,
    /// The most the page set's RMSLE may rise over plain compression, as a fraction (default
    /// `0.05`: at most 5% above plain, half the 10%; `f64::INFINITY` turns the bound
    /// off). Enforced after the sweeps by reverting the changed blocks whose log error rose
    /// most (crate docs, "The RMSLE bound").
    pub max_rmsle_rise: f64,
}

impl Default for RestitchSettings {
    /// [`RestitchSettings::final_quality`].
    fn default() -> Self {
        Self::final_quality()
    }
}

impl RestitchSettings {
    /// Final bakes, and the default: the field docs' defaults, with ISPC re-encodings of the
    /// seam blocks.
    pub const fn final_quality() -> Self {
        Self {
            endpoint_weight: 0.01,
            source_weight: 0.2,
            iterations: 4,
            search_sweeps: 2,
            reencode: true,
            reencode_quality: Quality::very_slow(),
            max_rmsle_rise: 0.05,
        }
    }

    /// Draft bakes: as final.
    pub const fn draft() -> Self {
        Self::final_quality()
    }

    /// Preview bakes: no ISPC re-encodings (most of the re-stitch's time, `BENCH.md`); the
    /// continuous solve and the block refinement still close the seams.
    pub const fn preview() -> Self {
        Self {
            reencode: false,
            ..Self::final_quality()
        }
    }

    /// Checks that the weights are finite and positive and the counts at most 64.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("endpoint_weight", self.endpoint_weight),
            ("source_weight", self.source_weight),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::new(
                    ErrorKind::Settings,
                    format!("re-stitch {name} must be finite and > 0, got {v}"),
                ));
            }
        }
        if self.max_rmsle_rise.is_nan() || self.max_rmsle_rise < 0.0 {
            return Err(Error::new(
                ErrorKind::Settings,
                format!(
                    "re-stitch max_rmsle_rise must be >= 0 (a fraction of the plain RMSLE; \
                     infinity turns the bound off), got {}",
                    self.max_rmsle_rise
                ),
            ));
        }
        if self.iterations > 64 || self.search_sweeps > 64 {
            return Err(Error::new(
                ErrorKind::Settings,
                format!(
                    "re-stitch iterations ({}) and search_sweeps ({}) must be at most 64",
                    self.iterations, self.search_sweeps
                ),
            ));
        }
        Ok(())
    }
}
