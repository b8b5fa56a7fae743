//! Procedural levels for examples, benchmarks and tests: a Cornell box and a sunlit courtyard,
//! built with [`scene::procedural`] so they go through the real importer.

use glam::{Quat, Vec3};
use scene::procedural::{GltfBuilder, NodeSpec, hard_box, material, quad};
use serde_json::json;

fn node(name: &str, mesh: usize, t: Vec3, r: Quat, s: Vec3, resolution: u32) -> NodeSpec {
    NodeSpec {
        translation: t.to_array(),
        rotation: r.to_array(),
        scale: s.to_array(),
        ..NodeSpec::mesh(name, mesh).resolution(resolution)
    }
}

/// A node placing light `light` at `position`, pointing along `direction` (its -Z axis).
pub fn light_node(name: &str, light: usize, position: Vec3, direction: Vec3) -> NodeSpec {
    NodeSpec {
        name: name.into(),
        mesh: None,
        light: Some(light),
        translation: position.to_array(),
        rotation: Quat::from_rotation_arc(Vec3::NEG_Z, direction.normalize()).to_array(),
        scale: [1.0; 3],
        extras: None,
    }
}

/// The Cornell box: a unit room `[-0.5, 0.5] x [0, 1] x [-0.5, 0.5]` open towards +Z, five
/// single-sided walls facing inward (white floor, ceiling and back wall, red left wall at
/// -X, green right wall at +X), an emissive patch (radiance 15, 0.3 x 0.3) under the ceiling,
/// and two white boxes. `resolution` texels per wall side (boxes get half).
pub fn cornell_box(resolution: u32) -> GltfBuilder {
    let mut b = GltfBuilder {
        materials: vec![
            material("white", [0.73, 0.73, 0.73], [0.0; 3], false),
            material("red", [0.63, 0.065, 0.05], [0.0; 3], false),
            material("green", [0.14, 0.45, 0.091], [0.0; 3], false),
            material("light", [0.78, 0.78, 0.78], [15.0, 15.0, 15.0], false),
        ],
        ..GltfBuilder::default()
    };
    let with = |m: usize| {
        let mut p = quad();
        p.material = Some(m);
        p
    };
    let white = b.add_mesh("white wall", with(0));
    let red = b.add_mesh("red wall", with(1));
    let green = b.add_mesh("green wall", with(2));
    let lamp = b.add_mesh("lamp", with(3));
    let mut cube = hard_box();
    cube.material = Some(0);
    let cube = b.add_mesh("box", cube);
    let half = std::f32::consts::FRAC_PI_2;
    let r = resolution;
    b.nodes = vec![
        node("floor", white, Vec3::ZERO, Quat::IDENTITY, Vec3::ONE, r),
        node(
            "ceiling",
            white,
            Vec3::new(0.0, 1.0, 0.0),
            Quat::from_rotation_x(std::f32::consts::PI),
            Vec3::ONE,
            r,
        ),
        node(
            "back",
            white,
            Vec3::new(0.0, 0.5, -0.5),
            Quat::from_rotation_x(half),
            Vec3::ONE,
            r,
        ),
        node(
            "left",
            red,
            Vec3::new(-0.5, 0.5, 0.0),
            Quat::from_rotation_z(-half),
            Vec3::ONE,
            r,
        ),
        node(
            "right",
            green,
            Vec3::new(0.5, 0.5, 0.0),
            Quat::from_rotation_z(half),
            Vec3::ONE,
            r,
        ),
        NodeSpec {
            extras: Some(json!({"kiln": {"receive": false}})),
            ..node(
                "lamp",
                lamp,
                Vec3::new(0.0, 0.998, 0.0),
                Quat::from_rotation_x(std::f32::consts::PI),
                Vec3::new(0.3, 1.0, 0.3),
                r,
            )
        },
        node(
            "tall box",
            cube,
            Vec3::new(-0.17, 0.3, -0.15),
            Quat::from_rotation_y(0.3),
            Vec3::new(0.3, 0.6, 0.3),
            r.div_ceil(2).next_multiple_of(4),
        ),
        node(
            "short box",
            cube,
            Vec3::new(0.18, 0.15, 0.17),
            Quat::from_rotation_y(-0.3),
            Vec3::new(0.3, 0.3, 0.3),
            r.div_ceil(2).next_multiple_of(4),
        ),
    ];
    b
}

/// A larger outdoor level: an `n x n` grid of boxes of varying heights on a 10 x 10 ground,
/// lit by a sun (illuminance 3, 40 degrees above the horizon) and meant for a sky of
/// radiance ~0.3. Ground at `ground_resolution` texels, each box at 16.
pub fn courtyard(n: u32, ground_resolution: u32) -> GltfBuilder {
    let mut b = GltfBuilder {
        materials: vec![
            material("ground", [0.5, 0.45, 0.4], [0.0; 3], false),
            material("stone", [0.7, 0.7, 0.65], [0.0; 3], false),
        ],
        ..GltfBuilder::default()
    };
    let mut g = quad();
    g.material = Some(0);
    let ground = b.add_mesh("ground", g);
    let mut cube = hard_box();
    cube.material = Some(1);
    let cube = b.add_mesh("box", cube);
    b.nodes.push(node(
        "ground",
        ground,
        Vec3::ZERO,
        Quat::IDENTITY,
        Vec3::new(10.0, 1.0, 10.0),
        ground_resolution,
    ));
    for j in 0..n {
        for i in 0..n {
            let h = 0.5 + ((i * 7 + j * 3) % 5) as f32 * 0.4;
            let x = -4.0 + 8.0 * (i as f32 + 0.5) / n as f32;
            let z = -4.0 + 8.0 * (j as f32 + 0.5) / n as f32;
            b.nodes.push(node(
                &format!("box {i} {j}"),
                cube,
                Vec3::new(x, h / 2.0, z),
                Quat::from_rotation_y(0.2 * (i + j) as f32),
                Vec3::new(0.8, h, 0.8),
                16,
            ));
        }
    }
    b.lights.push(
        json!({"type": "directional", "name": "sun", "intensity": 3.0, "color": [1.0, 0.95, 0.85]}),
    );
    let elevation = 40f32.to_radians();
    let towards_sun = Vec3::new(
        elevation.cos() * 0.6,
        elevation.sin(),
        elevation.cos() * 0.8,
    );
    b.nodes.push(light_node(
        "sun",
        0,
        Vec3::new(0.0, 10.0, 0.0),
        -towards_sun,
    ));
    b
}

/// Imports a builder's level from memory (as `.glb`), with default level settings.
pub fn import(builder: &GltfBuilder) -> Result<scene::Scene, scene::Error> {
    scene::import_bytes(
        &builder.to_glb(),
        std::path::Path::new("procedural.glb"),
        scene::LevelSettings::default(),
    )
}
