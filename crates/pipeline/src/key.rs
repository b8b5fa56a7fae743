//! Job keys: the content address of a job's result.
//!
//! # Definition
//!
//! ```text
//! JobKey(spec, resolved) = BLAKE3-256(E)
//!
//! E = str("kiln.pipeline.job-key/1")            domain tag
//!     str(kind.as_str()) u32(kind.version())
//!     u64(#params)  { str(name) value }          names in ascending byte order
//!     u64(#inputs)  { str(name) digest }         spec order; digest = resolved[i] (32 raw bytes)
//!     u64(#outputs) { str(name) }                the spec's extra outputs, spec order
//!
//! str(s)  = u64(len(s)) bytes(s)                 UTF-8
//! u32(x), u64(x) = little-endian
//! value   = tag:u8 payload
//!   0x01 bool   u8 (0 or 1)
//!   0x02 i64    8 bytes little-endian two's complement
//!   0x03 u64    8 bytes little-endian
//!   0x04 f64    u64(bits of the canonical float: -0.0 -> +0.0, NaN -> 0x7ff8000000000000)
//!   0x05 str    str(s)
//!   0x06 bytes  u64(len) bytes
//!   0x07 list   u64(#items) { value }
//! ```
//!
//! Every variable-length field is length-prefixed and every value is type-tagged, so two
//! different specs never encode to the same bytes (no `("ab","c")` vs `("a","bc")` collisions,
//! no `U64(1)` vs `I64(1)` collisions). The label is not hashed. An input is hashed by its name
//! and its *resolved* digest only: whether it came from a blob or an upstream job does not
//! matter, which gives early cutoff (an upstream job that reruns and writes identical bytes leaves
//! every downstream key unchanged).
//!
//! # Why this representation?
//!
//! The key must be a pure function of what determines a job's output, stable across machines,
//! processes and releases: hashing a hand-written byte layout (rather than, say, serde JSON, whose
//! float and map formatting is not a format contract) makes the encoding a documented, pinned
//! contract. A snapshot test pins the key of a known job; changing this encoding on purpose means
//! bumping the domain tag, which invalidates every cache entry at once.
//!
//! # References
//!
//! - E. Dolstra, "The Purely Functional Software Deployment Model" (Nix), 2006: store paths as
//!   hashes of build inputs.
//! - A. Mokhov, N. Mitchell, S. Peyton Jones, "Build Systems à la Carte", ICFP 2018: constructive
//!   traces and early cutoff.

use std::fmt;
use std::str::FromStr;

use digest::Digest;
use serde::{Deserialize, Serialize};

use crate::error::{Error, ErrorKind, Result};
use crate::params::{Params, Value};
use crate::spec::{Input, JobSpec};

/// Domain tag hashed first into every key. Bump its version to invalidate all keys at once.
pub const KEY_DOMAIN: &str = "kiln.pipeline.job-key/1";

/// The key of a job: BLAKE3 of its canonical encoding (see the module docs). Shown and
/// serialized as 64 lowercase hex digits, like [`Digest`]; it is also the key of the job's
/// record in the action cache.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct JobKey(pub Digest);

impl JobKey {
    /// The key as a digest (for `cas::Store::put_action`).
    pub fn digest(&self) -> &Digest {
        &self.0
    }

    /// Lowercase hex form.
    pub fn to_hex(&self) -> String {
        self.0.to_hex()
    }
}

impl fmt::Display for JobKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.0, f)
    }
}

impl fmt::Debug for JobKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "JobKey({})", self.0)
    }
}

impl FromStr for JobKey {
    type Err = digest::ParseDigestError;

    fn from_str(s: &str) -> std::result::Result<Self, digest::ParseDigestError> {
        s.parse().map(JobKey)
    }
}

impl JobSpec {
    /// The job's key, given the digest of every input in spec order (`resolved[i]` for
    /// `inputs[i]`; for a blob input it must equal the blob's own digest).
    ///
    /// Errors: [`ErrorKind::ResolvedCount`] when `resolved` does not have one digest per input,
    /// [`ErrorKind::ResolvedMismatch`] when a blob input's resolved digest differs from its own.
    pub fn key(&self, resolved: &[Digest]) -> Result<JobKey> {
        if resolved.len() != self.inputs.len() {
            return Err(Error::new(
                ErrorKind::ResolvedCount,
                format!(
                    "job {}: {} resolved digests given for {} inputs; pass one digest per input, in spec order",
                    self.describe(),
                    resolved.len(),
                    self.inputs.len()
                ),
            ));
        }
        for (input, digest) in self.inputs.iter().zip(resolved) {
            if let Input::Blob { name, digest: own } = input
                && own != digest
            {
                return Err(Error::new(
                    ErrorKind::ResolvedMismatch,
                    format!(
                        "job {}: blob input {name:?} has digest {own} but {digest} was passed for it",
                        self.describe()
                    ),
                ));
            }
        }
        let names = self.inputs.iter().map(Input::name);
        Ok(key_of(
            self.kind.as_str(),
            self.kind.version(),
            &self.params,
            names.zip(resolved.iter().copied()),
            self.outputs.iter().map(String::as_str),
        ))
    }

    /// The key of a job whose inputs are all blobs (an import); `None` if any input is a job
    /// output, whose digest is only known at run time.
    pub fn blob_key(&self) -> Option<JobKey> {
        let resolved: Option<Vec<Digest>> = self
            .inputs
            .iter()
            .map(|i| match i {
                Input::Blob { digest, .. } => Some(*digest),
                Input::Job { .. } => None,
            })
            .collect();
        self.key(&resolved?).ok()
    }
}

/// Hashes the encoding `E` of the module docs.
pub(crate) fn key_of<'a>(
    kind: &str,
    version: u32,
    params: &Params,
    inputs: impl ExactSizeIterator<Item = (&'a str, Digest)>,
    outputs: impl ExactSizeIterator<Item = &'a str>,
) -> JobKey {
    let mut h = Encoder(blake3::Hasher::new());
    h.str(KEY_DOMAIN);
    h.str(kind);
    h.bytes(&version.to_le_bytes());
    h.len(params.len());
    for (name, value) in params.iter() {
        h.str(name);
        h.value(value);
    }
    h.len(inputs.len());
    for (name, digest) in inputs {
        h.str(name);
        h.bytes(digest.as_bytes());
    }
    h.len(outputs.len());
    for name in outputs {
        h.str(name);
    }
    JobKey(Digest::from(h.0.finalize()))
}

/// Writes the primitives of the encoding into a hasher.
struct Encoder(blake3::Hasher);

impl Encoder {
    fn bytes(&mut self, b: &[u8]) {
        self.0.update(b);
    }

    fn len(&mut self, n: usize) {
        self.bytes(&(n as u64).to_le_bytes());
    }

    fn str(&mut self, s: &str) {
        self.len(s.len());
        self.bytes(s.as_bytes());
    }

    fn value(&mut self, v: &Value) {
        self.bytes(&[v.tag()]);
        match v {
            Value::Bool(b) => self.bytes(&[u8::from(*b)]),
            Value::I64(x) => self.bytes(&x.to_le_bytes()),
            Value::U64(x) => self.bytes(&x.to_le_bytes()),
            Value::F64(x) => self.bytes(&x.to_bits().to_le_bytes()),
            Value::Str(s) => self.str(s),
            Value::Bytes(b) => {
                self.len(b.len());
                self.bytes(b);
            }
            Value::List(items) => {
                self.len(items.len());
                for item in items {
                    self.value(item);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::kind::JobKind;
    use crate::spec::JobId;

    fn d(n: u8) -> Digest {
        Digest::of(&[n])
    }

    /// A bake of page 0 of a Cornell box, fed by an import's scene output.
    fn known_job() -> JobSpec {
        JobSpec::new(JobKind::Bake, "cornell/page0")
            .with_params(
                Params::new()
                    .with_u64("samples", 256)
                    .with_f64("ray_bias", 1e-4)
                    .with_bool("preview", false)
                    .with_str("basis", "sh2"),
            )
            .with_input("scene", JobId(0), "scene")
            .with_blob("settings", Digest::of(b"{}"))
    }

    /// Snapshot: the key of `known_job` with its scene resolved to BLAKE3("scene") is pinned. If
    /// this fails, the encoding, a kind name or BAKE_VERSION changed: every cached result is now
    /// a miss. If that is intended, update the literal (and bump KEY_DOMAIN for an encoding
    /// change).
    #[test]
    fn snapshot_key_of_known_job() {
        let job = known_job();
        let key = job.key(&[Digest::of(b"scene"), Digest::of(b"{}")]).unwrap();
        assert_eq!(
            key.to_hex(),
            "4b9fef97b755e179ae46354e3c19c196ddf0a50183f4ecb1b9b4ffc015d2209d"
        );
    }

    /// The documented layout, written out byte by byte for `known_job`, hashes to the same key
    /// as the encoder: the module docs are the format.
    #[test]
    fn encoding_matches_documented_layout() {
        fn s(out: &mut Vec<u8>, x: &str) {
            out.extend_from_slice(&(x.len() as u64).to_le_bytes());
            out.extend_from_slice(x.as_bytes());
        }
        let mut e = Vec::new();
        s(&mut e, "kiln.pipeline.job-key/1");
        s(&mut e, "bake");
        e.extend_from_slice(&crate::kind::BAKE_VERSION.to_le_bytes());
        e.extend_from_slice(&4u64.to_le_bytes());
        // basis (str), preview (bool), ray_bias (f64), samples (u64): ascending names.
        s(&mut e, "basis");
        e.push(5);
        s(&mut e, "sh2");
        s(&mut e, "preview");
        e.extend_from_slice(&[1, 0]);
        s(&mut e, "ray_bias");
        e.push(4);
        e.extend_from_slice(&1e-4f64.to_bits().to_le_bytes());
        s(&mut e, "samples");
        e.push(3);
        e.extend_from_slice(&256u64.to_le_bytes());
        e.extend_from_slice(&2u64.to_le_bytes());
        s(&mut e, "scene");
        e.extend_from_slice(Digest::of(b"scene").as_bytes());
        s(&mut e, "settings");
        e.extend_from_slice(Digest::of(b"{}").as_bytes());
        e.extend_from_slice(&0u64.to_le_bytes());
        let key = known_job()
            .key(&[Digest::of(b"scene"), Digest::of(b"{}")])
            .unwrap();
        assert_eq!(key.0, Digest::of(&e));
    }

    /// Wrong count or a blob digest that disagrees with the blob are errors naming the job.
    #[test]
    fn key_rejects_bad_resolution() {
        let job = known_job();
        let e = job.key(&[d(1)]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::ResolvedCount);
        assert!(e.message().contains("bake \"cornell/page0\""), "{e}");
        let e = job.key(&[d(1), d(2)]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::ResolvedMismatch);
        assert!(e.message().contains("settings"), "{e}");
    }

    /// The label is for humans only: relabelling keeps the key.
    #[test]
    fn label_is_not_hashed() {
        let a = known_job();
        let mut b = known_job();
        b.label = "other".into();
        let r = [d(9), Digest::of(b"{}")];
        assert_eq!(a.key(&r).unwrap(), b.key(&r).unwrap());
    }

    fn value_strategy() -> impl Strategy<Value = Value> {
        let leaf = prop_oneof![
            any::<bool>().prop_map(Value::Bool),
            any::<i64>().prop_map(Value::I64),
            any::<u64>().prop_map(Value::U64),
            any::<f64>().prop_map(Value::from),
            "[a-z]{0,6}".prop_map(Value::Str),
            proptest::collection::vec(any::<u8>(), 0..6).prop_map(Value::Bytes),
        ];
        leaf.prop_recursive(2, 8, 3, |inner| {
            proptest::collection::vec(inner, 0..3).prop_map(Value::List)
        })
    }

    fn params_strategy() -> impl Strategy<Value = Vec<(String, Value)>> {
        proptest::collection::vec(("[a-e]{1,3}", value_strategy()), 0..6)
    }

    fn key_for(kind: &str, version: u32, params: &Params, inputs: &[(String, Digest)]) -> JobKey {
        key_of(
            kind,
            version,
            params,
            inputs.iter().map(|(n, d)| (n.as_str(), *d)),
            std::iter::empty(),
        )
    }

    fn build(pairs: &[(String, Value)]) -> Params {
        pairs
            .iter()
            .fold(Params::new(), |p, (n, v)| p.with(n.clone(), v.clone()))
    }

    proptest! {
        /// Parameter insertion order does not change the key (the map is sorted before hashing).
        #[test]
        fn insertion_order_is_irrelevant(pairs in params_strategy()) {
            // Dedupe names first (last write wins would differ between orders).
            let mut seen = std::collections::BTreeSet::new();
            let unique: Vec<_> = pairs.into_iter().filter(|(n, _)| seen.insert(n.clone())).collect();
            let mut reversed = unique.clone();
            reversed.reverse();
            let inputs = [("scene".to_string(), d(1))];
            prop_assert_eq!(
                key_for("bake", 1, &build(&unique), &inputs),
                key_for("bake", 1, &build(&reversed), &inputs)
            );
        }

        /// Changing any one thing that is hashed changes the key: the kind name, the version, a
        /// parameter's value, its type (same number as another type), its name, an input digest or
        /// an input name.
        #[test]
        fn any_change_changes_the_key(
            pairs in params_strategy(),
            name in "[a-e]{1,3}",
            x in any::<u64>(),
            y in any::<u64>(),
            version in 0u32..1000,
            seed in any::<u8>(),
        ) {
            let base_params = build(&pairs).with_u64(name.clone(), x);
            let inputs = vec![("scene".to_string(), d(seed)), ("mesh".to_string(), d(seed.wrapping_add(1)))];
            let base = key_for("bake", version, &base_params, &inputs);

            prop_assert_ne!(base, key_for("project", version, &base_params, &inputs));
            prop_assert_ne!(base, key_for("bake", version + 1, &base_params, &inputs));
            if x != y {
                prop_assert_ne!(base, key_for("bake", version, &base_params.clone().with_u64(name.clone(), y), &inputs));
            }
            // Same 64 bits, another type.
            prop_assert_ne!(base, key_for("bake", version, &base_params.clone().with_i64(name.clone(), x as i64), &inputs));
            prop_assert_ne!(base, key_for("bake", version, &base_params.clone().with_f64(name.clone(), f64::from_bits(x)), &inputs));
            // Same value under another (new) name.
            let mut renamed = base_params.clone();
            renamed.remove(&name);
            let renamed = renamed.with_u64(format!("{name}z"), x);
            prop_assert_ne!(base, key_for("bake", version, &renamed, &inputs));
            // An input digest, or an input name.
            let mut other = inputs.clone();
            other[1].1 = d(seed.wrapping_add(2));
            prop_assert_ne!(base, key_for("bake", version, &base_params, &other));
            let mut other = inputs.clone();
            other[0].0 = "scene2".into();
            prop_assert_ne!(base, key_for("bake", version, &base_params, &other));
            // Input order is part of the key (inputs are hashed in spec order).
            let mut swapped = inputs.clone();
            swapped.swap(0, 1);
            prop_assert_ne!(base, key_for("bake", version, &base_params, &swapped));
        }

        /// A JSON round trip of a spec keeps its key (specs travel to farm workers as JSON).
        #[test]
        fn json_round_trip_keeps_key(pairs in params_strategy(), seed in any::<u8>()) {
            let spec = JobSpec::new(JobKind::Stitch, "level")
                .with_params(build(&pairs))
                .with_input("page0", JobId(0), "projected")
                .with_output("page0");
            let json = serde_json::to_string(&spec).unwrap();
            let back: JobSpec = serde_json::from_str(&json).unwrap();
            prop_assert_eq!(&back, &spec);
            prop_assert_eq!(back.key(&[d(seed)]).unwrap(), spec.key(&[d(seed)]).unwrap());
        }
    }

    /// Extra outputs are hashed: asking a stitch for one more page output changes its key.
    #[test]
    fn extra_outputs_are_hashed() {
        let a = JobSpec::new(JobKind::Stitch, "l").with_output("page0");
        let b = a.clone().with_output("page1");
        assert_ne!(a.key(&[]).unwrap(), b.key(&[]).unwrap());
        assert_eq!(a.blob_key(), a.key(&[]).ok());
        assert_eq!(known_job().blob_key(), None);
    }
}
