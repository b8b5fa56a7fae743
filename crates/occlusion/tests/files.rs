//! The cone-sphere table's files: DDS and KTX2 3D textures, EXR, JSON, and the cache key.

use formats::{Channels, Dimension, ReadLimits, TextureFormat};
use occlusion::{
    Axis, ConeSphereTable, ErrorKind, TABLE_VERSION, TableSettings, table_build_files, table_files,
};

const CONES: [f32; 3] = [0.15, 0.4, 0.9];

fn build() -> occlusion::TableBuild {
    ConeSphereTable::build(
        &CONES,
        Axis::default_theta(6),
        Axis::default_phi(10),
        &TableSettings {
            target_standard_error: 0.05,
            seed: 3,
        },
    )
    .unwrap()
}

/// Whether `got` is `want` rounded to half precision: half has 11 significant bits, so the
/// rounding error is at most 2^-11 relative (values here are in [0, 1]; subnormals below 2^-14
/// have an absolute spacing of 2^-24).
fn half_close(got: f32, want: f32) -> bool {
    (got - want).abs() <= want.abs() * 2f32.powi(-11) + 2f32.powi(-24)
}

/// The DDS parses with this crate's reader and with `ddsfile` as a 3D R16_FLOAT texture,
/// width = phi count (10), height = theta count (6), depth = cone angles (3), and texel
/// (j, i, s) is the table's entry (s, i, j) in half precision. The KTX2 holds the same texels.
#[test]
fn dds_and_ktx2_are_3d_r16f() {
    let b = build();
    let t = &b.table;
    let files = table_files(t).unwrap();
    let expect_dim = Dimension::D3 {
        width: 10,
        height: 6,
        depth: 3,
    };
    let info = formats::parse_dds(&files.dds).unwrap();
    assert_eq!(info.format, TextureFormat::R16Float);
    assert_eq!(info.dimension, expect_dim);
    let dds = ddsfile::Dds::read(&files.dds[..]).unwrap();
    assert_eq!(dds.get_dxgi_format(), Some(ddsfile::DxgiFormat::R16_Float));
    assert_eq!(
        (dds.get_width(), dds.get_height(), dds.get_depth()),
        (10, 6, 3)
    );
    assert_eq!(
        dds.header10.as_ref().unwrap().resource_dimension,
        ddsfile::D3D10ResourceDimension::Texture3D
    );
    assert_eq!(dds.data, info.data);
    let ktx = formats::parse_ktx2(&files.ktx2).unwrap();
    assert_eq!(ktx.format, TextureFormat::R16Float);
    assert_eq!(ktx.dimension, expect_dim);
    assert_eq!(ktx.data, info.data);
    for s in 0..3 {
        for i in 0..6 {
            for j in 0..10 {
                let o = ((s * 6 + i) * 10 + j) * 2;
                let got = half::f16::from_le_bytes([info.data[o], info.data[o + 1]]).to_f32();
                let want = t.get(s, i, j).unwrap();
                assert!(half_close(got, want), "({s},{i},{j}) {got} vs {want}");
            }
        }
    }
}

/// The EXR read back has one channel `Y`, width = phi count, height = theta count x cone
/// count, and pixel (column j, row s * theta.count + i) is entry (s, i, j) to half precision.
#[test]
fn exr_slices_stacked_vertically() {
    let b = build();
    let t = &b.table;
    let files = table_files(t).unwrap();
    let img = formats::exr_from_bytes(&files.exr, Channels::All, &ReadLimits::default()).unwrap();
    assert_eq!(img.channels, vec!["Y".to_owned()]);
    assert_eq!((img.width, img.height), (10, 18));
    for s in 0..3 {
        for i in 0..6 {
            for j in 0..10 {
                let got = img.pixel(j, s * 6 + i).unwrap()[0];
                let want = t.get(s, i, j).unwrap();
                assert!(half_close(got, want), "({s},{i},{j}) {got} vs {want}");
            }
        }
    }
}

/// The JSON has `cone_angles` (radians, as given) and `theta` / `phi` as {min, max, count,
/// centered} in radians, the version, and from a build the convergence record.
#[test]
fn json_description_has_keys() {
    let b = build();
    let plain: serde_json::Value =
        serde_json::from_str(&table_files(&b.table).unwrap().json).unwrap();
    let with: serde_json::Value =
        serde_json::from_str(&table_build_files(&b).unwrap().json).unwrap();
    for json in [&plain, &with] {
        let cones: Vec<f32> = json["cone_angles"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        assert_eq!(cones, CONES);
        for (key, axis) in [("theta", b.table.theta), ("phi", b.table.phi)] {
            let a = &json[key];
            assert_eq!(a["min"].as_f64().unwrap() as f32, axis.min, "{key}");
            assert_eq!(a["max"].as_f64().unwrap() as f32, axis.max, "{key}");
            assert_eq!(a["count"], axis.count, "{key}");
            assert_eq!(a["centered"], axis.centered, "{key}");
        }
        assert_eq!(json["version"], TABLE_VERSION);
        assert_eq!(json["format"], "R16Float");
    }
    assert!(plain.get("max_standard_error").is_none());
    assert_eq!(with["samples_per_cell"], b.samples_per_cell());
    let se = with["max_standard_error"].as_f64().unwrap() as f32;
    assert_eq!(se, b.max_standard_error());
}

/// Same table, same bytes (the files are a pure function of the table); a bad table is an
/// error, not a file.
#[test]
fn deterministic_and_validated() {
    let b = build();
    assert_eq!(
        table_files(&b.table).unwrap(),
        table_files(&b.table).unwrap()
    );
    let mut bad = b.table.clone();
    bad.values.pop();
    assert_eq!(
        table_files(&bad).unwrap_err().kind(),
        ErrorKind::InvalidTable
    );
    let mut bad = b.table.clone();
    bad.values[0] = 1.5;
    assert_eq!(
        table_files(&bad).unwrap_err().kind(),
        ErrorKind::InvalidTable
    );
}
