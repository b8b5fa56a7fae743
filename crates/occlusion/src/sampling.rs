//! Direction sampling used by the Monte Carlo table and the brute-force references: the
//! `sampling` crate's `f64` routines (`sampling::double`), re-exported. The sampling routines of
//! the bake and of this crate have one home there.

pub use ::sampling::double::*;
