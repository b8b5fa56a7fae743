//! Crafted bad files (truncated, wrong magic, huge declared sizes) give errors, never panics or
//! giant allocations.

use formats::{
    Channels, Dimension, ErrorKind, ExrOptions, Image, ReadLimits, Texture, TextureFormat,
    dds_to_bytes, exr_from_bytes, exr_to_bytes, ktx2_to_bytes, parse_dds, parse_ktx2,
};
use proptest::prelude::*;

fn small_exr() -> Vec<u8> {
    let data = (0..4 * 3 * 4).map(|i| i as f32).collect();
    let image = Image::from_data(4, 3, &["R", "G", "B", "A"], data).unwrap();
    exr_to_bytes(&image, &ExrOptions::f16()).unwrap()
}

/// Offset of the 16 bytes of the `dataWindow` box (xMin, yMin, xMax, yMax as i32).
fn data_window_offset(bytes: &[u8]) -> usize {
    let key = b"dataWindow\0box2i\0";
    let at = bytes.windows(key.len()).position(|w| w == key).unwrap();
    at + key.len() + 4 // skip the attribute's byte count
}

#[test]
fn exr_with_wrong_magic_is_bad_magic() {
    let mut bytes = small_exr();
    bytes[0] = b'P';
    let err = exr_from_bytes(&bytes, Channels::All, &ReadLimits::default()).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::BadMagic);
    let err = exr_from_bytes(b"abc", Channels::All, &ReadLimits::default()).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Truncated);
}

/// Cutting the file anywhere (inside the header, the offset table or the pixel chunks) is an
/// error, not a panic.
#[test]
fn truncated_exr_is_an_error_at_every_length() {
    let bytes = small_exr();
    for len in 0..bytes.len() {
        let result = exr_from_bytes(&bytes[..len], Channels::All, &ReadLimits::default());
        assert!(
            result.is_err(),
            "a file cut to {len} of {} bytes was accepted",
            bytes.len()
        );
    }
}

/// A header declaring 2^30 x 2^30 pixels is refused from the header alone (TooLarge) instead
/// of allocating 2^60 samples.
#[test]
fn exr_declaring_huge_size_is_too_large() {
    let mut bytes = small_exr();
    let at = data_window_offset(&bytes);
    bytes[at + 8..at + 12].copy_from_slice(&((1i32 << 30) - 1).to_le_bytes());
    bytes[at + 12..at + 16].copy_from_slice(&((1i32 << 30) - 1).to_le_bytes());
    let err = exr_from_bytes(&bytes, Channels::All, &ReadLimits::default()).unwrap_err();
    assert!(
        matches!(err.kind(), ErrorKind::TooLarge | ErrorKind::Malformed),
        "{err}"
    );
    // Within exr's own sanity bounds but over ours: 30000 x 30000 (9e8 pixels > 2^26).
    let mut bytes = small_exr();
    bytes[at + 8..at + 12].copy_from_slice(&29_999i32.to_le_bytes());
    bytes[at + 12..at + 16].copy_from_slice(&29_999i32.to_le_bytes());
    let err = exr_from_bytes(&bytes, Channels::All, &ReadLimits::default()).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::TooLarge, "{err}");
    // The caller's limits apply: a genuine 4x3 file over a 10-pixel limit is refused.
    let limits = ReadLimits {
        max_pixels: 10,
        max_samples: 1000,
    };
    let err = exr_from_bytes(&small_exr(), Channels::All, &limits).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::TooLarge);
}

/// An attribute whose byte count claims 2 GiB (the dataWindow's size field set to i32::MAX)
/// is an error; exr's reader grows buffers only as bytes actually arrive.
#[test]
fn exr_attribute_with_huge_byte_count_is_an_error() {
    let mut bytes = small_exr();
    let at = data_window_offset(&bytes);
    bytes[at - 4..at].copy_from_slice(&i32::MAX.to_le_bytes());
    assert!(exr_from_bytes(&bytes, Channels::All, &ReadLimits::default()).is_err());
}

fn bc6h_dds() -> Vec<u8> {
    let data = vec![0x55u8; 2 * 2 * 16];
    let texture = Texture {
        format: TextureFormat::Bc6hUf16,
        dimension: Dimension::D2 {
            width: 8,
            height: 8,
        },
        data: &data,
    };
    dds_to_bytes(&texture).unwrap()
}

#[test]
fn dds_bad_magic_truncation_and_huge_sizes_are_errors() {
    let bytes = bc6h_dds();
    assert_eq!(
        parse_dds(b"PNG\x89 and more").unwrap_err().kind(),
        ErrorKind::BadMagic
    );
    for len in 0..bytes.len() {
        assert!(parse_dds(&bytes[..len]).is_err(), "cut to {len}");
    }
    // Height and width fields set to 2^31: the data would be 2^60 bytes; the parser borrows, so
    // it only compares lengths and answers Truncated.
    let mut huge = bytes.clone();
    huge[12..16].copy_from_slice(&(1u32 << 31).to_le_bytes());
    huge[16..20].copy_from_slice(&(1u32 << 31).to_le_bytes());
    assert_eq!(parse_dds(&huge).unwrap_err().kind(), ErrorKind::Truncated);
    // A DXGI format we do not write is refused by name.
    let mut unknown = bytes.clone();
    unknown[128..132].copy_from_slice(&71u32.to_le_bytes()); // BC1: not a format we write
    assert_eq!(
        parse_dds(&unknown).unwrap_err().kind(),
        ErrorKind::Unsupported
    );
}

fn bc7_ktx2() -> Vec<u8> {
    let data = vec![0xAAu8; 16];
    let texture = Texture {
        format: TextureFormat::Bc7Unorm,
        dimension: Dimension::D2 {
            width: 4,
            height: 4,
        },
        data: &data,
    };
    ktx2_to_bytes(&texture).unwrap()
}

#[test]
fn ktx2_bad_magic_truncation_and_huge_sizes_are_errors() {
    let bytes = bc7_ktx2();
    let mut wrong = bytes.clone();
    wrong[1] = b'Q';
    assert_eq!(parse_ktx2(&wrong).unwrap_err().kind(), ErrorKind::BadMagic);
    for len in 0..bytes.len() {
        assert!(parse_ktx2(&bytes[..len]).is_err(), "cut to {len}");
    }
    // Level 0 declared 2^62 bytes long: past the end of the file.
    let mut huge = bytes.clone();
    huge[88..96].copy_from_slice(&(1u64 << 62).to_le_bytes());
    assert_eq!(parse_ktx2(&huge).unwrap_err().kind(), ErrorKind::Truncated);
    // Level offset near u64::MAX: offset + length overflows, still an error.
    let mut overflow = bytes.clone();
    overflow[80..88].copy_from_slice(&u64::MAX.to_le_bytes());
    assert_eq!(
        parse_ktx2(&overflow).unwrap_err().kind(),
        ErrorKind::Truncated
    );
    // Huge pixel sizes with the original 16-byte level: the sizes disagree, Malformed.
    let mut big = bytes.clone();
    big[20..24].copy_from_slice(&u32::MAX.to_le_bytes());
    assert_eq!(parse_ktx2(&big).unwrap_err().kind(), ErrorKind::Malformed);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Flipping any byte of a valid file to any value never panics any of the readers (they
    /// return Ok or Err).
    #[test]
    fn corrupted_files_never_panic(index in any::<prop::sample::Index>(), value in any::<u8>()) {
        let limits = ReadLimits::default();
        for (which, mut bytes) in [small_exr(), bc6h_dds(), bc7_ktx2()].into_iter().enumerate() {
            let i = index.index(bytes.len());
            bytes[i] = value;
            match which {
                0 => { let _ = exr_from_bytes(&bytes, Channels::All, &limits); }
                1 => { let _ = parse_dds(&bytes); }
                _ => { let _ = parse_ktx2(&bytes); }
            }
        }
    }
}
