//! The bundled example project: a Cornell box level written as real glTF, baked by the README's
//! main command with no other setup.

use std::path::Path;

use scene::procedural::{GltfBuilder, NodeSpec, hard_box, material, quad};
use serde_json::json;

const WHITE: [f32; 3] = [0.73, 0.73, 0.73];
const RED: [f32; 3] = [0.63, 0.065, 0.05];
const GREEN: [f32; 3] = [0.14, 0.45, 0.091];

/// A Cornell box: a 2 x 2 x 2 room open at +Z (floor, ceiling, back, left red, right green), an
/// emissive patch under the ceiling, and two boxes. Each wall is its own node, so each gets its
/// own lightmap region.
pub fn cornell_box() -> GltfBuilder {
    let mut b = GltfBuilder::default();
    b.materials.push(material("white", WHITE, [0.0; 3], false));
    b.materials.push(material("red", RED, [0.0; 3], false));
    b.materials.push(material("green", GREEN, [0.0; 3], false));
    let mut light = material("light", [0.78; 3], [1.0, 0.85, 0.6], false);
    light["extensions"] = json!({"KHR_materials_emissive_strength": {"emissiveStrength": 12.0}});
    b.materials.push(light);
    let wall = |b: &mut GltfBuilder, name: &str, mat: usize, t: [f32; 3], r: [f32; 4], s: f32| {
        let mut q = quad();
        q.material = Some(mat);
        let m = b.add_mesh(name, q);
        let mut n = NodeSpec::mesh(name, m);
        n.translation = t;
        n.rotation = r;
        n.scale = [s, 1.0, s];
        n.extras = Some(json!({"kiln": {"texels_per_unit": 24.0}}));
        b.nodes.push(n);
    };
    let h = std::f32::consts::FRAC_1_SQRT_2;
    wall(
        &mut b,
        "floor",
        0,
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        2.0,
    );
    wall(
        &mut b,
        "ceiling",
        0,
        [0.0, 2.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        2.0,
    );
    wall(&mut b, "back", 0, [0.0, 1.0, -1.0], [h, 0.0, 0.0, h], 2.0);
    wall(&mut b, "left", 1, [-1.0, 1.0, 0.0], [0.0, 0.0, -h, h], 2.0);
    wall(&mut b, "right", 2, [1.0, 1.0, 0.0], [0.0, 0.0, h, h], 2.0);
    wall(
        &mut b,
        "light",
        3,
        [0.0, 1.99, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        0.5,
    );
    let mut cube = hard_box();
    cube.material = Some(0);
    let m = b.add_mesh("box", cube);
    for (name, t, s, angle) in [
        ("tall_box", [-0.35, 0.6, -0.3], [0.6, 1.2, 0.6], 0.3f32),
        ("short_box", [0.35, 0.3, 0.3], [0.6, 0.6, 0.6], -0.3),
    ] {
        let mut n = NodeSpec::mesh(name, m);
        n.translation = t;
        n.scale = s;
        n.rotation = [0.0, (angle / 2.0).sin(), 0.0, (angle / 2.0).cos()];
        n.extras = Some(json!({"kiln": {"texels_per_unit": 24.0}}));
        b.nodes.push(n);
    }
    b
}

/// Writes the example project into `dir`: `cornell.gltf` and its sidecar `cornell.kiln.toml`.
pub fn write_project(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let (mut root, bin) = cornell_box().build();
    root["extensionsUsed"] = json!(["KHR_materials_emissive_strength"]);
    use base64::Engine as _;
    root["buffers"][0]["uri"] = json!(format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bin)
    ));
    formats::write_atomic(dir.join("cornell.gltf"), &serde_json::to_vec_pretty(&root)?)
        .map_err(std::io::Error::other)?;
    let sidecar = "# Level settings for cornell.gltf (see README: Settings).\n[layout]\npage_size = 512\npadding = 4\n\n[bake]\nbounces = 4\n\n[sky]\nradiance = [0.0, 0.0, 0.0]\n";
    formats::write_atomic(dir.join("cornell.kiln.toml"), sidecar.as_bytes())
        .map_err(std::io::Error::other)?;
    Ok(())
}
