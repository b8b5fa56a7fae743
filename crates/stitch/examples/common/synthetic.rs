//! The synthetic atlas both stitch examples measure (`stitch_quality`, `stitch_phases`).

use glam::Vec2;
use stitch::{EdgeSide, PageMap, SeamEdge, Seams};

/// A `size` x `size` page with vertical seam pairs every 16 texels (64-texel edges) and four
/// full-width horizontal seams joining them: about `size^2 / 4` unknowns in one component.
pub fn synthetic(size: u32) -> Seams {
    let s = size as f32;
    let side = |a: (f32, f32), b: (f32, f32)| EdgeSide {
        page: 0,
        uv0: Vec2::new(a.0, a.1),
        uv1: Vec2::new(b.0, b.1),
    };
    let seg = 64;
    let mut edges = Vec::new();
    let mut c = 0;
    while c + 8 <= size {
        let (xa, xb) = ((c as f32 + 1.3) / s, (c as f32 + 5.3) / s);
        let mut y = 0;
        while y < size {
            let (y0, y1) = (y as f32 / s, (y + seg).min(size) as f32 / s);
            edges.push(SeamEdge {
                a: side((xa, y0), (xa, y1)),
                b: side((xb, y0), (xb, y1)),
            });
            y += seg;
        }
        c += 16;
    }
    for k in 0..4 {
        let ya = ((k * size / 4) as f32 + 2.3) / s;
        let yb = ya + 3.0 / s;
        let mut x = 0;
        while x < size {
            let (x0, x1) = (x as f32 / s, (x + seg).min(size) as f32 / s);
            edges.push(SeamEdge {
                a: side((x0, ya), (x1, ya)),
                b: side((x0, yb), (x1, yb)),
            });
            x += seg;
        }
    }
    Seams {
        page_sizes: vec![[size, size]],
        edges,
    }
}

/// A smooth 3-channel map with a step every 4 columns (so every seam has a jump to close).
pub fn synthetic_map(size: u32) -> PageMap {
    PageMap {
        width: size,
        height: size,
        channels: 3,
        data: (0..size * size)
            .flat_map(|t| {
                let (x, y) = (t % size, t / size);
                let v = (x / 4) as f32 * 0.05 + 0.001 * y as f32;
                [v, 0.5 * v, 1.0 + v]
            })
            .collect(),
    }
}
