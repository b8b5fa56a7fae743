//! Benchmarks of seam stitching: `CARGO_TARGET_DIR=/work/targets/stitch cargo bench -p stitch`.

use scene::procedural::{GltfBuilder, NodeSpec, cut_cylinder};
use stitch::{PageMap, Seams, StitchSettings, find_seams, stitch};

fn main() {
    divan::main();
}

fn setup(res: u32) -> (Seams, Vec<PageMap>) {
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("cyl", cut_cylinder(64, 64));
    b.nodes.push(NodeSpec::mesh("cyl", m).resolution(res));
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("cyl.gltf");
    b.write(&path).expect("write glTF");
    let s = scene::import(&path).expect("import");
    let l = atlas::layout(&s);
    let seams = find_seams(&s, &l, &StitchSettings::default());
    let maps = l
        .pages
        .iter()
        .map(|p| PageMap {
            width: p.width,
            height: p.height,
            channels: 3,
            data: (0..p.width * p.height * 3)
                .map(|i| (i % 7) as f32)
                .collect(),
        })
        .collect();
    (seams, maps)
}

/// Full stitch (assembly, Cholesky, 3-channel solve, write-back) of a cut cylinder's seam at
/// lightmap resolution `res`: the cost the bake pays per page set, growing with seam length.
#[divan::bench(args = [128, 512, 2048])]
fn stitch_cylinder(bencher: divan::Bencher, res: u32) {
    let (seams, maps) = setup(res);
    bencher
        .with_inputs(|| maps.clone())
        .bench_local_values(|mut m| {
            stitch(&mut m, &seams, &StitchSettings::default()).expect("stitch")
        });
}

/// A synthetic `size` x `size` page with vertical seam pairs every 16 texels (64-texel edges)
/// joined by four horizontal seams: one component of about `size^2 / 4` unknowns.
fn synthetic(size: u32) -> (Seams, Vec<PageMap>) {
    use glam::Vec2;
    use stitch::{EdgeSide, SeamEdge};
    let s = size as f32;
    let side = |a: (f32, f32), b: (f32, f32)| EdgeSide {
        page: 0,
        uv0: Vec2::new(a.0, a.1),
        uv1: Vec2::new(b.0, b.1),
    };
    let mut edges = Vec::new();
    for c in (0..size.saturating_sub(7)).step_by(16) {
        let (xa, xb) = ((c as f32 + 1.3) / s, (c as f32 + 5.3) / s);
        for y in (0..size).step_by(64) {
            let (y0, y1) = (y as f32 / s, (y + 64).min(size) as f32 / s);
            edges.push(SeamEdge {
                a: side((xa, y0), (xa, y1)),
                b: side((xb, y0), (xb, y1)),
            });
        }
    }
    for k in 0..4 {
        let ya = ((k * size / 4) as f32 + 2.3) / s;
        for x in (0..size).step_by(64) {
            let (x0, x1) = (x as f32 / s, (x + 64).min(size) as f32 / s);
            edges.push(SeamEdge {
                a: side((x0, ya), (x1, ya)),
                b: side((x0, ya + 3.0 / s), (x1, ya + 3.0 / s)),
            });
        }
    }
    let map = PageMap {
        width: size,
        height: size,
        channels: 3,
        data: (0..size * size * 3)
            .map(|i| ((i / 12) % 7) as f32)
            .collect(),
    };
    (
        Seams {
            page_sizes: vec![[size, size]],
            edges,
        },
        vec![map],
    )
}

/// Stitch of the synthetic atlas (one big component, 3 channels) by sparse Cholesky
/// (`cg = false`) or by the forced CG fallback (`cg = true`): how the two solvers scale with
/// the unknowns (size 200: ~10^4, 640: ~10^5).
#[divan::bench(args = [(200, false), (200, true), (640, false), (640, true)])]
fn stitch_synthetic(bencher: divan::Bencher, (size, cg): (u32, bool)) {
    let (seams, maps) = synthetic(size);
    let settings = StitchSettings {
        max_factor_bytes: if cg { 0 } else { 2 << 30 },
        ..Default::default()
    };
    bencher
        .with_inputs(|| maps.clone())
        .bench_local_values(|mut m| stitch(&mut m, &seams, &settings).expect("stitch"));
}
