//! The LUT's files read back by independent readers: `ddsfile` for DDS, `ktx2` for KTX2 (its
//! own Data Format Descriptor table as the reference), `png` for the strip.

use grade::{Lut, Storage, write_all};

fn test_lut(n: usize) -> Lut {
    Lut::from_fn(n, |r, g, b| {
        let s = (n - 1) as f32;
        [r as f32 / s, (g as f32 / s).powf(1.3), 1.0 - b as f32 / s]
    })
    .unwrap()
}

/// Every storage writes a `N x N x N` volume whose texels are the LUT's storage codes, red
/// fastest, in the DXGI format and VkFormat the module table states; the KTX2 DFD equals the
/// one the `ktx2` crate derives from the VkFormat (bit offsets, lengths, channels, bounds).
#[test]
fn dds_and_ktx2_open_in_independent_readers() {
    let n = 5;
    let dir = tempfile::tempdir().unwrap();
    for storage in Storage::ALL {
        let lut = test_lut(n).quantized(storage);
        let written = write_all(
            &dir.path().join(format!("lut_{}.cube", storage.name())),
            &lut,
            storage,
            &[],
        )
        .unwrap();

        let dds = ddsfile::Dds::read(std::fs::File::open(&written.dds).unwrap()).unwrap();
        let (dxgi, vk, bytes) = match storage {
            Storage::Rgba8 => (
                ddsfile::DxgiFormat::R8G8B8A8_UNorm,
                ktx2::Format::R8G8B8A8_UNORM,
                4,
            ),
            Storage::Rgb10a2 => (
                ddsfile::DxgiFormat::R10G10B10A2_UNorm,
                ktx2::Format::A2B10G10R10_UNORM_PACK32,
                4,
            ),
            Storage::Rgba16f => (
                ddsfile::DxgiFormat::R16G16B16A16_Float,
                ktx2::Format::R16G16B16A16_SFLOAT,
                8,
            ),
        };
        assert_eq!(dds.get_dxgi_format(), Some(dxgi), "{storage:?}");
        assert_eq!(
            (dds.get_width(), dds.get_height(), dds.get_depth()),
            (5, 5, 5)
        );
        let data = dds.get_data(0).unwrap();
        assert_eq!(data.len(), n * n * n * bytes);

        let ktx_bytes = std::fs::read(&written.ktx2).unwrap();
        let ktx = ktx2::Reader::new(&ktx_bytes[..]).unwrap();
        let h = ktx.header();
        assert_eq!(h.format, Some(vk), "{storage:?}");
        assert_eq!((h.pixel_width, h.pixel_height, h.pixel_depth), (5, 5, 5));
        let level = ktx.levels().next().unwrap();
        assert_eq!(level.data, data, "{storage:?}: KTX2 and DDS texels differ");
        let (reference, type_size) = ktx2::dfd::Basic::from_format(vk).unwrap();
        assert_eq!(h.type_size, type_size, "{storage:?}");
        let ours = ktx.basic_dfd().unwrap();
        assert_eq!(
            ours.sample_information, reference.sample_information,
            "{storage:?}"
        );
        assert_eq!(ours.color_model, reference.color_model, "{storage:?}");
        assert_eq!(ours.bytes_planes, reference.bytes_planes, "{storage:?}");

        // Texel (r, g, b) = (3, 1, 4), decoded by hand from the bytes as the format defines.
        let (r, g, b) = (3, 1, 4);
        let e = lut.get(r, g, b);
        let i = (r + n * (g + n * b)) * bytes;
        let texel = &data[i..i + bytes];
        let decoded: [f32; 3] = match storage {
            Storage::Rgba8 => [0, 1, 2].map(|c| f32::from(texel[c]) / 255.0),
            Storage::Rgb10a2 => {
                let w = u32::from_le_bytes(texel.try_into().unwrap());
                [0, 10, 20].map(|s| ((w >> s) & 1023) as f32 / 1023.0)
            }
            Storage::Rgba16f => {
                [0, 2, 4].map(|o| half::f16::from_le_bytes([texel[o], texel[o + 1]]).to_f32())
            }
        };
        assert_eq!(decoded, e, "{storage:?}");

        // The strip PNG: 8 bits for RGBA8 (the codes), 16 bits otherwise.
        let png = grade::png_from_bytes(&std::fs::read(&written.png).unwrap());
        match storage {
            Storage::Rgba8 => {
                let img = png.unwrap();
                assert_eq!((img.width(), img.height()), (25, 5));
                assert_eq!(grade::extract(&img, n, 0, 0).unwrap(), lut);
            }
            _ => assert_eq!(png.unwrap_err().kind(), grade::ErrorKind::Unsupported),
        }
        let cube = grade::parse_cube(&std::fs::read_to_string(&written.cube).unwrap()).unwrap();
        assert_eq!(cube, lut);
    }
}
