//! Layout edge cases: named pages (`extras.kiln.lightmap`: a node alone fills its page; nodes
//! that cannot fit one page even at the smallest region end the halving with a warning instead
//! of looping) and UVs outside the UV square.

use scene::LevelSettings;
use serde_json::json;

fn import(b: &scene::procedural::GltfBuilder, page_size: u32) -> scene::Scene {
    let mut settings = LevelSettings::default();
    settings.layout.page_size = page_size;
    fixtures::import_with(b, settings).unwrap()
}

/// A node alone in a named page gets the page's whole side, its UV box corner on a block.
#[test]
fn a_node_alone_fills_its_named_page() {
    let mut b = fixtures::mixed_instances(3, 2, 5);
    b.nodes[1].extras = Some(json!({"kiln": {"lightmap": "hero"}}));
    let level = import(&b, 1024);
    let layout = atlas::layout(&level);
    layout.validate(1024, 4).unwrap();
    let r = layout.regions[1].as_ref().unwrap();
    let page = &layout.pages[r.page];
    assert_eq!(page.id, "hero");
    assert_eq!(page.nodes, vec![1]);
    assert_eq!(r.width.max(r.height), page.width.max(page.height));
}

/// 30 nodes named into one 16-texel page (at most 4 regions of one block fit): the layout
/// halves their density until every region is one block, then bakes those that fit and warns.
#[test]
fn too_many_nodes_for_a_named_page_end_with_a_warning() {
    let mut b = fixtures::mixed_instances(30, 1, 9);
    for n in &mut b.nodes {
        n.extras = Some(json!({"kiln": {"lightmap": "crowded"}}));
    }
    let level = import(&b, 16);
    let layout = atlas::layout(&level);
    layout.validate(16, 4).unwrap();
    let baked = layout.regions.iter().flatten().count();
    assert!((1..30).contains(&baked), "{baked}");
    assert!(
        layout
            .warnings
            .iter()
            .any(|w| w.message.contains("those that do not fit are not baked")),
        "{:?}",
        layout.warnings
    );
}

/// A node whose lightmap UVs all lie outside the UV square is not baked, and the warning says
/// why (not "zero area").
#[test]
fn uvs_entirely_outside_the_square_are_named() {
    let mut b = fixtures::mixed_instances(2, 1, 5);
    let mut shifted = scene::procedural::quad();
    for uv in shifted.uv1.as_mut().unwrap() {
        uv[0] += 2.0;
    }
    let m = b.add_mesh("shifted", shifted);
    b.nodes
        .push(scene::procedural::NodeSpec::mesh("shifted", m));
    let level = import(&b, 1024);
    let layout = atlas::layout(&level);
    assert!(layout.regions[2].is_none());
    assert!(
        layout
            .warnings
            .iter()
            .any(|w| w.subject == "node \"shifted\"" && w.message.contains("lie outside [0, 1]")),
        "{:?}",
        layout.warnings
    );
}
