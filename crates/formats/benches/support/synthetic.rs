//! Deterministic lightmap-like test images shared by the EXR benchmark and the size table.

/// A smooth lightmap-like image: low-frequency gradients and bands per channel plus 2% hash
/// noise (Monte Carlo residue), so compressors see realistic, not random or constant, data.
pub fn lightmap(width: usize, height: usize, names: &[&str]) -> formats::Image {
    let n = names.len();
    let mut data = Vec::with_capacity(width * height * n);
    for y in 0..height {
        for x in 0..width {
            let (u, v) = (x as f32 / width as f32, y as f32 / height as f32);
            for c in 0..n {
                let phase = c as f32 * 0.7;
                let smooth = 0.5 + 0.4 * (6.0 * u + phase).sin() * (4.0 * v - phase).cos();
                let h = ((x * 73_856_093) ^ (y * 19_349_663) ^ (c * 83_492_791)) as u32;
                let noise = (h.wrapping_mul(0x9E37_79B9) >> 8) as f32 / (1u32 << 24) as f32;
                data.push(smooth * (1.0 + 0.02 * (noise - 0.5)) * (1.0 + c as f32 * 0.1));
            }
        }
    }
    formats::Image::from_data(width, height, names, data).expect("consistent sizes")
}

/// The 27 channel names of the bake's SH map.
pub fn sh_names() -> Vec<String> {
    (0..9)
        .flat_map(|k| ["R", "G", "B"].map(|c| format!("c{k}.{c}")))
        .collect()
}
