//! Ray queries over a triangle soup: closest hit and occlusion, with a per-hit filter for
//! alpha-masked geometry, on an 8-wide BVH with `f32` boxes (AVX node tests and SSE tests of a
//! leaf's triangles together where the CPU has AVX) collapsed from obvhs's PLOC tree.
//!
//! The crate knows nothing of glTF, materials or threads: a [`Scene`] is built from plain
//! world-space triangles and answers single-threaded queries; it is `Send + Sync`, so callers
//! parallelize by sharing it.
//!
//! Main types:
//! - [`Scene`]: the triangles in BVH order with the tree; built with a [`BuildQuality`] preset.
//! - [`Ray`]: origin, direction (any length) and `t_min`.
//! - [`Hit`]: distance, original triangle index, barycentrics, facing and geometric normal.
//!
//! Triangle tests are watertight ([`intersect`] module docs): a ray through an edge shared by two
//! triangles cannot slip between them. Degenerate and non-finite triangles are dropped at build.
//! Of hits at exactly the same distance the lowest input index is reported, so answers do not
//! depend on the tree.
//!
//! The tree: obvhs (a prescribed dependency) builds the binary tree by PLOC, called with padded
//! Morton bounds (obvhs's own call wraps the codes of triangles on the scene's upper faces to 0,
//! which made the benchmark room's tree 8x worse: `scene::morton_bounds`) and collapses it into
//! 8-wide nodes (its CWBVH conversion); this crate stores those nodes with exact `f32` boxes
//! instead of 8-bit ones (`wide`) and traverses them with AVX node tests and SSE leaf tests
//! where the CPU has AVX (`simd`), since obvhs's CWBVH traversal spends most of its time
//! decompressing child boxes. `simd` and `stack` (the traversal stack's uninitialized slots)
//! are the only modules with `unsafe`. [`Scene::sah_cost`] and [`Scene::traversal_cost`]
//! measure the tree; `QUALITY.md` has the numbers and the side-by-side table against Embree.
//!
//! ```
//! use glam::Vec3;
//! use trace::{BuildQuality, Ray, Scene};
//!
//! // A unit quad in the plane z = 0, facing +z (counter-clockwise seen from +z).
//! let quad = [
//!     [Vec3::ZERO, Vec3::X, Vec3::Y],
//!     [Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
//! ];
//! let scene = Scene::build(&quad, BuildQuality::balanced())?;
//!
//! let ray = Ray::new(Vec3::new(0.75, 0.75, 2.0), Vec3::NEG_Z);
//! let hit = scene.closest_hit_opaque(&ray, f32::INFINITY).expect("the quad is below");
//! assert_eq!(hit.t, 2.0);
//! assert_eq!(hit.triangle, 1);
//! assert!(hit.front_face);
//! assert_eq!(hit.geometric_normal, Vec3::Z);
//!
//! // Alpha test: a filter that rejects triangle 1 makes it invisible.
//! assert!(scene.closest_hit(&ray, f32::INFINITY, |tri, _u, _v| tri != 1).is_none());
//! // A shadow ray that stops short of the quad is not occluded.
//! assert!(!scene.occluded_opaque(&ray, 1.5));
//! # Ok::<(), trace::Error>(())
//! ```
//!
//! Why these dependencies: `obvhs` (prescribed: the PLOC build and the collapse into wide
//! nodes), `glam` (vectors); no glTF, scene or bake.

mod batch;
mod build;
mod error;
pub mod intersect;
pub mod procedural;
mod ray;
mod scene;
mod simd;
mod stack;
mod wide;

#[cfg(test)]
mod tests;

pub use batch::BatchOrder;
pub use build::{BuildQuality, BuildStats};
pub use error::{Error, ErrorKind};
pub use ray::{Hit, Ray};
pub use scene::{SahCost, Scene, TraversalCost, accept_all};
