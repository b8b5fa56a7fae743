//! Canonical job parameters: a sorted map of name to typed value.
//!
//! # Definition
//!
//! ```text
//! Params = { name -> Value }        names unique, iterated in ascending byte order
//! Value  = Bool(bool) | I64(i64) | U64(u64) | F64(f64) | Str(string) | Bytes(bytes) | List([Value])
//!
//! F64 canonical form (applied on construction, so equality, keys and JSON agree):
//!   -0.0          -> +0.0                     (bits 0x0000000000000000)
//!   any NaN       -> the quiet NaN             (bits 0x7ff8000000000000)
//!   anything else -> unchanged                 (compared and hashed by its IEEE-754 bits)
//! ```
//!
//! The type is part of the value: `I64(1)`, `U64(1)` and `F64(1.0)` are three different
//! parameters with three different job keys. Pick one type per parameter and keep it.
//!
//! # Why this representation?
//!
//! A job key must not depend on how the planner happened to build the parameters, so the map is
//! sorted (insertion order cannot leak) and floats compare by bits (no `0.1 + 0.2` surprises, no
//! NaN that is unequal to itself). `-0.0` and `0.0` make every stage behave the same, so they are
//! one value; all NaNs are one value because no setting has a meaningful NaN payload.
//! Serialization is a plain tagged JSON object, so a spec can travel to a farm worker and back
//! and keep its key.

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A 64-bit float in canonical form (see the module docs): `-0.0` is stored as `+0.0` and every
/// NaN as the quiet NaN `0x7ff8000000000000`. Equality and ordering are by bits.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct CanonicalF64(u64);

/// Bits of the one NaN a [`CanonicalF64`] can hold.
pub const CANONICAL_NAN_BITS: u64 = 0x7ff8_0000_0000_0000;

impl CanonicalF64 {
    /// Canonicalizes `x`.
    pub fn new(x: f64) -> Self {
        if x.is_nan() {
            Self(CANONICAL_NAN_BITS)
        } else if x == 0.0 {
            Self(0)
        } else {
            Self(x.to_bits())
        }
    }

    /// The value.
    pub fn get(self) -> f64 {
        f64::from_bits(self.0)
    }

    /// The IEEE-754 bits that are hashed into job keys.
    pub fn to_bits(self) -> u64 {
        self.0
    }
}

impl fmt::Debug for CanonicalF64 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&self.get(), f)
    }
}

/// JSON form: a string holding Rust's shortest round-trip decimal (`"0.1"`, `"1e-300"`, `"NaN"`,
/// `"inf"`, `"-inf"`). A string rather than a JSON number because JSON has no NaN or infinities
/// and serde_json's default number parser is not exact in the last bit, while `str::parse::<f64>`
/// is. Plain JSON numbers are accepted on input (hand-written specs).
impl Serialize for CanonicalF64 {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{:?}", self.get()))
    }
}

impl<'de> Deserialize<'de> for CanonicalF64 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Repr {
            Num(f64),
            Text(String),
        }
        match Repr::deserialize(d)? {
            Repr::Num(x) => Ok(Self::new(x)),
            Repr::Text(t) => t.parse::<f64>().map(Self::new).map_err(|_| {
                serde::de::Error::custom(format!(
                    "expected a decimal float, \"NaN\", \"inf\" or \"-inf\", found {t:?}"
                ))
            }),
        }
    }
}

/// One typed parameter value. JSON form: `{"f64": "0.5"}`, `{"list": [{"u64": 3}]}`, and so on.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Value {
    /// A flag.
    Bool(bool),
    /// A signed integer.
    I64(i64),
    /// An unsigned integer (counts, sizes, seeds).
    U64(u64),
    /// A float in canonical form.
    F64(CanonicalF64),
    /// UTF-8 text (an enum setting's name, a node name).
    Str(String),
    /// Raw bytes (a packed table of settings).
    Bytes(Vec<u8>),
    /// An ordered list of values (order matters).
    List(Vec<Value>),
}

impl Value {
    /// Type tag of the value in the key encoding ([`crate::key`]).
    pub(crate) fn tag(&self) -> u8 {
        match self {
            Value::Bool(_) => 1,
            Value::I64(_) => 2,
            Value::U64(_) => 3,
            Value::F64(_) => 4,
            Value::Str(_) => 5,
            Value::Bytes(_) => 6,
            Value::List(_) => 7,
        }
    }
}

impl From<bool> for Value {
    fn from(v: bool) -> Self {
        Value::Bool(v)
    }
}
impl From<i64> for Value {
    fn from(v: i64) -> Self {
        Value::I64(v)
    }
}
impl From<u64> for Value {
    fn from(v: u64) -> Self {
        Value::U64(v)
    }
}
impl From<f64> for Value {
    fn from(v: f64) -> Self {
        Value::F64(CanonicalF64::new(v))
    }
}
impl From<&str> for Value {
    fn from(v: &str) -> Self {
        Value::Str(v.to_owned())
    }
}
impl From<String> for Value {
    fn from(v: String) -> Self {
        Value::Str(v)
    }
}
impl From<Vec<u8>> for Value {
    fn from(v: Vec<u8>) -> Self {
        Value::Bytes(v)
    }
}
impl From<Vec<Value>> for Value {
    fn from(v: Vec<Value>) -> Self {
        Value::List(v)
    }
}

/// The parameters of one job: name to [`Value`], sorted by name. Build with the `with_*` methods:
///
/// ```
/// use pipeline::Params;
/// let p = Params::new().with_u64("samples", 256).with_f64("gamma", 2.2).with_str("basis", "sh2");
/// assert_eq!(p.names().collect::<Vec<_>>(), ["basis", "gamma", "samples"]);
/// ```
#[derive(Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Params(BTreeMap<String, Value>);

impl Params {
    /// No parameters.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets `name` to `value` (replacing an earlier value of that name).
    pub fn with(mut self, name: impl Into<String>, value: impl Into<Value>) -> Self {
        self.insert(name, value);
        self
    }

    /// Sets a flag.
    pub fn with_bool(self, name: impl Into<String>, v: bool) -> Self {
        self.with(name, v)
    }

    /// Sets a signed integer.
    pub fn with_i64(self, name: impl Into<String>, v: i64) -> Self {
        self.with(name, v)
    }

    /// Sets an unsigned integer.
    pub fn with_u64(self, name: impl Into<String>, v: u64) -> Self {
        self.with(name, v)
    }

    /// Sets a float (canonicalized, see the module docs).
    pub fn with_f64(self, name: impl Into<String>, v: f64) -> Self {
        self.with(name, v)
    }

    /// Sets a string.
    pub fn with_str(self, name: impl Into<String>, v: impl Into<String>) -> Self {
        self.with(name, Value::Str(v.into()))
    }

    /// Sets raw bytes.
    pub fn with_bytes(self, name: impl Into<String>, v: impl Into<Vec<u8>>) -> Self {
        self.with(name, Value::Bytes(v.into()))
    }

    /// Sets a list.
    pub fn with_list(self, name: impl Into<String>, v: Vec<Value>) -> Self {
        self.with(name, Value::List(v))
    }

    /// Sets `name` to `value` in place; returns the value it replaces.
    pub fn insert(&mut self, name: impl Into<String>, value: impl Into<Value>) -> Option<Value> {
        self.0.insert(name.into(), value.into())
    }

    /// The value of `name`.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.0.get(name)
    }

    /// `name` as a bool, if present with that type.
    pub fn get_bool(&self, name: &str) -> Option<bool> {
        match self.get(name) {
            Some(Value::Bool(v)) => Some(*v),
            _ => None,
        }
    }

    /// `name` as an i64, if present with that type.
    pub fn get_i64(&self, name: &str) -> Option<i64> {
        match self.get(name) {
            Some(Value::I64(v)) => Some(*v),
            _ => None,
        }
    }

    /// `name` as a u64, if present with that type.
    pub fn get_u64(&self, name: &str) -> Option<u64> {
        match self.get(name) {
            Some(Value::U64(v)) => Some(*v),
            _ => None,
        }
    }

    /// `name` as an f64, if present with that type.
    pub fn get_f64(&self, name: &str) -> Option<f64> {
        match self.get(name) {
            Some(Value::F64(v)) => Some(v.get()),
            _ => None,
        }
    }

    /// `name` as a string, if present with that type.
    pub fn get_str(&self, name: &str) -> Option<&str> {
        match self.get(name) {
            Some(Value::Str(v)) => Some(v),
            _ => None,
        }
    }

    /// Removes `name`; returns its value.
    pub fn remove(&mut self, name: &str) -> Option<Value> {
        self.0.remove(name)
    }

    /// Names and values in ascending name order (the order hashed into keys).
    pub fn iter(&self) -> impl Iterator<Item = (&str, &Value)> {
        self.0.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Names in ascending order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.0.keys().map(String::as_str)
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there are no parameters.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// -0.0 becomes +0.0 and every NaN (any payload, any sign) becomes the one quiet NaN, as the
    /// module docs promise; other values keep their bits exactly.
    #[test]
    fn f64_canonical_form() {
        assert_eq!(CanonicalF64::new(-0.0).to_bits(), 0);
        assert_eq!(CanonicalF64::new(0.0).to_bits(), 0);
        assert_eq!(CanonicalF64::new(f64::NAN).to_bits(), CANONICAL_NAN_BITS);
        let odd_nan = f64::from_bits(0xfff0_0000_dead_beef);
        assert!(odd_nan.is_nan());
        assert_eq!(CanonicalF64::new(odd_nan).to_bits(), CANONICAL_NAN_BITS);
        assert_eq!(CanonicalF64::new(1.5).to_bits(), 1.5f64.to_bits());
        assert_eq!(Value::from(-0.0), Value::from(0.0));
    }

    /// Params survive a JSON round trip unchanged, including non-finite floats and nested lists
    /// (a spec sent to a farm worker must come back with the same key).
    #[test]
    fn json_round_trip() {
        let p = Params::new()
            .with_f64("a", 0.1)
            .with_f64("nan", f64::NAN)
            .with_f64("inf", f64::NEG_INFINITY)
            .with_i64("i", -3)
            .with_u64("u", u64::MAX)
            .with_bytes("b", vec![0u8, 255])
            .with_list("l", vec![Value::from(true), Value::from("x")]);
        let json = serde_json::to_string(&p).unwrap();
        let back: Params = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
        assert_eq!(back.get_f64("a"), Some(0.1));
        assert_eq!(back.get_u64("u"), Some(u64::MAX));
        assert!(serde_json::from_str::<Params>(r#"{"x":{"f64":"big"}}"#).is_err());
    }
}
