//! Writes the generated seeds of `fuzz/seeds/`: small valid files of every format and variant
//! the readers accept, so that the fuzzers start past the magic and header checks (the files in
//! `../shared/data/` are large, or in formats the readers refuse). Run from the repository
//! root: `cargo run --manifest-path fuzz/seedgen/Cargo.toml`. The output is deterministic.

use formats::{
    Dimension, ExrCompression, ExrOptions, ExrPixel, Image, Texture, TextureFormat, dds_to_bytes,
    exr_to_bytes, ktx2_to_bytes,
};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seeds = Path::new("fuzz/seeds");
    let (dds, ktx2, exr) = (seeds.join("dds"), seeds.join("ktx2"), seeds.join("exr_sky"));
    for dir in [&dds, &ktx2, &exr] {
        std::fs::create_dir_all(dir)?;
    }
    // Every texture format, 2D 5x3 (partial edge blocks) and 3D 4x4x2.
    let dims = [
        (
            "2d",
            Dimension::D2 {
                width: 5,
                height: 3,
            },
        ),
        (
            "3d",
            Dimension::D3 {
                width: 4,
                height: 4,
                depth: 2,
            },
        ),
    ];
    for format in TextureFormat::ALL {
        for (name, dimension) in dims {
            let len = Texture::expected_len(format, dimension).ok_or("size")? as usize;
            let data: Vec<u8> = (0..len).map(|i| (i * 37 % 251) as u8).collect();
            let texture = Texture {
                format,
                dimension,
                data: &data,
            };
            let stem = format!("{format:?}_{name}").to_lowercase();
            std::fs::write(dds.join(format!("{stem}.dds")), dds_to_bytes(&texture)?)?;
            std::fs::write(ktx2.join(format!("{stem}.ktx2")), ktx2_to_bytes(&texture)?)?;
        }
    }
    // A 4x2 sky (RGB) and a 3x2 RGBA image, every compression, half and float.
    let sky: Vec<f32> = (0..24).map(|i| i as f32 * 0.25).collect();
    let rgba: Vec<f32> = (0..24).map(|i| 1.0 - i as f32 / 24.0).collect();
    let images = [
        ("rgb", Image::from_data(4, 2, &["R", "G", "B"], sky)?),
        ("rgba", Image::from_data(3, 2, &["R", "G", "B", "A"], rgba)?),
    ];
    for (name, image) in &images {
        for compression in ExrCompression::ALL {
            for (pixel, p) in [(ExrPixel::F16, "f16"), (ExrPixel::F32, "f32")] {
                let options = ExrOptions { pixel, compression };
                let file = format!("{name}_{p}_{compression:?}.exr").to_lowercase();
                std::fs::write(exr.join(file), exr_to_bytes(image, &options)?)?;
            }
        }
    }
    Ok(())
}
