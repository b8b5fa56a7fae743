//! The per-component solver: determinism across thread counts, the CG fallback, multi-page
//! seams, degenerate seams and the large-system stress case.

use std::collections::BTreeSet;

use glam::Vec2;
use scene::procedural::{GltfBuilder, NodeSpec, cut_cylinder, quad};
use stitch::{
    EdgeSide, ErrorKind, PageMap, SeamEdge, Seams, StitchSettings, StitchStats, find_seams,
    renormalize_directions, stitch, stitching_points,
};

fn load(b: &GltfBuilder) -> (scene::Scene, atlas::Layout) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("level.gltf");
    b.write(&path).unwrap();
    let s = scene::import(&path).unwrap();
    let l = atlas::layout(&s);
    (s, l)
}

/// Page maps holding page-local `u` at texel centres in two channels (`u`, `1 - u`).
fn u_maps(sizes: &[[u32; 2]]) -> Vec<PageMap> {
    sizes
        .iter()
        .map(|&[w, h]| PageMap {
            width: w,
            height: h,
            channels: 2,
            data: (0..w * h)
                .flat_map(|t| {
                    let u = ((t % w) as f32 + 0.5) / w as f32;
                    [u, 1.0 - u]
                })
                .collect(),
        })
        .collect()
}

fn side(page: usize, a: (f32, f32), b: (f32, f32)) -> EdgeSide {
    EdgeSide {
        page,
        uv0: Vec2::new(a.0, a.1),
        uv1: Vec2::new(b.0, b.1),
    }
}

/// A synthetic atlas page `size` x `size` with vertical seam pairs every `period` texels
/// (side a two texels right of a column line, side b four texels further), cut into edges of
/// `seg` texels, plus `links` full-width horizontal seams that join every pair into one
/// component. Offsets of 0.3 texel keep all four bilinear weights nonzero.
fn synthetic(size: u32, period: u32, seg: u32, links: u32) -> Seams {
    let s = size as f32;
    let mut edges = Vec::new();
    let mut c = 0;
    while c + 8 <= size {
        let (xa, xb) = ((c as f32 + 1.3) / s, (c as f32 + 5.3) / s);
        let mut y = 0;
        while y < size {
            let (y0, y1) = (y as f32 / s, ((y + seg).min(size)) as f32 / s);
            edges.push(SeamEdge {
                a: side(0, (xa, y0), (xa, y1)),
                b: side(0, (xb, y0), (xb, y1)),
            });
            y += seg;
        }
        c += period;
    }
    for k in 0..links {
        let ya = ((k * size / links.max(1)) as f32 + 2.3) / s;
        let yb = ya + 3.0 / s;
        let mut x = 0;
        while x < size {
            let (x0, x1) = (x as f32 / s, ((x + seg).min(size)) as f32 / s);
            edges.push(SeamEdge {
                a: side(0, (x0, ya), (x1, ya)),
                b: side(0, (x0, yb), (x1, yb)),
            });
            x += seg;
        }
    }
    Seams {
        page_sizes: vec![[size, size]],
        edges,
    }
}

/// Stats without the wall-clock field, for equality.
fn timeless(mut s: StitchStats) -> StitchStats {
    s.solve_seconds = 0.0;
    s
}

/// Every texel whose bits changed is in `stats.touched`, and every touched texel is under a
/// footprint with a nonzero weight. Returns the number of changed texels.
fn assert_confined(
    maps: &[PageMap],
    before: &[PageMap],
    seams: &Seams,
    settings: &StitchSettings,
    stats: &StitchStats,
) -> usize {
    let foot: BTreeSet<(usize, u32)> = stitching_points(seams, settings)
        .iter()
        .flat_map(|p| {
            let a = p.a.map(|(t, w)| (p.page_a, t, w));
            let b = p.b.map(|(t, w)| (p.page_b, t, w));
            a.into_iter().chain(b)
        })
        .filter(|&(_, _, w)| w != 0.0)
        .map(|(page, t, _)| (page, t))
        .collect();
    let mut changed = 0;
    for (page, (m, m0)) in maps.iter().zip(before).enumerate() {
        let touched: BTreeSet<u32> = stats.touched_on(page).iter().copied().collect();
        for &t in &touched {
            assert!(
                foot.contains(&(page, t)),
                "touched texel {t} of page {page}"
            );
        }
        let ch = m.channels as usize;
        for (i, (v, v0)) in m.data.iter().zip(&m0.data).enumerate() {
            if v.to_bits() != v0.to_bits() {
                changed += 1;
                let t = (i / ch) as u32;
                assert!(touched.contains(&t), "texel {t} of page {page} changed");
            }
        }
    }
    changed
}

#[test]
fn seam_between_two_atlas_pages_closes() {
    // Two unit quads side by side (x in [-0.5, 0.5] and [0.5, 1.5]) sharing the edge x = 0.5,
    // each its own node on its own named page: the seam joins u = 1 of page "left" to u = 0 of
    // page "right". With u maps the jump is about a whole unit.
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("quad", quad());
    for (name, x) in [("left", 0.0), ("right", 1.0)] {
        let mut n = NodeSpec::mesh(name, m);
        n.translation = [x, 0.0, 0.0];
        n.extras = Some(serde_json::json!({"kiln": {"resolution": 16, "lightmap": name}}));
        b.nodes.push(n);
    }
    let (s, l) = load(&b);
    assert_eq!(l.pages.len(), 2);
    let settings = StitchSettings::default();
    let seams = find_seams(&s, &l, &settings);
    assert_eq!(seams.edges.len(), 1, "{seams:?}");
    let e = seams.edges[0];
    assert_ne!(e.a.page, e.b.page);
    let mut maps = u_maps(&seams.page_sizes);
    let before = maps.clone();
    let stats = stitch(&mut maps, &seams, &settings).unwrap();
    assert!(stats.error_before > 0.5, "{stats:?}");
    assert!(stats.error_after < 0.05 * stats.error_before, "{stats:?}");
    // One component spanning both pages, solved directly.
    assert_eq!((stats.components, stats.cholesky_components), (1, 1));
    assert!(!stats.touched_on(0).is_empty() && !stats.touched_on(1).is_empty());
    assert!(assert_confined(&maps, &before, &seams, &settings, &stats) > 0);
}

#[test]
fn bits_do_not_depend_on_thread_count() {
    // Many components (one per seam pair) solved in parallel: 1 and 4 threads give the same
    // bytes and the same stats.
    let seams = synthetic(128, 16, 16, 0);
    let settings = StitchSettings::default();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut maps = u_maps(&seams.page_sizes);
            let stats = stitch(&mut maps, &seams, &settings).unwrap();
            (maps, timeless(stats))
        })
    };
    let (m1, s1) = run(1);
    let (m4, s4) = run(4);
    assert_eq!(s1.components, 8, "{s1:?}");
    assert_eq!(s1, s4);
    let bits = |m: &[PageMap]| -> Vec<u32> {
        m.iter()
            .flat_map(|p| p.data.iter().map(|v| v.to_bits()))
            .collect()
    };
    assert_eq!(bits(&m1), bits(&m4));
}

#[test]
fn cg_fallback_matches_cholesky() {
    // A zero factor budget forces every component onto Jacobi CG (warm-started from the input);
    // at the default tolerance 1e-10 its solution is the Cholesky one to ~1e-8, so the seam
    // errors after agree to 1e-4 relative.
    let seams = synthetic(64, 16, 16, 1);
    let chol = StitchSettings::default();
    let cg = StitchSettings {
        max_factor_bytes: 0,
        ..Default::default()
    };
    let mut ma = u_maps(&seams.page_sizes);
    let sa = stitch(&mut ma, &seams, &chol).unwrap();
    let mut mb = u_maps(&seams.page_sizes);
    let sb = stitch(&mut mb, &seams, &cg).unwrap();
    assert_eq!(
        sa.components, 1,
        "the horizontal link joins all pairs: {sa:?}"
    );
    assert_eq!((sa.cholesky_components, sa.cg_components), (1, 0));
    assert_eq!((sb.cholesky_components, sb.cg_components), (0, 1));
    assert!(sa.factor_bytes > 0 && sb.factor_bytes == sa.factor_bytes);
    assert!(sb.cg_iterations > 0 && sa.cg_iterations == 0);
    assert!(mb.iter().all(|m| m.data.iter().all(|v| v.is_finite())));
    assert!(
        (sa.error_after - sb.error_after).abs() <= 1e-4 * sa.error_after + 1e-7,
        "{sa:?} {sb:?}"
    );
    let max_diff = ma[0]
        .data
        .iter()
        .zip(&mb[0].data)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(max_diff < 1e-5, "{max_diff}");
    // A CG that may not iterate enough is an error naming the component, not a silent result.
    let starved = StitchSettings {
        max_factor_bytes: 0,
        cg_max_iterations: 1,
        ..Default::default()
    };
    let mut mc = u_maps(&seams.page_sizes);
    let e = stitch(&mut mc, &seams, &starved).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Solve);
    assert!(e.message.contains("did not converge"), "{}", e.message);
}

#[test]
fn error_after_grows_with_strength() {
    // Tikhonov: with y = x - x0 the objective is |A y + A x0|^2 + lambda^2 |y|^2, whose residual
    // |A x| is non-decreasing in lambda. Check from 1e-6 (almost pure seam closing) to 1e3
    // (almost no change), with a slack for rounding.
    let (s, l) = load(&{
        let mut b = GltfBuilder::default();
        let m = b.add_mesh("cyl", cut_cylinder(16, 4));
        b.nodes.push(NodeSpec::mesh("cyl", m).resolution(32));
        b
    });
    let seams = find_seams(&s, &l, &StitchSettings::default());
    let mut last = 0.0f64;
    let mut before = 0.0;
    for strength in [1e-6, 1e-4, 1e-2, 0.1, 1.0, 10.0, 1e3] {
        let settings = StitchSettings {
            strength,
            ..Default::default()
        };
        let mut maps = u_maps(&seams.page_sizes);
        let st = stitch(&mut maps, &seams, &settings).unwrap();
        assert!(maps.iter().all(|m| m.data.iter().all(|v| v.is_finite())));
        assert!(st.error_after.is_finite() && st.deviation.is_finite());
        assert!(
            st.error_after >= last - 1e-7,
            "{strength}: {st:?} after {last}"
        );
        assert!(st.error_after <= st.error_before * (1.0 + 1e-9));
        last = st.error_after;
        before = st.error_before;
    }
    // At lambda = 1e3 the texels barely move: the error stays within 1% of before.
    assert!(last > 0.99 * before, "{last} {before}");
}

#[test]
fn degenerate_seams_are_stable() {
    let settings = StitchSettings::default();
    let size = [16u32, 16];
    // One texel long (3 points), a zero-length side against a long one, and a zero-length pair.
    let one = SeamEdge {
        a: side(0, (2.3 / 16.0, 4.0 / 16.0), (2.3 / 16.0, 5.0 / 16.0)),
        b: side(0, (12.3 / 16.0, 4.0 / 16.0), (12.3 / 16.0, 5.0 / 16.0)),
    };
    let point_vs_line = SeamEdge {
        a: side(0, (6.5 / 16.0, 9.5 / 16.0), (6.5 / 16.0, 9.5 / 16.0)),
        b: side(0, (10.3 / 16.0, 8.0 / 16.0), (10.3 / 16.0, 12.0 / 16.0)),
    };
    let zero = SeamEdge {
        a: side(0, (1.5 / 16.0, 14.5 / 16.0), (1.5 / 16.0, 14.5 / 16.0)),
        b: side(0, (14.5 / 16.0, 14.5 / 16.0), (14.5 / 16.0, 14.5 / 16.0)),
    };
    for (edge, points) in [(one, 3), (point_vs_line, 12), (zero, 1)] {
        let seams = Seams {
            page_sizes: vec![size],
            edges: vec![edge],
        };
        assert_eq!(stitching_points(&seams, &settings).len(), points);
        let mut maps = u_maps(&seams.page_sizes);
        let st = stitch(&mut maps, &seams, &settings).unwrap();
        assert!(maps[0].data.iter().all(|v| v.is_finite()));
        assert!(st.error_after < 0.05 * st.error_before, "{st:?}");
    }
}

#[test]
fn duplicated_edges_equal_a_weaker_lambda() {
    // Listing every edge twice doubles A^T A: (2 A^T A + l2 I) x = l2 x0 is the single-edge
    // system at lambda / sqrt(2).
    let seams = synthetic(32, 16, 8, 0);
    let dup = Seams {
        page_sizes: seams.page_sizes.clone(),
        edges: seams.edges.iter().flat_map(|e| [*e, *e]).collect(),
    };
    let lambda = 0.3;
    let mut a = u_maps(&seams.page_sizes);
    stitch(
        &mut a,
        &dup,
        &StitchSettings {
            strength: lambda,
            ..Default::default()
        },
    )
    .unwrap();
    let mut b = u_maps(&seams.page_sizes);
    stitch(
        &mut b,
        &seams,
        &StitchSettings {
            strength: lambda / 2f64.sqrt(),
            ..Default::default()
        },
    )
    .unwrap();
    for (x, y) in a[0].data.iter().zip(&b[0].data) {
        assert!((x - y).abs() < 1e-6, "{x} {y}");
    }
}

#[test]
fn mirrored_side_closes_like_the_straight_one() {
    // Side b runs the opposite way (a mirrored chart). Its map is the straight map flipped in
    // v, so stitching the mirrored seam on the flipped map is the straight problem with
    // rows renamed: the same errors.
    let size = 16u32;
    let s = size as f32;
    let straight = SeamEdge {
        a: side(0, (2.3 / s, 0.0), (2.3 / s, 1.0)),
        b: side(1, (9.3 / s, 0.0), (9.3 / s, 1.0)),
    };
    let mirrored = SeamEdge {
        a: straight.a,
        b: side(1, (9.3 / s, 1.0), (9.3 / s, 0.0)),
    };
    let settings = StitchSettings::default();
    let ramp = |flip: bool| -> Vec<PageMap> {
        (0..2)
            .map(|page| PageMap {
                width: size,
                height: size,
                channels: 1,
                data: (0..size * size)
                    .map(|t| {
                        let (x, mut y) = (t % size, t / size);
                        if page == 1 && flip {
                            y = size - 1 - y;
                        }
                        (x + page * 20) as f32 + 0.1 * y as f32
                    })
                    .collect(),
            })
            .collect()
    };
    let pages = vec![[size, size]; 2];
    let mut a = ramp(false);
    let sa = stitch(
        &mut a,
        &Seams {
            page_sizes: pages.clone(),
            edges: vec![straight],
        },
        &settings,
    )
    .unwrap();
    let mut b = ramp(true);
    let sb = stitch(
        &mut b,
        &Seams {
            page_sizes: pages,
            edges: vec![mirrored],
        },
        &settings,
    )
    .unwrap();
    assert!(sb.error_after < 0.05 * sb.error_before, "{sb:?}");
    assert!((sa.error_before - sb.error_before).abs() < 1e-9 * sa.error_before);
    assert!((sa.error_after - sb.error_after).abs() < 1e-5 * sa.error_before);
}

#[test]
fn non_finite_texels_are_reported_only_under_footprints() {
    let seams = synthetic(32, 16, 8, 0);
    let settings = StitchSettings::default();
    let p = &stitching_points(&seams, &settings)[5];
    let (page, t) = (p.page_b, p.b[3].0);
    let mut maps = u_maps(&seams.page_sizes);
    maps[page].data[t as usize * 2] = f32::INFINITY;
    let e = stitch(&mut maps, &seams, &settings).unwrap_err();
    let (x, y) = (t % 32, t / 32);
    assert_eq!(e.kind, ErrorKind::NonFinite { page, x, y });
    assert!(
        e.message.contains(&format!("page {page} texel ({x}, {y})")),
        "{}",
        e.message
    );
    // Column 31 is under no seam: a NaN there is not the stitcher's business and stays.
    let mut maps = u_maps(&seams.page_sizes);
    maps[0].data[31 * 2] = f32::NAN;
    stitch(&mut maps, &seams, &settings).unwrap();
    assert!(maps[0].data[31 * 2].is_nan());
}

#[test]
fn directions_are_renormalized_after_stitching() {
    // Side a holds +X, side b +Y: the stitched blends are shorter than 1 until renormalized.
    let size = 16u32;
    let seams = Seams {
        page_sizes: vec![[size, size]],
        edges: vec![SeamEdge {
            a: side(0, (3.3 / 16.0, 0.0), (3.3 / 16.0, 1.0)),
            b: side(0, (11.3 / 16.0, 0.0), (11.3 / 16.0, 1.0)),
        }],
    };
    let mut map = PageMap {
        width: size,
        height: size,
        channels: 3,
        data: (0..size * size)
            .flat_map(|t| match t % size {
                0..8 => [1.0, 0.0, 0.0],
                _ => [0.0, 1.0, 0.0],
            })
            .collect(),
    };
    // A zero vector (off the seam, listed explicitly) must stay zero, not become NaN.
    let zero_texel = 15u32;
    map.data[zero_texel as usize * 3..zero_texel as usize * 3 + 3].fill(0.0);
    let mut maps = vec![map];
    let stats = stitch(&mut maps, &seams, &StitchSettings::default()).unwrap();
    let mut texels = stats.touched_on(0).to_vec();
    assert!(!texels.is_empty());
    let short = texels
        .iter()
        .map(|&t| {
            let v = &maps[0].data[t as usize * 3..t as usize * 3 + 3];
            v.iter().map(|c| c * c).sum::<f32>().sqrt()
        })
        .fold(1.0f32, f32::min);
    assert!(short < 0.9, "blends are shorter than unit: {short}");
    texels.push(zero_texel);
    renormalize_directions(&mut maps[0], &texels).unwrap();
    for &t in stats.touched_on(0) {
        let v = &maps[0].data[t as usize * 3..t as usize * 3 + 3];
        let len = v.iter().map(|c| c * c).sum::<f32>().sqrt();
        assert!((len - 1.0).abs() < 1e-6, "texel {t}: {v:?}");
    }
    assert_eq!(
        &maps[0].data[zero_texel as usize * 3..zero_texel as usize * 3 + 3],
        &[0.0; 3]
    );
    // Bad input is an error, not a panic.
    let e = renormalize_directions(&mut maps[0], &[size * size]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::PageMismatch);
    let mut two = PageMap {
        width: 1,
        height: 1,
        channels: 2,
        data: vec![1.0, 1.0],
    };
    assert!(renormalize_directions(&mut two, &[0]).is_err());
}

#[test]
fn settings_new_keys() {
    let v: toml::Value =
        toml::from_str("max_factor_bytes = 1024\ncg_tolerance = 1e-6\ncg_max_iterations = 50")
            .unwrap();
    let s = StitchSettings::from_stage_table(Some(&v)).unwrap();
    assert_eq!(
        (s.max_factor_bytes, s.cg_tolerance, s.cg_max_iterations),
        (1024, 1e-6, 50)
    );
    assert_eq!(StitchSettings::default().max_factor_bytes, 2 << 30);
    for bad in [
        "max_factor_bytes = -1",
        "cg_tolerance = 0.0",
        "cg_tolerance = 2.0",
        "cg_max_iterations = 0",
    ] {
        let v: toml::Value = toml::from_str(bad).unwrap();
        let e = StitchSettings::from_stage_table(Some(&v)).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Settings, "{bad}");
    }
}

#[test]
fn million_unknown_component_is_finite() {
    // 2048^2 page, seam pairs every 16 columns cut into 64-texel edges, joined into one
    // component by 4 full-width horizontal seams: each pair touches 4 of 16 columns, so about
    // 2048^2 / 4 + 16k = 1.06e6 unknowns.
    let seams = synthetic(2048, 16, 64, 4);
    let settings = StitchSettings::default();
    let mut maps = vec![PageMap {
        width: 2048,
        height: 2048,
        channels: 1,
        data: (0..2048u32 * 2048)
            .map(|t| ((t % 2048) / 4) as f32 * 0.01)
            .collect(),
    }];
    let st = stitch(&mut maps, &seams, &settings).unwrap();
    assert!(st.unknowns > 1_000_000, "{st:?}");
    assert_eq!(st.components, 1, "{st:?}");
    assert!(maps[0].data.iter().all(|v| v.is_finite()));
    assert!(st.error_after < 0.05 * st.error_before, "{st:?}");
}
