//! The daemon's `Range` and `If-None-Match` parsing (`daemon::fuzzing`, thin wrappers over
//! `http::parse_range` and `http::etag_matches`).
//!
//! Input: 8 bytes of blob length (little-endian; the top byte is cleared half the time so that
//! small lengths are common), then header text: the first line is the `Range` value, the rest
//! are `If-None-Match` values.
//!
//! Properties: nothing panics; a single range `a..=b` has `a <= b < len`; a `bytes=-n` suffix
//! of a non-empty blob ends at `len - 1`; `*`, the ETag itself and its weak form `W/` + ETag
//! always match.
#![no_main]

use daemon::fuzzing::{etag_matches, parse_range};
use libfuzzer_sys::fuzz_target;

const ETAG: &str = "\"6f1ed002ab5595859014ebf0951522d9\"";

fuzz_target!(|data: &[u8]| {
    let Some((len, text)) = data.split_first_chunk::<8>() else {
        return;
    };
    let mut len = u64::from_le_bytes(*len);
    if len & 1 == 0 {
        len &= 0xffff;
    }
    let mut lines = text.split(|&b| b == b'\n');
    let range = lines.next().unwrap_or_default();
    if let Ok(range) = std::str::from_utf8(range) {
        match parse_range(range, len) {
            Some(Some((a, b))) => {
                assert!(a <= b && b < len, "{range:?} len {len}: {a}..={b}");
                if range.trim().starts_with("bytes=-") {
                    assert_eq!(b, len - 1, "{range:?}: a suffix ends at the last byte");
                }
            }
            Some(None) | None => {}
        }
    }
    let values: Vec<&[u8]> = lines.collect();
    let _ = etag_matches(&values, ETAG);
    let weak = format!("W/{ETAG}");
    for always in ["*", ETAG, weak.as_str()] {
        let mut with: Vec<&[u8]> = values.clone();
        with.push(always.as_bytes());
        assert!(etag_matches(&with, ETAG), "{always} must match");
    }
});
