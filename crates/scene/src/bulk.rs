//! Large arrays in artifact encodings: a `Vec` of fixed-size values as one base64 string of
//! their little-endian bytes, for `#[serde(with = "scene::bulk")]`.
//!
//! Kiln's job artifacts (the imported scene, a page raster, the seams) are JSON so that any tool
//! can read them, but a mesh written as JSON numbers is five times its binary size and slow to
//! parse. So every array of plain numbers is written as its bytes instead:
//!
//! ```text
//! "positions": "<base64 (RFC 4648, with padding) of x0 y0 z0 x1 y1 z1 ..., each an IEEE-754
//!               binary32 or u32, little-endian>"
//! ```
//!
//! Bits round-trip exactly (NaN payloads and signed zeros included), on any machine. A string
//! whose length is not a whole number of values is an error naming the type.

use std::marker::PhantomData;

use base64::Engine as _;
use glam::{Vec2, Vec3};
use serde::de::{Deserializer, Error as _, Visitor};
use serde::ser::Serializer;

/// A value with a fixed little-endian encoding of [`Column::SIZE`] bytes.
pub trait Column: Sized {
    /// Bytes per value.
    const SIZE: usize;
    /// Appends the value's bytes.
    fn put(&self, out: &mut Vec<u8>);
    /// Reads a value from exactly [`Column::SIZE`] bytes.
    fn get(bytes: &[u8]) -> Self;
}

/// Reads the little-endian `u32` at word `i` of `b`.
pub fn word(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes(b[4 * i..4 * i + 4].try_into().expect("4 bytes"))
}

/// Reads the little-endian `f32` at word `i` of `b`.
pub fn float(b: &[u8], i: usize) -> f32 {
    f32::from_bits(word(b, i))
}

impl Column for u32 {
    const SIZE: usize = 4;
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn get(b: &[u8]) -> Self {
        word(b, 0)
    }
}

impl Column for f32 {
    const SIZE: usize = 4;
    fn put(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_bits().to_le_bytes());
    }
    fn get(b: &[u8]) -> Self {
        float(b, 0)
    }
}

impl<T: Column, const N: usize> Column for [T; N] {
    const SIZE: usize = T::SIZE * N;
    fn put(&self, out: &mut Vec<u8>) {
        self.iter().for_each(|x| x.put(out));
    }
    fn get(b: &[u8]) -> Self {
        std::array::from_fn(|i| T::get(&b[i * T::SIZE..(i + 1) * T::SIZE]))
    }
}

impl Column for Vec2 {
    const SIZE: usize = 8;
    fn put(&self, out: &mut Vec<u8>) {
        self.to_array().put(out);
    }
    fn get(b: &[u8]) -> Self {
        Vec2::from_array(<[f32; 2]>::get(b))
    }
}

impl Column for Vec3 {
    const SIZE: usize = 12;
    fn put(&self, out: &mut Vec<u8>) {
        self.to_array().put(out);
    }
    fn get(b: &[u8]) -> Self {
        Vec3::from_array(<[f32; 3]>::get(b))
    }
}

/// The bytes of `values`, base64-encoded.
pub fn encode<T: Column>(values: &[T]) -> String {
    let mut bytes = Vec::with_capacity(values.len() * T::SIZE);
    values.iter().for_each(|v| v.put(&mut bytes));
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// The values of a string from [`encode`].
pub fn decode<T: Column>(text: &str) -> Result<Vec<T>, String> {
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(text)
        .map_err(|e| format!("invalid base64: {e}"))?;
    if bytes.len() % T::SIZE != 0 {
        return Err(format!(
            "{} bytes are not a whole number of {}-byte {} values",
            bytes.len(),
            T::SIZE,
            std::any::type_name::<T>()
        ));
    }
    Ok(bytes.chunks_exact(T::SIZE).map(T::get).collect())
}

/// `serialize_with` for a `Vec<T>`.
pub fn serialize<T: Column, S: Serializer>(values: &[T], s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&encode(values))
}

/// `deserialize_with` for a `Vec<T>`.
pub fn deserialize<'de, T: Column, D: Deserializer<'de>>(d: D) -> Result<Vec<T>, D::Error> {
    struct V<T>(PhantomData<T>);
    impl<T: Column> Visitor<'_> for V<T> {
        type Value = Vec<T>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a base64 string of little-endian values")
        }
        fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<Vec<T>, E> {
            decode(s).map_err(E::custom)
        }
    }
    d.deserialize_str(V(PhantomData))
}

/// The same for an `Option<Vec<T>>` (`null` when absent).
pub mod option {
    use super::*;

    /// `serialize_with` for an `Option<Vec<T>>`.
    pub fn serialize<T: Column, S: Serializer>(
        values: &Option<Vec<T>>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        match values {
            Some(v) => s.serialize_some(&encode(v)),
            None => s.serialize_none(),
        }
    }

    /// `deserialize_with` for an `Option<Vec<T>>`.
    pub fn deserialize<'de, T: Column, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Option<Vec<T>>, D::Error> {
        let text: Option<String> = serde::Deserialize::deserialize(d)?;
        text.map(|t| decode(&t).map_err(D::Error::custom))
            .transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_round_trip_exactly() {
        let v = vec![
            Vec3::new(1.5, -0.0, f32::MIN_POSITIVE),
            Vec3::new(f32::NAN, f32::INFINITY, 3.0e-42),
        ];
        let back: Vec<Vec3> = decode(&encode(&v)).unwrap();
        let bits = |v: &[Vec3]| -> Vec<u32> {
            v.iter()
                .flat_map(|p| p.to_array().map(f32::to_bits))
                .collect()
        };
        assert_eq!(bits(&back), bits(&v));
    }

    #[test]
    fn a_partial_value_is_an_error() {
        let text = base64::engine::general_purpose::STANDARD.encode([0u8; 10]);
        let e = decode::<Vec3>(&text).unwrap_err();
        assert!(e.contains("10 bytes"), "{e}");
    }
}
