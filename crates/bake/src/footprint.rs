//! Where a texel's samples start: spread over the central box of the texel, as a texel's value
//! is the mean irradiance over the surface about its centre, not the value at one point.
//!
//! The raster gives each covered texel one sample point per triangle that overlaps it, with the
//! triangle's corners in the texel's unit square ([`texel::SamplePoint::footprint`]). A sample
//! starts at a point `q` uniform over the covered part of the box `B` of side
//! [`FOOTPRINT_WIDTH`] (half a texel) about the texel's centre, lifted onto its triangle
//! (position and shading normal interpolated at `q`'s barycentrics), so the texel estimates
//!
//! ```text
//! value = 1 / |A| integral over A of E(x, n(x)) dx,     A = the covered part of B on the surface
//! ```
//!
//! Where the triangles leave none of the box (a texel at a chart's border, covered only at a
//! corner), `B` is the whole texel.
//!
//! Why a box, and why half a texel:
//! - One point (the centroid, as before) gives, where a shadow edge crosses the texel, the lit
//!   or the shadowed value by which side the centre falls: a sun's edge aliases into a
//!   staircase of whole texels, and every texel on it is off the surface's mean by up to the
//!   edge's contrast.
//! - A lightmap is read through bilinear filtering, a tent two texels wide; a box of the whole
//!   texel on top of it would blur a sun's edge over three texels. Half a texel keeps edges as
//!   sharp as the texel grid allows while averaging what the point missed.
//! - It is Cycles' footprint: its bake jitters each sample by `(filter - 1/2)` times the UV
//!   differentials, which Blender sets to half a pixel's (`bake_differentials`, `0.5f / A`):
//!   the central half of the pixel. Measured against Cycles in the sun room of
//!   `crates/bake/CYCLES.md` (1024 samples, `E_N`): one point 3.27%, a box of 1/4 texel 2.93%,
//!   1/2 texel 2.58%, the whole texel 4.49%; in the sky-lit and the emitter-lit scenes (soft
//!   edges) one point and the whole texel agree to 0.01 percentage points.
//!
//! `q` comes from the texel's sequence ([`crate::sampling::TexelSequence::jitter`]: a (0,
//! 2)-sequence scrambled apart from the gather's, its samples paired with the gather's at
//! random within each round), so each round of 16 also covers the box in a 4 x 4
//! stratification. Where `q` falls in no triangle (the uncovered part of a border texel), the
//! sample takes a piece of the overlap by area and a uniform point in it from hashed numbers
//! instead; both ways draw `q` uniformly over the covered area, so the estimate is unbiased.
//! Triangles of one chart that overlap in UV space (folded UVs) would count their common area
//! twice in the first way: such texels take the second way for every sample. A sliver that
//! only touches the texel (no area to clip) keeps the raster's point and weight.

use glam::{DVec2, Vec2, Vec3};
use texel::SamplePoint;

use crate::bake_scene::BakeScene;
use crate::sampling::sample_uniform_triangle;

/// Where one sample starts.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Start {
    pub position: Vec3,
    /// Unit shading normal.
    pub normal: Vec3,
    /// Unit geometric normal of the triangle.
    pub geometric_normal: Vec3,
}

/// One usable sample point's triangle, lifted.
struct Triangle<'a> {
    point: &'a SamplePoint,
    /// World corners and shading normals; `None`: the scene does not have the triangle the
    /// raster names, and every sample on it starts at the raster's point.
    corners: Option<([Vec3; 3], [Vec3; 3])>,
    /// Corners in the texel's unit square (f64), and `1 / (2 * signed area)`.
    uv: [DVec2; 3],
    inv_area2: f64,
}

/// A triangle of the fan of one overlap polygon, and the covered area up to and with it.
struct Piece {
    triangle: usize,
    uv: [DVec2; 3],
    area_end: f64,
}

/// A texel's footprint: the overlaps of its sample points' triangles with its central box (or
/// the whole texel).
pub(crate) struct Footprint<'a> {
    triangles: Vec<Triangle<'a>>,
    pieces: Vec<Piece>,
    /// Whether a point of the box lies in at most one triangle (the overlaps sum to at most
    /// the box), so that looking `q` up is uniform over the covered area.
    lookup: bool,
    /// The box of the texel's square the samples cover: `[lo, lo + size]^2`.
    lo: f64,
    size: f64,
}

impl<'a> Footprint<'a> {
    /// The footprint of the usable sample points `points` of one texel: their overlaps with
    /// the central box of side [`FOOTPRINT_WIDTH`], or with the whole texel where they leave
    /// none of that box.
    pub fn new(scene: &BakeScene, points: &[&'a SamplePoint]) -> Self {
        let w = FOOTPRINT_WIDTH;
        let central = Self::clipped(scene, points, 0.5 - 0.5 * w, w);
        if central.pieces.iter().any(|p| p.uv[0].is_finite()) {
            central
        } else {
            Self::clipped(scene, points, 0.0, 1.0)
        }
    }

    /// The overlaps with the box `[lo, lo + size]^2` of the texel's square.
    fn clipped(scene: &BakeScene, points: &[&'a SamplePoint], lo: f64, size: f64) -> Self {
        let mut triangles = Vec::with_capacity(points.len());
        let mut pieces = Vec::new();
        let mut covered = 0.0f64;
        let (lo2, hi2) = (DVec2::splat(lo), DVec2::splat(lo + size));
        for &point in points {
            let uv = point.footprint.map(|v| v.as_dvec2());
            let area2 = cross(uv[1] - uv[0], uv[2] - uv[0]);
            let k = triangles.len();
            let corners = scene.corners(point.triangle);
            let ok = corners.is_some() && area2.abs() > 1e-12;
            let polygon = if ok {
                texel::overlap_polygon(point.footprint, lo2, hi2)
            } else {
                Vec::new()
            };
            let before = pieces.len();
            for i in 1..polygon.len().saturating_sub(1) {
                let tri = [polygon[0], polygon[i], polygon[i + 1]];
                let area = 0.5 * cross(tri[1] - tri[0], tri[2] - tri[0]).abs();
                if area > 0.0 && area.is_finite() {
                    covered += area;
                    pieces.push(Piece {
                        triangle: k,
                        uv: tri,
                        area_end: covered,
                    });
                }
            }
            if pieces.len() == before && (!ok || size == 1.0) {
                // Nothing to spread over (a sliver that only touches the texel, or a triangle the
                // scene lacks): the point itself, by the raster's weight.
                covered += point.weight.max(1e-9) as f64 * size * size;
                pieces.push(Piece {
                    triangle: k,
                    uv: [DVec2::NAN; 3],
                    area_end: covered,
                });
            }
            triangles.push(Triangle {
                point,
                corners: corners.filter(|_| ok),
                uv,
                inv_area2: if ok { 1.0 / area2 } else { 0.0 },
            });
        }
        Footprint {
            triangles,
            pieces,
            lookup: covered <= size * size * (1.0 + 1e-6),
            lo,
            size,
        }
    }

    /// Where a sample starts: `jitter` is its stratified point of the square
    /// ([`crate::sampling::TexelSequence::jitter`]), `pick` and `inner` hashed numbers for the
    /// fallback.
    pub fn start(&self, jitter: Vec2, pick: f32, inner: Vec2) -> Start {
        let q = DVec2::splat(self.lo) + jitter.as_dvec2() * self.size;
        if self.lookup {
            for t in &self.triangles {
                if t.corners.is_some()
                    && let Some(b) = t.barycentrics(q)
                {
                    return t.lift(b);
                }
            }
        }
        let total = self.pieces.last().map_or(0.0, |p| p.area_end);
        let u = pick as f64 * total;
        let i = self
            .pieces
            .partition_point(|p| p.area_end <= u)
            .min(self.pieces.len() - 1);
        let piece = &self.pieces[i];
        let t = &self.triangles[piece.triangle];
        if t.corners.is_none() || !piece.uv[0].is_finite() {
            return t.at_point();
        }
        let w = sample_uniform_triangle(inner).map(f64::from);
        let q = piece.uv[0] * w[0] + piece.uv[1] * w[1] + piece.uv[2] * w[2];
        let b = t.barycentrics_unclamped(q);
        t.lift(b.map(|x| x.clamp(0.0, 1.0)))
    }
}

/// The side of the central box of the texel that its samples cover, in texels.
pub const FOOTPRINT_WIDTH: f64 = 0.5;

impl Triangle<'_> {
    /// Barycentrics of `q` in this triangle's UV corners, unclamped.
    fn barycentrics_unclamped(&self, q: DVec2) -> [f64; 3] {
        let [a, b, c] = self.uv;
        let l1 = cross(q - a, c - a) * self.inv_area2;
        let l2 = cross(b - a, q - a) * self.inv_area2;
        [1.0 - l1 - l2, l1, l2]
    }

    /// Barycentrics of `q` if it lies in the triangle (edges included).
    fn barycentrics(&self, q: DVec2) -> Option<[f64; 3]> {
        let b = self.barycentrics_unclamped(q);
        b.iter().all(|&x| x >= 0.0).then_some(b)
    }

    /// The surface point at barycentrics `b`.
    fn lift(&self, b: [f64; 3]) -> Start {
        let Some((p, n)) = self.corners else {
            return self.at_point();
        };
        let b = b.map(|x| x as f32);
        let position = p[0] * b[0] + p[1] * b[1] + p[2] * b[2];
        let normal = (n[0] * b[0] + n[1] * b[1] + n[2] * b[2]).normalize_or_zero();
        let geometric_normal = self.point.geometric_normal;
        Start {
            position,
            normal: if normal.is_finite() && normal != Vec3::ZERO {
                normal
            } else {
                self.point.normal.normalize()
            },
            geometric_normal,
        }
    }

    /// The raster's sample point.
    fn at_point(&self) -> Start {
        Start {
            position: self.point.position,
            normal: self.point.normal.normalize(),
            geometric_normal: self.point.geometric_normal,
        }
    }
}

fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}
