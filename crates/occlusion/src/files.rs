//! The cone-sphere table as files: DDS and KTX2 3D textures, an EXR and a JSON description.
//!
//! # Layout
//!
//! All three images hold the same half-float numbers, in the order of
//! [`ConeSphereTable::values`] (see [`crate::table`]):
//!
//! ```text
//! DDS, KTX2   3D texture, R16_FLOAT (DXGI 54, VK 76), one mip level
//!             width = phi.count, height = theta.count, depth = cone_angles.len()
//!             texel (x = j, y = i, z = s) = T(cone_angles[s], theta.value(i), phi.value(j))
//! EXR         one half-float channel "Y", ZIP, width = phi.count,
//!             height = theta.count * cone_angles.len(): slice s occupies rows
//!             s * theta.count .. (s + 1) * theta.count (columns over phi, rows over theta,
//!             slices stacked vertically in the order of cone_angles)
//! JSON        FILE.json beside each file: {"version", "kind", "format", "layout", "value",
//!             "cone_angles" (radians), "theta" and "phi" as {"min", "max", "count", "centered"}
//!             (radians), and, from a TableBuild, "samples_per_cell" and "max_standard_error"}
//! ```
//!
//! Half precision: values are fractions in `[0, 1]`, where a half has a spacing of at most
//! `2^-11` (about 0.0005), finer than the final-quality standard error 0.001.
//!
//! # Cache key
//!
//! The table is a job of the pipeline (`JobKind::OcclusionTable`), keyed like every job by its
//! kind, [`TABLE_VERSION`] and its parameters (cone angles, axes, target error, seed; see
//! `kiln occlusion table`). Bump [`TABLE_VERSION`] whenever the same parameters would give other
//! bytes (a change of estimator, layout or encoding).
//!
//! # Why this representation?
//!
//! DDS and KTX2 go straight to the GPU as the 3D texture the runtime samples with one trilinear
//! fetch; the EXR is for people (any viewer shows the slices one above the other); the JSON lets a
//! loader map texel coordinates back to angles without knowing this crate.

use crate::error::{Error, ErrorKind, Result};
use crate::table::{Axis, ConeSphereTable, TableBuild};
use formats::{Dimension, ExrOptions, Image, Texture, TextureFormat};
use serde::Serialize;

/// Version of the table's output bytes, written in its JSON description: the table stage's one
/// version constant, [`pipeline::OCCLUSION_TABLE_VERSION`]. Bump that on any change of output.
pub const TABLE_VERSION: u32 = pipeline::OCCLUSION_TABLE_VERSION;

/// The encoded table: the bytes of each file, ready to write or to store in the cache.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TableFiles {
    /// DDS (DX10 header), 3D R16_FLOAT texture.
    pub dds: Vec<u8>,
    /// KTX2, 3D R16_FLOAT texture.
    pub ktx2: Vec<u8>,
    /// OpenEXR, one half channel `Y`, slices stacked vertically.
    pub exr: Vec<u8>,
    /// The JSON description (`FILE.json`), pretty-printed, with a trailing newline.
    pub json: String,
}

/// One axis in the JSON description, radians.
#[derive(Debug, Serialize)]
struct AxisJson {
    min: f32,
    max: f32,
    count: u32,
    centered: bool,
}

impl From<Axis> for AxisJson {
    fn from(a: Axis) -> Self {
        Self {
            min: a.min,
            max: a.max,
            count: a.count,
            centered: a.centered,
        }
    }
}

/// The JSON description; field order is the file's key order.
#[derive(Debug, Serialize)]
struct TableJson {
    version: u32,
    kind: &'static str,
    format: &'static str,
    layout: &'static str,
    value: &'static str,
    cone_angles: Vec<f32>,
    theta: AxisJson,
    phi: AxisJson,
    #[serde(skip_serializing_if = "Option::is_none")]
    samples_per_cell: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_standard_error: Option<f32>,
}

/// Encodes `table` as DDS, KTX2, EXR and its JSON description (module docs). Validates the table
/// first.
///
/// Errors: [`ErrorKind::InvalidTable`] (or an axis / cone-angle kind) for a table that fails
/// [`ConeSphereTable::validate`], [`ErrorKind::Encode`] when a writer fails.
pub fn table_files(table: &ConeSphereTable) -> Result<TableFiles> {
    encode_table(table, None)
}

/// [`table_files`] for a build, adding its convergence record (`samples_per_cell`,
/// `max_standard_error`) to the JSON.
pub fn table_build_files(build: &TableBuild) -> Result<TableFiles> {
    encode_table(
        &build.table,
        Some((build.samples_per_cell(), build.max_standard_error())),
    )
}

fn encode_table(table: &ConeSphereTable, record: Option<(u64, f32)>) -> Result<TableFiles> {
    table.validate()?;
    let (width, height, depth) = (
        table.phi.count,
        table.theta.count,
        table.cone_angles.len() as u32,
    );
    let data = formats::f32_to_f16_le_bytes(&table.values);
    let texture = Texture {
        format: TextureFormat::R16Float,
        dimension: Dimension::D3 {
            width,
            height,
            depth,
        },
        data: &data,
    };
    let dds = formats::dds_to_bytes(&texture).map_err(|e| encode_error("table DDS", &e))?;
    let ktx2 = formats::ktx2_to_bytes(&texture).map_err(|e| encode_error("table KTX2", &e))?;
    let image = Image::from_data(
        width as usize,
        height as usize * depth as usize,
        &["Y"],
        table.values.clone(),
    )
    .map_err(|e| encode_error("table EXR image", &e))?;
    let exr = formats::exr_to_bytes(&image, &ExrOptions::f16())
        .map_err(|e| encode_error("table EXR", &e))?;
    let description = TableJson {
        version: TABLE_VERSION,
        kind: "kiln.occlusion.cone_sphere_table",
        format: "R16Float",
        layout: "3D texture: x = phi (columns), y = theta (rows), z = cone angle (slices, in the order of cone_angles); EXR: channel Y, slices stacked vertically",
        value: "fraction of the cone of half-angle psi covered by a sphere subtending theta whose centre is phi from the cone axis",
        cone_angles: table.cone_angles.clone(),
        theta: table.theta.into(),
        phi: table.phi.into(),
        samples_per_cell: record.map(|r| r.0),
        max_standard_error: record.map(|r| r.1),
    };
    let json = to_json(&description, "table JSON")?;
    Ok(TableFiles {
        dds,
        ktx2,
        exr,
        json,
    })
}

/// Pretty JSON with a trailing newline.
pub(crate) fn to_json<T: Serialize>(value: &T, what: &str) -> Result<String> {
    let mut s = serde_json::to_string_pretty(value).map_err(|e| {
        Error::new(
            ErrorKind::Encode,
            format!("{what}: JSON encoding failed: {e}"),
        )
    })?;
    s.push('\n');
    Ok(s)
}

pub(crate) fn encode_error(what: &str, e: &formats::Error) -> Error {
    Error::new(ErrorKind::Encode, format!("{what}: {e}"))
}
