//! Octahedral mapping of unit vectors to `[-1, 1]^2`, for the direction map in BC5.
//!
//! # Definition
//!
//! ```text
//! encode(n):  p = n / (|x| + |y| + |z|)
//!             (u, v) = (p.x, p.y)                                     if p.z >= 0
//!             (u, v) = ((1 - |p.y|) sgn(p.x), (1 - |p.x|) sgn(p.y))   otherwise
//! decode(u, v): z = 1 - |u| - |v|
//!             (x, y) = (u, v)                                         if z >= 0
//!             (x, y) = ((1 - |v|) sgn(u), (1 - |u|) sgn(v))           otherwise
//!             n = normalize(x, y, z)
//! ```
//!
//! with `sgn(0) = +1`. The upper hemisphere maps to the inner diamond, the lower one is folded
//! into the four corners.
//!
//! # Why this representation?
//!
//! Two channels instead of three: the BC5 block spends all 128 bits on two independent
//! 8-bit-endpoint channels, and no bits on the redundant length of the vector. The octahedral
//! map is continuous over the sphere except along the folds of the lower hemisphere, and its
//! cell area varies by at most a factor of about 2, so quantization error is close to uniform in
//! angle.
//!
//! # References
//!
//! - Z. H. Cigolle, S. Donow, D. Evangelakos, M. Mara, M. McGuire, Q. Meyer, "A Survey of
//!   Efficient Representations for Independent Unit Vectors", JCGT 3(2), 2014.

fn sgn(v: f32) -> f32 {
    if v >= 0.0 { 1.0 } else { -1.0 }
}

/// Maps a non-zero vector (any length) to the octahedral square `[-1, 1]^2`.
pub fn octahedral_encode(n: [f32; 3]) -> [f32; 2] {
    let l1 = n[0].abs() + n[1].abs() + n[2].abs();
    let (x, y, z) = (n[0] / l1, n[1] / l1, n[2] / l1);
    if z >= 0.0 {
        [x, y]
    } else {
        [(1.0 - y.abs()) * sgn(x), (1.0 - x.abs()) * sgn(y)]
    }
}

/// Maps a point of `[-1, 1]^2` (values outside are clamped) back to a unit vector.
pub fn octahedral_decode(e: [f32; 2]) -> [f32; 3] {
    let (u, v) = (e[0].clamp(-1.0, 1.0), e[1].clamp(-1.0, 1.0));
    let z = 1.0 - u.abs() - v.abs();
    let (x, y) = if z >= 0.0 {
        (u, v)
    } else {
        ((1.0 - v.abs()) * sgn(u), (1.0 - u.abs()) * sgn(v))
    };
    let len = (x * x + y * y + z * z).sqrt();
    [x / len, y / len, z / len]
}

/// The angle in degrees between two non-zero vectors, computed with `atan2(|a x b|, a . b)`
/// in f64 (accurate for small angles, unlike `acos`).
pub fn angle_degrees(a: [f32; 3], b: [f32; 3]) -> f64 {
    let a = a.map(f64::from);
    let b = b.map(f64::from);
    let cross = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let cl = (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt();
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    cl.atan2(dot).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The axes map to the diamond's centre and corners: +Z to (0, 0), +X to (1, 0), -Z to a
    /// corner (1, 1).
    #[test]
    fn axes_map_to_known_points() {
        assert_eq!(octahedral_encode([0.0, 0.0, 1.0]), [0.0, 0.0]);
        assert_eq!(octahedral_encode([1.0, 0.0, 0.0]), [1.0, 0.0]);
        assert_eq!(octahedral_encode([0.0, 0.0, -1.0]), [1.0, 1.0]);
        assert_eq!(octahedral_decode([1.0, 1.0]), [0.0, 0.0, -1.0]);
    }

    proptest! {
        /// decode(encode(n)) is n (normalized) to float precision, over the whole sphere.
        #[test]
        fn octahedral_round_trip(x in -1.0f32..1.0, y in -1.0f32..1.0, z in -1.0f32..1.0) {
            prop_assume!(x.abs() + y.abs() + z.abs() > 1e-3);
            let len = (x * x + y * y + z * z).sqrt();
            let n = [x / len, y / len, z / len];
            let back = octahedral_decode(octahedral_encode(n));
            prop_assert!(angle_degrees(n, back) < 1e-3, "{n:?} -> {back:?}");
        }
    }
}
