//! The lightmap atlas of a level: which texels of which page each mesh instance gets.
//!
//! Every node that receives light and has lightmap UVs gets its own rectangle of a page: the part
//! of its UV square its charts use, at its texel density (or its `resolution`), on sides and
//! origins that are multiples of 4 so that no 4x4 compression block straddles two nodes; the
//! rectangles are packed by MaxRects ([`pack`]) into as few power-of-two pages as the page size
//! allows, and each node's triangles are grouped into charts (connected in UV space). The
//! formulas, the packing rule and how BC blocks stay within charts are in
//! [`layout`](mod@layout)'s docs.
//!
//! Main types: [`Layout`] (the pages and each node's region, with what the layout warned about),
//! [`Page`], [`Region`] (its texel map `to_texel`, `scale_offset`, the manifest's
//! `lightmapScaleOffset`, and the chart of every triangle); [`layout()`] computes it from an imported [`scene::Scene`], and
//! [`Layout::validate`] checks its invariants.
//!
//! ```
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("quad.gltf");
//! scene::procedural::open_quad(16).write(&path).unwrap();
//! let level = scene::import(&path).unwrap();
//! let layout = atlas::layout(&level);
//! assert_eq!(layout.pages[0].width, 16);
//! assert_eq!(layout.regions[0].as_ref().unwrap().scale_offset, [1.0, 1.0, 0.0, 0.0]);
//! let s = &level.settings.layout;
//! layout.validate(s.page_size, s.padding).unwrap();
//! ```
//!
//! Why a crate of its own: the layout is the stage after import (its own job, `kiln.layout`),
//! and what the raster, the bake, the projection and the seams all read; `scene` stays the
//! import. The `[layout]` settings stay in `scene` ([`scene::settings::LayoutSettings`]): they
//! are part of the level's sidecar, parsed and digested with it, and the lightmap UV generation
//! ([`scene::unwrap`]) reads the same density and page size to unwrap at the resolution the
//! region will have, so it needs the settings but nothing of this crate.
//!
//! Why these dependencies: `scene` (the imported level it lays out, its `Warning`, and
//! `scene::bulk` for the triangle charts' artifact encoding), `glam` (UV vectors), `serde` (the
//! layout is the `kiln.layout` job artifact).

pub mod layout;
pub mod pack;

pub use layout::{Layout, Page, Region, charts, layout};
