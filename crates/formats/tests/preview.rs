//! PNG previews: the tone curve and sRGB encoding checked against hand values, and the PNG
//! decoded back with the `png` crate.

use formats::{
    ErrorKind, Image, PreviewSettings, Tonemap, png_preview_to_bytes, preview::linear_to_srgb,
    preview::preview_value,
};

/// Reference points: Reinhard(1) = 0.5; sRGB(0.5) = 1.055 * 0.5^(1/2.4) - 0.055 = 0.735357,
/// so 255 * 0.735357 = 187.52 -> 188. ACES fit at 0 is 0 and saturates to 1 (255) for large x.
/// Clamp maps 0.18 (mid grey) to sRGB 0.46135 -> 118. Exposure +1 doubles: 0.5 at +1 stop is
/// Reinhard(1) again.
#[test]
fn tone_curve_and_srgb_match_hand_values() {
    assert!((linear_to_srgb(0.5) - 0.735_357).abs() < 1e-5);
    assert!(
        (linear_to_srgb(0.002) - 0.025_84).abs() < 1e-6,
        "linear segment 12.92 t"
    );
    let reinhard = PreviewSettings {
        exposure: 0.0,
        tonemap: Tonemap::Reinhard,
    };
    assert_eq!(preview_value(1.0, &reinhard), 188);
    assert_eq!(
        preview_value(
            0.5,
            &PreviewSettings {
                exposure: 1.0,
                ..reinhard
            }
        ),
        188
    );
    let aces = PreviewSettings {
        exposure: 0.0,
        tonemap: Tonemap::AcesFit,
    };
    assert_eq!(preview_value(0.0, &aces), 0);
    assert_eq!(preview_value(1.0e6, &aces), 255);
    let clamp = PreviewSettings {
        exposure: 0.0,
        tonemap: Tonemap::Clamp,
    };
    assert_eq!(preview_value(0.18, &clamp), 118);
    // Negative, NaN and infinite input stay in range.
    assert_eq!(preview_value(-3.0, &aces), 0);
    assert_eq!(preview_value(f32::NAN, &aces), 0);
    assert_eq!(preview_value(f32::INFINITY, &reinhard), 255);
}

/// Every curve is monotone non-decreasing on [0, 100] (a brighter texel never previews darker).
#[test]
fn tone_curves_are_monotone() {
    for tonemap in [Tonemap::Reinhard, Tonemap::AcesFit, Tonemap::Clamp] {
        let settings = PreviewSettings {
            exposure: 0.0,
            tonemap,
        };
        let values: Vec<u8> = (0..10_000)
            .map(|i| preview_value(i as f32 / 100.0, &settings))
            .collect();
        assert!(values.windows(2).all(|w| w[0] <= w[1]), "{tonemap:?}");
    }
}

/// The PNG decodes to the right size and colour type, with row 0 on top and per-pixel values
/// equal to `preview_value`; a one-channel preview is greyscale.
#[test]
fn png_decodes_with_expected_pixels() {
    // 2x2: top row red then green, bottom row blue then white (linear 1.0).
    let data = vec![
        1.0, 0.0, 0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, 1.0, 1.0, 1.0, 1.0,
    ];
    let image = Image::from_data(2, 2, &["R", "G", "B"], data).unwrap();
    let settings = PreviewSettings::default();
    let bytes = png_preview_to_bytes(&image, &["R", "G", "B"], &settings).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(
        (info.width, info.height, info.color_type),
        (2, 2, png::ColorType::Rgb)
    );
    let one = preview_value(1.0, &settings);
    assert_eq!(
        &buf[..12],
        &[one, 0, 0, 0, one, 0, 0, 0, one, one, one, one]
    );

    let grey = png_preview_to_bytes(&image, &["G"], &settings).unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(grey))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Grayscale);
    assert_eq!(&buf[..4], &[0, one, 0, one]);

    let err = png_preview_to_bytes(&image, &["R", "X", "B"], &settings).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::MissingChannel);
    assert!(err.to_string().contains("'X'"));
}

/// Image::validate catches inconsistent sizes and names.
#[test]
fn image_validate_rejects_inconsistent_images() {
    assert_eq!(
        Image::from_data(2, 2, &["R"], vec![0.0; 3])
            .unwrap_err()
            .kind(),
        ErrorKind::InvalidInput
    );
    assert!(Image::from_data(0, 2, &["R"], vec![]).is_err());
    assert!(Image::from_data(1, 1, &["R", "R"], vec![0.0; 2]).is_err());
    assert!(Image::from_data(1, 1, &[""], vec![0.0]).is_err());
    assert!(Image::zeros(usize::MAX, 2, &["R"]).is_err());
    let ok = Image::zeros(3, 2, &["R", "G"]).unwrap();
    assert_eq!(ok.data.len(), 12);
    assert_eq!(ok.plane(1).len(), 6);
}
