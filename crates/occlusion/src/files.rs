//! The cone-sphere table as files: DDS and KTX2 3D textures, an EXR, a JSON description, and the
//! cache key of the parameters the table depends on.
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
//! [`table_key`] is BLAKE3 of [`table_key_material`], a canonical little-endian encoding of
//! everything the table's bytes depend on:
//!
//! ```text
//! "kiln.occlusion.table\0"   21 bytes, the job kind
//! TABLE_VERSION              u32
//! cone_angles.len()          u32, then each angle as f32 bits (u32)
//! theta, phi                 each: min f32 bits, max f32 bits, count u32, centered u8
//! target_standard_error      f64 bits (u64)
//! seed                       u64
//! ```
//!
//! Bump [`TABLE_VERSION`] whenever the same parameters would give other bytes (a change of
//! estimator, layout or encoding); the snapshot test of a known key catches accidental changes.
//!
//! # Why this representation?
//!
//! DDS and KTX2 go straight to the GPU as the 3D texture the runtime samples with one trilinear
//! fetch; the EXR is for people (any viewer shows the slices one above the other); the JSON lets a
//! loader map texel coordinates back to angles without knowing this crate.

use crate::error::{Error, ErrorKind, Result};
use crate::table::{Axis, ConeSphereTable, TableBuild, TableSettings};
use formats::{Dimension, ExrOptions, Image, Texture, TextureFormat};
use serde::Serialize;

/// Version of the table's output bytes; part of [`table_key`]. Bump on any change of output.
pub const TABLE_VERSION: u32 = 1;

/// The job kind string at the start of [`table_key_material`].
const TABLE_KIND: &[u8; 21] = b"kiln.occlusion.table\0";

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

/// The canonical encoding of the table's parameters that [`table_key`] hashes (module docs).
pub fn table_key_material(
    cone_angles: &[f32],
    theta: Axis,
    phi: Axis,
    settings: &TableSettings,
) -> Vec<u8> {
    let mut out = Vec::with_capacity(64 + 4 * cone_angles.len());
    out.extend_from_slice(TABLE_KIND);
    out.extend_from_slice(&TABLE_VERSION.to_le_bytes());
    out.extend_from_slice(&(cone_angles.len() as u32).to_le_bytes());
    for a in cone_angles {
        out.extend_from_slice(&a.to_bits().to_le_bytes());
    }
    for axis in [theta, phi] {
        out.extend_from_slice(&axis.min.to_bits().to_le_bytes());
        out.extend_from_slice(&axis.max.to_bits().to_le_bytes());
        out.extend_from_slice(&axis.count.to_le_bytes());
        out.push(u8::from(axis.centered));
    }
    out.extend_from_slice(&settings.target_standard_error.to_bits().to_le_bytes());
    out.extend_from_slice(&settings.seed.to_le_bytes());
    out
}

/// The cache key of a table job: BLAKE3 of [`table_key_material`]. Equal keys mean equal
/// [`table_files`] bytes (for the same [`TABLE_VERSION`]).
pub fn table_key(
    cone_angles: &[f32],
    theta: Axis,
    phi: Axis,
    settings: &TableSettings,
) -> [u8; 32] {
    *blake3::hash(&table_key_material(cone_angles, theta, phi, settings)).as_bytes()
}
