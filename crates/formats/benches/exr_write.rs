//! EXR write speed per compression, on the two shapes the bake writes most: a 2048^2 RGBA half
//! `ambient.exr` and a 1024^2 27-channel f32 `sh.exr`. Measures `exr_to_bytes` (encoding in
//! memory, no disk), so the numbers say what each compression costs a bake job. File sizes for
//! the same images are printed by `cargo run --release -p formats --example exr_table`.

use formats::{ExrCompression, ExrOptions, exr_to_bytes};

#[path = "support/synthetic.rs"]
mod synthetic;

fn main() {
    divan::main();
}

/// 2048^2 RGBA, 16-bit half.
#[divan::bench(args = ExrCompression::ALL, sample_count = 3, sample_size = 1)]
fn rgba_half_2048(bencher: divan::Bencher, compression: ExrCompression) {
    let image = synthetic::lightmap(2048, 2048, &["R", "G", "B", "A"]);
    let options = ExrOptions::f16().with_compression(compression);
    bencher.bench(|| exr_to_bytes(divan::black_box(&image), &options).expect("encodes"));
}

/// 1024^2 with the 27 SH channels, 32-bit float.
#[divan::bench(args = ExrCompression::ALL, sample_count = 3, sample_size = 1)]
fn sh27_f32_1024(bencher: divan::Bencher, compression: ExrCompression) {
    let names = synthetic::sh_names();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let image = synthetic::lightmap(1024, 1024, &names);
    let options = ExrOptions::f32().with_compression(compression);
    bencher.bench(|| exr_to_bytes(divan::black_box(&image), &options).expect("encodes"));
}
