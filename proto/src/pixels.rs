//! `kiln.pixels/1`: a published layer's texels in the form a browser decodes for free, served by
//! `GET /v1/pixels/{blake3}` (the dashboard's HDR viewer reads it).
//!
//! # Layout (little-endian)
//!
//! ```text
//! offset  size          field
//!      0  8             magic  b"KILNPIX1"
//!      8  4  u32        width  (texels per row, >= 1)
//!     12  4  u32        height (rows, >= 1; row 0 is v = 0, as in the page's EXR)
//!     16  4  u32        channels C (1 ..= 64)
//!     20  4  u32        data offset D (a multiple of 8)
//!     24  ...           the C channel names, UTF-8, each followed by one NUL byte,
//!                       then NUL padding up to D
//!      D  W * H * C * 2 IEEE 754 binary16 samples, channels interleaved, row-major
//! ```
//!
//! Worked example: a 2x1 image with channels `Y` gives the 24-byte head, `Y\0` and six bytes of
//! padding (D = 32), then four bytes of samples: 36 bytes in all.
//!
//! # Why this representation?
//!
//! A browser has no EXR decoder, and PNG or 8-bit canvases would clip the HDR values the viewer
//! exists to show. Half floats are what the GPU samples from BC6H anyway, keep 11 bits of
//! mantissa (far more than an 8-bit display needs after any exposure), and cost 2 bytes a
//! channel: a `Uint16Array` view over the body at offset D (8-aligned, so the view is legal) plus
//! a 65,536-entry lookup table decode a 1024-squared RGBA page in a few milliseconds, with no
//! library and no copy. The response is named by the source layer's digest and never changes, so
//! it is served with the CAS's immutable cache headers.

/// The magic bytes at offset 0.
pub const MAGIC: [u8; 8] = *b"KILNPIX1";

/// The wire name of this format (the `X-Kiln-Pixels` response header).
pub const FORMAT: &str = "kiln.pixels/1";

/// Size of the fixed head before the channel names.
pub const HEAD: usize = 24;

/// Most channels an image may have (`sh` has 27).
pub const MAX_CHANNELS: usize = 64;

/// Why an image cannot be encoded or a buffer decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PixelsError(pub String);

impl std::fmt::Display for PixelsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PixelsError {}

/// Encodes a `width` x `height` image whose channels are `channels` from `halves` (binary16
/// bit patterns, `width * height * channels.len()` of them, interleaved).
pub fn encode(
    width: u32,
    height: u32,
    channels: &[&str],
    halves: &[u16],
) -> Result<Vec<u8>, PixelsError> {
    let bad = |m: String| Err(PixelsError(m));
    if width == 0 || height == 0 {
        return bad(format!("a {width}x{height} image has no texels"));
    }
    if channels.is_empty() || channels.len() > MAX_CHANNELS {
        return bad(format!(
            "{} channels (1 to {MAX_CHANNELS} allowed)",
            channels.len()
        ));
    }
    if channels.iter().any(|c| c.is_empty() || c.contains('\0')) {
        return bad("a channel name is empty or holds a NUL byte".into());
    }
    let expected = (width as u64) * (height as u64) * channels.len() as u64;
    if halves.len() as u64 != expected {
        return bad(format!(
            "{} samples for {width}x{height}x{} (expected {expected})",
            halves.len(),
            channels.len()
        ));
    }
    let names: usize = channels.iter().map(|c| c.len() + 1).sum();
    let offset = (HEAD + names).next_multiple_of(8);
    let offset32 = u32::try_from(offset).map_err(|_| PixelsError("names too long".into()))?;
    let mut out = Vec::with_capacity(offset + halves.len() * 2);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&width.to_le_bytes());
    out.extend_from_slice(&height.to_le_bytes());
    out.extend_from_slice(&(channels.len() as u32).to_le_bytes());
    out.extend_from_slice(&offset32.to_le_bytes());
    for c in channels {
        out.extend_from_slice(c.as_bytes());
        out.push(0);
    }
    out.resize(offset, 0);
    for h in halves {
        out.extend_from_slice(&h.to_le_bytes());
    }
    Ok(out)
}

/// A decoded `kiln.pixels/1` buffer (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pixels {
    /// Texels per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Channel names, in sample order.
    pub channels: Vec<String>,
    /// Binary16 bit patterns, interleaved.
    pub halves: Vec<u16>,
}

/// Decodes a `kiln.pixels/1` buffer, checking every size against the bytes there.
pub fn decode(bytes: &[u8]) -> Result<Pixels, PixelsError> {
    let bad = |m: &str| Err(PixelsError(format!("kiln.pixels/1: {m}")));
    if bytes.len() < HEAD || bytes[..8] != MAGIC {
        return bad("no KILNPIX1 head");
    }
    let word =
        |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let (width, height, count, offset) = (word(8), word(12), word(16) as usize, word(20) as usize);
    if width == 0 || height == 0 || count == 0 || count > MAX_CHANNELS {
        return bad("bad width, height or channel count");
    }
    if offset % 8 != 0 || offset < HEAD || offset > bytes.len() {
        return bad("bad data offset");
    }
    let names: Vec<String> = bytes[HEAD..offset]
        .split(|&b| b == 0)
        .take(count)
        .map(|n| String::from_utf8_lossy(n).into_owned())
        .collect();
    if names.len() != count || names.iter().any(String::is_empty) {
        return bad("channel names do not match the count");
    }
    let samples = (width as u64) * (height as u64) * count as u64;
    if (bytes.len() - offset) as u64 != samples * 2 {
        return bad("the body is not width * height * channels halves");
    }
    let halves = bytes[offset..]
        .chunks_exact(2)
        .map(|p| u16::from_le_bytes([p[0], p[1]]))
        .collect();
    Ok(Pixels {
        width,
        height,
        channels: names,
        halves,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The module doc's worked example, byte for byte, and its round trip.
    #[test]
    fn worked_example_is_36_bytes_and_round_trips() {
        let bytes = encode(2, 1, &["Y"], &[0x3c00, 0x4000]).unwrap();
        assert_eq!(bytes.len(), 36);
        assert_eq!(&bytes[..8], b"KILNPIX1");
        assert_eq!(u32::from_le_bytes(bytes[20..24].try_into().unwrap()), 32);
        assert_eq!(&bytes[24..26], b"Y\0");
        assert_eq!(&bytes[32..], &[0x00, 0x3c, 0x00, 0x40]);
        let back = decode(&bytes).unwrap();
        assert_eq!(back.channels, vec!["Y".to_string()]);
        assert_eq!(back.halves, vec![0x3c00, 0x4000]);
    }

    /// Wrong sizes are errors on both sides, never a panic or a short read.
    #[test]
    fn sizes_are_checked() {
        assert!(encode(0, 1, &["Y"], &[]).is_err());
        assert!(encode(1, 1, &["R", "G"], &[0]).is_err());
        assert!(encode(1, 1, &[""], &[0]).is_err());
        let good = encode(3, 2, &["R", "G", "B", "A"], &[0; 24]).unwrap();
        for cut in 0..good.len() {
            assert!(decode(&good[..cut]).is_err(), "{cut}");
        }
        let mut lie = good.clone();
        lie[8] = 200;
        assert!(decode(&lie).is_err());
        assert_eq!(decode(&good).unwrap().channels.len(), 4);
    }
}
