//! The blobs that flow between a level's jobs, and a bounded cache of them decoded.
//!
//! # Encodings
//!
//! Every artifact a job hands to another through the CAS is one of:
//! - **JSON artifacts** (this module's [`Codec`]s): `{"format": NAME, "version": N, "data": ...}`
//!   where `data` is the serde form of the Rust type, and every large array of numbers in it is
//!   one base64 string of its little-endian bytes (`scene::bulk`), so a mesh costs 4/3 of its
//!   binary size and decodes at memory speed. A reader refuses another format name or version.
//!
//!   | codec | type | job output |
//!   |---|---|---|
//!   | [`SCENE`] `kiln.scene` v1 | `scene::Scene`: meshes, materials with decoded textures, lights, settings, warnings (no file paths) | `import/scene` |
//!   | [`SKY`] `kiln.sky` v1 | `bake::Sky`: the decoded sky | `import/sky` |
//!   | [`LAYOUT`] `kiln.layout` v1 | `atlas::Layout`: pages, regions, warnings | `layout/layout` |
//!   | [`RASTER`] `kiln.raster` v2 | `texel::PageRaster`: per texel its chart and sample points | `raster/raster` |
//!   | [`SEAMS`] `kiln.seams` v1 | `stitch::Seams`: page sizes and seam edges | `seams/seams` |
//!   | [`MESH`] `kiln.mesh` v1 | [`NodeMesh`]: one node's world-space triangles | `node_mesh/mesh` |
//! - **images and textures** in standard files: EXR (32-bit float, named channels) for the
//!   bake's and the projection's maps, raw BC6H/BC7 blocks between compress, restitch and package,
//!   DDS, KTX2 and PNG for the layers;
//! - **`kiln.bake-tile`**, a tile's texels in `bake::tile`'s own binary form.
//!
//! # Decoded artifacts
//!
//! A job reads its inputs by digest. [`Memo`] keeps decoded values by the digest of their
//! bytes (and derived values, such as the ray-tracing scene, by the digests they come from), up
//! to a byte budget, least recently used first out: the bake tiles of a page decode its scene
//! and build its BVH once per process, and a job that just encoded a value hands the decoded
//! value to the next without a round trip.

use std::any::Any;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use cas::Digest;
use serde::{Deserialize, Serialize, de::DeserializeOwned};

/// A JSON artifact's format name and version.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Codec {
    /// The `format` field.
    pub format: &'static str,
    /// The `version` field: bumped when the encoding changes.
    pub version: u32,
}

/// The imported scene (`scene::Scene`).
pub const SCENE: Codec = Codec {
    format: "kiln.scene",
    version: 1,
};
/// The decoded sky (`bake::Sky`).
pub const SKY: Codec = Codec {
    format: "kiln.sky",
    version: 1,
};
/// The atlas layout (`atlas::Layout`).
pub const LAYOUT: Codec = Codec {
    format: "kiln.layout",
    version: 1,
};
/// One page's raster (`texel::PageRaster`).
pub const RASTER: Codec = Codec {
    format: "kiln.raster",
    // 2: sample points carry their triangle's footprint in the texel (68 bytes each).
    version: 2,
};
/// The seam set (`stitch::Seams`).
pub const SEAMS: Codec = Codec {
    format: "kiln.seams",
    version: 1,
};
/// One node's triangles ([`NodeMesh`]).
pub const MESH: Codec = Codec {
    format: "kiln.mesh",
    version: 1,
};

/// One node's world-space triangles: what its occlusion volume is built from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeMesh {
    /// The node's name, for messages and stats.
    pub name: String,
    /// The triangles' corners.
    #[serde(with = "scene::bulk")]
    pub triangles: Vec<[glam::Vec3; 3]>,
}

#[derive(Serialize)]
struct Envelope<'a, T> {
    format: &'a str,
    version: u32,
    data: &'a T,
}

#[derive(Deserialize)]
struct Owned<T> {
    format: String,
    version: u32,
    data: T,
}

#[derive(Deserialize)]
struct Header {
    format: String,
    version: u32,
}

impl Codec {
    /// `value` in this encoding.
    pub fn encode<T: Serialize>(self, value: &T) -> Result<Vec<u8>, String> {
        serde_json::to_vec(&Envelope {
            format: self.format,
            version: self.version,
            data: value,
        })
        .map_err(|e| format!("cannot encode a {} artifact: {e}", self.format))
    }

    /// The value of `bytes`, which must be this format and version.
    pub fn decode<T: DeserializeOwned>(self, bytes: &[u8]) -> Result<T, String> {
        let bad = |e: serde_json::Error| format!("not a valid {} artifact: {e}", self.format);
        let v: Owned<T> = serde_json::from_slice(bytes).map_err(|e| {
            // Name the format actually found when the header reads.
            match serde_json::from_slice::<Header>(bytes) {
                Ok(h) if (h.format.as_str(), h.version) != (self.format, self.version) => {
                    self.mismatch(&h.format, h.version)
                }
                _ => bad(e),
            }
        })?;
        if (v.format.as_str(), v.version) != (self.format, self.version) {
            return Err(self.mismatch(&v.format, v.version));
        }
        Ok(v.data)
    }

    fn mismatch(self, format: &str, version: u32) -> String {
        format!(
            "expected a {} v{} artifact, found {format} v{version}",
            self.format, self.version
        )
    }
}

/// Decoded artifacts by digest, bounded by an estimate of their size in bytes.
pub struct Memo {
    budget: u64,
    inner: Mutex<MemoInner>,
}

#[derive(Default)]
struct MemoInner {
    entries: HashMap<Digest, Entry>,
    bytes: u64,
    clock: u64,
}

struct Entry {
    value: Arc<dyn Any + Send + Sync>,
    bytes: u64,
    used: u64,
}

impl std::fmt::Debug for Memo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = self.lock();
        f.debug_struct("Memo")
            .field("budget", &self.budget)
            .field("entries", &m.entries.len())
            .field("bytes", &m.bytes)
            .finish()
    }
}

/// The default budget of a [`Memo`]: 2 GiB of decoded artifacts.
pub const DEFAULT_MEMO_BYTES: u64 = 2 << 30;

impl Default for Memo {
    fn default() -> Self {
        Memo::new(DEFAULT_MEMO_BYTES)
    }
}

impl Memo {
    /// An empty memo holding at most about `budget` bytes.
    pub fn new(budget: u64) -> Self {
        Memo {
            budget,
            inner: Mutex::new(MemoInner::default()),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, MemoInner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The value kept under `key`, if it is a `T`.
    pub fn get<T: Any + Send + Sync>(&self, key: &Digest) -> Option<Arc<T>> {
        let mut m = self.lock();
        m.clock += 1;
        let now = m.clock;
        let e = m.entries.get_mut(key)?;
        e.used = now;
        e.value.clone().downcast::<T>().ok()
    }

    /// Keeps `value` (about `bytes` bytes) under `key`, evicting the least recently used
    /// entries past the budget; a value over the whole budget is not kept.
    pub fn insert<T: Any + Send + Sync>(&self, key: Digest, value: Arc<T>, bytes: u64) {
        if bytes > self.budget {
            return;
        }
        let mut m = self.lock();
        m.clock += 1;
        let used = m.clock;
        if let Some(old) = m.entries.insert(key, Entry { value, bytes, used }) {
            m.bytes -= old.bytes;
        }
        m.bytes += bytes;
        while m.bytes > self.budget {
            let Some(oldest) = m
                .entries
                .iter()
                .filter(|(k, _)| **k != key)
                .min_by_key(|(_, e)| e.used)
                .map(|(k, _)| *k)
            else {
                break;
            };
            let e = m.entries.remove(&oldest).expect("found above");
            m.bytes -= e.bytes;
        }
    }

    /// The value under `key`, or `make()`'s, kept (`bytes` estimates its size). Two threads
    /// asking at once may both make it; both get an equal value.
    pub fn get_or_make<T: Any + Send + Sync, E>(
        &self,
        key: Digest,
        bytes: u64,
        make: impl FnOnce() -> Result<T, E>,
    ) -> Result<Arc<T>, E> {
        if let Some(v) = self.get::<T>(&key) {
            return Ok(v);
        }
        let v = Arc::new(make()?);
        self.insert(key, v.clone(), bytes);
        Ok(v)
    }

    /// Decoded values kept.
    pub fn len(&self) -> usize {
        self.lock().entries.len()
    }

    /// Whether nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A key for a value derived from several artifacts (`what` names the derivation).
pub fn derived_key(what: &str, from: &[&Digest]) -> Digest {
    let mut h = blake3::Hasher::new();
    h.update(what.as_bytes());
    for d in from {
        h.update(b"\0");
        h.update(d.to_hex().as_bytes());
    }
    Digest::of(h.finalize().as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scene_round_trips_bit_for_bit() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cornell.gltf");
        crate::example::write_project(dir.path()).unwrap();
        let mut level = scene::import(&path).unwrap();
        let bytes = SCENE.encode(&level).unwrap();
        let back: scene::Scene = SCENE.decode(&bytes).unwrap();
        level.files.clear();
        assert_eq!(back, level);
        assert_eq!(scene::digest(&back), scene::digest(&level));
        assert_eq!(SCENE.encode(&back).unwrap(), bytes);
    }

    #[test]
    fn another_format_or_version_is_refused() {
        let bytes = LAYOUT.encode(&Vec::<u32>::new()).unwrap();
        let e = SCENE.decode::<Vec<u32>>(&bytes).unwrap_err();
        assert!(
            e.contains("expected a kiln.scene v1 artifact, found kiln.layout v1"),
            "{e}"
        );
        let old = Codec {
            version: 0,
            ..SCENE
        };
        let e = SCENE
            .decode::<Vec<u32>>(&old.encode(&Vec::<u32>::new()).unwrap())
            .unwrap_err();
        assert!(e.contains("found kiln.scene v0"), "{e}");
    }

    #[test]
    fn the_memo_evicts_the_least_recently_used_past_its_budget() {
        let memo = Memo::new(100);
        let key = |i: u8| Digest::of(&[i]);
        memo.insert(key(1), Arc::new(1u32), 40);
        memo.insert(key(2), Arc::new(2u32), 40);
        assert_eq!(memo.get::<u32>(&key(1)).as_deref(), Some(&1));
        memo.insert(key(3), Arc::new(3u32), 40);
        assert!(
            memo.get::<u32>(&key(2)).is_none(),
            "2 was the least recently used"
        );
        assert_eq!(memo.get::<u32>(&key(1)).as_deref(), Some(&1));
        assert!(
            memo.get::<String>(&key(3)).is_none(),
            "another type is a miss"
        );
        memo.insert(key(4), Arc::new(4u32), 1000);
        assert!(memo.get::<u32>(&key(4)).is_none(), "over the whole budget");
    }
}
