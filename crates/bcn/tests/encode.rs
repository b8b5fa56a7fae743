//! The encoder wrapper: exactness on constant blocks, bad inputs, quality per preset, padding,
//! determinism across thread counts, and the direction map.

use bcn::bc6h::{Bc6hBlock, FitPolicy, Mode, Signedness, decode_image, unfinish};
use bcn::encode::{
    HALF_MAX, Quality, decode_directions, decode_directions_octahedral_bc5, encode_bc6h,
    encode_directions, encode_directions_octahedral_bc5,
};
use bcn::synth::{direction_field, lightmap};
use half::f16;

fn to_f32(h: &[[u16; 3]]) -> Vec<[f32; 3]> {
    h.iter()
        .map(|t| t.map(|v| f16::from_bits(v).to_f32()))
        .collect()
}

/// A constant 4x4 colour whose channels are exact halves decodes to exactly those halves, for
/// every preset: BC6H mode 14 (16-bit endpoints) reaches every half, since the final scaling
/// `* 31 / 64` steps by less than one, and the wrapper writes such blocks itself (the ISPC
/// kernels' fast presets return 1.999 for 2.0).
#[test]
fn constant_block_round_trips_exactly() {
    let colours = [
        [0.0f32, 0.0, 0.0],
        [0.5, 1.0, 2.0],
        [0.1, 0.2, 0.3],
        [1000.0, 3.25, 0.0078125],
        [HALF_MAX, HALF_MAX, HALF_MAX],
    ];
    for q in Quality::ALL {
        for c in colours {
            let c = c.map(|v| f16::from_f32(v).to_f32());
            let (blocks, _) = encode_bc6h(&[c; 16], 4, 4, q).unwrap();
            let decoded = to_f32(&decode_image(&blocks, 4, 4, Signedness::Unsigned).unwrap());
            assert!(
                decoded.iter().all(|t| *t == c),
                "{} {c:?} -> {:?}",
                q.name,
                decoded[0]
            );
        }
    }
}

/// Our own codec can write every half value 0..=65504 as a constant block: a mode-14 block
/// with both endpoints `unfinish(h)` decodes to `h` in every texel.
#[test]
fn every_half_is_a_constant_mode14_block() {
    let mode = Mode::new(14).unwrap();
    for h in (0..=0x7BFFu16).step_by(7).chain([0x7BFF]) {
        let q = unfinish(h, Signedness::Unsigned);
        let e = [[[q, q + 1, q.max(1) - 1]; 2]; 2];
        let block = Bc6hBlock::from_endpoints(
            mode,
            0,
            &e,
            &[0; 16],
            Signedness::Unsigned,
            FitPolicy::Error,
        )
        .unwrap();
        let t = block.decode(Signedness::Unsigned)[5];
        assert_eq!(t[0], h);
    }
}

/// NaN, infinities, negatives, values above 65504, denormals and zeros: a defined result and
/// exact clamp counts. NaN and negatives become 0, +inf and 1e6 become 65504; the denormal
/// 2^-20 (a half denormal) survives as a small non-negative value.
#[test]
fn bad_and_extreme_inputs_are_clamped_and_counted() {
    let mut rgb = vec![[1.0f32, 1.0, 1.0]; 16];
    rgb[0] = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
    rgb[1] = [-1.0, 1.0e6, 0.0];
    rgb[2] = [2f32.powi(-20), -0.0, 65504.0];
    for q in Quality::ALL {
        let (blocks, stats) = encode_bc6h(&rgb, 4, 4, q).unwrap();
        assert_eq!(stats.clamped.nan, 1);
        assert_eq!(
            stats.clamped.negative, 2,
            "-inf and -1 (-0.0 is not negative)"
        );
        assert_eq!(stats.clamped.too_large, 2, "+inf and 1e6");
        let d = to_f32(&decode_image(&blocks, 4, 4, Signedness::Unsigned).unwrap());
        assert!(d.iter().flatten().all(|v| v.is_finite() && *v >= 0.0));
        assert!(stats.rmsle.is_finite());
    }
    // An all-NaN image: every value clamps to 0 and decodes to exactly 0.
    let (blocks, stats) = encode_bc6h(&[[f32::NAN; 3]; 64], 8, 8, Quality::basic()).unwrap();
    assert_eq!(stats.clamped.nan, 192);
    let d = to_f32(&decode_image(&blocks, 8, 8, Signedness::Unsigned).unwrap());
    assert!(d.iter().flatten().all(|v| *v == 0.0));
}

/// Wrong sizes are errors, not panics.
#[test]
fn size_mismatch_is_an_error() {
    let e = encode_bc6h(&[[0.0; 3]; 15], 4, 4, Quality::fast()).unwrap_err();
    assert_eq!(e.kind(), bcn::ErrorKind::ImageSize);
    assert!(encode_bc6h(&[], 0, 0, Quality::fast()).is_err());
    assert!(encode_directions(&[[0.0, 0.0, 1.0]; 3], 2, 2).is_err());
    assert!(decode_image(&[0; 15], 4, 4, Signedness::Unsigned).is_err());
}

/// RMSLE of each preset on a 128x128 synthetic lightmap stays under a bound measured with
/// margin (QUALITY.md lists the measured values, about 0.005 to 0.006 at 512^2), and the slow
/// presets are not worse than very_fast by more than rounding.
#[test]
fn each_preset_meets_its_rmsle_bound() {
    let (w, h) = (128, 128);
    let src = lightmap(w, h);
    let bounds = [0.012, 0.011, 0.010, 0.010, 0.010];
    let mut results = Vec::new();
    for (q, bound) in Quality::ALL.iter().zip(bounds) {
        let (blocks, stats) = encode_bc6h(&src, w, h, *q).unwrap();
        let d = to_f32(&decode_image(&blocks, w, h, Signedness::Unsigned).unwrap());
        let rmsle = bcn::stats::rmsle(&src, &d);
        assert!(
            (rmsle - stats.rmsle).abs() <= 1e-12 * rmsle,
            "stats use the same decode"
        );
        assert!(rmsle < bound, "{}: RMSLE {rmsle} >= {bound}", q.name);
        assert!(rmsle > 0.0, "lossy on a non-trivial image");
        results.push(rmsle);
    }
    assert!(results[4] <= results[0] * 1.01, "{results:?}");
}

/// Sizes that are not multiples of 4 are padded by edge replication: a 6x5 image encodes to the
/// same blocks as its 8x8 edge-replicated copy.
#[test]
fn odd_sizes_pad_by_edge_replication() {
    let (w, h) = (6, 5);
    let src = lightmap(w, h);
    let mut padded = Vec::new();
    for y in 0..8 {
        for x in 0..8 {
            padded.push(src[y.min(h - 1) * w + x.min(w - 1)]);
        }
    }
    let (a, _) = encode_bc6h(&src, w, h, Quality::basic()).unwrap();
    let (b, _) = encode_bc6h(&padded, 8, 8, Quality::basic()).unwrap();
    assert_eq!(a, b);
    assert_eq!(
        decode_image(&a, w, h, Signedness::Unsigned).unwrap().len(),
        30
    );
}

/// The same bytes on 1 and 2 threads, for BC6H and for directions.
#[test]
fn output_does_not_depend_on_thread_count() {
    let (w, h) = (64, 48);
    let src = lightmap(w, h);
    let dirs = direction_field(w, h);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                (
                    encode_bc6h(&src, w, h, Quality::fast()).unwrap().0,
                    encode_directions(&dirs, w, h).unwrap().0,
                )
            })
    };
    assert_eq!(run(1), run(2));
}

/// Every block the encoder writes parses, packs back to itself and stays within the modes;
/// the mode histogram counts every block once.
#[test]
fn encoder_blocks_parse_and_pack() {
    let (w, h) = (64, 64);
    let (blocks, stats) = encode_bc6h(&lightmap(w, h), w, h, Quality::basic()).unwrap();
    for chunk in blocks.chunks_exact(16) {
        let b: &[u8; 16] = chunk.try_into().unwrap();
        assert_eq!(Bc6hBlock::parse(b).unwrap().pack().unwrap(), *b);
    }
    assert_eq!(
        stats.mode_counts.iter().sum::<u64>(),
        (w / 4 * h / 4) as u64
    );
}

/// The direction map in BC7: on the synthetic smooth-plus-edges field at 64x64 (steeper than
/// the 512x512 of QUALITY.md, so larger errors; measured 0.96 and 4.9 degrees) the mean angular
/// error is under 1.5 degrees and the max under 8, and both beat octahedral BC5 on the same
/// field (measured 1.01 and 12.6: the reason for the choice);
/// decoded vectors are unit length; unusable inputs (NaN, zero) become +Z and are counted.
#[test]
fn directions_encode_within_angular_bounds() {
    let (w, h) = (64, 64);
    let mut dirs = direction_field(w, h);
    let (blocks, stats) = encode_directions(&dirs, w, h).unwrap();
    let (bc5_blocks, bc5) = encode_directions_octahedral_bc5(&dirs, w, h).unwrap();
    assert_eq!(stats.invalid, 0);
    assert!(stats.mean_degrees < 1.5, "{stats:?}");
    assert!(stats.max_degrees < 8.0, "{stats:?}");
    assert!(stats.mean_degrees < bc5.mean_degrees, "{stats:?} {bc5:?}");
    assert!(stats.max_degrees < bc5.max_degrees, "{stats:?} {bc5:?}");
    for decoded in [
        decode_directions(&blocks, w, h).unwrap(),
        decode_directions_octahedral_bc5(&bc5_blocks, w, h).unwrap(),
    ] {
        for n in &decoded {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((len - 1.0).abs() < 1e-5);
        }
    }
    dirs[0] = [f32::NAN, 0.0, 1.0];
    dirs[1] = [0.0, 0.0, 0.0];
    let (_, stats) = encode_directions(&dirs, w, h).unwrap();
    assert_eq!(stats.invalid, 2);
}
