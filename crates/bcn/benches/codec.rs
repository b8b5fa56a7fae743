//! Benchmarks of the BC6H codec and the encoder wrapper.

use bcn::bc6h::{Bc6hBlock, Signedness, decode_image};
use bcn::encode::{Quality, encode_bc6h, encode_directions};
use bcn::synth::{direction_field, lightmap};
use divan::Bencher;

fn main() {
    divan::main();
}

const N: usize = 256;

/// Encoding a 256x256 lightmap with each preset (current rayon pool): the time side of the
/// quality table, and what a bake spends per colour map.
#[divan::bench(args = Quality::ALL.map(|q| q.name))]
fn encode_bc6h_256(bencher: Bencher, name: &str) {
    let q = Quality::ALL.into_iter().find(|q| q.name == name).unwrap();
    let src = lightmap(N, N);
    bencher.bench(|| encode_bc6h(divan::black_box(&src), N, N, q).unwrap());
}

/// Decoding 256x256 of BC6H blocks with our decoder: the re-stitcher decodes every seam block
/// at least once per iteration.
#[divan::bench]
fn decode_bc6h_256(bencher: Bencher) {
    let (blocks, _) = encode_bc6h(&lightmap(N, N), N, N, Quality::basic()).unwrap();
    bencher.bench(|| decode_image(divan::black_box(&blocks), N, N, Signedness::Unsigned).unwrap());
}

/// Parse then pack of every block of a 256x256 image: the re-stitcher's per-block overhead.
#[divan::bench]
fn parse_pack_256(bencher: Bencher) {
    let (blocks, _) = encode_bc6h(&lightmap(N, N), N, N, Quality::basic()).unwrap();
    bencher.bench(|| {
        let mut acc = 0u8;
        for chunk in divan::black_box(&blocks).chunks_exact(16) {
            let b = Bc6hBlock::parse(chunk.try_into().unwrap()).unwrap();
            acc ^= b.pack().unwrap()[15];
        }
        acc
    });
}

/// Encoding a 256x256 direction map as octahedral BC5.
#[divan::bench]
fn encode_directions_256(bencher: Bencher) {
    let dirs = direction_field(N, N);
    bencher.bench(|| encode_directions(divan::black_box(&dirs), N, N).unwrap());
}
