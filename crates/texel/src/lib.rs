//! Conservative UV-space rasterization of lightmap charts into texel sample points.
//!
//! Given a page of the atlas [`atlas::Layout`], every triangle of every node in the page is
//! rasterized in texel space: a texel that the triangle touches is *covered*, and gets one
//! [`SamplePoint`] per touching triangle, at the centroid of the triangle-texel overlap, with its
//! world position, interpolated shading normal, geometric normal and triangle id. The bake traces
//! from those points; texels no triangle touches are never baked.
//!
//! Conventions (shared by every stage): texel `(i, j)` spans `u` in `[i/w, (i+1)/w)` and `v` in
//! `[j/h, (j+1)/h)`, so its centre is at `((i + 0.5)/w, (j + 0.5)/h)` and image row 0 is `v = 0`
//! (glTF's convention).
//!
//! *Touches* means: the triangle overlaps the texel square shrunk by [`TOUCH_EPSILON`] texels on
//! each side, or the texel holds the triangle's centroid. The tolerance absorbs the rounding of
//! UVs authored on texel boundaries (a chart edge at `u = 2/48` is not 2.0000001 texels in);
//! the centroid rule guarantees that a triangle smaller than the tolerance still covers a texel.
//!
//! Main types: [`PageRaster`] (per-texel chart ids and sample points), [`RasterTriangle`] (the
//! input of the core [`rasterize`]); [`rasterize_page`] adapts a scene page; [`dilate`] fills
//! uncovered or invalid texels from their chart's neighbours.
//!
//! ```
//! use glam::{DVec2, Vec3};
//! use texel::{RasterTriangle, rasterize};
//! // One triangle covering the lower-left half of a 4x4 page.
//! let tri = RasterTriangle {
//!     uv: [DVec2::new(0.0, 0.0), DVec2::new(4.0, 0.0), DVec2::new(0.0, 4.0)],
//!     position: [Vec3::ZERO, Vec3::X, Vec3::Z],
//!     normal: [Vec3::Y; 3],
//!     chart: 0,
//!     triangle: 0,
//!     clip: [0, 0, 4, 4],
//! };
//! let raster = rasterize(4, 4, &[tri]);
//! // Rows 0..4 hold 4, 3, 2, 1 fully or partly covered texels, plus the diagonal's neighbours.
//! assert_eq!(raster.covered_texels(), 10);
//! raster.validate().unwrap();
//! ```
//!
//! Why these dependencies: `scene` (the imported level's triangles and normals), `atlas` (the
//! pages and regions it rasterizes), `glam` (vectors), `serde` (the page raster is the
//! `kiln.raster` job artifact).

mod dilate;
mod raster;

pub use dilate::dilate;
pub use raster::{
    ChartOverlap, PageRaster, RasterTriangle, SamplePoint, TOUCH_EPSILON, UNCOVERED,
    overlap_polygon, rasterize, rasterize_page,
};
