//! DDS reading: `formats::parse_dds` (the bounded DX10 reader), then a decode of the texels it
//! returns with the `bcn` decoders when the image is small.
//!
//! Property: no input panics; every failure is a `formats::Error`; parsed data has exactly the
//! length the header declares, and it decodes.
#![no_main]

#[path = "common/decode.rs"]
mod decode;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(info) = formats::parse_dds(data) else {
        return;
    };
    assert_eq!(
        formats::Texture::expected_len(info.format, info.dimension),
        Some(info.data.len() as u64)
    );
    decode::decode(info.format, info.dimension, info.data);
});
