//! Scene import for Kiln: glTF 2.0 in, plain bake data out.
//!
//! This crate reads a level (`.gltf` with external or data-URI buffers, or `.glb`) through the
//! `gltf` crate and turns it into a [`Scene`]: every mesh instance in world space with its
//! materials, decoded textures and punctual lights, plus the level's sidecar settings. Nothing of
//! glTF leaks past it. It also generates lightmap UVs where a mesh has none ([`unwrap`]), and
//! computes the level's canonical content [`digest()`]. The lightmap atlas of the level is the
//! next stage, crate `atlas`.
//!
//! Kiln owns the parse (GLB split, JSON, normalization of what the spec allows but `gltf-json`
//! rejects, `gltf-json`'s schema checks minus its known false positives), so that no file, valid
//! or not, can make the `gltf` wrapper panic. Broken data the bake uses is an [`Error`]; every
//! other object is still checked (buffers load, accessors fit and match their `min`/`max`, images
//! decode, extensions are declared and placed where they apply, the node graph is a forest) and
//! what is wrong is a [`Warning`] naming its JSON pointer.
//!
//! Main types: [`Scene`] (and its [`Node`], [`Material`], [`Light`]), [`LevelSettings`] (the
//! sidecar, `[layout]` included), [`Error`] (names the file and JSON pointer).
//!
//! ```
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("quad.gltf");
//! scene::procedural::open_quad(16).write(&path).unwrap();
//! let level = scene::import(&path).unwrap();
//! assert_eq!(level.nodes.len(), 1);
//! assert!(level.nodes[0].lightmap_uvs.is_some());
//! assert_eq!(scene::digest(&level).level.len(), 64);
//! ```
//!
//! Why these dependencies: `gltf` (prescribed; without its `import` feature, which would fail a
//! whole file on one unusual image and pulls the whole `image` stack), `png` and `zune-jpeg` to
//! decode only the textures the bake samples, `base64` and `percent-encoding` for data URIs and
//! file URIs, `toml` for the sidecar, `blake3` for digests, `glam` for vectors, `libc` (Unix)
//! for `O_NONBLOCK`, so that a FIFO a level names is refused instead of blocking the import,
//! `uvunwrap` (pure Rust, without its `direct-solver` feature, so no second `faer` and results
//! that depend only on IEEE-754 arithmetic) for lightmap UVs of meshes that have none
//! ([`unwrap`]), `draco-core` (pure Rust, decoder only: `KHR_draco_mesh_compression`
//! primitives; Google's C++ library is not packaged here, and this crate states byte-exact
//! parity with its 1.5.7 bitstream).

mod accessor;
pub mod bulk;
mod container;
mod context;
mod deps;
pub mod digest;
mod draco;
mod error;
pub mod files;
mod image;
mod import;
mod instancing;
mod mesh;
mod model;
mod parse;
pub mod procedural;
pub mod settings;
pub mod unwrap;
mod validate;

pub use accessor::MAX_ACCESSOR_COUNT;
pub use context::SUPPORTED_EXTENSIONS;
pub use deps::{dependencies, dependencies_with};
pub use digest::{SceneDigests, digest, digest_with};
pub use error::{Error, ErrorKind, Warning};
pub use files::FileAccess;
pub use image::{MAX_TEXTURE_SIDE, srgb_to_linear};
pub use import::{import, import_bytes, import_with};
pub use instancing::MAX_INSTANCES;
pub use model::*;
pub use settings::{GenerateLightmapUvs, LevelSettings, NodeSettings};
