//! From bytes to a `gltf::Document` that the importer can walk without a panic.
//!
//! The `gltf` crate's own loader is too strict for valid files and too trusting for invalid
//! ones, so Kiln owns the parse:
//!
//! 1. split a GLB container ([`crate::container`]) or take the bytes as JSON;
//! 2. parse the JSON into a `serde_json::Value` (syntax errors give line and column);
//! 3. check `asset.version` and `extensionsRequired` on the raw JSON;
//! 4. normalize what the glTF spec allows but `gltf-json`'s serde model rejects ([`normalize`]);
//! 5. deserialize into `gltf::json::Root` and run `gltf-json`'s `Validate` pass, dropping its
//!    known false positives ([`tolerated`]); everything else it reports is an error, because the
//!    `gltf` wrapper API unwraps those indices and enums;
//! 6. wrap the checked root with `gltf::Document::from_json_without_validation`.

use std::path::Path;

use gltf::json::validation::{Error as SchemaError, Validate as _};
use serde_json::Value;

use crate::container::split_glb;
use crate::context::SUPPORTED_EXTENSIONS;
use crate::error::{Error, ErrorKind, Warnings};

/// A parsed, schema-checked glTF file.
pub(crate) struct Parsed {
    /// The checked document.
    pub document: gltf::Document,
    /// The JSON as written in the file (before normalization), for the checks in
    /// [`crate::validate`].
    pub value: Value,
    /// The GLB BIN chunk, when there is one.
    pub blob: Option<Vec<u8>>,
}

/// Parses a `.gltf` or `.glb` file's bytes.
pub(crate) fn parse(bytes: &[u8], path: &Path, warnings: &mut Warnings) -> Result<Parsed, Error> {
    let malformed = |m: String| Error::new(ErrorKind::Malformed, path, m);
    let (json, blob) = if bytes.starts_with(b"glTF") {
        let glb = split_glb(bytes, path, warnings)?;
        (glb.json, glb.bin.map(<[u8]>::to_vec))
    } else {
        (bytes, None)
    };
    let value: Value = serde_json::from_slice(json)
        .map_err(|e| malformed(format!("the file is not valid JSON: {e}")))?;
    if !value.is_object() {
        return Err(malformed(
            "the top-level JSON value must be an object".into(),
        ));
    }
    check_asset(&value, path, warnings)?;
    check_required_extensions(&value, path)?;
    let mut normalized = value.clone();
    normalize(&mut normalized);
    let root: gltf::json::Root = serde_json::from_value(normalized).map_err(|e| {
        // `from_value` knows no positions; the same parse of the original text usually fails at
        // the same place and names its line and column.
        let located = serde_json::from_slice::<gltf::json::Root>(json)
            .err()
            .map_or_else(|| e.to_string(), |e| e.to_string());
        malformed(format!("the file breaks the glTF schema: {located}"))
    })?;
    check_position_references(&root, path)?;
    let mut errors: Vec<(String, SchemaError)> = Vec::new();
    root.validate(&root, gltf::json::Path::new, &mut |p, e| {
        let pointer = json_pointer(&p().to_string());
        if !tolerated(&pointer, e) {
            errors.push((pointer, e));
        }
    });
    if let Some((first, _)) = errors.first() {
        let shown: Vec<String> = errors
            .iter()
            .take(8)
            .map(|(p, e)| format!("{p}: {e}"))
            .collect();
        let more = if errors.len() > 8 {
            format!(" (and {} more)", errors.len() - 8)
        } else {
            String::new()
        };
        return Err(
            malformed(format!("invalid glTF: {}{more}", shown.join("; "))).at(first.clone()),
        );
    }
    Ok(Parsed {
        document: gltf::Document::from_json_without_validation(root),
        value,
        blob,
    })
}

/// `gltf-json` validation reports that the glTF spec does not make errors, each handled later.
///
/// - `/accessors/N/bufferView` missing: the spec allows it (the accessor is zeros, or only its
///   sparse values are set); the accessor reader does exactly that.
/// - `/textures/N/source` missing: allowed when an extension (`EXT_texture_webp`,
///   `KHR_texture_basisu`) provides the image; the importer uses the material's factors alone.
/// - `/extensionsRequired/N` unsupported: `gltf-json` compares against its own compiled-in list;
///   [`check_required_extensions`] has already compared against Kiln's.
/// - `.../attributes/POSITION` missing: a primitive without positions is allowed; the importer
///   skips it with a warning.
/// - an unknown accessor `type` or `componentType`: allowed in an unused accessor; the accessor
///   reader refuses to read one.
/// - an unknown `KHR_lights_punctual` light `type`: the extension says loaders ignore such
///   lights; the importer does, with a warning.
fn tolerated(pointer: &str, e: SchemaError) -> bool {
    let parts: Vec<&str> = pointer.split('/').skip(1).collect();
    matches!(
        (e, parts.as_slice()),
        (SchemaError::Missing, ["accessors", _, "bufferView"])
            | (SchemaError::Missing, ["textures", _, "source"])
            | (SchemaError::Unsupported, ["extensionsRequired", ..])
            | (SchemaError::Missing, [.., "attributes", "POSITION"])
            | (
                SchemaError::Invalid,
                ["accessors", _, "type" | "componentType"]
            )
            | (
                SchemaError::Invalid,
                ["extensions", "KHR_lights_punctual", "lights", _, "type"]
            )
    )
}

/// Checks `asset.version` (`MAJOR.MINOR`, major 2) and `asset.minVersion`.
fn check_asset(value: &Value, path: &Path, warnings: &mut Warnings) -> Result<(), Error> {
    let malformed = |m: String, p: &str| Error::new(ErrorKind::Malformed, path, m).at(p);
    let parse = |s: &str| -> Option<(u32, u32)> {
        let (a, b) = s.split_once('.')?;
        let digits = |t: &str| !t.is_empty() && t.bytes().all(|c| c.is_ascii_digit());
        if !(digits(a) && digits(b)) {
            return None;
        }
        Some((a.parse().ok()?, b.parse().ok()?))
    };
    let Some(version) = value.pointer("/asset/version").and_then(Value::as_str) else {
        return Err(malformed(
            "asset.version is missing; a glTF 2.0 file has \"version\": \"2.0\"".into(),
            "/asset/version",
        ));
    };
    let Some(v) = parse(version) else {
        return Err(malformed(
            format!("asset.version {version:?} is not of the form MAJOR.MINOR (\"2.0\")"),
            "/asset/version",
        ));
    };
    if v.0 != 2 {
        return Err(malformed(
            format!(
                "the file is glTF {version}; Kiln reads glTF 2.x only (convert the file to glTF 2.0)"
            ),
            "/asset/version",
        ));
    }
    if let Some(min) = value.pointer("/asset/minVersion") {
        let Some(m) = min.as_str().and_then(parse) else {
            return Err(malformed(
                format!("asset.minVersion {min} is not of the form MAJOR.MINOR"),
                "/asset/minVersion",
            ));
        };
        if m > v {
            return Err(malformed(
                format!("asset.minVersion {min} is greater than asset.version {version:?}"),
                "/asset/minVersion",
            ));
        }
        if m > (2, 0) {
            warnings.push(
                "/asset/minVersion",
                format!("the file needs glTF {min}; Kiln implements 2.0 and reads it as 2.0"),
            );
        }
    }
    Ok(())
}

/// Refuses a file that requires an extension Kiln lacks, before any schema check: such a file
/// should say so, not list the data the extension would have provided as missing.
fn check_required_extensions(value: &Value, path: &Path) -> Result<(), Error> {
    let Some(list) = value.get("extensionsRequired").and_then(Value::as_array) else {
        return Ok(());
    };
    for (i, ext) in list.iter().enumerate() {
        let name = ext.as_str().unwrap_or_default();
        if !SUPPORTED_EXTENSIONS.contains(&name) {
            return Err(Error::new(
                ErrorKind::UnsupportedExtension,
                path,
                format!(
                    "the file requires extension {ext}, which Kiln does not support (supported: {})",
                    SUPPORTED_EXTENSIONS.join(", ")
                ),
            )
            .at(format!("/extensionsRequired/{i}")));
        }
    }
    Ok(())
}

/// Rewrites what the glTF spec allows but `gltf-json`'s serde model rejects:
///
/// - a number with an integral value written as a float (`1.0`) becomes an integer: JSON does not
///   distinguish them and the glTF spec calls both an integer ("integer_written_as_float");
/// - a scene without `nodes` gets an empty list (the property is optional);
/// - an animation channel whose target has no `node` (allowed, e.g. with KHR_animation_pointer) is
///   dropped: Kiln bakes the rest pose and ignores animations.
///
/// `extras` are left as written: they belong to the application (Kiln's own settings block).
pub(crate) fn normalize(value: &mut Value) {
    fn integral(v: &mut Value) {
        match v {
            Value::Number(n) if n.is_f64() => {
                let f = n.as_f64().unwrap_or(f64::NAN);
                if f.fract() == 0.0 && f.abs() < 9.0e15 {
                    *v = if f >= 0.0 {
                        Value::from(f as u64)
                    } else {
                        Value::from(f as i64)
                    };
                }
            }
            Value::Array(a) => a.iter_mut().for_each(integral),
            Value::Object(o) => {
                for (k, v) in o.iter_mut() {
                    if k != "extras" {
                        integral(v);
                    }
                }
            }
            _ => {}
        }
    }
    integral(value);
    if let Some(scenes) = value.get_mut("scenes").and_then(Value::as_array_mut) {
        for s in scenes.iter_mut().filter_map(Value::as_object_mut) {
            s.entry("nodes").or_insert_with(|| Value::Array(Vec::new()));
        }
    }
    if let Some(anims) = value.get_mut("animations").and_then(Value::as_array_mut) {
        for a in anims {
            if let Some(ch) = a.get_mut("channels").and_then(Value::as_array_mut) {
                ch.retain(|c| c.pointer("/target/node").is_some());
            }
        }
    }
}

/// `gltf-json`'s validation indexes `accessors` with a primitive's POSITION reference before
/// checking it (a panic on a dangling reference): check those references first.
fn check_position_references(root: &gltf::json::Root, path: &Path) -> Result<(), Error> {
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if let Some(index) = prim.attributes.get(&gltf::json::validation::Checked::Valid(
                gltf::Semantic::Positions,
            )) && index.value() >= root.accessors.len()
            {
                return Err(Error::new(
                    ErrorKind::Malformed,
                    path,
                    format!(
                        "POSITION refers to accessor {}, but the file has {}",
                        index.value(),
                        root.accessors.len()
                    ),
                )
                .at(format!("/meshes/{m}/primitives/{p}/attributes/POSITION")));
            }
        }
    }
    Ok(())
}

/// Converts gltf-json's path syntax (`meshes[0].primitives[1]`) to a JSON pointer, with
/// extension names as they are written in the file.
pub(crate) fn json_pointer(path: &str) -> String {
    let mut out = String::new();
    for part in path.split('.') {
        let mut rest = part;
        while let Some(open) = rest.find('[') {
            if open > 0 {
                out.push('/');
                out.push_str(&rest[..open]);
            }
            let close = rest[open..].find(']').map_or(rest.len(), |c| open + c);
            out.push('/');
            out.push_str(rest[open + 1..close].trim_matches('"'));
            rest = &rest[(close + 1).min(rest.len())..];
        }
        if !rest.is_empty() {
            out.push('/');
            out.push_str(rest);
        }
    }
    let out = out
        .replace("/khrLightsPunctual", "/KHR_lights_punctual")
        .replace(
            "/khrMaterialsEmissiveStrength",
            "/KHR_materials_emissive_strength",
        )
        .replace("/khrTextureTransform", "/KHR_texture_transform");
    if out.is_empty() { "/".into() } else { out }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_str(json: &str) -> Result<(Parsed, Vec<String>), Error> {
        let mut w = Warnings::default();
        let p = parse(json.as_bytes(), Path::new("t.gltf"), &mut w)?;
        Ok((p, w.0.into_iter().map(|w| w.to_string()).collect()))
    }

    #[test]
    fn gltf_paths_become_json_pointers() {
        assert_eq!(
            json_pointer("meshes[0].primitives[1].attributes[\"POSITION\"]"),
            "/meshes/0/primitives/1/attributes/POSITION"
        );
        assert_eq!(json_pointer("asset.version"), "/asset/version");
        assert_eq!(json_pointer("nodes[3]"), "/nodes/3");
        assert_eq!(
            json_pointer("extensions.khrLightsPunctual.lights[0].type"),
            "/extensions/KHR_lights_punctual/lights/0/type"
        );
    }

    #[test]
    fn integral_floats_become_integers_outside_extras() {
        let mut v: Value =
            serde_json::from_str(r#"{"a": 1.0, "b": [2.0, 2.5, -3.0], "extras": {"c": 1.0}}"#)
                .unwrap();
        normalize(&mut v);
        // 1.0 and 2.0 and -3.0 are integers now; 2.5 stays; extras are untouched.
        assert_eq!(v["a"], Value::from(1u64));
        assert!(v["b"][0].is_u64() && v["b"][1].is_f64() && v["b"][2].is_i64());
        assert!(v["extras"]["c"].is_f64());
    }

    #[test]
    fn spec_optional_fields_that_gltf_json_requires_are_accepted() {
        // A scene without nodes, an animation channel without a target node, a texture without
        // source, an accessor without bufferView, a count written as 1.0: all valid glTF.
        let json = r#"{"asset":{"version":"2.0"},"scenes":[{}],
            "accessors":[{"componentType":5126,"count":1.0,"type":"SCALAR","min":[0],"max":[0]},
                         {"componentType":5126,"count":1,"type":"SCALAR"}],
            "animations":[{"channels":[{"sampler":0,"target":{"path":"pointer"}}],
                           "samplers":[{"input":0,"output":1}]}],
            "textures":[{}]}"#;
        let (p, _) = parse_str(json).unwrap();
        assert_eq!(p.document.scenes().len(), 1);
        assert_eq!(p.document.accessors().next().unwrap().count(), 1);
        // The original JSON is kept as written.
        assert!(p.value["accessors"][0]["count"].is_f64());
    }

    #[test]
    fn asset_versions_are_checked() {
        for (asset, expected) in [
            (r#"{"version":"1.0"}"#, "glTF 2.x only"),
            (r#"{"version":"2"}"#, "MAJOR.MINOR"),
            (r#"{"version":"2.0","minVersion":"2.1"}"#, "greater than"),
            (r#"{}"#, "missing"),
        ] {
            let e = parse_str(&format!(r#"{{"asset":{asset}}}"#)).err().unwrap();
            assert_eq!(e.kind(), ErrorKind::Malformed);
            assert!(e.message().contains(expected), "{e}");
            assert!(e.pointer().unwrap().starts_with("/asset/"), "{e}");
        }
        // 2.1 with minVersion 2.0 reads as 2.0 without a word.
        let (_, w) = parse_str(r#"{"asset":{"version":"2.1","minVersion":"2.0"}}"#).unwrap();
        assert!(w.is_empty(), "{w:?}");
    }

    #[test]
    fn syntax_and_schema_errors_are_located() {
        let e = parse_str("{\"asset\":\n{\"version\":\"2.0\",}}")
            .err()
            .unwrap();
        assert!(e.message().contains("line 2"), "{e}");
        let e = parse_str(r#"{"asset":{"version":"2.0"},"nodes":[{"mesh":3}]}"#)
            .err()
            .unwrap();
        assert_eq!(e.pointer(), Some("/nodes/0/mesh"), "{e}");
        assert!(e.to_string().starts_with("t.gltf at /nodes/0/mesh"), "{e}");
    }

    #[test]
    fn required_extensions_are_checked_against_kiln_not_gltf_json() {
        let ok = r#"{"asset":{"version":"2.0"},"extensionsUsed":["KHR_mesh_quantization"],
            "extensionsRequired":["KHR_mesh_quantization"]}"#;
        assert!(parse_str(ok).is_ok());
        let e = parse_str(
            r#"{"asset":{"version":"2.0"},"extensionsRequired":["EXT_meshopt_compression"]}"#,
        )
        .err()
        .unwrap();
        assert_eq!(e.kind(), ErrorKind::UnsupportedExtension);
        assert_eq!(e.pointer(), Some("/extensionsRequired/0"));
    }
}
