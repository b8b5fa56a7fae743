//! EXR reading as the sky loader does it (`formats::exr_from_bytes` with the default
//! `ReadLimits`, channels R, G, B, then the sky's clamp), and with every channel.
//!
//! Property: no input panics; every failure is a `formats::Error`; a decoded image holds
//! exactly width x height x channels samples.
#![no_main]

use formats::{Channels, ReadLimits, exr_from_bytes};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let limits = ReadLimits::default();
    for channels in [Channels::Named(&["R", "G", "B"]), Channels::All] {
        if let Ok(image) = exr_from_bytes(data, channels, &limits) {
            assert_eq!(
                image.data.len(),
                image.width * image.height * image.channel_count()
            );
            image.validate().expect("a decoded image is valid");
        }
    }
});
