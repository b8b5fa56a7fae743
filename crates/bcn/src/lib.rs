//! Block compression for Kiln's lightmaps: BC6H for colour, BC7 for directions.
//!
//! The crate has its own complete BC6H codec, so that a re-stitcher (crate `restitch`) can read
//! the blocks a production encoder wrote, move their endpoints and write them back. It is a
//! codec only: it knows no scene, seams or stitching.
//!
//! - [`bc6h::Bc6hBlock`]: a parsed BC6H block (any of the 14 modes, unsigned or signed) with its
//!   fields as stored; [`bc6h::Bc6hBlock::parse`] and [`bc6h::Bc6hBlock::pack`] are bit-exact
//!   inverses, [`bc6h::Bc6hBlock::texel_weights`] and
//!   [`bc6h::Bc6hBlock::unquantized_endpoints`] expose the affine texel = lerp(e0, e1, w)
//!   structure, and [`bc6h::Bc6hBlock::from_endpoints`] re-quantizes endpoints into a mode.
//! - [`encode::encode_bc6h`] with a [`encode::Quality`] preset: the ISPC kernels through
//!   `ctt-intel-texture-compressor`, deterministic for any thread count, returning
//!   [`encode::EncodeStats`] (clamp counts, RMSLE, mode histogram).
//! - [`encode::encode_directions`] / [`encode::decode_directions`]: unit vectors in BC7
//!   ([`bc7`] has our decoder), chosen over octahedral BC5 ([`bc5`], [`direction`]) by measured
//!   angular error (`QUALITY.md`).
//! - [`CompressedPage`]: a page of BC6H blocks as the pipeline stores it, and its decode.
//! - [`settings::CompressSettings`]: the sidecar's `[compress]` table.
//! - [`stats::rmsle`]: the project's BC6H error measure.
//!
//! ```
//! use bcn::bc6h::{Bc6hBlock, Signedness};
//! use bcn::encode::{Quality, encode_bc6h};
//!
//! // A 4x4 image of one colour encodes to one block that decodes back to that colour.
//! let rgb = vec![[0.5f32, 1.0, 2.0]; 16];
//! let (blocks, stats) = encode_bc6h(&rgb, 4, 4, Quality::basic()).unwrap();
//! assert_eq!(blocks.len(), 16);
//! assert_eq!(stats.clamped.total(), 0);
//! let block = Bc6hBlock::parse(blocks[..16].try_into().unwrap()).unwrap();
//! assert_eq!(block.pack().unwrap(), blocks[..16]);
//! let texel = block.decode(Signedness::Unsigned)[0];
//! let as_f32 = texel.map(|h| half::f16::from_bits(h).to_f32());
//! assert_eq!(as_f32, [0.5, 1.0, 2.0]);
//! ```
//!
//! Why these dependencies: `ctt-intel-texture-compressor` (the ISPC BC6H/BC7 kernels, the
//! production encoder), `half` (BC6H's half floats), `rayon` (blocks encoded in parallel, bytes
//! independent of the thread count), `toml` (the sidecar's `[compress]` table). No `stitch`,
//! `scene` or `faer`: the seam-aware re-stitcher is the crate `restitch`.

pub mod bc5;
pub mod bc6h;
pub mod bc7;
pub mod direction;
pub mod encode;
pub mod error;
mod page;
pub mod settings;
pub mod stats;
pub mod synth;

pub use error::{Error, ErrorKind, Result};
pub use page::CompressedPage;
