//! DDS and KTX2 writers checked by independent readers (`ddsfile`, `ktx2`) and by this crate's
//! own minimal parsers.

use formats::{
    Dimension, ErrorKind, Texture, TextureFormat, dds_to_bytes, f32_to_f16_le_bytes, ktx2_to_bytes,
    parse_dds, parse_ktx2, write_dds, write_ktx2,
};

/// Sizes that exercise partial blocks (5x3, 1x1), exact blocks (8x4) and volumes.
const SHAPES: [Dimension; 5] = [
    Dimension::D2 {
        width: 1,
        height: 1,
    },
    Dimension::D2 {
        width: 5,
        height: 3,
    },
    Dimension::D2 {
        width: 8,
        height: 4,
    },
    Dimension::D3 {
        width: 4,
        height: 4,
        depth: 3,
    },
    Dimension::D3 {
        width: 6,
        height: 5,
        depth: 2,
    },
];

/// Recognisable bytes: byte i is i * 31 + 7 (mod 256), so a shifted or truncated payload differs.
fn payload(format: TextureFormat, dimension: Dimension) -> Vec<u8> {
    let len = Texture::expected_len(format, dimension).unwrap() as usize;
    (0..len).map(|i| (i * 31 + 7) as u8).collect()
}

fn dds_format(format: TextureFormat) -> ddsfile::DxgiFormat {
    match format {
        TextureFormat::Bc6hUf16 => ddsfile::DxgiFormat::BC6H_UF16,
        TextureFormat::Bc7Unorm => ddsfile::DxgiFormat::BC7_UNorm,
        TextureFormat::Bc5Unorm => ddsfile::DxgiFormat::BC5_UNorm,
        TextureFormat::R16Float => ddsfile::DxgiFormat::R16_Float,
        TextureFormat::Rgba16Float => ddsfile::DxgiFormat::R16G16B16A16_Float,
    }
}

fn ktx_format(format: TextureFormat) -> ktx2::Format {
    match format {
        TextureFormat::Bc6hUf16 => ktx2::Format::BC6H_UFLOAT_BLOCK,
        TextureFormat::Bc7Unorm => ktx2::Format::BC7_UNORM_BLOCK,
        TextureFormat::Bc5Unorm => ktx2::Format::BC5_UNORM_BLOCK,
        TextureFormat::R16Float => ktx2::Format::R16_SFLOAT,
        TextureFormat::Rgba16Float => ktx2::Format::R16G16B16A16_SFLOAT,
    }
}

/// Block sizes: ceil(5/4) x ceil(3/4) = 2 x 1 blocks of 16 bytes = 32; a 6x5x2 volume is
/// 2 x 2 blocks per slice x 2 slices x 16 = 128; R16F 5x3 is 15 texels x 2 = 30 bytes.
#[test]
fn expected_lengths_match_hand_counts() {
    let len = |f, d| Texture::expected_len(f, d).unwrap();
    assert_eq!(len(TextureFormat::Bc6hUf16, SHAPES[1]), 32);
    assert_eq!(len(TextureFormat::Bc7Unorm, SHAPES[4]), 128);
    assert_eq!(len(TextureFormat::R16Float, SHAPES[1]), 30);
    assert_eq!(len(TextureFormat::Rgba16Float, SHAPES[3]), 4 * 4 * 3 * 8);
}

/// `ddsfile` reads back width, height, depth, DXGI format, resource dimension, one mip, one
/// array layer, and exactly our payload; our parser agrees and the header is 148 bytes.
#[test]
fn dds_is_read_by_ddsfile() {
    for format in TextureFormat::ALL {
        for dimension in SHAPES {
            let data = payload(format, dimension);
            let texture = Texture {
                format,
                dimension,
                data: &data,
            };
            let bytes = dds_to_bytes(&texture).unwrap();
            assert_eq!(bytes.len(), 148 + data.len());

            let dds = ddsfile::Dds::read(&bytes[..]).unwrap();
            let ctx = format!("{format:?} {dimension:?}");
            assert_eq!(dds.get_width(), dimension.width(), "{ctx}");
            assert_eq!(dds.get_height(), dimension.height(), "{ctx}");
            assert_eq!(dds.get_depth(), dimension.depth(), "{ctx}");
            assert_eq!(dds.get_num_mipmap_levels(), 1, "{ctx}");
            assert_eq!(dds.get_num_array_layers(), 1, "{ctx}");
            assert_eq!(dds.get_dxgi_format(), Some(dds_format(format)), "{ctx}");
            let h10 = dds.header10.as_ref().unwrap();
            let expected_dim = if dimension.is_3d() {
                ddsfile::D3D10ResourceDimension::Texture3D
            } else {
                ddsfile::D3D10ResourceDimension::Texture2D
            };
            assert_eq!(h10.resource_dimension, expected_dim, "{ctx}");
            assert_eq!(
                dds.header.caps2.contains(ddsfile::Caps2::VOLUME),
                dimension.is_3d()
            );
            assert_eq!(dds.data, data, "{ctx}");
            // dwPitchOrLinearSize: bytes of one slice for block formats (ceil(w/4) * ceil(h/4)
            // * 16), bytes of one row for uncompressed ones (w * texel bytes).
            let blocks = |v: u32| v.div_ceil(format.block_side());
            if format.is_block_compressed() {
                let slice = blocks(dimension.width()) * blocks(dimension.height()) * 16;
                assert_eq!(dds.header.linear_size, Some(slice), "{ctx}");
            } else {
                let row = dimension.width() * format.block_bytes();
                assert_eq!(dds.header.pitch, Some(row), "{ctx}");
            }
            // ddsfile's own size computation for one layer agrees with ours.
            assert_eq!(
                dds.get_array_stride().unwrap() as usize,
                data.len(),
                "{ctx}"
            );

            let info = parse_dds(&bytes).unwrap();
            assert_eq!(
                (info.format, info.dimension, info.mip_count),
                (format, dimension, 1)
            );
            assert_eq!(info.data, &data[..]);
        }
    }
}

/// The `ktx2` crate reads back the header (format, type size, sizes, one level, no
/// supercompression), the level bytes, the writer key, and a basic DFD equal to the one the
/// `ktx2` crate itself generates for the format (colour model, BT709, linear, block dimensions,
/// bytes per plane, every sample's bits, channel, qualifiers and range).
#[test]
fn ktx2_is_read_by_ktx2_crate() {
    for format in TextureFormat::ALL {
        for dimension in SHAPES {
            let data = payload(format, dimension);
            let texture = Texture {
                format,
                dimension,
                data: &data,
            };
            let bytes = ktx2_to_bytes(&texture).unwrap();
            let ctx = format!("{format:?} {dimension:?}");

            let reader = ktx2::Reader::new(&bytes[..]).unwrap();
            let header = reader.header();
            assert_eq!(header.format, Some(ktx_format(format)), "{ctx}");
            let (basic, type_size) = ktx2::dfd::Basic::from_format(ktx_format(format)).unwrap();
            assert_eq!(header.type_size, type_size, "{ctx}");
            assert_eq!(header.pixel_width, dimension.width());
            assert_eq!(header.pixel_height, dimension.height());
            assert_eq!(
                header.pixel_depth,
                if dimension.is_3d() {
                    dimension.depth()
                } else {
                    0
                }
            );
            assert_eq!(
                (header.layer_count, header.face_count, header.level_count),
                (0, 1, 1)
            );
            assert!(header.supercompression_scheme.is_none());
            let levels: Vec<_> = reader.levels().collect();
            assert_eq!(levels.len(), 1);
            assert_eq!(levels[0].data, &data[..], "{ctx}");
            assert_eq!(levels[0].uncompressed_byte_length, data.len() as u64);
            // Level data is aligned to lcm(block bytes, 4) from the start of the file.
            let offset = levels[0].data.as_ptr() as usize - bytes.as_ptr() as usize;
            assert_eq!(offset % (format.block_bytes().max(4) as usize), 0, "{ctx}");
            assert_eq!(reader.basic_dfd(), Some(&basic), "{ctx}");
            // The spec stores the value NUL-terminated; the ktx2 crate returns the NUL with it.
            let writer = reader.writer().map(|w| w.trim_end_matches('\0'));
            assert_eq!(writer, Some(formats::ktx::KTX_WRITER));

            let info = parse_ktx2(&bytes).unwrap();
            assert_eq!(
                (info.format, info.dimension, info.type_size),
                (format, dimension, type_size)
            );
            assert_eq!(info.data, &data[..]);
            // Block header: vendorId 0, descriptorType 0, versionNumber 2, descriptorBlockSize
            // 24 + 16 per sample; then the body byte for byte as the ktx2 crate serializes it.
            let size = 24 + 16 * basic.sample_information.len() as u16;
            assert_eq!(
                &info.dfd_block[..8],
                &[0, 0, 0, 0, 2, 0, size as u8, (size >> 8) as u8]
            );
            assert_eq!(
                &info.dfd_block[8..],
                &basic.to_vec()[..],
                "{ctx}: DFD bytes"
            );
        }
    }
}

/// A half-float 3D lookup table goes through both writers with its values intact.
#[test]
fn half_lut_values_survive_both_containers() {
    let values: Vec<f32> = (0..4 * 4 * 4 * 4).map(|i| i as f32 / 8.0).collect();
    let data = f32_to_f16_le_bytes(&values);
    let dimension = Dimension::D3 {
        width: 4,
        height: 4,
        depth: 4,
    };
    let texture = Texture {
        format: TextureFormat::Rgba16Float,
        dimension,
        data: &data,
    };
    let dir = tempfile::tempdir().unwrap();
    write_dds(dir.path().join("lut.dds"), &texture).unwrap();
    write_ktx2(dir.path().join("lut.ktx2"), &texture).unwrap();
    let dds = std::fs::read(dir.path().join("lut.dds")).unwrap();
    let ktx = std::fs::read(dir.path().join("lut.ktx2")).unwrap();
    for body in [
        parse_dds(&dds).unwrap().data,
        parse_ktx2(&ktx).unwrap().data,
    ] {
        let back: Vec<f32> = body
            .chunks_exact(2)
            .map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32())
            .collect();
        // i / 8 for i < 256 is exact in half (at most 8 significant bits).
        assert_eq!(back, values);
    }
}

/// Wrong data lengths and zero sizes are refused with InvalidInput before anything is written.
#[test]
fn inconsistent_textures_are_refused() {
    let data = vec![0u8; 31];
    let bad = Texture {
        format: TextureFormat::Bc6hUf16,
        dimension: SHAPES[1],
        data: &data,
    };
    assert_eq!(
        dds_to_bytes(&bad).unwrap_err().kind(),
        ErrorKind::InvalidInput
    );
    assert_eq!(
        ktx2_to_bytes(&bad).unwrap_err().kind(),
        ErrorKind::InvalidInput
    );
    let zero = Texture {
        format: TextureFormat::R16Float,
        dimension: Dimension::D3 {
            width: 2,
            height: 2,
            depth: 0,
        },
        data: &[],
    };
    assert_eq!(zero.validate().unwrap_err().kind(), ErrorKind::InvalidInput);
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    fn any_texture() -> impl Strategy<Value = (TextureFormat, Dimension)> {
        let format = prop::sample::select(TextureFormat::ALL.to_vec());
        let dimension = (1u32..20, 1u32..20, 0u32..5).prop_map(|(width, height, depth)| {
            if depth == 0 {
                Dimension::D2 { width, height }
            } else {
                Dimension::D3 {
                    width,
                    height,
                    depth,
                }
            }
        });
        (format, dimension)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// For any format and any 2D or 3D size, both containers parse back (by our parser and
        /// by the independent one) to the same format, size and bytes.
        #[test]
        fn containers_round_trip((format, dimension) in any_texture()) {
            let data = payload(format, dimension);
            let texture = Texture { format, dimension, data: &data };
            let dds = dds_to_bytes(&texture).unwrap();
            let info = parse_dds(&dds).unwrap();
            prop_assert_eq!((info.format, info.dimension, info.data), (format, dimension, &data[..]));
            let independent = ddsfile::Dds::read(&dds[..]).unwrap();
            prop_assert_eq!(&independent.data, &data);
            prop_assert_eq!(independent.get_depth(), dimension.depth());

            let ktx = ktx2_to_bytes(&texture).unwrap();
            let info = parse_ktx2(&ktx).unwrap();
            prop_assert_eq!((info.format, info.dimension, info.data), (format, dimension, &data[..]));
            let reader = ktx2::Reader::new(&ktx[..]).unwrap();
            prop_assert_eq!(reader.levels().next().unwrap().data, &data[..]);
        }
    }
}

/// The documented DDS layout, field by field, for an 8x8x2 BC7 volume: flags
/// CAPS|HEIGHT|WIDTH|PIXELFORMAT|MIPMAPCOUNT|LINEARSIZE|DEPTH = 0x8A_1007, linear size of one
/// slice 2 x 2 blocks x 16 = 64, depth 2, one mip, FourCC "DX10", caps TEXTURE|COMPLEX, caps2
/// VOLUME, DXGI 98, dimension 4 (3D), array size 1, data from byte 148.
#[test]
fn dds_header_fields_match_the_documented_layout() {
    let data = vec![9u8; 2 * 2 * 2 * 16];
    let dimension = Dimension::D3 {
        width: 8,
        height: 8,
        depth: 2,
    };
    let bytes = dds_to_bytes(&Texture {
        format: TextureFormat::Bc7Unorm,
        dimension,
        data: &data,
    })
    .unwrap();
    let word = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap());
    assert_eq!(&bytes[..4], b"DDS ");
    let expected = [
        (4, 124),
        (8, 0x8A_1007),
        (12, 8),
        (16, 8),
        (20, 64),
        (24, 2),
        (28, 1),
        (76, 32),
        (80, 4),
        (84, u32::from_le_bytes(*b"DX10")),
        (108, 0x1008),
        (112, 0x20_0000),
        (128, 98),
        (132, 4),
        (136, 0),
        (140, 1),
    ];
    for (offset, value) in expected {
        assert_eq!(word(offset), value, "field at byte {offset}");
    }
    assert_eq!(&bytes[148..], &data[..]);
}
