//! The conservative rasterizer.

use std::collections::BTreeMap;

use glam::{DVec2, Vec2, Vec3};

/// Chart id of a texel that no triangle covers.
pub const UNCOVERED: u32 = u32::MAX;

/// How far (in texels) a triangle must reach into a texel to touch it.
pub const TOUCH_EPSILON: f64 = 1e-4;

/// One triangle to rasterize, in texel space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RasterTriangle {
    /// Corners in texel coordinates: `(u * width, v * height)`.
    pub uv: [DVec2; 3],
    /// World-space corners.
    pub position: [Vec3; 3],
    /// Unit shading normals at the corners.
    pub normal: [Vec3; 3],
    /// Chart id (within the page).
    pub chart: u32,
    /// Scene-wide triangle id.
    pub triangle: u32,
    /// The texel rectangle `[x0, y0, x1, y1)` the triangle may cover (its node's region).
    pub clip: [u32; 4],
}

/// A point on the surface inside one texel, where the bake starts its paths.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplePoint {
    /// World position (the centroid of the triangle-texel overlap).
    pub position: Vec3,
    /// Unit interpolated shading normal.
    pub normal: Vec3,
    /// Unit geometric normal of the triangle (counter-clockwise front side).
    pub geometric_normal: Vec3,
    /// Scene-wide triangle id.
    pub triangle: u32,
    /// Fraction of the texel's area the triangle covers, in `(0, 1]`.
    pub weight: f32,
    /// The triangle's corners in texel units relative to this texel's lower corner (the texel
    /// is the unit square): its overlap with the texel is [`overlap_polygon`] of these, where
    /// the bake spreads its samples.
    pub footprint: [Vec2; 3],
}

impl scene::bulk::Column for SamplePoint {
    const SIZE: usize = 68;
    fn put(&self, out: &mut Vec<u8>) {
        for v in [self.position, self.normal, self.geometric_normal] {
            v.put(out);
        }
        self.triangle.put(out);
        self.weight.put(out);
        for v in self.footprint {
            v.x.put(out);
            v.y.put(out);
        }
    }
    fn get(b: &[u8]) -> Self {
        SamplePoint {
            position: Vec3::get(&b[0..12]),
            normal: Vec3::get(&b[12..24]),
            geometric_normal: Vec3::get(&b[24..36]),
            triangle: u32::get(&b[36..40]),
            weight: f32::get(&b[40..44]),
            footprint: std::array::from_fn(|k| {
                Vec2::new(
                    f32::get(&b[44 + 8 * k..48 + 8 * k]),
                    f32::get(&b[48 + 8 * k..52 + 8 * k]),
                )
            }),
        }
    }
}

/// Two charts that claim the same texel (overlapping UVs, or charts packed closer than a texel).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ChartOverlap {
    /// The chart that kept the texels (larger covered area; ties: lower id).
    pub kept: u32,
    /// The chart whose samples were dropped there.
    pub dropped: u32,
    /// How many texels.
    pub texels: u32,
}

/// The rasterized page: per texel, its chart and sample points.
///
/// Serialized (serde) with its arrays as little-endian bytes (`scene::bulk`): the `raster`
/// artifact of a page's raster job.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PageRaster {
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// Chart of each texel (row-major), [`UNCOVERED`] if none.
    #[serde(with = "scene::bulk")]
    pub chart: Vec<u32>,
    /// `samples[sample_offsets[t]..sample_offsets[t + 1]]` are texel `t`'s points.
    #[serde(with = "scene::bulk")]
    pub sample_offsets: Vec<u32>,
    /// All sample points, grouped by texel, within a texel ordered by triangle id.
    #[serde(with = "scene::bulk")]
    pub samples: Vec<SamplePoint>,
    /// Texels claimed by two charts.
    pub overlaps: Vec<ChartOverlap>,
    /// Triangles skipped because they have no area in UV space.
    pub degenerate_triangles: u32,
}

impl PageRaster {
    /// The sample points of texel `(x, y)`.
    pub fn samples_of(&self, x: u32, y: u32) -> &[SamplePoint] {
        let t = (y * self.width + x) as usize;
        &self.samples[self.sample_offsets[t] as usize..self.sample_offsets[t + 1] as usize]
    }

    /// The mean position of texel `(x, y)`'s sample points, weighted by their area (summed in
    /// f64); `None` when the texel has none, or no weight.
    pub fn mean_position(&self, x: u32, y: u32) -> Option<Vec3> {
        let samples = self.samples_of(x, y);
        let weight: f64 = samples.iter().map(|s| f64::from(s.weight)).sum();
        if samples.is_empty() || weight <= 0.0 {
            return None;
        }
        let sum = samples.iter().fold(glam::DVec3::ZERO, |acc, s| {
            acc + s.position.as_dvec3() * f64::from(s.weight)
        });
        Some((sum / weight).as_vec3())
    }

    /// How many texels are covered.
    pub fn covered_texels(&self) -> usize {
        self.chart.iter().filter(|&&c| c != UNCOVERED).count()
    }

    /// Checks the invariants: a texel is covered exactly when it has samples; sample weights are
    /// in `(0, 1]` and sum to at most 1 (plus rounding); normals are unit; positions finite.
    pub fn validate(&self) -> Result<(), String> {
        let n = (self.width * self.height) as usize;
        if self.chart.len() != n || self.sample_offsets.len() != n + 1 {
            return Err("array sizes do not match the page".into());
        }
        for t in 0..n {
            let s =
                &self.samples[self.sample_offsets[t] as usize..self.sample_offsets[t + 1] as usize];
            if s.is_empty() != (self.chart[t] == UNCOVERED) {
                return Err(format!(
                    "texel {t}: covered = {} but {} samples",
                    self.chart[t] != UNCOVERED,
                    s.len()
                ));
            }
            let total: f32 = s.iter().map(|p| p.weight).sum();
            if total > 1.0 + 1e-3 {
                return Err(format!("texel {t}: sample weights sum to {total}"));
            }
            for p in s {
                let good = p.weight > 0.0
                    && p.weight <= 1.0 + 1e-5
                    && p.position.is_finite()
                    && (p.normal.length() - 1.0).abs() <= 1e-3
                    && (p.geometric_normal.length() - 1.0).abs() <= 1e-3;
                if !good {
                    return Err(format!("texel {t}: bad sample {p:?}"));
                }
            }
        }
        Ok(())
    }
}

fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// The overlap of a sample point's triangle with the box `[lo, hi]` of its texel's unit square
/// (`[0, 1]^2` for the whole texel): the convex polygon (counter-clockwise or clockwise as the
/// triangle's UVs wind; empty when they do not overlap) of [`SamplePoint::footprint`] clipped
/// to the box.
pub fn overlap_polygon(footprint: [Vec2; 3], lo: DVec2, hi: DVec2) -> Vec<DVec2> {
    clip_to_box(&footprint.map(|v| v.as_dvec2()), lo, hi)
}

/// Clips a convex polygon to the axis-aligned box `[lo, hi]` (Sutherland-Hodgman).
fn clip_to_box(poly: &[DVec2], lo: DVec2, hi: DVec2) -> Vec<DVec2> {
    let mut cur: Vec<DVec2> = poly.to_vec();
    for (axis, bound, keep_below) in [
        (0, lo.x, false),
        (0, hi.x, true),
        (1, lo.y, false),
        (1, hi.y, true),
    ] {
        if cur.is_empty() {
            break;
        }
        let inside = |p: DVec2| {
            if keep_below {
                p[axis] <= bound
            } else {
                p[axis] >= bound
            }
        };
        let mut next = Vec::with_capacity(cur.len() + 2);
        for i in 0..cur.len() {
            let (a, b) = (cur[i], cur[(i + 1) % cur.len()]);
            let (ia, ib) = (inside(a), inside(b));
            if ia {
                next.push(a);
            }
            if ia != ib {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                next.push(a + (b - a) * t);
            }
        }
        cur = next;
    }
    cur
}

/// Area and centroid of a simple polygon.
fn area_centroid(poly: &[DVec2]) -> (f64, DVec2) {
    if poly.len() < 3 {
        return (0.0, DVec2::ZERO);
    }
    let (mut a, mut c) = (0.0, DVec2::ZERO);
    for i in 0..poly.len() {
        let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
        let w = cross(p, q);
        a += w;
        c += (p + q) * w;
    }
    if a.abs() < 1e-300 {
        return (0.0, DVec2::ZERO);
    }
    (a.abs() * 0.5, c / (3.0 * a))
}

struct Candidate {
    texel: u32,
    chart: u32,
    sample: SamplePoint,
}

/// Appends triangle `tri`'s sample point candidates to `out`: the texel centre of every texel
/// it covers whole, and the centroid of its part of every texel it only touches (weighted by
/// that part's area). Returns `false`, adding nothing, for a triangle with no area in UV.
fn candidates(tri: &RasterTriangle, width: u32, height: u32, out: &mut Vec<Candidate>) -> bool {
    let uv = tri.uv;
    let signed = cross(uv[1] - uv[0], uv[2] - uv[0]);
    // Written so that a NaN area counts as degenerate.
    let has_area = signed.abs() > 1e-12;
    if !has_area || !uv.iter().all(|p| p.is_finite()) {
        return false;
    }
    // Counter-clockwise copy for the inside test.
    let ccw = if signed > 0.0 {
        uv
    } else {
        [uv[0], uv[2], uv[1]]
    };
    let inside = |p: DVec2| (0..3).all(|e| cross(ccw[(e + 1) % 3] - ccw[e], p - ccw[e]) >= 0.0);
    let bary = |p: DVec2| -> [f64; 3] {
        let l1 = cross(p - uv[0], uv[2] - uv[0]) / cross(uv[1] - uv[0], uv[2] - uv[0]);
        let l2 = cross(uv[1] - uv[0], p - uv[0]) / cross(uv[1] - uv[0], uv[2] - uv[0]);
        [1.0 - l1 - l2, l1, l2]
    };
    let p = tri.position.map(|v| v.as_dvec3());
    let geometric = (p[1] - p[0])
        .cross(p[2] - p[0])
        .normalize_or(glam::DVec3::Y)
        .as_vec3();
    let [cx0, cy0, cx1, cy1] = tri.clip.map(|v| v as i64);
    let (cx1, cy1) = (cx1.min(width as i64), cy1.min(height as i64));
    let lo = uv[0].min(uv[1]).min(uv[2]);
    let hi = uv[0].max(uv[1]).max(uv[2]);
    let (x0, y0) = (
        (lo.x.floor() as i64).max(cx0),
        (lo.y.floor() as i64).max(cy0),
    );
    let (x1, y1) = (
        (hi.x.floor() as i64 + 1).min(cx1),
        (hi.y.floor() as i64 + 1).min(cy1),
    );
    let centroid = (uv[0] + uv[1] + uv[2]) / 3.0;
    let centroid_texel = (centroid.x.floor() as i64, centroid.y.floor() as i64);
    let make_sample = |at: DVec2, weight: f64, corner: DVec2| {
        let b = bary(at);
        let pos = p[0] * b[0] + p[1] * b[1] + p[2] * b[2];
        let n = tri.normal.map(|v| v.as_dvec3());
        let nrm = (n[0] * b[0] + n[1] * b[1] + n[2] * b[2])
            .normalize_or(geometric.as_dvec3())
            .as_vec3();
        SamplePoint {
            position: pos.as_vec3(),
            normal: nrm,
            geometric_normal: geometric,
            triangle: tri.triangle,
            weight: weight.min(1.0) as f32,
            footprint: uv.map(|v| (v - corner).as_vec2()),
        }
    };
    for y in y0..y1 {
        for x in x0..x1 {
            let (bx, by) = (x as f64, y as f64);
            let corners = [
                DVec2::new(bx, by),
                DVec2::new(bx + 1.0, by),
                DVec2::new(bx, by + 1.0),
                DVec2::new(bx + 1.0, by + 1.0),
            ];
            let texel = (y as u32) * width + x as u32;
            if corners.iter().all(|&c| inside(c)) {
                out.push(Candidate {
                    texel,
                    chart: tri.chart,
                    sample: make_sample(DVec2::new(bx + 0.5, by + 0.5), 1.0, corners[0]),
                });
                continue;
            }
            let e = TOUCH_EPSILON;
            let shrunk = clip_to_box(
                &uv,
                DVec2::new(bx + e, by + e),
                DVec2::new(bx + 1.0 - e, by + 1.0 - e),
            );
            let touches = area_centroid(&shrunk).0 > 0.0 || (x, y) == centroid_texel;
            if !touches {
                continue;
            }
            let full = clip_to_box(&uv, corners[0], corners[3]);
            let (area, c) = area_centroid(&full);
            let (area, c) = if area > 0.0 {
                (area, c)
            } else {
                (1e-9, centroid.clamp(corners[0], corners[3]))
            };
            out.push(Candidate {
                texel,
                chart: tri.chart,
                sample: make_sample(c, area, corners[0]),
            });
        }
    }
    true
}

/// Rasterizes `triangles` into a `width x height` page. Deterministic: the output depends only
/// on the input order of triangles.
pub fn rasterize(width: u32, height: u32, triangles: &[RasterTriangle]) -> PageRaster {
    let mut cands: Vec<Candidate> = Vec::new();
    let mut degenerate = 0;
    for tri in triangles {
        if !candidates(tri, width, height, &mut cands) {
            degenerate += 1;
        }
    }
    cands.sort_by_key(|c| (c.texel, c.sample.triangle));

    let n = (width * height) as usize;
    let mut chart = vec![UNCOVERED; n];
    let mut offsets = vec![0u32; n + 1];
    let mut samples = Vec::with_capacity(cands.len());
    let mut overlaps: BTreeMap<(u32, u32), u32> = BTreeMap::new();
    let mut i = 0;
    while i < cands.len() {
        let t = cands[i].texel;
        let mut j = i;
        while j < cands.len() && cands[j].texel == t {
            j += 1;
        }
        let group = &cands[i..j];
        // Area per chart in this texel; the largest keeps it (ties: lower chart id).
        let mut per_chart: BTreeMap<u32, f64> = BTreeMap::new();
        for c in group {
            *per_chart.entry(c.chart).or_default() += c.sample.weight as f64;
        }
        let kept = per_chart
            .iter()
            .fold(
                (UNCOVERED, -1.0),
                |best, (&k, &a)| if a > best.1 { (k, a) } else { best },
            )
            .0;
        for &other in per_chart.keys().filter(|&&k| k != kept) {
            *overlaps.entry((kept, other)).or_default() += 1;
        }
        chart[t as usize] = kept;
        let mut total = 0.0f32;
        let start = samples.len();
        for c in group.iter().filter(|c| c.chart == kept) {
            samples.push(c.sample);
            total += c.sample.weight;
        }
        // Overlapping triangles of one chart (folded UVs) can sum past 1: renormalize.
        if total > 1.0 {
            for s in &mut samples[start..] {
                s.weight /= total;
            }
        }
        i = j;
    }
    // Offsets from the grouped order: count samples per texel.
    let mut counts = vec![0u32; n];
    {
        let mut s = 0usize;
        let mut idx = 0usize;
        while idx < cands.len() {
            let t = cands[idx].texel as usize;
            let mut j = idx;
            while j < cands.len() && cands[j].texel as usize == t {
                if cands[j].chart == chart[t] {
                    counts[t] += 1;
                    s += 1;
                }
                j += 1;
            }
            idx = j;
        }
        debug_assert_eq!(s, samples.len());
    }
    let mut acc = 0u32;
    for t in 0..n {
        offsets[t] = acc;
        acc += counts[t];
    }
    offsets[n] = acc;
    PageRaster {
        width,
        height,
        chart,
        sample_offsets: offsets,
        samples,
        overlaps: overlaps
            .into_iter()
            .map(|((kept, dropped), texels)| ChartOverlap {
                kept,
                dropped,
                texels,
            })
            .collect(),
        degenerate_triangles: degenerate,
    }
}

/// Rasterizes page `page` of `layout`: every triangle of every node placed there, in texel space
/// through the node's [`atlas::Region::to_texel`], clipped to the node's region.
pub fn rasterize_page(scene: &scene::Scene, layout: &atlas::Layout, page: usize) -> PageRaster {
    let p = &layout.pages[page];
    let triangle_base = scene.triangle_offsets();
    let mut tris = Vec::new();
    for &n in &p.nodes {
        let (node, region) = (
            &scene.nodes[n],
            layout.regions[n].as_ref().expect("page nodes have regions"),
        );
        let Some(uvs) = &node.lightmap_uvs else {
            continue;
        };
        for (k, t) in node.indices.iter().enumerate() {
            tris.push(RasterTriangle {
                uv: t.map(|i| region.to_texel(uvs[i as usize])),
                position: t.map(|i| node.positions[i as usize]),
                normal: t.map(|i| node.normals[i as usize]),
                chart: region.triangle_charts[k],
                triangle: triangle_base[n] + k as u32,
                clip: region.bounds(),
            });
        }
    }
    rasterize(p.width, p.height, &tris)
}
