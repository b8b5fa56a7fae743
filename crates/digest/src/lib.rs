//! Content digests: BLAKE3-256 of a blob's uncompressed bytes.
//!
//! A leaf crate (BLAKE3 and serde only) so that whoever names content by its digest (the store
//! `cas`, the job graph `pipeline`, the services) shares one type without depending on the
//! store's IO: `cas` re-exports [`Digest`], so `cas::Digest` is this type.
//!
//! # Definition
//!
//! ```text
//! Digest(b) = BLAKE3-256(b)            32 bytes, b = the UNCOMPRESSED blob bytes
//! text form = 64 lowercase hex digits, most significant nibble of byte 0 first
//! ```
//!
//! The text form is what appears in file names (`objects/ab/ab12...`), JSON (action records,
//! manifests) and HTTP (`/artifacts/<digest>`, strong `ETag`). Parsing is strict: exactly 64
//! characters from `0-9a-f`. Uppercase is rejected so that one digest has exactly one spelling
//! (a file name, a JSON string and an ETag compare byte for byte).
//!
//! # Why this representation?
//!
//! Naming a blob by the hash of its uncompressed bytes makes the name independent of the
//! compression level and codec, so the store can recompress without renaming and two machines
//! with different settings agree on every name. BLAKE3 is fast (SIMD, about 1-3 GB/s on one core)
//! and cryptographically strong, so collisions are not a practical concern.
//!
//! # References
//!
//! - J. O'Connor, J.-P. Aumasson, S. Neves, Z. Wilcox-O'Hearn, "BLAKE3: one function, fast
//!   everywhere", 2020.
//!
//! ```
//! use digest::Digest;
//!
//! let d = Digest::of(b"");
//! assert_eq!(
//!     d.to_hex(),
//!     "af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262"
//! );
//! assert_eq!(d.to_hex().parse::<Digest>().unwrap(), d);
//! assert!("AF13".parse::<Digest>().is_err());
//! ```
//!
//! Why these dependencies: `blake3` (the hash), `serde` (digests in artifacts and job
//! descriptions); nothing else, so that the job graph can name content without the store.

use std::fmt;
use std::str::FromStr;

/// BLAKE3-256 of a blob's uncompressed bytes. Ordered bytewise, which is also the order of the
/// hex text form.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Digest([u8; 32]);

/// Length of the text form of a digest.
pub const DIGEST_HEX_LEN: usize = 64;

/// A digest string that is not exactly 64 lowercase hex digits. `Display` says what is wrong
/// and where (the character count, or the position of the first bad character).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseDigestError {
    message: String,
}

impl fmt::Display for ParseDigestError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ParseDigestError {}

impl Digest {
    /// Wraps raw digest bytes.
    pub const fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }

    /// The raw 32 bytes.
    pub const fn as_bytes(&self) -> &[u8; 32] {
        &self.0
    }

    /// BLAKE3 of `bytes`: the name the store gives them.
    pub fn of(bytes: &[u8]) -> Self {
        Self(*blake3::hash(bytes).as_bytes())
    }

    /// Lowercase hex text form (64 characters).
    pub fn to_hex(&self) -> String {
        self.to_string()
    }
}

impl From<blake3::Hash> for Digest {
    fn from(hash: blake3::Hash) -> Self {
        Self(*hash.as_bytes())
    }
}

impl fmt::Display for Digest {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(blake3::Hash::from_bytes(self.0).to_hex().as_str())
    }
}

impl fmt::Debug for Digest {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Digest({self})")
    }
}

fn nibble(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        _ => None,
    }
}

impl FromStr for Digest {
    type Err = ParseDigestError;

    /// Parses exactly 64 lowercase hex digits.
    fn from_str(s: &str) -> Result<Self, ParseDigestError> {
        let bytes = s.as_bytes();
        // Count characters, not bytes, so the message matches what the user sees; after this
        // check a non-ASCII character would make the byte length differ, so `bytes` is ASCII.
        if s.chars().count() != DIGEST_HEX_LEN || bytes.len() != DIGEST_HEX_LEN {
            return Err(ParseDigestError {
                message: format!(
                    "digest {s:?} has {} characters; a digest is exactly {DIGEST_HEX_LEN} \
                     lowercase hex digits (BLAKE3-256)",
                    s.chars().count()
                ),
            });
        }
        let mut out = [0u8; 32];
        for (i, pair) in bytes.chunks_exact(2).enumerate() {
            let mut byte = 0u8;
            for (j, &c) in pair.iter().enumerate() {
                let Some(v) = nibble(c) else {
                    let pos = 2 * i + j;
                    let hint = if c.is_ascii_uppercase() {
                        "; digests are written in lowercase"
                    } else {
                        ""
                    };
                    return Err(ParseDigestError {
                        message: format!(
                            "digest {s:?} has {:?} at position {pos}, which is not a lowercase \
                             hex digit (0-9, a-f){hint}",
                            char::from(c)
                        ),
                    });
                };
                byte = (byte << 4) | v;
            }
            out[i] = byte;
        }
        Ok(Self(out))
    }
}

impl serde::Serialize for Digest {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(blake3::Hash::from_bytes(self.0).to_hex().as_str())
    }
}

impl<'de> serde::Deserialize<'de> for Digest {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = Digest;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a digest: 64 lowercase hex digits")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Digest, E> {
                v.parse().map_err(E::custom)
            }
        }
        deserializer.deserialize_str(Visitor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// BLAKE3 of the empty input, from the BLAKE3 specification's test vectors.
    const EMPTY: &str = "af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262";

    #[test]
    fn empty_input_matches_the_published_test_vector() {
        assert_eq!(Digest::of(b"").to_string(), EMPTY);
        assert_eq!(EMPTY.parse::<Digest>().unwrap(), Digest::of(b""));
    }

    #[test]
    fn parse_rejects_wrong_length_with_the_count() {
        let e = "abc".parse::<Digest>().unwrap_err();
        assert!(e.to_string().contains("has 3 characters"), "{e}");
        let long = format!("{EMPTY}0");
        assert!(long.parse::<Digest>().is_err());
        // 64 bytes but 63 characters: a multi-byte character must not be sliced or accepted.
        let multibyte = format!("é{}", &EMPTY[2..]);
        assert_eq!(multibyte.len(), 64);
        let e = multibyte.parse::<Digest>().unwrap_err();
        assert!(e.to_string().contains("63 characters"), "{e}");
    }

    #[test]
    fn parse_rejects_uppercase_and_non_hex_naming_the_position() {
        let upper = EMPTY.to_uppercase();
        let e = upper.parse::<Digest>().unwrap_err();
        assert!(e.to_string().contains("position 0"), "{e}");
        assert!(e.to_string().contains("lowercase"), "{e}");

        let mut bad = EMPTY.to_string();
        bad.replace_range(10..11, "g");
        let e = bad.parse::<Digest>().unwrap_err();
        assert!(e.to_string().contains("'g' at position 10"), "{e}");
    }

    #[test]
    fn serde_uses_the_hex_string() {
        let d = Digest::of(b"kiln");
        let json = serde_json::to_string(&d).unwrap();
        assert_eq!(json, format!("\"{d}\""));
        assert_eq!(serde_json::from_str::<Digest>(&json).unwrap(), d);
        assert!(serde_json::from_str::<Digest>("\"zz\"").is_err());
        assert!(serde_json::from_str::<Digest>("42").is_err());
    }
}
