//! Our BC6H and BC5 decoders against the independent decoder `bcdec_rs`, on random blocks of
//! every mode and on every BC6H and BC5 DDS file in the shared test data.

use bcn::bc5::{Norm, decode_bc5_block};
use bcn::bc6h::{Bc6hBlock, FitPolicy, Mode, Signedness, decode_block};
use bcn::bc7::decode_bc7_block;
use proptest::prelude::*;
use std::path::{Path, PathBuf};

const SIGNS: [Signedness; 2] = [Signedness::Unsigned, Signedness::Signed];

/// A small deterministic generator (SplitMix64), so every run tests the same blocks.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn block(&mut self) -> [u8; 16] {
        let mut b = [0u8; 16];
        b[..8].copy_from_slice(&self.next().to_le_bytes());
        b[8..].copy_from_slice(&self.next().to_le_bytes());
        b
    }
}

/// Overwrites the mode bits of random bytes with `mode`'s.
fn force_mode(mut b: [u8; 16], mode: Mode) -> [u8; 16] {
    let (value, bits) = mode.mode_bits();
    let m = ((1u16 << bits) - 1) as u8;
    b[0] = (b[0] & !m) | value;
    b
}

fn bcdec_bc6h(b: &[u8; 16], s: Signedness) -> [[u16; 3]; 16] {
    let mut out = [0u16; 48];
    bcdec_rs::bc6h_half(b, &mut out, 12, s == Signedness::Signed);
    std::array::from_fn(|t| [out[t * 3], out[t * 3 + 1], out[t * 3 + 2]])
}

/// For one block: the decode equals bcdec's, parse-then-pack gives back the same bytes, and
/// re-quantizing the parsed absolute endpoints (`from_endpoints`) packs to the same bytes too.
fn check_block(b: &[u8; 16]) {
    for s in SIGNS {
        assert_eq!(decode_block(b, s), bcdec_bc6h(b, s), "block {b:02x?} {s:?}");
    }
    let parsed = Bc6hBlock::parse(b).expect("not a reserved mode");
    parsed.validate().unwrap();
    assert_eq!(parsed.pack().unwrap(), *b);
    for s in SIGNS {
        let e = parsed.endpoints(s);
        let again = Bc6hBlock::from_endpoints(
            parsed.mode,
            parsed.partition,
            &e,
            &parsed.indices,
            s,
            FitPolicy::Error,
        )
        .unwrap();
        assert_eq!(again.pack().unwrap(), *b, "from_endpoints {s:?}");
    }
}

/// 3000 random blocks of each of the 14 modes, unsigned and signed.
#[test]
fn every_mode_matches_bcdec_and_round_trips() {
    let mut rng = SplitMix(0x5EED);
    for mode in Mode::ALL {
        for _ in 0..3000 {
            let b = force_mode(rng.block(), mode);
            assert_eq!(Mode::of_block(&b), Some(mode));
            check_block(&b);
        }
    }
}

/// The four reserved 5-bit mode values decode to zero, as D3D and bcdec do, and do not parse.
#[test]
fn reserved_modes_decode_to_zero_and_do_not_parse() {
    let mut rng = SplitMix(7);
    for value in [0x13u8, 0x17, 0x1b, 0x1f] {
        for _ in 0..100 {
            let mut b = rng.block();
            b[0] = (b[0] & !0x1f) | value;
            for s in SIGNS {
                assert_eq!(decode_block(&b, s), [[0; 3]; 16]);
                assert_eq!(bcdec_bc6h(&b, s), [[0; 3]; 16]);
            }
            let err = Bc6hBlock::parse(&b).unwrap_err();
            assert_eq!(err.kind(), bcn::ErrorKind::ReservedMode);
        }
    }
}

proptest! {
    /// Any 16 bytes with a valid mode decode like bcdec and round-trip through parse and pack.
    #[test]
    fn random_bytes_match_bcdec(bytes in prop::array::uniform16(any::<u8>()), m in 0usize..14) {
        check_block(&force_mode(bytes, Mode::ALL[m]));
    }
}

/// What a DDS file holds, from its header.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Bc6h(Signedness),
    Bc5(Norm),
    Bc7,
}

/// Minimal DDS header reading (test code only): magic, height at 12, width at 16, FourCC at
/// 84, and the DX10 header's DXGI format at 128 when the FourCC is "DX10".
fn read_dds(path: &Path) -> Option<(Kind, usize, usize, Vec<u8>)> {
    let bytes = std::fs::read(path).ok()?;
    if bytes.len() < 128 || &bytes[..4] != b"DDS " {
        return None;
    }
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let (height, width) = (u32_at(12) as usize, u32_at(16) as usize);
    let fourcc = &bytes[84..88];
    let (kind, data_start) = match fourcc {
        b"ATI2" | b"BC5U" => (Kind::Bc5(Norm::Unorm), 128),
        b"BC5S" => (Kind::Bc5(Norm::Snorm), 128),
        b"DX10" if bytes.len() >= 148 => match u32_at(128) {
            82 | 83 => (Kind::Bc5(Norm::Unorm), 148),
            84 => (Kind::Bc5(Norm::Snorm), 148),
            94 | 95 => (Kind::Bc6h(Signedness::Unsigned), 148),
            96 => (Kind::Bc6h(Signedness::Signed), 148),
            97..=99 => (Kind::Bc7, 148),
            _ => return None,
        },
        _ => return None,
    };
    let size = width.div_ceil(4) * height.div_ceil(4) * 16;
    let data = bytes.get(data_start..data_start + size)?.to_vec();
    Some((kind, width, height, data))
}

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/dds")
}

/// Every BC6H, BC7 and BC5 DDS file in shared/data/dds decodes (top mip) exactly like bcdec,
/// and every BC6H block in them round-trips through parse and pack. There are 3 BC6H files, at
/// least 3 BC7 and at least 6 BC5 files there (data README); the counts are asserted so that a
/// missing folder cannot make the test pass vacuously.
#[test]
fn dds_files_decode_like_bcdec() {
    let mut files: Vec<PathBuf> = ["pillow", "bcdec/test_images"]
        .iter()
        .flat_map(|d| std::fs::read_dir(data_dir().join(d)).expect("shared dds data"))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "dds"))
        .collect();
    files.sort();
    let (mut n6, mut n5, mut n7, mut modes_seen) = (0, 0, 0, [false; 14]);
    for path in &files {
        let Some((kind, _w, _h, data)) = read_dds(path) else {
            continue;
        };
        for chunk in data.chunks_exact(16) {
            let b: &[u8; 16] = chunk.try_into().unwrap();
            match kind {
                Kind::Bc6h(s) => {
                    assert_eq!(decode_block(b, s), bcdec_bc6h(b, s), "{}", path.display());
                    if let Ok(p) = Bc6hBlock::parse(b) {
                        assert_eq!(p.pack().unwrap(), *b);
                        modes_seen[p.mode.number() as usize - 1] = true;
                    }
                }
                Kind::Bc7 => {
                    let mut theirs = [0u8; 64];
                    bcdec_rs::bc7(b, &mut theirs, 16);
                    let ours: Vec<u8> = decode_bc7_block(b).concat();
                    assert_eq!(ours, theirs, "{}", path.display());
                }
                Kind::Bc5(norm) => {
                    let ours = decode_bc5_block(b, norm);
                    let mut theirs = [0f32; 32];
                    bcdec_rs::bc5_float(b, &mut theirs, 8, norm == Norm::Snorm);
                    for t in 0..16 {
                        assert_eq!(
                            ours[t],
                            [theirs[2 * t], theirs[2 * t + 1]],
                            "{}",
                            path.display()
                        );
                    }
                }
            }
        }
        match kind {
            Kind::Bc6h(_) => n6 += 1,
            Kind::Bc5(_) => n5 += 1,
            Kind::Bc7 => n7 += 1,
        }
    }
    assert_eq!(n6, 3, "BC6H files found");
    assert!(n5 >= 6, "BC5 files found: {n5}");
    assert!(n7 >= 3, "BC7 files found: {n7}");
    // The signed room "uses nearly every mode" (data README): at least 10 distinct modes.
    assert!(
        modes_seen.iter().filter(|&&m| m).count() >= 10,
        "{modes_seen:?}"
    );
}

/// Random BC5 blocks, UNORM and SNORM, decode exactly like bcdec's float decoder.
#[test]
fn random_bc5_blocks_match_bcdec() {
    let mut rng = SplitMix(99);
    for _ in 0..5000 {
        let b = rng.block();
        for norm in [Norm::Unorm, Norm::Snorm] {
            let ours = decode_bc5_block(&b, norm);
            let mut theirs = [0f32; 32];
            bcdec_rs::bc5_float(&b, &mut theirs, 8, norm == Norm::Snorm);
            for t in 0..16 {
                assert_eq!(ours[t], [theirs[2 * t], theirs[2 * t + 1]]);
            }
        }
    }
}

/// The re-stitcher's contract: for every mode, texel = finish(interpolate(e0, e1, w)) with the
/// (region, weight) of `texel_weights` and the endpoints of `unquantized_endpoints`, computed
/// here by hand and compared with bcdec.
#[test]
fn texel_weights_reproduce_bcdec() {
    let mut rng = SplitMix(0xA11CE);
    for mode in Mode::ALL {
        for _ in 0..300 {
            let b = force_mode(rng.block(), mode);
            let p = Bc6hBlock::parse(&b).unwrap();
            for s in SIGNS {
                let e = p.unquantized_endpoints(s);
                let theirs = bcdec_bc6h(&b, s);
                for (t, tw) in p.texel_weights().iter().enumerate() {
                    let [a, c] = e[tw.region as usize];
                    let w = i32::from(tw.weight);
                    for ch in 0..3 {
                        let v = (a[ch] * (64 - w) + c[ch] * w + 32) >> 6;
                        let half = match s {
                            Signedness::Unsigned => ((v * 31) >> 6) as u16,
                            // Negative values that round to magnitude 0 give +0.
                            Signedness::Signed if v < 0 && (-v * 31) >> 5 > 0 => {
                                0x8000 | ((-v * 31) >> 5) as u16
                            }
                            Signedness::Signed => ((v.abs() * 31) >> 5) as u16,
                        };
                        assert_eq!(half, theirs[t][ch]);
                    }
                }
            }
        }
    }
}

/// from_endpoints applies the anchor rule: indices whose anchors have the top bit set are
/// inverted with the endpoints swapped, and the block decodes exactly as the unswapped
/// (unstorable) block would by formula.
#[test]
fn anchor_rule_preserves_the_decode() {
    let mut rng = SplitMix(3);
    for mode in Mode::ALL {
        let s = Signedness::Unsigned;
        let p = mode.precision();
        for _ in 0..200 {
            let mut e = [[[0i32; 3]; 2]; 2];
            // Endpoints close together so that every delta fits.
            let base = (rng.next() % (1 << (p - 1))) as i32;
            for v in e.iter_mut().flatten().flatten() {
                *v = base + (rng.next() % 4) as i32;
            }
            let max = (1u8 << mode.index_bits()) - 1;
            let indices: [u8; 16] = std::array::from_fn(|_| (rng.next() as u8) & max);
            let partition = if mode.regions() == 2 {
                (rng.next() % 32) as u8
            } else {
                0
            };
            let block =
                Bc6hBlock::from_endpoints(mode, partition, &e, &indices, s, FitPolicy::Error)
                    .unwrap();
            let decoded = block.decode(s);
            let weights: &[i32] = if mode.regions() == 2 {
                &bcn::bc6h::WEIGHTS3
            } else {
                &bcn::bc6h::WEIGHTS4
            };
            for t in 0..16 {
                let r = if mode.regions() == 2 {
                    bcn::bc6h::partition_region(partition, t)
                } else {
                    0
                };
                for ch in 0..3 {
                    let a = bcn::bc6h::unquantize(e[r][0][ch], p, s);
                    let c = bcn::bc6h::unquantize(e[r][1][ch], p, s);
                    let v = bcn::bc6h::interpolate(a, c, weights[indices[t] as usize]);
                    assert_eq!(decoded[t][ch], bcn::bc6h::finish_unquantize(v, s));
                }
            }
        }
    }
}

/// A delta that does not fit is an error under FitPolicy::Error, and is clamped to the nearest
/// representable endpoint under FitPolicy::Nearest: mode 1 (10-bit base, 5-bit deltas, range
/// -16..=15) with w = 100, x = 200 stores x as 100 + 15 = 115.
#[test]
fn delta_out_of_range_errors_or_clamps() {
    let mode = Mode::new(1).unwrap();
    let mut e = [[[100i32; 3]; 2]; 2];
    e[0][1] = [200, 100, 100];
    let s = Signedness::Unsigned;
    let err = Bc6hBlock::from_endpoints(mode, 0, &e, &[0; 16], s, FitPolicy::Error).unwrap_err();
    assert_eq!(err.kind(), bcn::ErrorKind::DeltaOutOfRange);
    let b = Bc6hBlock::from_endpoints(mode, 0, &e, &[0; 16], s, FitPolicy::Nearest).unwrap();
    assert_eq!(b.endpoints(s)[0][1], [115, 100, 100]);
    // Wrap-around is representable: w = 0 and x = 1023 differ by -1 modulo 2^10.
    let mut e = [[[0i32; 3]; 2]; 2];
    e[0][1] = [1023, 0, 0];
    let b = Bc6hBlock::from_endpoints(mode, 0, &e, &[0; 16], s, FitPolicy::Error).unwrap();
    assert_eq!(b.endpoints(s)[0][1], [1023, 0, 0]);
    // Out-of-range endpoints: errors, or clamped to 0..=1023.
    e[0][0] = [-5, 0, 0];
    assert!(Bc6hBlock::from_endpoints(mode, 0, &e, &[0; 16], s, FitPolicy::Error).is_err());
    let b = Bc6hBlock::from_endpoints(mode, 0, &e, &[0; 16], s, FitPolicy::Nearest).unwrap();
    assert_eq!(b.endpoints(s)[0][0], [0, 0, 0]);
}

proptest! {
    /// For arbitrary endpoints (even out of range) and indices, FitPolicy::Nearest always gives
    /// a valid block that packs and parses back to itself; when FitPolicy::Error also succeeds,
    /// both give the same block, and its endpoints are the input up to the anchor swap.
    #[test]
    fn nearest_policy_always_packs(
        m in 0usize..14,
        signed in any::<bool>(),
        partition in 0u8..32,
        raw in prop::array::uniform12(-70000i32..70000),
        spread in 0i32..64,
        indices in prop::array::uniform16(0u8..16),
    ) {
        let mode = Mode::ALL[m];
        let s = if signed { Signedness::Signed } else { Signedness::Unsigned };
        let partition = if mode.regions() == 2 { partition } else { 0 };
        let indices = indices.map(|i| i & ((1 << mode.index_bits()) - 1));
        // Half the cases: endpoints near the first one, so that deltas often fit.
        let e: [[[i32; 3]; 2]; 2] = std::array::from_fn(|r| std::array::from_fn(|end| {
            std::array::from_fn(|c| {
                let v = raw[(r * 2 + end) * 3 + c];
                if spread < 32 { raw[c] % (1 << (mode.precision() - 1)) + v % (spread + 1) } else { v }
            })
        }));
        let near = Bc6hBlock::from_endpoints(mode, partition, &e, &indices, s, FitPolicy::Nearest).unwrap();
        let bytes = near.pack().unwrap();
        prop_assert_eq!(Bc6hBlock::parse(&bytes).unwrap(), near);
        if let Ok(exact) = Bc6hBlock::from_endpoints(mode, partition, &e, &indices, s, FitPolicy::Error) {
            prop_assert_eq!(exact, near);
            let got = exact.endpoints(s);
            for r in 0..mode.regions() {
                let same = got[r] == e[r];
                let swapped = got[r] == [e[r][1], e[r][0]];
                prop_assert!(same || swapped, "region {} {:?} vs {:?}", r, got[r], e[r]);
            }
        }
    }
}

/// 3000 random blocks of each of the 8 BC7 modes (plus the reserved all-zero first byte)
/// decode exactly like bcdec.
#[test]
fn every_bc7_mode_matches_bcdec() {
    let mut rng = SplitMix(0xBC7);
    for mode in 0..9u32 {
        for _ in 0..3000 {
            let mut b = rng.block();
            b[0] = if mode == 8 {
                0
            } else {
                (b[0] & !((2u8 << mode).wrapping_sub(1))) | (1 << mode)
            };
            let mut theirs = [0u8; 64];
            bcdec_rs::bc7(&b, &mut theirs, 16);
            assert_eq!(
                decode_bc7_block(&b).concat(),
                theirs.to_vec(),
                "mode {mode} {b:02x?}"
            );
        }
    }
}
