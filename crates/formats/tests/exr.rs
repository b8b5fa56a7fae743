//! EXR round trips, determinism, channel mapping by name and the reference sky files.

use formats::{
    Channels, ErrorKind, ExrCompression, ExrOptions, ExrPixel, Image, ReadLimits, exr_from_bytes,
    exr_to_bytes, read_exr, read_sky_rgb, write_exr,
};
use proptest::prelude::*;

/// The 27 channel names of the bake's `sh.exr`: `c0.R c0.G c0.B ... c8.B`.
fn sh_channels() -> Vec<String> {
    (0..9)
        .flat_map(|k| ["R", "G", "B"].map(|c| format!("c{k}.{c}")))
        .collect()
}

/// A deterministic image whose every sample differs: a hash of (x, y, c) mapped into
/// [-100, 100), with a few exact specials (0, -0, tiny and huge values) mixed in.
fn test_image(width: usize, height: usize, names: &[&str]) -> Image {
    let n = names.len();
    let data = (0..width * height * n)
        .map(|i| {
            let h = (i as u64 + 1)
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .rotate_left(17);
            match i % 11 {
                3 => 0.0,
                5 => -0.0,
                7 => 1.0e-30,
                9 => 3.0e9,
                _ => (h >> 40) as f32 / (1u64 << 24) as f32 * 200.0 - 100.0,
            }
        })
        .collect();
    Image::from_data(width, height, names, data).unwrap()
}

fn names(list: &[String]) -> Vec<&str> {
    list.iter().map(String::as_str).collect()
}

const SIZES: [(usize, usize); 3] = [(1, 1), (3, 5), (17, 9)];

/// f32 files are lossless: every sample (including -0 and 3e9) comes back bit for bit, for 1, 4
/// and 27 channels, odd sizes and every compression.
#[test]
fn f32_round_trip_is_exact() {
    let sh = sh_channels();
    for channel_set in [vec!["Y"], vec!["R", "G", "B", "A"], names(&sh)] {
        for (w, h) in SIZES {
            for compression in ExrCompression::ALL {
                let image = test_image(w, h, &channel_set);
                let options = ExrOptions::f32().with_compression(compression);
                let bytes = exr_to_bytes(&image, &options).unwrap();
                let back = exr_from_bytes(
                    &bytes,
                    Channels::Named(&channel_set),
                    &ReadLimits::default(),
                )
                .unwrap();
                assert_eq!((back.width, back.height), (w, h));
                assert_eq!(back.channels, image.channels);
                let same = back
                    .data
                    .iter()
                    .zip(&image.data)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(
                    same,
                    "{w}x{h} {} channels {compression:?}",
                    channel_set.len()
                );
            }
        }
    }
}

/// f16 files keep each finite sample within half precision: round to nearest gives a relative
/// error of at most 2^-11 for normal halves (|v| >= 2^-14) and an absolute error of at most
/// 2^-25 (half the subnormal step) below; 3e9 overflows half's 65504 and becomes +inf.
#[test]
fn f16_round_trip_is_within_half_precision() {
    let sh = sh_channels();
    for channel_set in [vec!["Y"], vec!["R", "G", "B", "A"], names(&sh)] {
        for (w, h) in SIZES {
            for compression in ExrCompression::ALL {
                let image = test_image(w, h, &channel_set);
                let options = ExrOptions::f16().with_compression(compression);
                let bytes = exr_to_bytes(&image, &options).unwrap();
                let back = exr_from_bytes(&bytes, Channels::All, &ReadLimits::default()).unwrap();
                // Channels::All returns the file's order: sorted by name.
                let mut sorted = image.channels.clone();
                sorted.sort();
                assert_eq!(back.channels, sorted);
                for (c, name) in image.channels.iter().enumerate() {
                    let bc = back.channel_index(name).unwrap();
                    for p in 0..w * h {
                        let v = image.data[p * channel_set.len() + c];
                        let r = back.data[p * channel_set.len() + bc];
                        if v.abs() > 65504.0 {
                            assert_eq!(r, f32::INFINITY.copysign(v));
                        } else if v.abs() >= 2f32.powi(-14) {
                            assert!(((r - v) / v).abs() <= 2f32.powi(-11), "{v} -> {r}");
                        } else {
                            assert!((r - v).abs() <= 2f32.powi(-25), "{v} -> {r}");
                        }
                    }
                }
            }
        }
    }
}

/// EXR stores channels sorted by name, so a file of channels listed G, A, R must still give
/// each requested name its own samples, in the order requested.
#[test]
fn channels_are_mapped_by_name_not_position() {
    // Pixel p has G = p, A = 100 + p, R = 200 + p.
    let data: Vec<f32> = (0..6)
        .flat_map(|p| [p as f32, 100.0 + p as f32, 200.0 + p as f32])
        .collect();
    let image = Image::from_data(3, 2, &["G", "A", "R"], data).unwrap();
    let bytes = exr_to_bytes(&image, &ExrOptions::default()).unwrap();
    let back = exr_from_bytes(
        &bytes,
        Channels::Named(&["R", "G", "A"]),
        &ReadLimits::default(),
    )
    .unwrap();
    assert_eq!(back.channels, ["R", "G", "A"]);
    for p in 0..6 {
        let expected = [200.0 + p as f32, p as f32, 100.0 + p as f32];
        assert_eq!(&back.data[p * 3..p * 3 + 3], &expected);
    }
    // Row 0 of the image is the file's first row: pixel (0, 1) is sample 3.
    assert_eq!(back.pixel(0, 1).unwrap(), &[203.0, 3.0, 103.0]);
    // A subset in another order.
    let sub = exr_from_bytes(&bytes, Channels::Named(&["A"]), &ReadLimits::default()).unwrap();
    assert_eq!(
        sub.data,
        (0..6).map(|p| 100.0 + p as f32).collect::<Vec<_>>()
    );
}

/// Asking for a channel the file lacks names the channel, the file and what it has.
#[test]
fn missing_channel_error_names_file_and_channel() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sh.exr");
    let image = test_image(2, 2, &["c0.R", "c0.G"]);
    write_exr(&path, &image, &ExrOptions::default()).unwrap();
    let err = read_exr(
        &path,
        Channels::Named(&["c0.R", "c4.G"]),
        &ReadLimits::default(),
    )
    .unwrap_err();
    assert_eq!(err.kind(), ErrorKind::MissingChannel);
    let text = err.to_string();
    assert!(
        text.contains("sh.exr") && text.contains("'c4.G'") && text.contains("c0.G"),
        "{text}"
    );
}

/// The same image gives the same bytes on repeated encodes, and listing the channels in another
/// order (with the samples permuted to match) describes the same file, so gives the same bytes.
/// (Thread-count independence is tested in `exr_io`'s unit tests.)
#[test]
fn bytes_are_deterministic() {
    let sh = sh_channels();
    let image = test_image(64, 48, &names(&sh));
    for compression in ExrCompression::ALL {
        for pixel in [ExrPixel::F32, ExrPixel::F16] {
            let options = ExrOptions { pixel, compression };
            let a = exr_to_bytes(&image, &options).unwrap();
            let b = exr_to_bytes(&image.clone(), &options).unwrap();
            assert_eq!(a, b, "{options:?}");
        }
    }
    // Listing the channels in another order describes the same file: same bytes.
    let mut reversed = image.clone();
    reversed.channels.reverse();
    let n = sh.len();
    for texel in reversed.data.chunks_exact_mut(n) {
        texel.reverse();
    }
    assert_eq!(
        exr_to_bytes(&image, &ExrOptions::default()).unwrap(),
        exr_to_bytes(&reversed, &ExrOptions::default()).unwrap()
    );
}

/// The Poly Haven skies (ZIP and DWAB) read as 512x256 RGB, all finite and non-negative after
/// clamping, and not all black.
#[test]
fn reference_skies_read_as_finite_rgb() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/hdri");
    for name in [
        "apartment.zip.exr",
        "sky.zip.exr",
        "sunset.zip.exr",
        "warehouse.zip.exr",
        "sky.dwab.exr",
    ] {
        let image = read_sky_rgb(dir.join(name), &ReadLimits::default()).unwrap();
        assert_eq!((image.width, image.height), (512, 256), "{name}");
        assert_eq!(image.channels, ["R", "G", "B"]);
        assert!(
            image.data.iter().all(|v| v.is_finite() && *v >= 0.0),
            "{name}"
        );
        let mean = image.data.iter().map(|&v| f64::from(v)).sum::<f64>() / image.data.len() as f64;
        assert!(mean > 0.0, "{name} is black");
    }
    // The raw DWAB decode really does ring negative near the sun (README), so clamping matters.
    let raw = read_exr(
        dir.join("sky.dwab.exr"),
        Channels::Named(&["R"]),
        &ReadLimits::default(),
    )
    .unwrap();
    assert!(raw.data.iter().any(|&v| v < 0.0));
}

/// A write replaces the destination in one step and leaves no temporary file behind.
#[test]
fn writes_are_atomic_and_clean() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ambient.exr");
    let first = test_image(4, 4, &["R", "G", "B", "A"]);
    write_exr(&path, &first, &ExrOptions::f16()).unwrap();
    let second = test_image(5, 3, &["R", "G", "B", "A"]);
    write_exr(&path, &second, &ExrOptions::f32()).unwrap();
    let back = read_exr(
        &path,
        Channels::Named(&["R", "G", "B", "A"]),
        &ReadLimits::default(),
    )
    .unwrap();
    assert_eq!(back, second);
    let entries: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(entries.len(), 1, "only ambient.exr remains");
    // A missing folder is an Io error naming the path, not a panic.
    let err = write_exr(
        dir.path().join("no/such/dir/x.exr"),
        &first,
        &ExrOptions::f16(),
    )
    .unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Io);
    assert!(err.to_string().contains("x.exr"));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// Any image of finite f32 samples with 1 to 6 channels survives an f32 ZIP round trip bit
    /// for bit.
    #[test]
    fn any_f32_image_round_trips(
        width in 1usize..9, height in 1usize..9, n in 1usize..7, seed in any::<u64>()
    ) {
        let names: Vec<String> = (0..n).map(|c| format!("ch{c}")).collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let data = (0..width * height * n)
            .map(|i| f32::from_bits(((seed ^ i as u64).wrapping_mul(0x2545_F491_4F6C_DD1D) >> 32) as u32))
            .map(|v| if v.is_finite() { v } else { 1.0 })
            .collect();
        let image = Image::from_data(width, height, &names, data).unwrap();
        let bytes = exr_to_bytes(&image, &ExrOptions::f32()).unwrap();
        let back = exr_from_bytes(&bytes, Channels::Named(&names), &ReadLimits::default()).unwrap();
        prop_assert!(back.data.iter().zip(&image.data).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
