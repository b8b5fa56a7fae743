//! Shared test images and grades.
#![allow(dead_code)]

use grade::{Lut, Rgb8Image, identity_strip, lattice_code};

/// The test grade: a gamma curve (`u^0.8` per channel, brightening) then a hue rotation by 20
/// degrees about the grey axis, clamped to `[0, 1]`.
pub fn gamma_hue(u: [f32; 3]) -> [f32; 3] {
    let g = u.map(|v| v.max(0.0).powf(0.8));
    let (s, c) = 20f32.to_radians().sin_cos();
    // Rodrigues rotation about (1, 1, 1) / sqrt 3.
    let k = 1.0 / 3f32.sqrt();
    let kv = k * (g[0] + g[1] + g[2]);
    let cross = [k * (g[2] - g[1]), k * (g[0] - g[2]), k * (g[1] - g[0])];
    [0, 1, 2].map(|i| (g[i] * c + cross[i] * s + k * kv * (1.0 - c)).clamp(0.0, 1.0))
}

/// The known LUT of size `n`: [`gamma_hue`] at the lattice points, unquantized.
pub fn known_lut(n: usize) -> Lut {
    let s = (n - 1) as f32;
    Lut::from_fn(n, |r, g, b| {
        gamma_hue([r as f32 / s, g as f32 / s, b as f32 / s])
    })
    .unwrap()
}

/// A screenshot: the identity strip of `n` at (0, 0), then rows of colours on a grid of
/// `steps` codes per channel (`round(255 i / (steps - 1))`) restricted to channels `<= max_code`,
/// `n^2` pixels wide; the last row is padded with black.
pub fn screenshot(n: usize, steps: usize, max_code: u8) -> Rgb8Image {
    let strip = identity_strip(n).unwrap();
    let axis: Vec<u8> = (0..steps)
        .map(|i| lattice_code(i, steps))
        .filter(|&c| c <= max_code)
        .collect();
    let mut colours = Vec::new();
    for &b in &axis {
        for &g in &axis {
            for &r in &axis {
                colours.push([r, g, b]);
            }
        }
    }
    let w = strip.width();
    let rows = (colours.len() as u32).div_ceil(w);
    let mut img = Rgb8Image::from_fn(w, n as u32 + rows, |x, y| {
        if y < n as u32 {
            [0, 0, 0]
        } else {
            let i = ((y - n as u32) * w + x) as usize;
            colours.get(i).copied().unwrap_or([0, 0, 0])
        }
    });
    img.paste(&strip, 0, 0).unwrap();
    img
}

/// The largest difference between two LUTs' entries over entries where `keep` holds, in codes
/// of 255.
pub fn max_entry_error(a: &Lut, b: &Lut, keep: impl Fn(usize) -> bool) -> f32 {
    a.entries()
        .iter()
        .zip(b.entries())
        .enumerate()
        .filter(|(i, _)| keep(*i))
        .flat_map(|(_, (x, y))| (0..3).map(move |c| (x[c] - y[c]).abs() * 255.0))
        .fold(0.0, f32::max)
}
