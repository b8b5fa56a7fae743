//! Occluder precompute for Kiln: the maths that lets the runtime darken baked lighting near
//! dynamic or proxy occluders, after "Lighting Technology of The Last of Us" (Iwanicki 2013).
//!
//! The baked lighting at a point is `C_amb + C_dir max(n . L, 0)`. Each occluder scales the
//! ambient part by one minus its cosine-weighted hemisphere occlusion and the directional part by
//! one minus the fraction of a cone about `L` that it covers. This crate provides:
//!
//! - [`sphere_form_factor`] / [`sphere_ambient_occlusion`]: the closed-form, horizon-clipped
//!   ambient occlusion of a sphere.
//! - [`cap_intersection`]: the exact solid angle of two intersecting spherical caps, the ground
//!   truth of the cone test.
//! - [`ConeSphereTable`]: the cone-sphere occlusion table (fraction of a cone of half-angle `psi`
//!   covered by a sphere subtending `theta` at `phi` from the axis), built by stratified Monte Carlo
//!   to a stated standard error, laid out as a 3D texture.
//! - [`Ellipsoid`] occluders by the talk's scaled-sphere approximation, and [`attenuate`], a CPU
//!   reference of the runtime evaluation over a list of [`Occluder`]s, checked against ray casting
//!   ([`mod@reference`]).
//! - [`table_files`]: the table as DDS and KTX2 3D R16F textures, an EXR (channel `Y`, slices
//!   stacked vertically) and its JSON description.
//! - [`build_volume`] / [`OcclusionVolume`]: occlusion volumes, a voxel grid around one object
//!   storing the occluded cone per voxel (ray cast with the `trace` crate), written by
//!   [`volume_files`] as two Rgba16Float 3D textures and a JSON header; volumes join the runtime
//!   products through [`attenuate_with_volumes`].
//!
//! Everything is synchronous and deterministic: the table and volume builds use rayon with
//! per-cell (per-voxel) seeds and sequential per-cell sums, so they are bit-identical for any
//! thread count.
//!
//! ```
//! use occlusion::{Axis, ConeModel, ConeSphereTable, Occluder, RuntimeSettings, ShadingPoint,
//!                 Sphere, TableSettings, attenuate};
//! use glam::Vec3;
//!
//! // A small table: three cone angles, 8 x 16 cells, standard error at most 0.01 per cell.
//! let cones = [0.2f32, 0.35, 0.5];
//! let build = ConeSphereTable::build(&cones, Axis::default_theta(8), Axis::default_phi(16),
//!                                    &TableSettings::preview())?;
//! build.table.validate()?;
//! assert!(build.max_standard_error() <= 0.01);
//!
//! // A unit sphere two units above a floor point, lit from straight above.
//! let point = ShadingPoint {
//!     position: Vec3::ZERO,
//!     normal: Vec3::Z,
//!     ambient: Vec3::splat(0.5),
//!     directional: Vec3::ONE,
//!     direction: Vec3::Z,
//! };
//! let ball = Occluder::Sphere(Sphere::new(Vec3::new(0.0, 0.0, 2.0), 1.0)?);
//! let settings = RuntimeSettings { cone_half_angle: 0.35 };
//! let lit = attenuate(&point, &[ball], &settings, ConeModel::Table(&build.table))?;
//! // Unclipped sphere form factor: cos(0) * (1/2)^2 = 0.25 of the ambient is blocked.
//! assert!((lit.ambient_visibility - 0.75).abs() < 1e-6);
//! // The sphere subtends 30 degrees, more than the 20-degree cone: the light is fully blocked.
//! assert_eq!(lit.directional_visibility, 0.0);
//!
//! // The table's files: a 16 x 8 x 3 R16F volume texture as DDS (148-byte header + 2 bytes a texel).
//! let files = occlusion::table_files(&build.table)?;
//! assert_eq!(files.dds.len(), 148 + 16 * 8 * 3 * 2);
//! assert!(files.json.contains("\"cone_angles\""));
//! # Ok::<(), occlusion::Error>(())
//! ```
//!
//! Why these dependencies: `trace` (rays against a node's triangles for the volumes), `sampling`
//! (its `f64` Monte Carlo maps), `pipeline` (the stage's version constants and keys), `formats`
//! (the 3D DDS/KTX2 and EXR files), `glam` (vectors), `rayon` (voxels and table cells in
//! parallel, bytes independent of the thread count), `rand` (a portable seeded generator),
//! `serde`/`serde_json` (the JSON description).

pub mod cap;
pub mod cone;
pub mod ellipsoid;
mod error;
pub mod files;
pub mod mesh;
pub mod occluder;
pub mod reference;
pub mod runtime;
pub mod sampling;
pub mod sphere_ao;
pub mod table;
pub mod volume;

pub use cap::{cap_intersection, cap_solid_angle, cone_cap_coverage};
pub use cone::{ConeModel, sphere_cone_occlusion};
pub use ellipsoid::{ellipsoid_ambient_occlusion, ellipsoid_cone_occlusion};
pub use error::{Error, ErrorKind, Result};
pub use files::{TABLE_VERSION, TableFiles, table_build_files, table_files};
pub use occluder::{Ellipsoid, Occluder, Sphere};
pub use runtime::{
    Attenuated, RuntimeSettings, ShadingPoint, ambient_occlusion, attenuate,
    attenuate_with_volumes, cone_occlusion,
};
pub use sphere_ao::{sphere_ambient_occlusion, sphere_form_factor};
pub use table::{Axis, ConeSphereTable, TableBuild, TableSettings};
pub use volume::{
    OcclusionVolume, TextureFiles, VOLUME_VERSION, VolumeFiles, VolumeSettings, Voxel,
    build_volume, volume_files,
};
