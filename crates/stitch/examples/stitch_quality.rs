//! Prints run time against seam error and deviation for a range of strengths on a cut cylinder
//! whose map is atlas u (a full-width jump across the cut). Output is QUALITY.md.

use scene::procedural::{GltfBuilder, NodeSpec, cut_cylinder};
use stitch::{PageMap, StitchSettings, find_seams, stitch};

fn main() {
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("cyl", cut_cylinder(64, 64));
    b.nodes.push(NodeSpec::mesh("cyl", m).resolution(512));
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("cyl.gltf");
    b.write(&path).expect("write glTF");
    let s = scene::import(&path).expect("import");
    let l = scene::layout(&s);
    let seams = find_seams(&s, &l, &StitchSettings::default());
    println!(
        "| strength | points | unknowns | solve s | error before | error after | after/before | deviation |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for strength in [0.01, 0.1, 0.3, 1.0, 3.0] {
        let mut maps: Vec<PageMap> = l
            .pages
            .iter()
            .map(|p| PageMap {
                width: p.width,
                height: p.height,
                channels: 3,
                data: (0..p.width * p.height)
                    .flat_map(|t| [((t % p.width) as f32 + 0.5) / p.width as f32; 3])
                    .collect(),
            })
            .collect();
        let settings = StitchSettings {
            strength,
            ..Default::default()
        };
        let st = stitch(&mut maps, &seams, &settings).expect("stitch");
        println!(
            "| {strength} | {} | {} | {:.4} | {:.4} | {:.2e} | {:.2e} | {:.4} |",
            st.points,
            st.unknowns,
            st.solve_seconds,
            st.error_before,
            st.error_after,
            st.error_after / st.error_before,
            st.deviation
        );
    }
}
