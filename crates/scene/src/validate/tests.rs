//! The checks of `validate`, each on a small glTF written inline.

use std::path::Path;

use base64::Engine as _;

use crate::{ErrorKind, LevelSettings};

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn floats(v: &[f32]) -> String {
    let bytes: Vec<u8> = v.iter().flat_map(|f| f.to_le_bytes()).collect();
    format!("data:application/octet-stream;base64,{}", b64(&bytes))
}

/// Imports `body` (the members of a glTF root after `asset`) and returns its warnings.
fn warnings(body: &str) -> Vec<String> {
    let json = format!(r#"{{"asset":{{"version":"2.0"}}{body}}}"#);
    match crate::import_bytes(
        json.as_bytes(),
        Path::new("t.gltf"),
        LevelSettings::default(),
    ) {
        Ok(s) => s.warnings.iter().map(ToString::to_string).collect(),
        Err(e) => panic!("{e}"),
    }
}

/// Whether a warning about `pointer` contains `text`.
fn has(w: &[String], pointer: &str, text: &str) -> bool {
    w.iter()
        .any(|w| w.starts_with(&format!("{pointer}: ")) && w.contains(text))
}

#[test]
fn empty_arrays_are_reported_at_their_pointer() {
    let w = warnings(r#","nodes":[],"scenes":[{"nodes":[]}]"#);
    assert!(has(&w, "/nodes", "empty array"), "{w:?}");
    assert!(has(&w, "/scenes/0/nodes", "empty array"), "{w:?}");
}

#[test]
fn extension_objects_are_checked() {
    let w = warnings(
        r#","extensionsUsed":["KHR_materials_unlit","KHR_materials_unlit"],
        "samplers":[{"extensions":{"KHR_materials_unlit":{}}}],
        "extensions":{"KHR_other":42}"#,
    );
    // Unlit extends materials, not samplers.
    assert!(
        has(
            &w,
            "/samplers/0/extensions/KHR_materials_unlit",
            "does not apply to a sampler"
        ),
        "{w:?}"
    );
    assert!(
        has(&w, "/extensions/KHR_other", "must be a JSON object"),
        "{w:?}"
    );
    assert!(
        has(
            &w,
            "/extensions/KHR_other",
            "not declared in extensionsUsed"
        ),
        "{w:?}"
    );
    assert!(has(&w, "/extensionsUsed/1", "listed twice"), "{w:?}");
    // An extension Kiln does not implement is named once.
    assert!(has(&w, "/extensions/KHR_other", "ignored by Kiln"), "{w:?}");
}

#[test]
fn unused_broken_buffers_warn_and_used_ones_fail() {
    let w = warnings(
        r#","buffers":[{"uri":"missing.bin","byteLength":4},
            {"uri":"data:text/plain;base64,AAAA","byteLength":4},
            {"uri":"data:application/octet-stream;base64,AAAAAA==","byteLength":2}]"#,
    );
    assert!(has(&w, "/buffers/0", "cannot read"), "{w:?}");
    assert!(has(&w, "/buffers/1/uri", "text/plain"), "{w:?}");
    // 4 decoded bytes for a declared 2.
    assert!(
        has(&w, "/buffers/2", "byteLength is 2 but the data has 4"),
        "{w:?}"
    );
    let json = r#"{"asset":{"version":"2.0"},"buffers":[{"uri":"missing.bin","byteLength":12}],
        "bufferViews":[{"buffer":0,"byteLength":12}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":1,"type":"VEC3","min":[0,0,0],"max":[0,0,0]}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}]}"#;
    let e = crate::import_bytes(
        json.as_bytes(),
        Path::new("t.gltf"),
        LevelSettings::default(),
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Io);
    assert!(e.to_string().starts_with("t.gltf at /buffers/0/uri"), "{e}");
}

#[test]
fn buffer_view_strides_are_checked() {
    let w = warnings(&format!(
        r#","buffers":[{{"uri":"{}","byteLength":8}}],
        "bufferViews":[{{"buffer":0,"byteLength":8,"byteStride":6}},
            {{"buffer":0,"byteLength":8,"byteStride":4,"target":34963}},
            {{"buffer":0,"byteLength":2,"byteStride":4}},
            {{"buffer":0,"byteOffset":4,"byteLength":8}}]"#,
        floats(&[0.0, 0.0])
    ));
    assert!(
        has(&w, "/bufferViews/0/byteStride", "multiple of 4"),
        "{w:?}"
    );
    assert!(
        has(&w, "/bufferViews/1/byteStride", "index buffer view"),
        "{w:?}"
    );
    assert!(
        has(&w, "/bufferViews/2/byteStride", "larger than the view"),
        "{w:?}"
    );
    assert!(has(&w, "/bufferViews/3", "reach past the buffer"), "{w:?}");
}

#[test]
fn accessor_data_is_checked_against_min_max_and_layout() {
    let w = warnings(&format!(
        r#","buffers":[{{"uri":"{}","byteLength":16}}],
        "bufferViews":[{{"buffer":0,"byteLength":16}}],
        "accessors":[
            {{"bufferView":0,"componentType":5126,"count":3,"type":"SCALAR","min":[0],"max":[3]}},
            {{"bufferView":0,"byteOffset":12,"componentType":5126,"count":1,"type":"SCALAR"}},
            {{"bufferView":0,"byteOffset":2,"componentType":5126,"count":1,"type":"SCALAR"}},
            {{"bufferView":0,"componentType":5126,"count":5,"type":"SCALAR"}},
            {{"componentType":5126,"count":1,"type":"SCALAR","byteOffset":4}},
            {{"bufferView":0,"componentType":5126,"count":1,"type":"SCALAR","normalized":true}}]"#,
        floats(&[0.0, 1.0, 2.0, f32::NAN])
    ));
    // The data's maximum is 2, not the declared 3; its minimum 0 matches.
    assert!(
        has(
            &w,
            "/accessors/0/max/0",
            "declared max 3 does not match the data's max 2"
        ),
        "{w:?}"
    );
    assert!(
        !w.iter().any(|w| w.starts_with("/accessors/0/min")),
        "{w:?}"
    );
    assert!(has(&w, "/accessors/1", "NaN"), "{w:?}");
    assert!(
        has(&w, "/accessors/2", "not a multiple of the component size 4"),
        "{w:?}"
    );
    // 5 floats need 20 bytes; the view has 16.
    assert!(
        has(&w, "/accessors/3", "need 20 bytes but the view has 16"),
        "{w:?}"
    );
    assert!(has(&w, "/accessors/4/byteOffset", "no bufferView"), "{w:?}");
    assert!(
        has(&w, "/accessors/5/normalized", "can be normalized"),
        "{w:?}"
    );
}

#[test]
fn images_are_checked_even_when_unused() {
    let png_head = b64(b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR");
    let w = warnings(&format!(
        r#","images":[{{"uri":"data:image/gif;base64,R0lG"}},
            {{"uri":"data:image/png;base64,{png_head}"}},
            {{"bufferView":0}}, {{}}],
        "buffers":[{{"uri":"data:application/octet-stream;base64,AAAAAA==","byteLength":4}}],
        "bufferViews":[{{"buffer":0,"byteLength":4}}]"#
    ));
    assert!(has(&w, "/images/0", "image/gif"), "{w:?}");
    assert!(has(&w, "/images/1", "cannot be decoded"), "{w:?}");
    assert!(has(&w, "/images/2", "needs a mimeType"), "{w:?}");
    assert!(
        has(&w, "/images/3", "exactly one of uri and bufferView"),
        "{w:?}"
    );
}

#[test]
fn cameras_nodes_and_lights_are_checked() {
    let w = warnings(
        r#","extensionsUsed":["KHR_lights_punctual"],
        "extensions":{"KHR_lights_punctual":{"lights":[{"type":"spherical"},
            {"type":"spot","spot":{"innerConeAngle":1.0,"outerConeAngle":0.5}}]}},
        "cameras":[{"type":"perspective","perspective":{"yfov":1,"znear":2,"zfar":1}}],
        "nodes":[{"children":[2]},{"children":[2]},{},{"children":[4]},{"children":[3]},
            {"extensions":{"KHR_lights_punctual":{"light":0}}}],
        "scenes":[{"nodes":[0,2,5]}]"#,
    );
    assert!(
        has(&w, "/cameras/0", "zfar must be greater than znear"),
        "{w:?}"
    );
    assert!(has(&w, "/nodes/2", "2 parents"), "{w:?}");
    assert!(has(&w, "/nodes/3", "cycle"), "{w:?}");
    assert!(has(&w, "/scenes/0/nodes/1", "root nodes"), "{w:?}");
    assert!(
        has(
            &w,
            "/extensions/KHR_lights_punctual/lights/0/type",
            "unknown"
        ),
        "{w:?}"
    );
    assert!(
        has(
            &w,
            "/extensions/KHR_lights_punctual/lights/1/spot",
            "cone angles"
        ),
        "{w:?}"
    );
}

#[test]
fn unknown_light_types_are_ignored_not_fatal() {
    let json = r#"{"asset":{"version":"2.0"},"extensionsUsed":["KHR_lights_punctual"],
        "extensions":{"KHR_lights_punctual":{"lights":[{"type":"spherical"},{"type":"point"}]}},
        "nodes":[{"extensions":{"KHR_lights_punctual":{"light":0}}},
                 {"extensions":{"KHR_lights_punctual":{"light":1}}}]}"#;
    let s = crate::import_bytes(
        json.as_bytes(),
        Path::new("t.gltf"),
        LevelSettings::default(),
    )
    .unwrap();
    // Only the point light is imported.
    assert_eq!(s.lights.len(), 1);
}

#[test]
fn placeholder_buffers_skip_their_primitives() {
    // A buffer without uri in a .gltf has no data (allowed, e.g. as a fallback buffer).
    let json = r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":36}],
        "bufferViews":[{"buffer":0,"byteLength":36}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],"nodes":[{"mesh":0}]}"#;
    let s = crate::import_bytes(
        json.as_bytes(),
        Path::new("t.gltf"),
        LevelSettings::default(),
    )
    .unwrap();
    assert!(s.nodes.is_empty());
    assert!(
        s.warnings.iter().any(|w| w.message.contains("no data")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn plain_data_uris_are_percent_decoded() {
    // "%00%00%80%3F" is the f32 1.0 little-endian; no warning about its length.
    let w = warnings(
        r#","buffers":[{"uri":"data:application/octet-stream,%00%00%80%3F","byteLength":4}]"#,
    );
    assert!(!w.iter().any(|w| w.starts_with("/buffers/0")), "{w:?}");
}

#[test]
fn mesh_primitives_are_checked_even_when_unused() {
    // Three vertices; indices 0, 1, 7 (7 is past the end) and 255, the u8 restart value.
    let w = warnings(&format!(
        r#","buffers":[{{"uri":"{}","byteLength":40}},
            {{"uri":"data:application/octet-stream;base64,{}","byteLength":4}}],
        "bufferViews":[{{"buffer":0,"byteLength":36}},{{"buffer":1,"byteLength":4}},
            {{"buffer":0,"byteOffset":36,"byteLength":4}}],
        "accessors":[
            {{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[2,0,0]}},
            {{"bufferView":1,"componentType":5121,"count":4,"type":"SCALAR"}},
            {{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}},
            {{"bufferView":2,"componentType":5126,"count":1,"type":"SCALAR"}}],
        "materials":[{{"emissiveTexture":{{"index":0,"texCoord":1}}}}],
        "textures":[{{}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":2,"COLOR_0":3}},"indices":1,"material":0}}]}}]"#,
        floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 1.5]),
        b64(&[0, 1, 7, 255])
    ));
    let p = "/meshes/0/primitives/0";
    assert!(
        has(
            &w,
            &format!("{p}/indices"),
            "index 7 is past the 3 vertices"
        ),
        "{w:?}"
    );
    assert!(
        has(&w, &format!("{p}/indices"), "primitive restart"),
        "{w:?}"
    );
    // The normals are the positions: (0,0,0) and (2,0,0) are not unit vectors.
    assert!(
        has(&w, &format!("{p}/attributes/NORMAL"), "unit length"),
        "{w:?}"
    );
    // One colour element against three positions, and 1.5 is out of [0, 1].
    assert!(
        has(&w, &format!("{p}/attributes/COLOR_0"), "1 elements, but"),
        "{w:?}"
    );
    assert!(
        has(&w, &format!("{p}/attributes/COLOR_0"), "outside [0, 1]"),
        "{w:?}"
    );
    assert!(
        has(&w, p, "samples TEXCOORD_1 but the primitive has 0"),
        "{w:?}"
    );
}

#[test]
fn truncated_png_is_detected_without_decoding() {
    // A PNG signature and an IHDR chunk header that promises 13 bytes it does not have.
    let e = crate::image::check_encoded(b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR\0\0").unwrap_err();
    assert!(e.contains("runs past the end"), "{e}");
    assert!(crate::image::check_encoded(b"GIF89a").is_err());
}
