//! Lightmap atlas layout: charts, node regions, and their packing into pages.
//!
//! Every node that receives light and has lightmap UVs gets its own rectangle of texels in one
//! page (two instances of one mesh are lit differently, so they never share texels). Its
//! lightmap UVs map onto that rectangle by one scale `k` (texels per unit of UV, the same along
//! `u` and `v`) and an offset:
//!
//! ```text
//! texel    = uv1 * k + o,       o = (x, y) - k * uv_min
//! uv_atlas = texel / (W, H),    scale_offset = [k / W, k / H, o_x / W, o_y / H]
//! ```
//!
//! where `(x, y)` is the rectangle's corner, `uv_min` the lower corner of the bounding box of
//! the node's UVs (within `[0, 1]^2`) snapped down to the 4x4 block it falls in (so `o` is whole
//! texels and the region's blocks are the blocks of the node's UV square), and `W x H` the page. `scale_offset` goes into the
//! manifest (Unity's `lightmapScaleOffset` order).
//!
//! # The density `k`
//!
//! The node's `resolution` `r` if set (the texels along a side of its whole UV square);
//! otherwise the texel density `t` (texels per world unit: the node's `texels_per_unit`, else
//! `[layout] texels_per_unit`) gives `k = t * sqrt(world_area / uv_area)`, so that one world
//! unit spans `t` texels whatever fraction of the UV square the charts fill. `k` is rounded up
//! to a multiple of 4 (a node whose charts fill the UV square gets whole 4x4 blocks, as it
//! always did), raised so that the rectangle's longer side is at least `min_resolution`, and
//! lowered, with a warning, when that side would pass `page_size` (the node's charts are then
//! *rescaled*; [`Region::rescaled`] and [`Layout::rescaled_charts`] count them).
//!
//! # The rectangle, and why charts are packed inside it
//!
//! The rectangle is the bounding box of the node's UVs at density `k`, its sides rounded up to
//! multiples of 4, so a node pays only for the part of its UV square its charts use (a
//! generated atlas of `W x H` texels is not made square; an artist's layout in one corner of
//! the square does not take the whole square). Inside it the node's charts keep the layout its
//! UVs give them: for generated UVs that is uvunwrap's shape packing of the charts (at this
//! density, rotated, nested into each other's concavities; [`scene::unwrap`]); for an
//! artist's UVs, the artist's packing, which the game's `TEXCOORD_1` holds and which Kiln does
//! not move (a repacked chart would need its own UVs in the game). Charts of different nodes
//! never mix, so a node's region is one scale and offset, which is what engines store per
//! renderer (Unity's `lightmapScaleOffset`, Bevy's `uv_rect`).
//!
//! # BC blocks and gutters
//!
//! Rectangles start on multiples of 4 and are at least `padding` texels apart (4 by default:
//! one texel of dilation ring on each side for bilinear filtering, and whole blocks between
//! them), so no 4x4 compression block holds texels of two nodes. Within a node, generated
//! charts are packed by uvunwrap with `block_align`, so no block holds texels of two of its
//! charts either; two charts of an artist's layout may share a block when the artist packed
//! them closer than 4 texels, and then the seam stitching and the block re-stitching see both.
//!
//! # Packing
//!
//! Rectangles (with their padding, in units of 4x4 blocks) are packed by MaxRects with the
//! best-short-side-fit rule ([`crate::pack`]), largest first (longer side, then shorter side;
//! ties in scene order), first fit over pages of `page_size` squared, a new page opened only
//! when no page has room; each page then shrinks to the smallest power-of-two width and height
//! that hold its regions. A node whose `extras.kiln.lightmap` names a page is placed in that
//! page: alone, it is scaled to fill the page's side (the power of two above its longer side);
//! with others, they are packed together, their densities halved until they fit one page.
//!
//! Charts are the connected components of a node's triangles in lightmap UV space, two triangles
//! being connected when they share an edge (both corners equal in UV).

use std::collections::{BTreeMap, HashMap};

use glam::{DVec2, Vec2};
use scene::{Scene, Warning};

/// A lightmap atlas page.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Page {
    /// The page's id: its `extras.kiln.lightmap` name, or `lm<N>` for automatically packed pages.
    pub id: String,
    /// Width in texels (a power of two).
    pub width: u32,
    /// Height in texels (a power of two).
    pub height: u32,
    /// The scene nodes placed in this page, in placement order.
    pub nodes: Vec<usize>,
    /// Total charts of all nodes in the page.
    pub charts: u32,
}

/// One node's rectangle in its page.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Region {
    /// Index of the page in [`Layout::pages`].
    pub page: usize,
    /// Left texel column.
    pub x: u32,
    /// Top texel row.
    pub y: u32,
    /// Width in texels (a multiple of 4).
    pub width: u32,
    /// Height in texels (a multiple of 4).
    pub height: u32,
    /// `k`: texels per unit of lightmap UV.
    pub scale: f64,
    /// `o`: the texel that UV `(0, 0)` maps to (`texel = uv1 * scale + offset`).
    pub offset: [f64; 2],
    /// `[scale_u, scale_v, offset_u, offset_v]`: `uv_atlas = uv1 * scale + offset`, the same
    /// map in page units (f32, for the manifest).
    pub scale_offset: [f32; 4],
    /// Whether the node's density was lowered to fit a page (its charts are rescaled).
    pub rescaled: bool,
    /// Chart of each triangle, numbered within the page (from `first_chart`).
    #[serde(with = "scene::bulk")]
    pub triangle_charts: Vec<u32>,
    /// The first chart id of this node within its page.
    pub first_chart: u32,
    /// How many charts the node has.
    pub chart_count: u32,
}

impl Region {
    /// The texel-space position (`x` right, `y` down, in texels of the page) of lightmap UV `uv`.
    pub fn to_texel(&self, uv: Vec2) -> DVec2 {
        uv.as_dvec2() * self.scale + DVec2::from_array(self.offset)
    }

    /// `[x0, y0, x1, y1]`: the region's texels, `x0 <= x < x1`, `y0 <= y < y1`.
    pub fn bounds(&self) -> [u32; 4] {
        [self.x, self.y, self.x + self.width, self.y + self.height]
    }
}

/// The atlas layout of a scene.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Layout {
    /// The pages.
    pub pages: Vec<Page>,
    /// For each scene node, its region, or `None` when the node is not baked.
    pub regions: Vec<Option<Region>>,
    /// What the layout found: nodes without usable UVs, UVs outside `[0, 1]`, sizes clamped.
    pub warnings: Vec<Warning>,
}

/// A rectangle's corner `(x, y)` and its size `(width, height)`, in texels.
type Corner = (u32, u32);
type Size = (u32, u32);

/// What node `node` asks for: its UV bounding box and density, and the rectangle they give.
struct Want {
    node: usize,
    /// Lower and upper corner of the UV bounding box, within `[0, 1]^2`.
    uv_min: DVec2,
    uv_max: DVec2,
    /// Texels per unit of UV.
    scale: f64,
    rescaled: bool,
    /// The density over the one it wanted (below 1 when it was scaled down to fit a page).
    kept: f64,
    page: Option<String>,
    charts: (Vec<u32>, u32),
}

impl Want {
    /// The texel (a multiple of 4 along both axes) that the UV bounding box's lower corner
    /// falls in at `scale`, counted from UV `(0, 0)`: snapping the region's corner to it keeps
    /// the region's 4x4 blocks on the blocks of the node's UV square (those uvunwrap aligned
    /// generated charts to).
    fn corner(&self, scale: f64) -> DVec2 {
        (self.uv_min * scale / 4.0).floor() * 4.0
    }

    /// The rectangle's width and height in texels at `scale`, multiples of 4, at most `max`.
    fn extent(&self, scale: f64, max: u32) -> (u32, u32) {
        let d = self.uv_max * scale - self.corner(scale);
        let side = |t: f64| ((t.ceil().max(1.0) as u64).div_ceil(4) * 4).min(max as u64) as u32;
        (side(d.x), side(d.y))
    }

    /// The UV bounding box's longer side, in UV units.
    fn longer_side(&self) -> f64 {
        (self.uv_max - self.uv_min).max_element()
    }
}

/// Lays out every node of `scene` that receives light and has lightmap UVs.
pub fn layout(scene: &Scene) -> Layout {
    let settings = &scene.settings.layout;
    let max = settings.page_size;
    let mut warnings = Vec::new();
    let mut wants: Vec<Want> = (scene.nodes.iter().enumerate())
        .filter_map(|(i, node)| want(i, node, settings, &mut warnings))
        .collect();
    too_dense(&wants, settings, &mut warnings);

    // Named pages in order of first appearance, then automatic pages.
    let mut named: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    let mut named_order = Vec::new();
    let mut auto = Vec::new();
    for (k, w) in wants.iter().enumerate() {
        match &w.page {
            Some(p) => {
                if !named.contains_key(p) {
                    named_order.push(p.clone());
                }
                named.entry(p.clone()).or_default().push(k);
            }
            None => auto.push(k),
        }
    }
    let mut pages: Vec<Page> = Vec::new();
    let mut regions: Vec<Option<Region>> = vec![None; scene.nodes.len()];
    let mut place = |pages: &mut Vec<Page>, page: usize, w: &Want, x: u32, y: u32| {
        let p = &mut pages[page];
        let first_chart = p.charts;
        p.charts += w.charts.1;
        p.nodes.push(w.node);
        let (width, height) = w.extent(w.scale, max);
        let offset = DVec2::new(x as f64, y as f64) - w.corner(w.scale);
        regions[w.node] = Some(Region {
            page,
            x,
            y,
            width,
            height,
            scale: w.scale,
            offset: offset.to_array(),
            scale_offset: [0.0; 4],
            rescaled: w.rescaled,
            triangle_charts: w.charts.0.iter().map(|c| c + first_chart).collect(),
            first_chart,
            chart_count: w.charts.1,
        });
    };

    for name in &named_order {
        let members = &named[name];
        let page = pages.len();
        if let [only] = members[..] {
            let w = &mut wants[only];
            let (ew, eh) = w.extent(w.scale, u32::MAX);
            let side = ew.max(eh).next_power_of_two().min(max);
            // Fill the page's side: the longer side of the UV box spans `side` texels (less one
            // block when the box's corner, snapped to the block grid, would push it past).
            let mut fill = side as f64 / w.longer_side();
            let (fw, fh) = w.extent(fill, u32::MAX);
            if fw.max(fh) > side {
                fill = (side as f64 - 4.0).max(1.0) / w.longer_side();
            }
            w.rescaled |= fill < w.scale;
            w.scale = fill;
            pages.push(Page {
                id: name.clone(),
                width: side,
                height: side,
                nodes: vec![],
                charts: 0,
            });
            place(&mut pages, page, &wants[only], 0, 0);
            continue;
        }
        let mut previous = Vec::new();
        let spots = loop {
            let sizes: Vec<(u32, u32)> = members
                .iter()
                .map(|&k| wants[k].extent(wants[k].scale, max))
                .collect();
            let spots = pack_regions(&sizes, max, settings.padding, 1);
            if let Some(spots) = spots.iter().copied().collect::<Option<Vec<_>>>() {
                break spots;
            }
            if sizes == previous {
                // Every region is down to one block and they still do not fit one page: the
                // ones that do not fit are not baked (halving further changes nothing).
                warnings.push(Warning {
                    subject: format!("lightmap {name:?}"),
                    message: format!(
                        "its {} nodes do not fit in one {max}x{max} page even at one 4x4 block each: those that do not fit are not baked",
                        members.len()
                    ),
                });
                break spots
                    .iter()
                    .map(|s| s.unwrap_or((usize::MAX, 0, 0)))
                    .collect();
            }
            previous = sizes;
            for &k in members {
                wants[k].scale /= 2.0;
                wants[k].rescaled = true;
            }
            warnings.push(Warning {
                subject: format!("lightmap {name:?}"),
                message: format!(
                    "its nodes do not fit in one {max}x{max} page: their resolutions were halved"
                ),
            });
        };
        let placed: Vec<(usize, Corner, Size)> = (members.iter().zip(&spots))
            .filter(|(_, s)| s.0 == 0)
            .map(|(&k, &(_, x, y))| (k, (x, y), wants[k].extent(wants[k].scale, max)))
            .collect();
        let (w, h) = extent(placed.iter().map(|&(_, at, size)| (at, size)));
        pages.push(Page {
            id: name.clone(),
            width: w,
            height: h,
            nodes: vec![],
            charts: 0,
        });
        for (k, (x, y), _) in placed {
            place(&mut pages, page, &wants[k], x, y);
        }
    }

    // Largest first: longer side, then shorter side, ties in scene order.
    let mut order: Vec<(usize, (u32, u32))> = auto
        .iter()
        .map(|&k| (k, wants[k].extent(wants[k].scale, max)))
        .collect();
    order.sort_by_key(|&(k, (w, h))| (std::cmp::Reverse((w.max(h), w.min(h))), k));
    let sizes: Vec<(u32, u32)> = order.iter().map(|&(_, s)| s).collect();
    let spots: Vec<(usize, u32, u32)> = pack_regions(&sizes, max, settings.padding, usize::MAX)
        .into_iter()
        .map(|s| s.expect("a region is never larger than a page, and pages are unbounded"))
        .collect();
    let page_count = spots.iter().map(|s| s.0 + 1).max().unwrap_or(0);
    let mut auto_id = 0;
    for p in 0..page_count {
        let mine: Vec<usize> = (0..order.len()).filter(|&i| spots[i].0 == p).collect();
        let (w, h) = extent(mine.iter().map(|&i| ((spots[i].1, spots[i].2), order[i].1)));
        let id = loop {
            let id = format!("lm{auto_id}");
            auto_id += 1;
            if !named.contains_key(&id) {
                break id;
            }
        };
        let page = pages.len();
        pages.push(Page {
            id,
            width: w,
            height: h,
            nodes: vec![],
            charts: 0,
        });
        for i in mine {
            place(&mut pages, page, &wants[order[i].0], spots[i].1, spots[i].2);
        }
    }
    for r in regions.iter_mut().flatten() {
        r.scale_offset = scale_offset(r, &pages[r.page]);
    }
    Layout {
        pages,
        regions,
        warnings,
    }
}

/// One warning for the level when more than 1% of its charts were scaled down to fit a page:
/// the density that would fit them all, and the likely cause (a file in centimetres or
/// millimetres, read as glTF's metres).
fn too_dense(
    wants: &[Want],
    settings: &scene::settings::LayoutSettings,
    warnings: &mut Vec<Warning>,
) {
    let charts: u32 = wants.iter().map(|w| w.charts.1).sum();
    let rescaled: u32 = wants
        .iter()
        .filter(|w| w.rescaled)
        .map(|w| w.charts.1)
        .sum();
    if rescaled as f64 <= 0.01 * charts as f64 {
        return;
    }
    let kept = wants.iter().map(|w| w.kept).fold(1.0, f64::min);
    warnings.push(Warning {
        subject: "[layout] texels_per_unit".into(),
        message: format!(
            "{rescaled} of {charts} charts ({:.1}%) were scaled down to fit a {}-texel page; \
             about {:.3} texels per unit ({kept:.3} times the density) would fit them all (a \
             file modelled in centimetres or millimetres, not glTF's metres, needs 1/100 or \
             1/1000 of a density in metres)",
            100.0 * rescaled as f64 / charts as f64,
            settings.page_size,
            settings.texels_per_unit as f64 * kept,
        ),
    });
}

/// A region's map in page units, as the manifest stores it.
fn scale_offset(r: &Region, p: &Page) -> [f32; 4] {
    let (w, h) = (p.width as f64, p.height as f64);
    [
        (r.scale / w) as f32,
        (r.scale / h) as f32,
        (r.offset[0] / w) as f32,
        (r.offset[1] / h) as f32,
    ]
}

/// What node `i` asks for: its UV bounding box (within `[0, 1]^2`) and its density `k` (from
/// its resolution, or its texel density times the square root of its world over its UV area,
/// rounded up to a multiple of 4, raised to `min_resolution` and lowered to the page size over
/// its longer side), its named page and its charts; `None` when it is not baked (it does not
/// receive, has no lightmap UVs, or their area is zero). Warnings name the node.
fn want(
    i: usize,
    node: &scene::Node,
    settings: &scene::settings::LayoutSettings,
    warnings: &mut Vec<Warning>,
) -> Option<Want> {
    let max = settings.page_size;
    let mut warn = |subject: String, message: String| warnings.push(Warning { subject, message });
    let subject = format!("node {:?}", node.name);
    if !node.settings.receive {
        return None;
    }
    let Some(uvs) = &node.lightmap_uvs else {
        return None;
    };
    let (mut uv_area, mut world_area, mut outside) = (0.0f64, 0.0f64, false);
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for t in &node.indices {
        let [a, b, c] = t.map(|i| uvs[i as usize].as_dvec2());
        uv_area += (b - a).perp_dot(c - a).abs() * 0.5;
        let [p, q, r] = t.map(|i| node.positions[i as usize].as_dvec3());
        world_area += (q - p).cross(r - p).length() * 0.5;
        for uv in [a, b, c] {
            outside |= uv.x < 0.0 || uv.y < 0.0 || uv.x > 1.0 || uv.y > 1.0;
            lo = lo.min(uv);
            hi = hi.max(uv);
        }
    }
    if outside {
        warn(
            subject.clone(),
            "lightmap UVs outside [0, 1]: texels outside the node's region are not baked".into(),
        );
    }
    let (uv_min, uv_max) = (
        lo.clamp(DVec2::ZERO, DVec2::ONE),
        hi.clamp(DVec2::ZERO, DVec2::ONE),
    );
    if uv_area.is_nan() || uv_area <= 1e-12 {
        warn(
            subject,
            "lightmap UVs have zero area: node not baked".into(),
        );
        return None;
    }
    if (uv_max - uv_min).min_element() <= 0.0 {
        warn(
            subject,
            "lightmap UVs lie outside [0, 1] (no part of the UV square is used): node not baked"
                .into(),
        );
        return None;
    }
    let raw = match (node.settings.resolution, node.settings.texels_per_unit) {
        (Some(r), _) => r as f64,
        (None, t) => t.unwrap_or(settings.texels_per_unit) as f64 * (world_area / uv_area).sqrt(),
    };
    let longer = (uv_max - uv_min).max_element();
    // Rounded up to whole blocks, forgiving float error (uvunwrap scales charts in f32, so a
    // generated atlas of side `S` asks for `S` to about 1e-6): `S` must not become `S + 4`.
    let mut scale = (((raw * (1.0 - 1e-4)).ceil().max(1.0) as u64).div_ceil(4) * 4) as f64;
    scale = scale.max(settings.min_resolution as f64 / longer);
    let mut rescaled = false;
    if scale * longer > max as f64 {
        warn(
            subject.clone(),
            format!(
                "wants {} texels along its longer side; its charts are scaled down to the page size {max}",
                (raw * longer).ceil()
            ),
        );
        scale = max as f64 / longer;
        rescaled = true;
    }
    Some(Want {
        kept: scale / raw.max(f64::MIN_POSITIVE),
        node: i,
        uv_min,
        uv_max,
        scale,
        rescaled,
        page: node.settings.lightmap.clone(),
        charts: charts(&node.indices, uvs),
    })
}

/// Packs rectangles `sizes` (texels) with `padding` texels between them into pages of side
/// `max`, on 4x4 block positions: `(page, x, y)` each, `None` past `max_pages`.
fn pack_regions(
    sizes: &[(u32, u32)],
    max: u32,
    padding: u32,
    max_pages: usize,
) -> Vec<Option<(usize, u32, u32)>> {
    // A region and its padding, in whole blocks; the page gets one padding more, which the last
    // region's padding may hang over (the region itself still ends inside the page).
    let blocks: Vec<(u32, u32)> = sizes
        .iter()
        .map(|&(w, h)| ((w + padding).div_ceil(4), (h + padding).div_ceil(4)))
        .collect();
    let page = (max + padding) / 4;
    crate::pack::pack(&blocks, page, page, max_pages)
        .into_iter()
        .map(|s| s.map(|(p, x, y)| (p, 4 * x, 4 * y)))
        .collect()
}

/// The smallest power-of-two page (at least 4 a side) holding rectangles `(corner, size)`.
fn extent(rects: impl Iterator<Item = (Corner, Size)>) -> Size {
    let (w, h) = rects.fold((4, 4), |(w, h), ((x, y), (rw, rh))| {
        (w.max(x + rw), h.max(y + rh))
    });
    (w.next_power_of_two(), h.next_power_of_two())
}

/// Connected components of triangles sharing a UV edge. Returns the chart of each triangle
/// (numbered by first appearance) and the chart count.
pub fn charts(indices: &[[u32; 3]], uvs: &[glam::Vec2]) -> (Vec<u32>, u32) {
    let mut parent: Vec<u32> = (0..indices.len() as u32).collect();
    fn find(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    let key = |i: u32| {
        let uv = uvs[i as usize];
        (uv.x.to_bits(), uv.y.to_bits())
    };
    /// A UV position by its bit pattern; an edge is a pair of them.
    type UvBits = (u32, u32);
    let mut first_with_edge: HashMap<(UvBits, UvBits), u32> = HashMap::new();
    for (t, tri) in indices.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (key(tri[e]), key(tri[(e + 1) % 3]));
            if a == b {
                continue;
            }
            let edge = if a < b { (a, b) } else { (b, a) };
            match first_with_edge.get(&edge) {
                Some(&other) => {
                    let (ra, rb) = (find(&mut parent, t as u32), find(&mut parent, other));
                    if ra != rb {
                        parent[ra.max(rb) as usize] = ra.min(rb);
                    }
                }
                None => {
                    first_with_edge.insert(edge, t as u32);
                }
            }
        }
    }
    let mut label: BTreeMap<u32, u32> = BTreeMap::new();
    let mut out = Vec::with_capacity(indices.len());
    for t in 0..indices.len() as u32 {
        let root = find(&mut parent, t);
        let next = label.len() as u32;
        out.push(*label.entry(root).or_insert(next));
    }
    (out, label.len() as u32)
}

impl Layout {
    /// Charts whose node's density was lowered to fit a page, and all charts.
    pub fn rescaled_charts(&self) -> (u32, u32) {
        let regions = self.regions.iter().flatten();
        let all = regions.clone().map(|r| r.chart_count).sum();
        let rescaled = regions.filter(|r| r.rescaled).map(|r| r.chart_count).sum();
        (rescaled, all)
    }

    /// Checks the layout's invariants: pages are powers of two no larger than `page_size`,
    /// every region lies in its page on whole 4x4 blocks, regions of a page are `padding` apart,
    /// `scale_offset` matches the region, and chart ids are contiguous per page.
    pub fn validate(&self, page_size: u32, padding: u32) -> Result<(), String> {
        for (pi, p) in self.pages.iter().enumerate() {
            if !p.width.is_power_of_two()
                || !p.height.is_power_of_two()
                || p.width > page_size
                || p.height > page_size
            {
                return Err(format!("page {} is {}x{}", p.id, p.width, p.height));
            }
            let rs: Vec<&Region> = p
                .nodes
                .iter()
                .map(|&n| {
                    self.regions[n]
                        .as_ref()
                        .ok_or(format!("page {} lists node {n} without a region", p.id))
                })
                .collect::<Result<_, _>>()?;
            let mut chart = 0;
            for (k, r) in rs.iter().enumerate() {
                let [x0, y0, x1, y1] = r.bounds();
                if r.page != pi || x1 > p.width || y1 > p.height {
                    return Err(format!("region {k} of page {} is outside it", p.id));
                }
                if x0 % 4 != 0 || y0 % 4 != 0 || r.width % 4 != 0 || r.height % 4 != 0 {
                    return Err(format!(
                        "region {k} of page {} is not on whole 4x4 blocks",
                        p.id
                    ));
                }
                let so = scale_offset(r, p);
                if so != r.scale_offset {
                    return Err(format!(
                        "region {k} of page {} has scale_offset {:?}, expected {so:?}",
                        p.id, r.scale_offset
                    ));
                }
                if r.first_chart != chart
                    || r.triangle_charts
                        .iter()
                        .any(|&c| c < r.first_chart || c >= r.first_chart + r.chart_count)
                {
                    return Err(format!(
                        "region {k} of page {} has inconsistent chart ids",
                        p.id
                    ));
                }
                chart += r.chart_count;
                for q in &rs[..k] {
                    let [qx0, qy0, qx1, qy1] = q.bounds();
                    let apart = x0 >= qx1 + padding
                        || qx0 >= x1 + padding
                        || y0 >= qy1 + padding
                        || qy0 >= y1 + padding;
                    if !apart {
                        return Err(format!(
                            "two regions of page {} are closer than {padding} texels",
                            p.id
                        ));
                    }
                }
            }
            if chart != p.charts {
                return Err(format!(
                    "page {} counts {} charts, its regions {chart}",
                    p.id, p.charts
                ));
            }
        }
        Ok(())
    }
}
