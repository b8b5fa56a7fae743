//! One BC6H block (16 bytes): `Bc6hBlock::parse`, `validate`, `pack`, `decode`, re-quantizing
//! the parsed endpoints with `from_endpoints`, against the independent decoder `bcdec_rs`.
//!
//! Properties, for any 16 bytes and both signednesses:
//! - `decode_block(b)` equals bcdec's decode (reserved modes: all zero in both);
//! - a block that parses validates, and `pack(parse(b)) == b`, so
//!   `decode(pack(parse(b))) == decode(b)`;
//! - `from_endpoints(parse(b).endpoints())` with `FitPolicy::Error` packs to `b` again;
//! - `from_endpoints` with `FitPolicy::Nearest` never panics on arbitrary endpoints (the rest
//!   of the input, read as i32s) and yields a block that validates.
#![no_main]

use bcn::bc6h::{Bc6hBlock, FitPolicy, Mode, Signedness, decode_block};
use libfuzzer_sys::fuzz_target;

const SIGNS: [Signedness; 2] = [Signedness::Unsigned, Signedness::Signed];

fn bcdec(b: &[u8; 16], s: Signedness) -> [[u16; 3]; 16] {
    let mut out = [0u16; 48];
    bcdec_rs::bc6h_half(b, &mut out, 12, s == Signedness::Signed);
    std::array::from_fn(|t| [out[t * 3], out[t * 3 + 1], out[t * 3 + 2]])
}

fuzz_target!(|data: &[u8]| {
    let Some((block, rest)) = data.split_first_chunk::<16>() else {
        return;
    };
    for s in SIGNS {
        assert_eq!(
            decode_block(block, s),
            bcdec(block, s),
            "{block:02x?} {s:?}"
        );
    }
    if let Ok(parsed) = Bc6hBlock::parse(block) {
        parsed.validate().expect("a parsed block is valid");
        let packed = parsed.pack().expect("a parsed block packs");
        assert_eq!(&packed, block, "pack(parse(b)) == b");
        for s in SIGNS {
            assert_eq!(decode_block(&packed, s), decode_block(block, s));
            let again = Bc6hBlock::from_endpoints(
                parsed.mode,
                parsed.partition,
                &parsed.endpoints(s),
                &parsed.indices,
                s,
                FitPolicy::Error,
            )
            .expect("a block's own endpoints fit its mode");
            assert_eq!(again.pack().expect("packs"), *block, "from_endpoints {s:?}");
        }
    }
    // Arbitrary endpoints: 12 i32s after the block, then a mode, a partition and indices.
    let Some((ends, tail)) = rest.split_first_chunk::<48>() else {
        return;
    };
    let Some((&[m, partition], tail)) = tail.split_first_chunk::<2>() else {
        return;
    };
    let Some(indices) = tail.first_chunk::<16>() else {
        return;
    };
    let word = |i: usize| i32::from_le_bytes(ends[i * 4..i * 4 + 4].try_into().expect("4 bytes"));
    let endpoints = std::array::from_fn(|r| {
        std::array::from_fn(|e| std::array::from_fn(|c| word(r * 6 + e * 3 + c)))
    });
    let mode = Mode::ALL[usize::from(m) % Mode::ALL.len()];
    for s in SIGNS {
        if let Ok(b) =
            Bc6hBlock::from_endpoints(mode, partition, &endpoints, indices, s, FitPolicy::Nearest)
        {
            b.validate().expect("from_endpoints builds valid blocks");
            let bytes = b.pack().expect("packs");
            assert_eq!(Bc6hBlock::parse(&bytes).expect("parses"), b);
        }
    }
});
