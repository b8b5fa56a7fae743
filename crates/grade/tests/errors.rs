//! Bad input gets an error that names the file and the problem, never a panic (issue 19).

use grade::{ErrorKind, FitSettings, Pairs, Rgb8Image, Storage, extract, fit, read_png};

fn encode(
    width: u32,
    height: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Vec<u8> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(color);
    encoder.set_depth(depth);
    let mut writer = encoder.write_header().unwrap();
    writer.write_image_data(data).unwrap();
    writer.finish().unwrap();
    out
}

/// A source and target of different sizes are refused, naming both sizes.
#[test]
fn mismatched_sizes_are_an_error() {
    let a = Rgb8Image::from_fn(4, 3, |_, _| [1, 2, 3]);
    let b = Rgb8Image::from_fn(3, 4, |_, _| [1, 2, 3]);
    let err = Pairs::new().add_pair(&a, &b).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::SizeMismatch);
    assert!(
        err.message().contains("4x3") && err.message().contains("3x4"),
        "{err}"
    );
}

/// A strip that does not fit inside the image (too far right, or the image too small for the
/// size) is refused with the strip's and the image's sizes.
#[test]
fn strip_out_of_bounds_is_an_error() {
    let img = Rgb8Image::from_fn(300, 20, |_, _| [0, 0, 0]);
    assert!(extract(&img, 17, 0, 0).is_ok());
    for (n, x, y) in [
        (17, 12, 0),
        (17, 0, 4),
        (33, 0, 0),
        (17, u32::MAX, u32::MAX),
    ] {
        let err = extract(&img, n, x, y).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::StripOutOfBounds);
        assert!(err.message().contains("300x20"), "{err}");
    }
}

/// 16-bit PNGs and PNGs with translucent alpha are refused naming the file (and the first
/// translucent pixel); opaque RGBA, grey and grey+alpha are accepted as documented.
#[test]
fn png_inputs_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: Vec<u8>| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let p16 = write(
        "deep.png",
        encode(2, 1, png::ColorType::Rgb, png::BitDepth::Sixteen, &[0; 12]),
    );
    let err = read_png(&p16).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Unsupported);
    assert!(
        err.to_string().contains("deep.png") && err.message().contains("16-bit"),
        "{err}"
    );

    let translucent = [10, 20, 30, 255, 40, 50, 60, 128];
    let pa = write(
        "alpha.png",
        encode(
            2,
            1,
            png::ColorType::Rgba,
            png::BitDepth::Eight,
            &translucent,
        ),
    );
    let err = read_png(&pa).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Unsupported);
    assert!(
        err.to_string().contains("alpha.png") && err.message().contains("(1, 0) has alpha 128"),
        "{err}"
    );

    let opaque = [10, 20, 30, 255, 40, 50, 60, 255];
    let po = write(
        "opaque.png",
        encode(2, 1, png::ColorType::Rgba, png::BitDepth::Eight, &opaque),
    );
    assert_eq!(read_png(&po).unwrap().data(), &[10, 20, 30, 40, 50, 60]);

    let pg = write(
        "grey.png",
        encode(
            2,
            1,
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            &[7, 9],
        ),
    );
    assert_eq!(read_png(&pg).unwrap().data(), &[7, 7, 7, 9, 9, 9]);

    let pga = write(
        "greya.png",
        encode(
            1,
            1,
            png::ColorType::GrayscaleAlpha,
            png::BitDepth::Eight,
            &[7, 0],
        ),
    );
    assert_eq!(read_png(&pga).unwrap_err().kind(), ErrorKind::Unsupported);

    let pj = write("junk.png", b"not a png at all".to_vec());
    let err = read_png(&pj).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Decode);
    assert!(err.to_string().contains("junk.png"), "{err}");

    let truncated = encode(8, 8, png::ColorType::Rgb, png::BitDepth::Eight, &[5; 192]);
    let pt = write("cut.png", truncated[..truncated.len() / 2].to_vec());
    assert!(read_png(&pt).is_err());

    let missing = read_png(dir.path().join("missing.png")).unwrap_err();
    assert_eq!(missing.kind(), ErrorKind::Io);
    assert!(missing.to_string().contains("missing.png"));
}

/// Settings out of range and an empty fit are errors, not panics.
#[test]
fn bad_settings_are_errors() {
    let img = Rgb8Image::from_fn(8, 8, |x, y| [x as u8 * 30, y as u8 * 30, 0]);
    let mut pairs = Pairs::new();
    assert_eq!(
        fit(&pairs, &FitSettings::new(9, Storage::Rgba8))
            .unwrap_err()
            .kind(),
        ErrorKind::Solve
    );
    pairs.add_pair(&img, &img).unwrap();
    for size in [0, 1, 66, 1000] {
        let err = fit(&pairs, &FitSettings::new(size, Storage::Rgba8)).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::InvalidSetting, "{size}");
    }
    for s in [-1.0, f64::NAN, f64::INFINITY] {
        let mut settings = FitSettings::new(9, Storage::Rgba8);
        settings.smoothness = s;
        assert_eq!(
            fit(&pairs, &settings).unwrap_err().kind(),
            ErrorKind::InvalidSetting
        );
    }
    // A single colour is enough: smoothness and the identity pull decide the rest.
    let flat = Rgb8Image::from_fn(4, 4, |_, _| [100, 50, 20]);
    let mut pairs = Pairs::new();
    pairs.add_pair(&flat, &flat).unwrap();
    let fitted = fit(&pairs, &FitSettings::new(17, Storage::Rgba8)).unwrap();
    assert_eq!(fitted.lut.apply_srgb8([100, 50, 20]), [100, 50, 20]);
}
