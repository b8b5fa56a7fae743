//! The runtime model: what the game does with a pixel and a 3D LUT.
//!
//! ```text
//! input           shaper                      lookup                         output
//! sRGB code c  -> u = c / 255                 v = trilinear(L, u)            o = round(255 clamp(v, 0, 1))
//! linear x     -> u = (log2 x - lo)/(hi - lo)  (texel centres (i + 0.5) / N)  (8-bit UNORM target)
//!                 clamped to [0, 1]
//! ```
//!
//! The LUT `L` holds `N^3` RGB entries, index `r + N (g + N b)` (red fastest, as in a `.cube`
//! file and a volume texture's memory). The GPU samples a volume texture at texture coordinate
//! `t = u (N - 1) / N + 0.5 / N` (the usual scale and offset so that `u = 0` and `u = 1` land on
//! the first and last texel centres); its bilinear rule `x = t N - 0.5` then gives the lattice
//! position `p = u (N - 1)` on each axis, cell `i = min(floor p, N - 2)`, fraction `f = p - i`,
//! and the value is the trilinear blend of the cell's 8 entries with weights
//! `(1 - f_r or f_r)(1 - f_g or f_g)(1 - f_b or f_b)`. The entries are the values the GPU reads
//! from the LUT's [`Storage`] (an 8-bit or 10-bit UNORM code divided by its maximum, or a half
//! float): [`Lut::quantized`] gives them. The output is written to an 8-bit UNORM render target,
//! rounding to nearest, in the same encoding the LUT's values are in (display-encoded sRGB for
//! the usual grade: the LUT maps sRGB codes to sRGB codes).
//!
//! Why exact weights and not the GPU's 8-bit subtexel fraction? Hardware filters with a
//! fraction of 8 bits (D3D11 requires at least 6): the difference is below one output code for
//! N >= 17 and varies by vendor, so the model states the exact rule and the tests keep to it.

use half::f16;

use crate::error::{Error, ErrorKind, Result};

/// LUT sizes the crate accepts: 2 to 65 entries per axis (16, 17, 32, 33 and 65 are usual).
pub const SIZE_RANGE: std::ops::RangeInclusive<usize> = 2..=65;

/// How the LUT's entries are stored on the GPU; fixes the values it can hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Storage {
    /// `R8G8B8A8_UNORM`: codes 0..=255 per channel, value = code / 255.
    Rgba8,
    /// `R10G10B10A2_UNORM`: codes 0..=1023 per colour channel, value = code / 1023.
    Rgb10a2,
    /// `R16G16B16A16_FLOAT`: half floats (any sign; the output clamps).
    Rgba16f,
}

impl Storage {
    /// All storage formats, for tests and tables that loop over them.
    pub const ALL: [Self; 3] = [Self::Rgba8, Self::Rgb10a2, Self::Rgba16f];

    /// The name used on the command line and in reports.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Rgba8 => "rgba8",
            Self::Rgb10a2 => "rgb10a2",
            Self::Rgba16f => "rgba16f",
        }
    }

    /// Parses [`Storage::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The largest UNORM code, or `None` for half floats.
    const fn unorm_max(self) -> Option<u32> {
        match self {
            Self::Rgba8 => Some(255),
            Self::Rgb10a2 => Some(1023),
            Self::Rgba16f => None,
        }
    }

    /// The storage code nearest `v`: a UNORM code (`v` clamped to `[0, 1]`), or for half floats
    /// a signed integer that orders the finite halves (`+h` for the bits `h` of a non-negative
    /// half, `-(h & 0x7fff)` for a negative one), so that code plus or minus one is the next
    /// representable value. Not finite `v` gives code 0.
    pub fn code(self, v: f32) -> i32 {
        if !v.is_finite() {
            return 0;
        }
        match self.unorm_max() {
            Some(max) => (v.clamp(0.0, 1.0) * max as f32).round() as i32,
            None => {
                let bits = i32::from(f16::from_f32(v).to_bits());
                // Saturate at the largest finite half (0x7bff) rather than infinity.
                let magnitude = (bits & 0x7fff).min(0x7bff);
                if bits & 0x8000 != 0 {
                    -magnitude
                } else {
                    magnitude
                }
            }
        }
    }

    /// The value the GPU reads for `code` (see [`Storage::code`]).
    pub fn value(self, code: i32) -> f32 {
        match self.unorm_max() {
            Some(max) => code.clamp(0, max as i32) as f32 / max as f32,
            None => {
                let magnitude = code.unsigned_abs().min(0x7bff) as u16;
                let bits = if code < 0 {
                    magnitude | 0x8000
                } else {
                    magnitude
                };
                f16::from_bits(bits).to_f32()
            }
        }
    }

    /// Whether `code` is a valid code of this storage.
    pub fn is_valid_code(self, code: i32) -> bool {
        match self.unorm_max() {
            Some(max) => (0..=max as i32).contains(&code),
            None => code.unsigned_abs() <= 0x7bff,
        }
    }

    /// `v` rounded to the nearest value this storage holds.
    pub fn quantize(self, v: f32) -> f32 {
        self.value(self.code(v))
    }
}

/// How a pixel becomes a LUT coordinate in `[0, 1]` (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Shaper {
    /// The input is an 8-bit sRGB-encoded code `c`; `u = c / 255`.
    Srgb8,
    /// The input is linear HDR `x`; `u = (log2 x - min_stops) / (max_stops - min_stops)`,
    /// clamped to `[0, 1]` (zero and negative `x` give 0).
    Log2 {
        /// `log2` of the darkest value told apart (`u = 0`).
        min_stops: f32,
        /// `log2` of the brightest value (`u = 1`).
        max_stops: f32,
    },
}

impl Shaper {
    /// Checks that a log2 range is finite and increasing.
    pub fn validate(self) -> Result<()> {
        match self {
            Self::Srgb8 => Ok(()),
            Self::Log2 {
                min_stops,
                max_stops,
            } => {
                if min_stops.is_finite() && max_stops.is_finite() && min_stops < max_stops {
                    Ok(())
                } else {
                    Err(Error::new(
                        ErrorKind::InvalidSetting,
                        format!(
                            "log2 shaper range [{min_stops}, {max_stops}] must be finite and \
                             increasing"
                        ),
                    ))
                }
            }
        }
    }

    /// The LUT coordinate of one linear channel value (for [`Shaper::Srgb8`], `x` is the code
    /// divided by 255 already and is only clamped).
    pub fn coordinate(self, x: f32) -> f32 {
        match self {
            Self::Srgb8 => clamp01(x),
            Self::Log2 {
                min_stops,
                max_stops,
            } => {
                if x.is_nan() || x <= 0.0 {
                    return 0.0;
                }
                clamp01((x.log2() - min_stops) / (max_stops - min_stops))
            }
        }
    }
}

fn clamp01(x: f32) -> f32 {
    if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) }
}

/// The coordinate of an 8-bit code: `c / 255`.
pub fn code_coordinate(c: u8) -> f32 {
    f32::from(c) / 255.0
}

/// The 8-bit UNORM output code of `v`: `round(255 clamp(v, 0, 1))` (not finite gives 0).
pub fn output_code(v: f32) -> u8 {
    (clamp01(v) * 255.0).round() as u8
}

/// Cell and fraction along one axis of a LUT of `size` entries: `p = u (N - 1)`,
/// `i = min(floor p, N - 2)`, `f = p - i`. `u` is clamped to `[0, 1]`.
#[inline]
pub fn axis_cell(u: f32, size: usize) -> (usize, f32) {
    let p = clamp01(u) * (size - 1) as f32;
    let i = (p.floor() as usize).min(size - 2);
    (i, p - i as f32)
}

/// A 3D LUT: `size^3` RGB entries, red fastest (index `r + N (g + N b)`).
#[derive(Debug, Clone, PartialEq)]
pub struct Lut {
    size: usize,
    entries: Vec<[f32; 3]>,
}

impl Lut {
    /// A LUT from its entries (red fastest). Errors if `size` is outside [`SIZE_RANGE`], the
    /// count is not `size^3`, or an entry is not finite.
    pub fn from_entries(size: usize, entries: Vec<[f32; 3]>) -> Result<Self> {
        check_size(size)?;
        if entries.len() != size * size * size {
            return Err(Error::new(
                ErrorKind::InvalidSetting,
                format!(
                    "a LUT of size {size} has {} entries, got {}",
                    size * size * size,
                    entries.len()
                ),
            ));
        }
        if let Some(i) = entries
            .iter()
            .position(|e| e.iter().any(|v| !v.is_finite()))
        {
            return Err(Error::new(
                ErrorKind::InvalidSetting,
                format!("LUT entry {i} is not finite: {:?}", entries[i]),
            ));
        }
        Ok(Self { size, entries })
    }

    /// The identity: entry `(r, g, b)` is `(r, g, b) / (N - 1)`.
    pub fn identity(size: usize) -> Result<Self> {
        Self::from_fn(size, |r, g, b| {
            let s = (size - 1) as f32;
            [r as f32 / s, g as f32 / s, b as f32 / s]
        })
    }

    /// A LUT whose entry `(r, g, b)` is `f(r, g, b)`.
    pub fn from_fn(
        size: usize,
        mut f: impl FnMut(usize, usize, usize) -> [f32; 3],
    ) -> Result<Self> {
        check_size(size)?;
        let mut entries = Vec::with_capacity(size * size * size);
        for b in 0..size {
            for g in 0..size {
                for r in 0..size {
                    entries.push(f(r, g, b));
                }
            }
        }
        Self::from_entries(size, entries)
    }

    /// Entries per axis.
    pub fn size(&self) -> usize {
        self.size
    }

    /// The entries, red fastest.
    pub fn entries(&self) -> &[[f32; 3]] {
        &self.entries
    }

    /// Entry `(r, g, b)`.
    pub fn get(&self, r: usize, g: usize, b: usize) -> [f32; 3] {
        self.entries[r + self.size * (g + self.size * b)]
    }

    /// Every entry rounded to what `storage` holds: the LUT as the GPU reads it.
    pub fn quantized(&self, storage: Storage) -> Self {
        Self {
            size: self.size,
            entries: self
                .entries
                .iter()
                .map(|e| e.map(|v| storage.quantize(v)))
                .collect(),
        }
    }

    /// Trilinear lookup at coordinate `u` in `[0, 1]^3` (see the module docs), in f32 as a GPU.
    pub fn sample(&self, u: [f32; 3]) -> [f32; 3] {
        let n = self.size;
        let (ir, fr) = axis_cell(u[0], n);
        let (ig, fg) = axis_cell(u[1], n);
        let (ib, fb) = axis_cell(u[2], n);
        let base = ir + n * (ig + n * ib);
        let corner = |k: usize| &self.entries[base + (k & 1) + n * (((k >> 1) & 1) + n * (k >> 2))];
        [0, 1, 2].map(|c| blend([fr, fg, fb], std::array::from_fn(|k| corner(k)[c])))
    }

    /// The runtime model for an 8-bit sRGB pixel: lookup at `code / 255`, 8-bit output.
    pub fn apply_srgb8(&self, rgb: [u8; 3]) -> [u8; 3] {
        self.sample(rgb.map(code_coordinate)).map(output_code)
    }

    /// The runtime model for a linear HDR pixel through `shaper`, 8-bit output.
    pub fn apply_linear(&self, shaper: Shaper, rgb: [f32; 3]) -> [u8; 3] {
        self.sample(rgb.map(|x| shaper.coordinate(x)))
            .map(output_code)
    }
}

/// The trilinear blend of a cell's 8 corner values (corner `k` at offset `(k & 1, (k >> 1) & 1,
/// k >> 2)`) at fractions `f`, summed in corner order in f32: the one definition the runtime
/// model and the polish share, so that they round identically.
#[inline]
pub fn blend(f: [f32; 3], corners: [f32; 8]) -> f32 {
    let mut out = 0.0f32;
    for (k, v) in corners.iter().enumerate() {
        let w = (if k & 1 == 1 { f[0] } else { 1.0 - f[0] })
            * (if (k >> 1) & 1 == 1 { f[1] } else { 1.0 - f[1] })
            * (if k >> 2 == 1 { f[2] } else { 1.0 - f[2] });
        out += w * v;
    }
    out
}

pub(crate) fn check_size(size: usize) -> Result<()> {
    if SIZE_RANGE.contains(&size) {
        Ok(())
    } else {
        Err(Error::new(
            ErrorKind::InvalidSetting,
            format!(
                "LUT size {size} is outside {}..={}",
                SIZE_RANGE.start(),
                SIZE_RANGE.end()
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The identity LUT maps every 8-bit code to itself at every size (exact lattice rule).
    #[test]
    fn identity_lut_is_identity_on_codes() {
        for n in [2, 16, 17, 33, 65] {
            let lut = Lut::identity(n).unwrap();
            for c in (0..=255u8).step_by(3) {
                let rgb = [c, 255 - c, c / 2];
                assert_eq!(lut.apply_srgb8(rgb), rgb, "size {n}");
            }
        }
    }

    /// Storage codes round-trip and neighbours are one representable step apart.
    #[test]
    fn storage_codes_round_trip() {
        for s in Storage::ALL {
            for v in [0.0f32, 0.25, 0.5, 1.0 / 3.0, 1.0] {
                let c = s.code(v);
                assert_eq!(s.code(s.value(c)), c, "{s:?} {v}");
                if s.is_valid_code(c + 1) {
                    assert!(s.value(c + 1) > s.value(c));
                }
            }
        }
        assert_eq!(
            Storage::Rgba8.value(Storage::Rgba8.code(0.5)),
            128.0 / 255.0
        );
        assert_eq!(Storage::Rgba16f.value(-1), -f16::from_bits(1).to_f32());
        assert_eq!(Storage::from_name("rgb10a2"), Some(Storage::Rgb10a2));
    }

    /// The log2 shaper maps its range onto [0, 1] and clamps outside it.
    #[test]
    fn log2_shaper_maps_its_range() {
        let s = Shaper::Log2 {
            min_stops: -8.0,
            max_stops: 4.0,
        };
        s.validate().unwrap();
        assert_eq!(s.coordinate(2f32.powi(-8)), 0.0);
        assert_eq!(s.coordinate(16.0), 1.0);
        assert!((s.coordinate(2f32.powi(-2)) - 0.5).abs() < 1e-6);
        assert_eq!(s.coordinate(0.0), 0.0);
        assert_eq!(s.coordinate(1e9), 1.0);
        assert!(
            Shaper::Log2 {
                min_stops: 1.0,
                max_stops: 1.0
            }
            .validate()
            .is_err()
        );
    }
}
