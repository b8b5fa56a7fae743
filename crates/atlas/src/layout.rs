//! Lightmap atlas layout: charts, node regions, and their packing into pages.
//!
//! Every node that receives light and has lightmap UVs gets its own square region of
//! `size x size` texels (two instances of one mesh are lit differently, so they never share
//! texels). Its lightmap UVs in `[0, 1]^2` map onto the region by
//!
//! ```text
//! uv_atlas = uv1 * scale + offset,   scale = size / page_size,   offset = region_origin / page_size
//! ```
//!
//! and `scale_offset = [scale_u, scale_v, offset_u, offset_v]` goes into the manifest (Unity's
//! `lightmapScaleOffset` order). Region sides are multiples of 4 and regions start on multiples of
//! 4 (with the default padding of 4), so 4x4 compression blocks never straddle two nodes.
//!
//! Region size: the node's `resolution` if set; otherwise the texel density `t` (texels per world
//! unit) gives `size = t * sqrt(world_area / uv_area)`, so that one world unit spans `t` texels
//! whatever fraction of the UV square the charts fill.
//!
//! Packing: regions sorted by size (largest first, ties in scene order) go onto shelves of pages of
//! at most `max_page_size`; each page then shrinks to the smallest power-of-two width and height
//! that hold its regions. A node whose `extras.kiln.lightmap` names a page is placed in that page:
//! alone, it gets the whole page; with others, they are shelf-packed together.
//!
//! Charts are the connected components of a node's triangles in lightmap UV space, two triangles
//! being connected when they share an edge (both corners equal in UV).

use std::collections::{BTreeMap, HashMap};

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

/// One node's square region in its page.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Region {
    /// Index of the page in [`Layout::pages`].
    pub page: usize,
    /// Left texel column.
    pub x: u32,
    /// Top texel row.
    pub y: u32,
    /// Side length in texels.
    pub size: u32,
    /// `[scale_u, scale_v, offset_u, offset_v]`: `uv_atlas = uv1 * scale + offset`.
    pub scale_offset: [f32; 4],
    /// Chart of each triangle, numbered within the page (from `first_chart`).
    #[serde(with = "scene::bulk")]
    pub triangle_charts: Vec<u32>,
    /// The first chart id of this node within its page.
    pub first_chart: u32,
    /// How many charts the node has.
    pub chart_count: u32,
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

struct Want {
    node: usize,
    size: u32,
    page: Option<String>,
    charts: (Vec<u32>, u32),
}

/// Lays out every node of `scene` that receives light and has lightmap UVs.
pub fn layout(scene: &Scene) -> Layout {
    let settings = &scene.settings.layout;
    let max = settings.max_page_size;
    let mut warnings = Vec::new();
    let wants: Vec<Want> = (scene.nodes.iter().enumerate())
        .filter_map(|(i, node)| want(i, node, settings, &mut warnings))
        .collect();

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
    let mut place = |pages: &mut Vec<Page>, page: usize, w: &Want, x: u32, y: u32, size: u32| {
        let p = &mut pages[page];
        let first_chart = p.charts;
        p.charts += w.charts.1;
        p.nodes.push(w.node);
        regions[w.node] = Some(Region {
            page,
            x,
            y,
            size,
            scale_offset: [0.0; 4],
            triangle_charts: w.charts.0.iter().map(|c| c + first_chart).collect(),
            first_chart,
            chart_count: w.charts.1,
        });
    };

    for name in &named_order {
        let members = &named[name];
        let page = pages.len();
        if let [only] = members[..] {
            let side = wants[only].size.next_power_of_two().min(max);
            pages.push(Page {
                id: name.clone(),
                width: side,
                height: side,
                nodes: vec![],
                charts: 0,
            });
            place(&mut pages, page, &wants[only], 0, 0, side);
            continue;
        }
        let mut sizes: Vec<(usize, u32)> = members.iter().map(|&k| (k, wants[k].size)).collect();
        let placed = loop {
            if let Some(spots) = shelf_pack(&sizes, max, settings.padding, 1)
                .filter(|s| s.iter().all(|&(p, ..)| p == 0))
            {
                break spots;
            }
            for s in &mut sizes {
                s.1 = ((s.1 / 2).max(4)).div_ceil(4) * 4;
            }
            warnings.push(Warning {
                subject: format!("lightmap {name:?}"),
                message: format!(
                    "its nodes do not fit in one {max}x{max} page: their resolutions were halved"
                ),
            });
        };
        let (w, h) = extent(&placed, &sizes);
        pages.push(Page {
            id: name.clone(),
            width: w,
            height: h,
            nodes: vec![],
            charts: 0,
        });
        for (&(k, size), &(_, x, y)) in sizes.iter().zip(&placed) {
            place(&mut pages, page, &wants[k], x, y, size);
        }
    }

    let mut sizes: Vec<(usize, u32)> = auto.iter().map(|&k| (k, wants[k].size)).collect();
    sizes.sort_by_key(|&(k, s)| (std::cmp::Reverse(s), k));
    let spots = shelf_pack(&sizes, max, settings.padding, usize::MAX)
        .expect("unbounded page count always fits");
    let page_count = spots.iter().map(|s| s.0 + 1).max().unwrap_or(0);
    let mut auto_id = 0;
    for p in 0..page_count {
        let mine: Vec<usize> = (0..sizes.len()).filter(|&i| spots[i].0 == p).collect();
        let (w, h) = extent(
            &mine.iter().map(|&i| spots[i]).collect::<Vec<_>>(),
            &mine.iter().map(|&i| sizes[i]).collect::<Vec<_>>(),
        );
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
            place(
                &mut pages,
                page,
                &wants[sizes[i].0],
                spots[i].1,
                spots[i].2,
                sizes[i].1,
            );
        }
    }
    for r in regions.iter_mut().flatten() {
        let p = &pages[r.page];
        r.scale_offset = [
            r.size as f32 / p.width as f32,
            r.size as f32 / p.height as f32,
            r.x as f32 / p.width as f32,
            r.y as f32 / p.height as f32,
        ];
    }
    Layout {
        pages,
        regions,
        warnings,
    }
}

/// The region node `i` asks for: its side in texels (from its resolution, or its texel density
/// times the square root of its world over its UV area, clamped to the page and rounded up to
/// whole BC blocks), its named page and its charts; `None` when it is not baked (it does not
/// receive, has no lightmap UVs, or their area is zero). Warnings name the node.
fn want(
    i: usize,
    node: &scene::Node,
    settings: &scene::settings::LayoutSettings,
    warnings: &mut Vec<Warning>,
) -> Option<Want> {
    let max = settings.max_page_size;
    let mut warn = |subject: String, message: String| warnings.push(Warning { subject, message });
    let subject = format!("node {:?}", node.name);
    if !node.settings.receive {
        return None;
    }
    let Some(uvs) = &node.lightmap_uvs else {
        return None;
    };
    let (mut uv_area, mut world_area, mut outside) = (0.0f64, 0.0f64, false);
    for t in &node.indices {
        let [a, b, c] = t.map(|i| uvs[i as usize].as_dvec2());
        uv_area += (b - a).perp_dot(c - a).abs() * 0.5;
        let [p, q, r] = t.map(|i| node.positions[i as usize].as_dvec3());
        world_area += (q - p).cross(r - p).length() * 0.5;
        outside |= [a, b, c]
            .iter()
            .any(|uv| uv.x < 0.0 || uv.y < 0.0 || uv.x > 1.0 || uv.y > 1.0);
    }
    if outside {
        warn(
            subject.clone(),
            "lightmap UVs outside [0, 1]: texels outside the node's region are not baked".into(),
        );
    }
    if uv_area <= 1e-12 {
        warn(
            subject,
            "lightmap UVs have zero area: node not baked".into(),
        );
        return None;
    }
    let raw = match (node.settings.resolution, node.settings.texels_per_unit) {
        (Some(r), _) => r as f64,
        (None, t) => t.unwrap_or(settings.texels_per_unit) as f64 * (world_area / uv_area).sqrt(),
    };
    let mut size =
        (raw.ceil().max(1.0) as u64).clamp(settings.min_resolution as u64, max as u64) as u32;
    if raw > max as f64 {
        warn(
            subject.clone(),
            format!(
                "wants {} texels per side; clamped to the page size {max}",
                raw.ceil()
            ),
        );
    }
    size = size.div_ceil(4) * 4;
    size = size.min(max);
    Some(Want {
        node: i,
        size,
        page: node.settings.lightmap.clone(),
        charts: charts(&node.indices, uvs),
    })
}

/// Shelf packing of squares `(key, size)` in the given order into pages of side `max`.
/// Returns `(page, x, y)` per entry, or `None` when more than `max_pages` would be needed.
fn shelf_pack(
    sizes: &[(usize, u32)],
    max: u32,
    padding: u32,
    max_pages: usize,
) -> Option<Vec<(usize, u32, u32)>> {
    let (mut page, mut x, mut y, mut shelf) = (0usize, 0u32, 0u32, 0u32);
    let mut out = Vec::with_capacity(sizes.len());
    for &(_, s) in sizes {
        if x > 0 && x + s > max {
            x = 0;
            y += shelf + padding;
            shelf = 0;
        }
        if y > 0 && y + s > max {
            page += 1;
            (x, y, shelf) = (0, 0, 0);
        }
        if page >= max_pages {
            return None;
        }
        out.push((page, x, y));
        x += s + padding;
        shelf = shelf.max(s);
    }
    Some(out)
}

fn extent(spots: &[(usize, u32, u32)], sizes: &[(usize, u32)]) -> (u32, u32) {
    let w = spots
        .iter()
        .zip(sizes)
        .map(|(&(_, x, _), &(_, s))| x + s)
        .max()
        .unwrap_or(4);
    let h = spots
        .iter()
        .zip(sizes)
        .map(|(&(_, _, y), &(_, s))| y + s)
        .max()
        .unwrap_or(4);
    (w.next_power_of_two().max(4), h.next_power_of_two().max(4))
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
    /// Checks the layout's invariants: pages are powers of two no larger than `max_page_size`,
    /// every region lies in its page, regions of a page are `padding` apart (except a page held
    /// by one node), `scale_offset` matches the region, and chart ids are contiguous per page.
    pub fn validate(&self, max_page_size: u32, padding: u32) -> Result<(), String> {
        for (pi, p) in self.pages.iter().enumerate() {
            if !p.width.is_power_of_two()
                || !p.height.is_power_of_two()
                || p.width > max_page_size
                || p.height > max_page_size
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
                if r.page != pi || r.x + r.size > p.width || r.y + r.size > p.height {
                    return Err(format!("region {k} of page {} is outside it", p.id));
                }
                let so = [
                    r.size as f32 / p.width as f32,
                    r.size as f32 / p.height as f32,
                    r.x as f32 / p.width as f32,
                    r.y as f32 / p.height as f32,
                ];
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
                    let apart = r.x >= q.x + q.size + padding
                        || q.x >= r.x + r.size + padding
                        || r.y >= q.y + q.size + padding
                        || q.y >= r.y + r.size + padding;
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
