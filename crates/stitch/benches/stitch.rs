//! Benchmarks of seam stitching.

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
    let l = scene::layout(&s);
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
