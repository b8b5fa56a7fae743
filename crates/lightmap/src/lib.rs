//! Direction filtering and projection of baked SH lightmaps to ambient + directional light.
//!
//! The bake leaves, per texel of an atlas page, the L2 SH of incoming radiance (27 floats). This
//! crate turns a page of it into the three runtime layers of "Lighting Technology of The Last of
//! Us" (Iwanicki, SIGGRAPH 2013): `I(n) = C_amb + C_dir max(n . L, 0)`. It finds each texel's
//! dominant direction, low-pass filters the directions within each chart (weighted by their
//! strength), optionally refines them, fits C_amb and C_dir with `sh`'s least-squares fitter (held
//! to the bake's irradiance at the normal when it is given), and dilates the layers past chart borders so bilinear sampling never fetches black.
//!
//! Main types:
//! - [`TexelFrame`]: per-texel normal, chart and validity, from a [`texel::PageRaster`].
//! - [`ProjectSettings`]: domain, filter radius, refinement, anchor, lights; from the sidecar's
//!   `[project]` table.
//! - [`project()`] → [`Projected`] (the layers and [`ProjectStats`]); [`project_with_irradiance`]
//!   with the bake's irradiance at the normal as the fit's anchor; [`project_with_lights`] also
//!   with the bake's dominant baked light per texel, kept exact; [`filter_directions`] alone.
//!
//! Architecture invariant: `lightmap` does no IO and knows nothing about file formats; every
//! output but the timing is a deterministic function of its inputs, on any thread count
//! (per-texel results, fixed-order sums).
//!
//! ```
//! use glam::Vec3;
//! use lightmap::{ProjectSettings, TexelFrame, project};
//! use sh::ShRgb;
//!
//! // A 4x4 flat chart facing up, lit by a sun at 60 degrees from the normal.
//! let frame = TexelFrame::uniform(4, 4, Vec3::Y);
//! let sun = Vec3::new(3f32.sqrt(), 1.0, 0.0).normalize(); // tan(60 deg) = sqrt(3)
//! let texel = ShRgb::project_direction(sun, [2.0, 2.0, 2.0])?.to_flat();
//! let sh: Vec<f32> = (0..16).flat_map(|_| texel).collect();
//!
//! let out = project(&sh, &frame, &ProjectSettings::default_settings())?;
//! assert!(out.direction[5].distance(sun) < 1e-5);
//! assert!(out.directional[5][0] > out.ambient[5][0]);
//! assert_eq!(out.stats.texels, 16);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Why these dependencies: `sh` (the SH maths and the ambient + directional fit), `texel` (the
//! page raster's charts, which filtering never mixes, and dilation), `glam` (vectors), `rayon`
//! (texels in parallel, bytes independent of the thread count), `toml` (the sidecar's
//! `[project]` table).

mod anchor;
mod error;
pub mod filter;
mod frame;
pub mod project;
mod settings;

pub use error::{Error, ErrorKind};
pub use filter::filter_directions;
pub use frame::TexelFrame;
pub use project::{
    AnchorStats, DILATION_RINGS, FitErrors, IRRADIANCE_FLOATS, LIGHT_FLOATS, LIGHT_SHARE_HIGH,
    LIGHT_SHARE_LOW, LightStats, NORMAL_ERROR_FLOOR, ProjectStats, Projected, SH_FLOATS,
    direction_and_strength, project, project_with_irradiance, project_with_lights,
};
pub use settings::{Anchor, Lights, MAX_FILTER_RADIUS, ProjectSettings};
