//! Property tests of the conservative rasterizer.

use glam::{DVec2, Vec3};
use proptest::prelude::*;
use texel::{RasterTriangle, TOUCH_EPSILON, UNCOVERED, rasterize};

const SIZE: u32 = 16;

fn triangle() -> impl Strategy<Value = [DVec2; 3]> {
    let corner = (0.0f64..SIZE as f64, 0.0f64..SIZE as f64).prop_map(|(x, y)| DVec2::new(x, y));
    [corner.clone(), corner.clone(), corner].prop_filter("not degenerate", |t| {
        let a = (t[1] - t[0]).perp_dot(t[2] - t[0]);
        a.abs() > 1e-3
    })
}

fn raster_tri(uv: [DVec2; 3], id: u32) -> RasterTriangle {
    RasterTriangle {
        uv,
        position: [Vec3::ZERO, Vec3::X, Vec3::Z],
        normal: [Vec3::Y; 3],
        chart: id,
        triangle: id,
        clip: [0, 0, SIZE, SIZE],
    }
}

/// Signed distance from `p` to the triangle (negative inside), brute force.
fn distance_outside(t: &[DVec2; 3], p: DVec2) -> f64 {
    let area = (t[1] - t[0]).perp_dot(t[2] - t[0]);
    let mut worst = f64::NEG_INFINITY;
    for e in 0..3 {
        let (a, b) = (t[e], t[(e + 1) % 3]);
        let d = (b - a).perp_dot(p - a) / (b - a).length() * area.signum();
        worst = worst.max(-d);
    }
    worst
}

proptest! {
    /// Every texel a triangle covers by more than the touch tolerance (checked by sampling a grid
    /// of points well inside the texel) is covered, and the texel holding the centroid is too.
    #[test]
    fn covers_every_touched_texel(t in triangle()) {
        let r = rasterize(SIZE, SIZE, &[raster_tri(t, 0)]);
        r.validate().unwrap();
        for y in 0..SIZE {
            for x in 0..SIZE {
                let m = 4.0 * TOUCH_EPSILON;
                let touched = (0..=8).any(|i| (0..=8).any(|j| {
                    let p = DVec2::new(x as f64 + m + (1.0 - 2.0 * m) * i as f64 / 8.0, y as f64 + m + (1.0 - 2.0 * m) * j as f64 / 8.0);
                    distance_outside(&t, p) < -1e-9
                }));
                if touched {
                    prop_assert!(r.chart[(y * SIZE + x) as usize] != UNCOVERED, "texel ({x}, {y}) is touched but not covered");
                }
            }
        }
        let c = (t[0] + t[1] + t[2]) / 3.0;
        prop_assert!(r.chart[(c.y as u32 * SIZE + c.x as u32) as usize] != UNCOVERED);
    }

    /// No texel outside the triangle's conservative footprint is covered: each covered texel's
    /// square comes within the tolerance of the triangle, and the sample weights add up to the
    /// triangle's area (the overlaps partition it), up to slivers narrower than the tolerance.
    #[test]
    fn covers_nothing_outside_the_footprint(t in triangle()) {
        let r = rasterize(SIZE, SIZE, &[raster_tri(t, 0)]);
        let mut total = 0.0f64;
        for y in 0..SIZE {
            for x in 0..SIZE {
                let i = (y * SIZE + x) as usize;
                if r.chart[i] == UNCOVERED { continue; }
                let centre = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                // The texel's square reaches within sqrt(2)/2 of its centre.
                prop_assert!(distance_outside(&t, centre) <= std::f64::consts::FRAC_1_SQRT_2 + 1e-6, "texel ({x}, {y}) is far from the triangle");
                for s in r.samples_of(x, y) { total += s.weight as f64; }
            }
        }
        let area = 0.5 * (t[1] - t[0]).perp_dot(t[2] - t[0]).abs();
        let perimeter: f64 = (0..3).map(|e| (t[(e + 1) % 3] - t[e]).length()).sum();
        prop_assert!((total - area).abs() <= 2.0 * TOUCH_EPSILON * perimeter + 1e-6, "weights {total} vs area {area}");
    }
}
