//! Unit tests of the continuous half-float model the solve linearizes, and of the ISPC
//! batching the refinement relies on.

use bcn::bc6h::{Signedness, WEIGHTS4, finish_unquantize, interpolate};
use bcn::encode::Quality;
use proptest::prelude::*;

use crate::refine::ispc_blocks;
use crate::system::{DH_DU, half_to_f32, half_value, texel_bits};

/// Exact decoded value of a texel blending unquantized endpoints `a, b` with weight `w`.
fn exact(a: i32, b: i32, w: i32) -> f64 {
    f64::from(half_to_f32(finish_unquantize(
        interpolate(a, b, w),
        Signedness::Unsigned,
    )))
}

proptest! {
    /// The continuous model `half_value(texel_bits(a, b, w))` the solve linearizes stays
    /// within one half-float step of the exact integer decode (the model replaces two floors
    /// by their mean, so it is off by at most one bit pattern, i.e. one step `2^(E - 10)`
    /// of the value's binade).
    #[test]
    fn continuous_texel_model_matches_decode(
        a in 0i32..=0xFFFF, b in 0i32..=0xFFFF, k in 0usize..16,
    ) {
        let w = WEIGHTS4[k];
        let v = exact(a, b, w);
        let (m, slope) = half_value(texel_bits(f64::from(a), f64::from(b), f64::from(w)));
        // One bit pattern on either side, with the larger slope of the two binades.
        let step = slope.max(half_value(texel_bits(f64::from(a), f64::from(b), f64::from(w)) + 1.0).1);
        prop_assert!((m - v).abs() <= step * 1.0001 + 1e-12, "{m} vs {v}, step {step}");
    }

    /// The Jacobian the Gauss-Newton solve uses for a texel, `dv/da = s * (31/64) *
    /// (64 - w) / 64` and `dv/db = s * (31/64) * w / 64` (`s` the half map's slope), equals a
    /// central finite difference of the continuous model, wherever both sides of the
    /// difference stay in one binade (there the model is affine, so they agree to rounding).
    #[test]
    fn texel_jacobian_matches_finite_differences(
        a in 64.0f64..65_000.0, b in 64.0f64..65_000.0, k in 0usize..16,
    ) {
        let w = f64::from(WEIGHTS4[k]);
        let h = 1e-3;
        let bits = texel_bits(a, b, w);
        let (_, s) = half_value(bits);
        let model = |a: f64, b: f64| half_value(texel_bits(a, b, w)).0;
        // Same slope at both ends of the difference: one binade, one bit-pattern segment.
        let same = |da: f64, db: f64| {
            let lo = texel_bits(a - da, b - db, w);
            let hi = texel_bits(a + da, b + db, w);
            lo.floor() == hi.floor() && lo.floor() == bits.floor()
        };
        let d = s * DH_DU / 64.0;
        if same(h, 0.0) {
            let fd = (model(a + h, b) - model(a - h, b)) / (2.0 * h);
            prop_assert!((fd - d * (64.0 - w)).abs() <= 1e-6 * (1.0 + fd.abs()), "{fd} vs {}", d * (64.0 - w));
        }
        if same(0.0, h) {
            let fd = (model(a, b + h) - model(a, b - h)) / (2.0 * h);
            prop_assert!((fd - d * w).abs() <= 1e-6 * (1.0 + fd.abs()), "{fd} vs {}", d * w);
        }
    }
}

/// The ISPC kernels encode each block from its own texels: a batch of targets gives the same
/// blocks as one call per target (what makes [`ispc_blocks`] independent of batching and of
/// the thread count).
#[test]
fn ispc_blocks_do_not_depend_on_batching() {
    let targets: Vec<[[f32; 3]; 16]> = (0..70)
        .map(|b| {
            std::array::from_fn(|t| {
                let x = (b * 16 + t) as f32;
                [
                    0.05 + (x * 0.37).sin().abs() * 3.0,
                    0.2 + (x * 0.11).cos().abs(),
                    0.01 * (b % 7) as f32 + (t % 4) as f32 * 0.3,
                ]
            })
        })
        .collect();
    let batched = ispc_blocks(&targets, Quality::very_slow());
    for (t, b) in targets.iter().zip(&batched) {
        assert_eq!(
            ispc_blocks(std::slice::from_ref(t), Quality::very_slow())[0],
            *b
        );
        assert!(b.is_some());
    }
}

/// The slope `half_value` reports is the difference of neighbouring half values: `2^-24`
/// (the denormal step) at pattern 0, `2^-10` in the binade `[1, 2)` (pattern `0x3C00`), and
/// `32` in the top binade `[32768, 65504]`.
#[test]
fn half_slope_is_the_binade_step() {
    assert_eq!(half_value(0.5).1, 2f64.powi(-24));
    assert_eq!(half_value(f64::from(0x3C00u16) + 0.5).1, 2f64.powi(-10));
    assert_eq!(half_value(f64::from(0x7800u16) + 0.5).1, 32.0);
    // Halfway between 1.0 and its successor.
    assert_eq!(
        half_value(f64::from(0x3C00u16) + 0.5).0,
        1.0 + 2f64.powi(-11)
    );
}
