//! Issue 16, item 2: lightmap UVs generated for meshes without `TEXCOORD_1`
//! (`[import] generate_lightmap_uvs`, `scene::unwrap`).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use glam::Vec2;
use scene::procedural::{self, GltfBuilder, NodeSpec, Primitive};

/// Writes a level of one node per `(name, primitive, scale)` (each its own mesh) with an optional
/// sidecar, and returns its path.
fn level(dir: &Path, nodes: &[(&str, Primitive, [f32; 3])], sidecar: Option<&str>) -> PathBuf {
    let mut b = GltfBuilder::default();
    for (name, prim, scale) in nodes {
        let m = b.add_mesh(name, prim.clone());
        let mut spec = NodeSpec::mesh(name, m);
        spec.scale = *scale;
        b.nodes.push(spec);
    }
    let path = dir.join("level.gltf");
    b.write(&path).unwrap();
    if let Some(text) = sidecar {
        std::fs::write(dir.join("level.kiln.toml"), text).unwrap();
    }
    path
}

fn without_uv1(mut p: Primitive) -> Primitive {
    p.uv1 = None;
    p
}

fn cube() -> Primitive {
    without_uv1(procedural::hard_box())
}

fn sphere() -> Primitive {
    // A UV sphere (24 around, 12 rings), turned to face outward.
    let mut p = without_uv1(procedural::inward_sphere(24, 12));
    outward(&mut p);
    p
}

/// 72 x 70 quads less the 144 pole triangles: 9,936 triangles.
fn dense_sphere() -> Primitive {
    let mut p = without_uv1(procedural::inward_sphere(72, 70));
    outward(&mut p);
    p
}

fn outward(p: &mut Primitive) {
    for t in p.indices.as_mut().unwrap().chunks_exact_mut(3) {
        t.swap(1, 2);
    }
    for n in p.normals.as_mut().unwrap() {
        *n = n.map(|x| -x);
    }
}

fn signed_area([a, b, c]: [Vec2; 3]) -> f64 {
    (b - a).as_dvec2().perp_dot((c - a).as_dvec2()) * 0.5
}

/// Whether the closed triangle `t` (texel units) overlaps the open texel square `[x, x+1] x
/// [y, y+1]` (separating axes: the square's two, the triangle's three edge normals).
fn touches(t: [glam::DVec2; 3], x: f64, y: f64) -> bool {
    let (lo, hi) = (
        t.iter().fold(glam::DVec2::INFINITY, |m, p| m.min(*p)),
        t.iter().fold(glam::DVec2::NEG_INFINITY, |m, p| m.max(*p)),
    );
    if hi.x < x || lo.x > x + 1.0 || hi.y < y || lo.y > y + 1.0 {
        return false;
    }
    let square = [
        glam::DVec2::new(x, y),
        glam::DVec2::new(x + 1.0, y),
        glam::DVec2::new(x, y + 1.0),
        glam::DVec2::new(x + 1.0, y + 1.0),
    ];
    for e in 0..3 {
        let (a, b) = (t[e], t[(e + 1) % 3]);
        let n = (b - a).perp();
        let third = t[(e + 2) % 3];
        let side = n.dot(third - a).signum();
        if square.iter().all(|q| n.dot(*q - a) * side < 0.0) {
            return false;
        }
    }
    true
}

/// The property bilinear filtering needs: at the node's region resolution (`size` texels along
/// a side of the UV square), the texels each chart touches (conservatively) grown by one texel
/// are owned by that chart alone. Returns the chart count.
fn assert_charts_apart(node: &scene::Node, size: u32) -> u32 {
    let uvs = node.lightmap_uvs.as_ref().unwrap();
    let (charts, count) = atlas::charts(&node.indices, uvs);
    let side = size as usize;
    let mut owner = vec![u32::MAX; side * side];
    let mut clash = BTreeSet::new();
    for (t, tri) in node.indices.iter().enumerate() {
        let p = tri.map(|i| uvs[i as usize].as_dvec2() * size as f64);
        let lo = p.iter().fold(glam::DVec2::INFINITY, |m, q| m.min(*q));
        let hi = p.iter().fold(glam::DVec2::NEG_INFINITY, |m, q| m.max(*q));
        for y in (lo.y.floor() as i64 - 1).max(0)..=(hi.y.floor() as i64 + 1).min(side as i64 - 1) {
            for x in
                (lo.x.floor() as i64 - 1).max(0)..=(hi.x.floor() as i64 + 1).min(side as i64 - 1)
            {
                // Grown by one texel: the texel itself or a neighbour is touched.
                let near = (-1..=1)
                    .any(|dy| (-1..=1).any(|dx| touches(p, (x + dx) as f64, (y + dy) as f64)));
                if !near {
                    continue;
                }
                let o = &mut owner[y as usize * side + x as usize];
                if *o == u32::MAX {
                    *o = charts[t];
                } else if *o != charts[t] {
                    clash.insert((x, y));
                }
            }
        }
    }
    assert!(
        clash.is_empty(),
        "{} texels of a {size}^2 region are within one texel of two charts, e.g. {:?}",
        clash.len(),
        clash.iter().next()
    );
    count
}

/// Checks a generated node against the primitive it came from (identity transform): UVs in
/// `[0, 1]`, positive UV area per triangle, every attribute re-indexed through the vertex
/// sources, and charts apart in its region. Returns `(charts, texels along a side of the UV
/// square)`.
fn check_generated(level: &scene::Scene, node: usize, prim: &Primitive) -> (u32, u32) {
    let n = &level.nodes[node];
    assert!(n.generated_lightmap_uvs, "{}", n.name);
    let uvs = n.lightmap_uvs.as_ref().unwrap();
    assert_eq!(uvs.len(), n.positions.len());
    assert_eq!(n.sources.len(), n.positions.len());
    assert_eq!(n.normals.len(), n.positions.len());
    for uv in uvs {
        assert!(
            (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y),
            "{uv}"
        );
    }
    for (k, t) in n.indices.iter().enumerate() {
        // Positive in the file's winding (a mirrored node's triangles were reversed).
        let sign = if n.mirrored { -1.0 } else { 1.0 };
        let a = sign * signed_area(t.map(|i| uvs[i as usize]));
        assert!(a > 0.0, "{}: triangle {k} has UV area {a}", n.name);
    }
    for (v, s) in n.sources.iter().enumerate() {
        assert_eq!(s.primitive, 0);
        assert_eq!(n.positions[v].to_array(), prim.positions[s.vertex as usize]);
        if let Some(normals) = &prim.normals {
            let want = glam::Vec3::from_array(normals[s.vertex as usize]).normalize();
            assert!((n.normals[v] - want).length() < 1e-6);
        }
    }
    let layout = atlas::layout(level);
    layout
        .validate(
            level.settings.layout.page_size,
            level.settings.layout.padding,
        )
        .unwrap();
    let region = layout.regions[node]
        .as_ref()
        .expect("a generated node is baked");
    let side = region.scale.round() as u32;
    (assert_charts_apart(n, side), side)
}

/// A cube with hard edges, a UV sphere and a 10k-triangle sphere, none with `TEXCOORD_1`, get
/// lightmap UVs by default: charts apart at their region's resolution, every triangle with
/// positive UV area, attributes re-indexed consistently.
#[test]
fn meshes_without_texcoord_1_get_lightmap_uvs() {
    let dir = tempfile::tempdir().unwrap();
    let prims = [
        ("cube", cube()),
        ("sphere", sphere()),
        ("dense", dense_sphere()),
    ];
    let nodes: Vec<_> = prims
        .iter()
        .map(|(n, p)| (*n, p.clone(), [1.0; 3]))
        .collect();
    let path = level(dir.path(), &nodes, None);
    let level = scene::import(&path).unwrap();
    assert!(
        !level
            .warnings
            .iter()
            .any(|w| w.message.contains("lightmap")),
        "{:?}",
        level.warnings
    );
    assert_eq!(level.nodes[2].indices.len(), 9936);
    for (i, (name, p)) in prims.iter().enumerate() {
        let (charts, size) = check_generated(&level, i, p);
        eprintln!("{name}: {charts} charts in {size}^2");
        if *name == "cube" {
            // Six faces at 90 degrees: at most one chart per face, at least two (the normal cone
            // is 70 degrees).
            assert!((2..=6).contains(&charts), "{charts}");
        }
    }
}

/// `"never"` keeps today's behaviour: the warning, and no region.
#[test]
fn never_keeps_the_warning_and_no_region() {
    let dir = tempfile::tempdir().unwrap();
    let path = level(
        dir.path(),
        &[("cube", cube(), [1.0; 3])],
        Some("[import]\ngenerate_lightmap_uvs = \"never\"\n"),
    );
    let level = scene::import(&path).unwrap();
    assert!(!level.nodes[0].generated_lightmap_uvs);
    assert!(level.nodes[0].lightmap_uvs.is_none());
    assert!(
        level.warnings.iter().any(|w| w
            .to_string()
            .contains("node \"cube\": no lightmap UVs (TEXCOORD_1)")),
        "{:?}",
        level.warnings
    );
    assert!(atlas::layout(&level).regions[0].is_none());
    assert!(scene::unwrap::generated_uvs(&level).nodes.is_empty());
}

/// `"missing"` leaves a file's UVs alone; `"always"` replaces them.
#[test]
fn always_replaces_existing_uvs() {
    let dir = tempfile::tempdir().unwrap();
    let boxed = procedural::hard_box();
    let path = level(dir.path(), &[("cube", boxed.clone(), [1.0; 3])], None);
    let kept = scene::import(&path).unwrap();
    assert!(!kept.nodes[0].generated_lightmap_uvs);
    assert_eq!(kept.nodes[0].positions.len(), 24);
    let file_uvs: Vec<Vec2> = boxed
        .uv1
        .as_ref()
        .unwrap()
        .iter()
        .map(|&uv| uv.into())
        .collect();
    assert_eq!(kept.nodes[0].lightmap_uvs.as_ref().unwrap(), &file_uvs);

    std::fs::write(
        dir.path().join("level.kiln.toml"),
        "[import]\ngenerate_lightmap_uvs = \"always\"\n",
    )
    .unwrap();
    let replaced = scene::import(&path).unwrap();
    check_generated(&replaced, 0, &boxed);
    assert_ne!(replaced.nodes[0].lightmap_uvs, kept.nodes[0].lightmap_uvs);
    assert_ne!(
        scene::digest(&replaced).nodes[0],
        scene::digest(&kept).nodes[0]
    );
}

/// Same mesh, same bytes: two imports, on rayon pools of 1 and 2 threads, give bit-identical
/// UVs, blobs and digests.
#[test]
fn generation_is_deterministic_across_thread_counts() {
    let dir = tempfile::tempdir().unwrap();
    let path = level(
        dir.path(),
        &[
            ("dense", dense_sphere(), [1.0; 3]),
            ("cube", cube(), [1.0; 3]),
        ],
        None,
    );
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let level = scene::import(&path).unwrap();
            let bytes: Vec<u8> = level
                .nodes
                .iter()
                .flat_map(|n| n.lightmap_uvs.as_ref().unwrap())
                .flat_map(|uv| [uv.x.to_le_bytes(), uv.y.to_le_bytes()].concat())
                .collect();
            let blob = serde_json::to_vec(&scene::unwrap::generated_uvs(&level)).unwrap();
            (bytes, blob, scene::digest(&level))
        })
    };
    let one = run(1);
    let two = run(2);
    assert!(one.0 == two.0, "UV bytes differ between 1 and 2 threads");
    assert!(one.1 == two.1, "blobs differ between 1 and 2 threads");
    assert_eq!(one.2, two.2);
    assert_eq!(one.0, run(2).0, "UV bytes differ between two runs");
}

/// The setting is part of the level digest, and generated UVs of the node digest.
#[test]
fn the_setting_and_generated_uvs_change_the_digest() {
    let dir = tempfile::tempdir().unwrap();
    let path = level(dir.path(), &[("cube", cube(), [1.0; 3])], None);
    let generated = scene::digest(&scene::import(&path).unwrap());
    std::fs::write(
        dir.path().join("level.kiln.toml"),
        "[import]\ngenerate_lightmap_uvs = \"never\"\n",
    )
    .unwrap();
    let never = scene::digest(&scene::import(&path).unwrap());
    assert_ne!(generated.level, never.level);
    assert_ne!(generated.nodes[0], never.nodes[0]);
    // A denser level density packs the atlas at another density: other UVs, another digest.
    std::fs::write(
        dir.path().join("level.kiln.toml"),
        "[layout]\ntexels_per_unit = 64.0\n",
    )
    .unwrap();
    let denser = scene::digest(&scene::import(&path).unwrap());
    assert_ne!(generated.nodes[0], denser.nodes[0]);
}

/// Unknown values and keys of `[import]` are errors naming the key.
#[test]
fn bad_settings_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = level(
        dir.path(),
        &[("cube", cube(), [1.0; 3])],
        Some("[import]\ngenerate_lightmap_uvs = \"sometimes\"\n"),
    );
    let e = scene::import(&path).unwrap_err().to_string();
    assert!(e.contains("generate_lightmap_uvs"), "{e}");
    assert!(e.contains("sometimes") && e.contains("missing"), "{e}");
    std::fs::write(
        dir.path().join("level.kiln.toml"),
        "[import]\ngenerate_lightmap_uv = \"always\"\n",
    )
    .unwrap();
    let e = scene::import(&path).unwrap_err().to_string();
    assert!(e.contains("generate_lightmap_uv"), "{e}");
}

/// Instances of one mesh share one unwrap (mesh space), a mirrored one too; the blob gives each primitive's
/// triangles in the file's numbering and winding, also for a mirrored instance, and in its
/// region even the smaller instance keeps its charts apart.
#[test]
fn instances_share_uvs_and_the_blob_is_in_gltf_numbering() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = GltfBuilder::default();
    let prim = sphere();
    let m = b.add_mesh("ball", prim.clone());
    for (name, scale) in [
        ("a", [1.0; 3]),
        ("b", [2.0; 3]),
        ("mirrored", [-1.0, 1.0, 1.0]),
    ] {
        let mut spec = NodeSpec::mesh(name, m);
        spec.scale = scale;
        spec.translation = [3.0 * b.nodes.len() as f32, 0.0, 0.0];
        b.nodes.push(spec);
    }
    let path = dir.path().join("level.gltf");
    b.write(&path).unwrap();
    let level = scene::import(&path).unwrap();
    let (a, big, mirrored) = (&level.nodes[0], &level.nodes[1], &level.nodes[2]);
    assert!(mirrored.mirrored);
    assert_eq!(
        a.lightmap_uvs, big.lightmap_uvs,
        "instances share their UVs"
    );
    assert_eq!(a.lightmap_uvs, mirrored.lightmap_uvs);
    assert_eq!(a.indices, big.indices);
    for (p, q) in a.indices.iter().zip(&mirrored.indices) {
        assert_eq!(
            *q,
            [p[0], p[2], p[1]],
            "the mirrored node keeps its reversed winding"
        );
    }
    let layout = atlas::layout(&level);
    let region = |i: usize| layout.regions[i].as_ref().unwrap().scale.round() as u32;
    assert!(region(1) > region(0), "{} vs {}", region(1), region(0));
    assert_charts_apart(a, region(0));
    assert_charts_apart(mirrored, region(2));

    let blob = scene::unwrap::generated_uvs(&level);
    assert_eq!(blob.format, "kiln.lightmap_uvs.v1");
    assert_eq!(blob.nodes.len(), 3);
    let file_tris: BTreeSet<[u32; 3]> = prim
        .indices
        .as_ref()
        .unwrap()
        .chunks_exact(3)
        .map(|c| canonical([c[0], c[1], c[2]]))
        .collect();
    for n in &blob.nodes {
        assert_eq!(n.gltf_mesh, 0);
        let [p] = &n.primitives[..] else {
            panic!("one primitive")
        };
        assert_eq!(p.vertex_count as usize, p.xref.len());
        assert_eq!(p.uvs.len(), p.xref.len());
        // The same triangles as the file, with the file's winding (rotations allowed).
        let tris: BTreeSet<[u32; 3]> = p
            .indices
            .chunks_exact(3)
            .map(|c| canonical([c[0], c[1], c[2]].map(|i| p.xref[i as usize])))
            .collect();
        assert_eq!(tris, file_tris, "node {}", n.name);
        assert!(p.xref.len() > prim.positions.len() / 2);
    }
    assert_eq!(blob.nodes[0].primitives, blob.nodes[1].primitives);
    assert_eq!(blob.nodes[0].primitives, blob.nodes[2].primitives);
}

/// A triangle's corners rotated so the smallest comes first (winding kept).
fn canonical(t: [u32; 3]) -> [u32; 3] {
    let k = (0..3).min_by_key(|&k| t[k]).unwrap();
    [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
}

/// A node whose `extras.kiln.resolution` sets its region is packed into exactly that side.
#[test]
fn a_fixed_resolution_packs_into_the_region() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = GltfBuilder::default();
    let m = b.add_mesh("ball", sphere());
    b.nodes.push(NodeSpec::mesh("ball", m).resolution(64));
    let path = dir.path().join("level.gltf");
    b.write(&path).unwrap();
    let level = scene::import(&path).unwrap();
    let (_, size) = check_generated(&level, 0, &sphere());
    assert_eq!(size, 64);
}
