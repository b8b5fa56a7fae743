//! Colour grading by least squares: fit the 3D LUT that makes the game's rendering of a
//! screenshot match the image an artist graded in an editor.
//!
//! The classic workflow embeds an identity strip in a screenshot, grades it, and reads the LUT
//! back from the graded strip ([`extract`]). The game then does not reproduce the editor's
//! image: the strip's colours are 8-bit codes rather than lattice points, the graded strip is 8
//! bits and the LUT's storage quantizes again, and trilinear filtering between lattice points
//! is nobody's concern. [`fit()`] instead treats the LUT's entries as unknowns and minimizes the
//! squared difference between the graded image and the runtime model's output over every pixel
//! (sparse least squares with a smoothness term, faer's Cholesky), then quantizes to the storage
//! format and polishes the quantized entries.
//!
//! Main types:
//! - [`Lut`]: `N^3` RGB entries with the runtime model ([`Lut::apply_srgb8`],
//!   [`Lut::apply_linear`] through a [`Shaper`]; [`model`] states the rule), [`Storage`] the
//!   formats it lives in (RGBA8 UNORM, RGB10A2, RGBA16F).
//! - [`Pairs`] collects source/graded pixel pairs, [`fit()`] solves them into a [`Fit`]
//!   ([`fit`](mod@fit) module docs: the objective, the polish, why normal equations).
//! - [`Rgb8Image`] with PNG in and out ([`read_png`]: what is accepted), [`identity_strip`],
//!   [`extract`]; [`write`](mod@write) for `.cube`, strip PNG, 3D DDS and KTX2; [`code_error`]
//!   for the report.
//!
//! ```
//! use grade::{FitSettings, Lut, Pairs, Rgb8Image, Storage, fit};
//!
//! // A screenshot and its grade (here: the grade is a known LUT, a darkening gamma).
//! let source = Rgb8Image::from_fn(64, 64, |x, y| [(x * 4) as u8, (y * 4) as u8, ((x + y) * 2) as u8]);
//! let grade = Lut::from_fn(9, |r, g, b| [r, g, b].map(|i| (i as f32 / 8.0).powf(1.5)))?;
//! let target = source.graded(&grade);
//!
//! let mut pairs = Pairs::new();
//! pairs.add_pair(&source, &target)?;
//! let fitted = fit(&pairs, &FitSettings::new(9, Storage::Rgba8))?;
//! let error = grade::code_error(&fitted.lut, &source, &target);
//! assert!(error.mean_codes < 0.5, "{error:?}");
//! # Ok::<(), grade::Error>(())
//! ```
//!
//! Dependencies: `lsq` (the sparse Cholesky of the direct solve, `lsq::cholesky` with faer's
//! AMD ordering, and `lsq::cg`, the conjugate gradient warm-started from the coarse fit: the
//! same faer calls the fit made itself, so the same bytes), `faer` (the matrices), `formats`
//! (atomic writes, the RGBA16F DDS/KTX2 writers), `png` (the workspace's PNG codec), `half` (RGBA16F values), `rayon` (the three
//! channels are polished in parallel; each is deterministic alone, so the bytes do not depend
//! on the thread count), `serde`/`serde_json` (the report).
//!
//! References: Adobe, "Cube LUT Specification" 1.0 (2013); the D3D11 functional specification,
//! section 7.18 (texture filtering, texel centres at `(i + 0.5) / N`).

/// Version of what the fit computes, for cache keys: raise it when the same pixels and
/// settings would give other bytes. 2: the report has CIEDE2000.
pub const VERSION: u32 = 2;

mod error;
pub mod fit;
pub mod image;
pub mod model;
pub mod report;
pub mod write;

pub use error::{Error, ErrorKind, Result};
pub use fit::{Fit, FitSettings, FitStats, Pairs, fit};
pub use image::{
    Rgb8Image, extract, identity_strip, lattice_code, png_from_bytes, png_to_bytes, read_png,
    write_png,
};
pub use model::{Lut, SIZE_RANGE, Shaper, Storage};
pub use report::{CodeError, code_error};
pub use write::{cube_to_string, parse_cube, write_all, write_cube};
