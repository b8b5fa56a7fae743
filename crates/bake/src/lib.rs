//! The GI integrator of Kiln: per covered lightmap texel, path-traced incoming radiance
//! projected on real L2 spherical harmonics (27 floats, RGB), deterministic for any thread
//! count.
//!
//! A level is prepared once as a [`BakeScene`] (BVH over the casting triangles, materials,
//! emitters sampled by power, lights, the sky with its importance sampler); each atlas page's
//! [`texel::PageRaster`] is then baked by [`bake_page`] into a [`PageBake`]: SH coefficients
//! per texel, the irradiance at each texel's normal with the exact cosine (`E_N`, from the same
//! samples), the valid mask (covered and not inside geometry) and [`PageStats`]. How hard it
//! tries is [`BakeSettings`] (presets [`BakeSettings::preview`], [`BakeSettings::draft`],
//! [`BakeSettings::final_quality`], or the sidecar's `[bake]`); the sky is a [`Sky`].
//!
//! The light transport, the estimator and the adaptive sampler are documented in
//! [`integrator`]; the random sequences and sampling routines in [`sampling`]; the sky
//! mapping in [`sky`]. A page may also be baked as tiles, bands of its rows baked apart and
//! merged into the same bytes ([`tile`]: the pipeline's bake tile jobs).
//!
//! Architecture invariant: `bake` does no IO (the CLI loads files and writes outputs) and
//! holds no shared mutable state that reaches its output.
//!
//! ```
//! use bake::{BakeScene, BakeSettings, Sky, bake_page};
//! // An open quad facing +Y under a uniform sky of radiance 1: irradiance pi everywhere.
//! let level = fixtures::import(&scene::procedural::open_quad(8)).unwrap();
//! let layout = atlas::layout(&level);
//! let raster = texel::rasterize_page(&level, &layout, 0);
//! let scene = BakeScene::new(&level, Sky::Constant([1.0; 3])).unwrap();
//! let settings = BakeSettings { min_samples: 256, max_samples: 256, ..BakeSettings::preview() };
//! let page = bake_page(&scene, &raster, 0, &settings, &|_, _| {});
//! let sh = sh::ShRgb::from_slice(&page.sh[..27]).unwrap();
//! let e = sh.eval_irradiance(glam::Vec3::Y);
//! assert!((e[1] / std::f32::consts::PI - 1.0).abs() < 0.01, "{e:?}");
//! // E_N, the exact-cosine irradiance at the normal, agrees under a uniform sky.
//! assert!((page.irradiance[1] / std::f32::consts::PI - 1.0).abs() < 0.01);
//! assert_eq!(page.stats.covered_texels, 64);
//! ```
//!
//! Why these dependencies: `scene`, `texel`, `trace`, `sh` (the pipeline's own stages),
//! `glam` (vectors, shared with them), `rayon` (texel parallelism), `toml` (the sidecar's
//! `[bake]` and `[sky]` tables), `serde` (the `kiln.sky` artifact, `sky.rs`), `pipeline` (the stage's
//! version constant), `sampling` (the sampling routines). Test levels are the dev-only crate
//! `fixtures`.

// Index loops over coefficient k and channel c mirror the formulas and the coefficient-major
// layout (as in `sh`).
#![allow(clippy::needless_range_loop)]

mod bake_scene;
mod denoise;
mod error;
mod footprint;
pub mod integrator;
mod path;
mod rounds;
pub mod sampling;
mod settings;
pub mod sky;
pub mod tile;

pub use bake_scene::BakeScene;
pub use denoise::DenoiseSettings;
pub use error::{Error, ErrorKind};
pub use integrator::{
    IRRADIANCE_FLOATS, LIGHT_FLOATS, PageBake, PageStats, SH_FLOATS, TexelBake, bake_page,
    bake_page_cancellable,
};
pub use settings::{BakeSettings, ROUND};
pub use sky::{Sky, SkySampler};
pub use tile::{TileBake, TileSettings, bake_tile, merge_tiles, plan_tiles};

/// Version of the bake's output for given inputs: the bake stage's one version constant,
/// [`pipeline::BAKE_VERSION`] (its history is there). Bump that whenever a change to the
/// integrator changes the baked values, so that cached bakes keyed on it are not reused.
pub const VERSION: u32 = pipeline::BAKE_VERSION;
