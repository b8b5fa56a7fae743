//! Prints a markdown table of EXR write time, read time and file size per compression for the
//! benchmark's two images (2048^2 RGBA half, 1024^2 27-channel f32). Used to generate
//! `QUALITY.md`: `cargo run --release -p formats --example exr_table`.

use std::time::Instant;

use formats::{Channels, ExrCompression, ExrOptions, ReadLimits, exr_from_bytes, exr_to_bytes};

#[path = "../benches/support/synthetic.rs"]
mod synthetic;

fn main() -> Result<(), formats::Error> {
    let sh = synthetic::sh_names();
    let sh: Vec<&str> = sh.iter().map(String::as_str).collect();
    let cases = [
        (
            "2048^2 RGBA f16",
            synthetic::lightmap(2048, 2048, &["R", "G", "B", "A"]),
            ExrOptions::f16(),
        ),
        (
            "1024^2 27-ch f32",
            synthetic::lightmap(1024, 1024, &sh),
            ExrOptions::f32(),
        ),
    ];
    println!(
        "| image | compression | write ms (best of 3) | read ms (best of 3) | size MiB | % of raw |"
    );
    println!("|---|---|---:|---:|---:|---:|");
    for (label, image, base) in &cases {
        let raw = match base.pixel {
            formats::ExrPixel::F16 => image.data.len() * 2,
            formats::ExrPixel::F32 => image.data.len() * 4,
        };
        for compression in ExrCompression::ALL {
            let options = base.with_compression(compression);
            let mut bytes = Vec::new();
            let mut write = f64::INFINITY;
            for _ in 0..3 {
                let t = Instant::now();
                bytes = exr_to_bytes(image, &options)?;
                write = write.min(t.elapsed().as_secs_f64());
            }
            let mut read = f64::INFINITY;
            for _ in 0..3 {
                let t = Instant::now();
                let back = exr_from_bytes(&bytes, Channels::All, &ReadLimits::default())?;
                read = read.min(t.elapsed().as_secs_f64());
                assert_eq!(back.data.len(), image.data.len());
            }
            println!(
                "| {label} | {compression:?} | {:.0} | {:.0} | {:.2} | {:.0}% |",
                write * 1e3,
                read * 1e3,
                bytes.len() as f64 / (1 << 20) as f64,
                100.0 * bytes.len() as f64 / raw as f64
            );
        }
    }
    Ok(())
}
