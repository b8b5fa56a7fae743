//! Seam detection and stitching on procedural scenes imported through the real glTF path.

use std::collections::BTreeSet;

use glam::Vec2;
use proptest::prelude::*;
use scene::procedural::{GltfBuilder, NodeSpec, cut_cylinder, hard_box, open_quad};
use stitch::{
    EdgeSide, ErrorKind, PageMap, SeamEdge, Seams, StitchSettings, bilinear_footprint, find_seams,
    point_errors, seam_norm, stitch, stitching_points, texel_errors,
};

fn load(b: &GltfBuilder) -> (scene::Scene, atlas::Layout) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("level.gltf");
    b.write(&path).unwrap();
    let s = scene::import(&path).unwrap();
    let l = atlas::layout(&s);
    (s, l)
}

fn single(name: &str, prim: scene::procedural::Primitive, res: u32) -> GltfBuilder {
    let mut b = GltfBuilder::default();
    let m = b.add_mesh(name, prim);
    b.nodes.push(NodeSpec::mesh(name, m).resolution(res));
    b
}

/// Each page filled with its atlas u at the texel centre: discontinuous across a UV cut.
fn u_maps(layout: &atlas::Layout) -> Vec<PageMap> {
    layout
        .pages
        .iter()
        .map(|p| PageMap {
            width: p.width,
            height: p.height,
            channels: 2,
            data: (0..p.width * p.height)
                .flat_map(|t| {
                    let u = ((t % p.width) as f32 + 0.5) / p.width as f32;
                    [u, 1.0 - u]
                })
                .collect(),
        })
        .collect()
}

#[test]
fn continuous_quad_has_no_seam_and_is_unchanged() {
    // The quad's diagonal is shared by both triangles with identical UVs: continuous.
    let (s, l) = load(&open_quad(16));
    let seams = find_seams(&s, &l, &StitchSettings::default());
    assert!(seams.edges.is_empty());
    seams.validate().unwrap();
    let mut maps = u_maps(&l);
    let before = maps.clone();
    let stats = stitch(&mut maps, &seams, &StitchSettings::default()).unwrap();
    assert_eq!(stats.unknowns, 0);
    assert_eq!(maps, before);
}

#[test]
fn cut_cylinder_seam_is_found_and_closed() {
    let rings = 4;
    let (s, l) = load(&single("cyl", cut_cylinder(16, rings), 32));
    let settings = StitchSettings::default();
    let seams = find_seams(&s, &l, &settings);
    // Exactly the `rings` vertical edges of the cut.
    assert_eq!(seams.edges.len(), rings as usize);
    seams.validate().unwrap();
    for e in &seams.edges {
        // Both sides are vertical lines in UV (same u at both ends), at different u.
        assert!((e.a.uv0.x - e.a.uv1.x).abs() < 1e-6);
        assert!((e.a.uv0.x - e.b.uv0.x).abs() > 0.1);
        // Matching endpoint order: both ends at the same v.
        assert!((e.a.uv0.y - e.b.uv0.y).abs() < 1e-6);
    }
    let mut maps = u_maps(&l);
    let before = maps.clone();
    let stats = stitch(&mut maps, &seams, &settings).unwrap();
    assert!(stats.error_before > 0.1, "{stats:?}");
    assert!(stats.error_after < 0.05 * stats.error_before, "{stats:?}");
    // Each side moves about half the jump; never more than the whole jump (relative to mean).
    assert!(
        stats.deviation.is_finite() && stats.deviation < 2.0,
        "{stats:?}"
    );
    // Only footprint texels change; all others are bit-identical.
    let foot: BTreeSet<(usize, u32)> = stitching_points(&seams, &settings)
        .iter()
        .flat_map(|p| {
            let a = p.a.map(|(t, _)| (p.page_a, t));
            let b = p.b.map(|(t, _)| (p.page_b, t));
            a.into_iter().chain(b)
        })
        .collect();
    let mut changed = 0;
    for (page, (m, m0)) in maps.iter().zip(&before).enumerate() {
        for (i, (v, v0)) in m.data.iter().zip(&m0.data).enumerate() {
            let t = (i / 2) as u32;
            if v.to_bits() != v0.to_bits() {
                changed += 1;
                assert!(
                    foot.contains(&(page, t)),
                    "texel {t} of page {page} changed"
                );
            }
        }
    }
    assert!(changed > 0);
    // Deterministic: a second run from the same input gives the same bytes.
    let mut again = before.clone();
    stitch(&mut again, &seams, &settings).unwrap();
    assert_eq!(again, maps);
    // The per-point errors under one normalization are the stats' rows: their RMS before and
    // after has the stats' ratio, and the per-texel maps are nonzero exactly on footprint
    // texels read with weight > 0, largest before.
    let points = stitching_points(&seams, &settings);
    let norm = seam_norm(&points, &maps);
    let rms = |e: &[f64]| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    let (eb, ea) = (
        point_errors(&points, &before, norm),
        point_errors(&points, &maps, norm),
    );
    let ratio = rms(&ea) / rms(&eb);
    let want = stats.error_after / stats.error_before;
    // (The stats see the solve's f64 values, the maps hold them rounded to f32.)
    assert!((ratio - want).abs() < 1e-4 * want, "{ratio} vs {want}");
    let (tb, ta) = (
        texel_errors(&points, &eb, &seams.page_sizes),
        texel_errors(&points, &ea, &seams.page_sizes),
    );
    let read: BTreeSet<(usize, u32)> = points
        .iter()
        .flat_map(|p| {
            let a = p.a.into_iter().map(move |(t, w)| (p.page_a, t, w));
            let b = p.b.into_iter().map(move |(t, w)| (p.page_b, t, w));
            a.chain(b).filter(|e| e.2 > 0.0).map(|(p, t, _)| (p, t))
        })
        .collect();
    for (page, (b, a)) in tb.iter().zip(&ta).enumerate() {
        for (t, (&vb, &va)) in b.iter().zip(a).enumerate() {
            assert_eq!(vb > 0.0, read.contains(&(page, t as u32)), "texel {t}");
            assert!(va >= 0.0 && (va == 0.0 || vb > 0.0), "texel {t}");
        }
    }
    let top = |m: &[Vec<f32>]| m.iter().flatten().fold(0.0f32, |a, &v| a.max(v));
    assert!(top(&ta) < 0.2 * top(&tb), "{} vs {}", top(&ta), top(&tb));
}

#[test]
fn hard_box_has_no_seams_at_default_angle() {
    let (s, l) = load(&single("box", hard_box(), 48));
    assert!(
        find_seams(&s, &l, &StitchSettings::default())
            .edges
            .is_empty()
    );
    // With any angle allowed, the cube's 12 edges (each shared by two faces in different
    // charts) are seams: the filter above is what removed them.
    let all = StitchSettings {
        normal_angle_degrees: 180.0,
        ..Default::default()
    };
    assert_eq!(find_seams(&s, &l, &all).edges.len(), 12);
}

#[test]
fn two_texel_seam_matches_closed_form() {
    // Page 2x1, side a at texel 0's centre, side b at texel 1's: one point, row x0 - x1.
    // minimize (x0 - x1)^2 + l2 ((x0 - 0)^2 + (x1 - 1)^2): by symmetry x0 + x1 = 1 and
    // x1 - x0 = l2 / (l2 + 2).
    let edge = SeamEdge {
        a: EdgeSide {
            page: 0,
            uv0: Vec2::new(0.25, 0.5),
            uv1: Vec2::new(0.25, 0.5),
        },
        b: EdgeSide {
            page: 0,
            uv0: Vec2::new(0.75, 0.5),
            uv1: Vec2::new(0.75, 0.5),
        },
    };
    let seams = Seams {
        page_sizes: vec![[2, 1]],
        edges: vec![edge],
    };
    let settings = StitchSettings::default();
    let mut maps = vec![PageMap {
        width: 2,
        height: 1,
        channels: 1,
        data: vec![0.0, 1.0],
    }];
    stitch(&mut maps, &seams, &settings).unwrap();
    let l2 = settings.strength * settings.strength;
    let d = l2 / (l2 + 2.0);
    assert!(
        (maps[0].data[0] as f64 - (0.5 - d / 2.0)).abs() < 1e-6,
        "{:?}",
        maps[0].data
    );
    assert!(
        (maps[0].data[1] as f64 - (0.5 + d / 2.0)).abs() < 1e-6,
        "{:?}",
        maps[0].data
    );
}

#[test]
fn extreme_strengths_are_finite_and_nan_is_an_error() {
    let (s, l) = load(&single("cyl", cut_cylinder(16, 4), 32));
    let seams = find_seams(&s, &l, &StitchSettings::default());
    for strength in [1e-6, 1e3] {
        let settings = StitchSettings {
            strength,
            ..Default::default()
        };
        let mut maps = u_maps(&l);
        stitch(&mut maps, &seams, &settings).unwrap();
        assert!(maps.iter().all(|m| m.data.iter().all(|v| v.is_finite())));
    }
    let settings = StitchSettings::default();
    let p = &stitching_points(&seams, &settings)[0];
    let (page, t) = (p.page_a, p.a[0].0);
    let mut maps = u_maps(&l);
    let w = maps[page].width;
    maps[page].data[t as usize * 2 + 1] = f32::NAN;
    let e = stitch(&mut maps, &seams, &settings).unwrap_err();
    assert_eq!(
        e.kind,
        ErrorKind::NonFinite {
            page,
            x: t % w,
            y: t / w
        }
    );
    assert!(
        e.message.contains(&format!("({}, {})", t % w, t / w)),
        "{}",
        e.message
    );
}

#[test]
fn settings_from_stage_table() {
    assert_eq!(
        StitchSettings::from_stage_table(None).unwrap(),
        StitchSettings::default()
    );
    let v: toml::Value =
        toml::from_str("strength = 0.5\npoints_per_texel = 2\nenabled = false").unwrap();
    let s = StitchSettings::from_stage_table(Some(&v)).unwrap();
    assert_eq!((s.strength, s.points_per_texel, s.enabled), (0.5, 2, false));
    for bad in [
        "strength = -1.0",
        "points_per_texel = 0",
        "stregth = 1.0",
        "enabled = 3",
    ] {
        let v: toml::Value = toml::from_str(bad).unwrap();
        let e = StitchSettings::from_stage_table(Some(&v)).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Settings, "{bad}");
    }
}

proptest! {
    /// Bilinear weights are non-negative and sum to 1, and away from the clamped border they
    /// reproduce a linear ramp exactly: texel i holds i, so the sample is u * w - 0.5.
    #[test]
    fn bilinear_reproduces_linear_ramp(u in 0.1f32..0.9, v in 0.1f32..0.9) {
        let (w, h) = (16u32, 8u32);
        let fp = bilinear_footprint(Vec2::new(u, v), w, h);
        let sum: f64 = fp.iter().map(|&(_, c)| c).sum();
        prop_assert!((sum - 1.0).abs() < 1e-12);
        prop_assert!(fp.iter().all(|&(t, c)| c >= 0.0 && t < w * h));
        let s: f64 = fp.iter().map(|&(t, c)| c * (t % w) as f64).sum();
        prop_assert!((s - (u as f64 * w as f64 - 0.5)).abs() < 1e-5);
    }
}
