//! Rectangle packing into pages: MaxRects with the best-short-side-fit rule.
//!
//! J. Jylänki, "A Thousand Ways to Pack the Bin: A Practical Approach to Two-Dimensional
//! Rectangle Bin Packing" (2010), section 5 (MaxRects). A page keeps the list of its *maximal
//! free rectangles* (free areas not contained in any other free area; they may overlap). A new
//! rectangle goes into the free rectangle where it leaves the shortest leftover side (ties: the
//! longest leftover side, then the lowest row, then the lowest column), at that free
//! rectangle's corner; every free rectangle it overlaps is then split into the up to four
//! maximal rectangles around it, and free rectangles contained in others are removed.
//!
//! Pages are filled first-fit: each rectangle, in the caller's order, goes into the first page
//! where it fits, and a new page opens when none has room. Sizes are in the caller's units (the
//! layout packs in 4x4 texel blocks, so that every position is block-aligned). Rectangles are
//! never rotated: a node's region maps its UVs by a scale and an offset only (the manifest's
//! `lightmapScaleOffset`).
//!
//! Why not a crate: the maintained packers for Rust (`crunch`, `rectangle-pack`) pack one bin
//! at a time and stop at the first rectangle that does not fit, so filling a page, then the
//! next, with the small rectangles that still fit the first page's gaps would repack from
//! scratch after every miss; `etagere` and `guillotiere` are dynamic shelf and guillotine
//! allocators for GPU texture caches, which pack less tightly than MaxRects. The rule above is
//! about 100 lines and deterministic by construction (integer arithmetic, the caller's order).

/// A rectangle in pack units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Rect {
    x: u32,
    y: u32,
    w: u32,
    h: u32,
}

impl Rect {
    fn contains(&self, o: &Rect) -> bool {
        o.x >= self.x
            && o.y >= self.y
            && o.x + o.w <= self.x + self.w
            && o.y + o.h <= self.y + self.h
    }

    fn overlaps(&self, o: &Rect) -> bool {
        o.x < self.x + self.w && self.x < o.x + o.w && o.y < self.y + self.h && self.y < o.y + o.h
    }
}

/// A placement's score, compared lexicographically.
type Score = (u32, u32, u32, u32);

/// One page being filled.
struct Bin {
    free: Vec<Rect>,
}

impl Bin {
    fn new(w: u32, h: u32) -> Self {
        Bin {
            free: vec![Rect { x: 0, y: 0, w, h }],
        }
    }

    /// The best place for a `w x h` rectangle: its corner and its score (smaller is better:
    /// shorter leftover side, longer leftover side, row, column).
    fn find(&self, w: u32, h: u32) -> Option<((u32, u32), Score)> {
        self.free
            .iter()
            .filter(|f| f.w >= w && f.h >= h)
            .map(|f| {
                let (lw, lh) = (f.w - w, f.h - h);
                ((f.x, f.y), (lw.min(lh), lw.max(lh), f.y, f.x))
            })
            .min_by_key(|&(_, score)| score)
    }

    /// Marks `r` used: splits the free rectangles it overlaps and prunes contained ones.
    fn place(&mut self, r: Rect) {
        let mut next = Vec::with_capacity(self.free.len() + 4);
        let mut new = Vec::new();
        for f in &self.free {
            if !f.overlaps(&r) {
                next.push(*f);
                continue;
            }
            if r.x > f.x {
                new.push(Rect { w: r.x - f.x, ..*f });
            }
            if r.x + r.w < f.x + f.w {
                new.push(Rect {
                    x: r.x + r.w,
                    w: f.x + f.w - (r.x + r.w),
                    ..*f
                });
            }
            if r.y > f.y {
                new.push(Rect { h: r.y - f.y, ..*f });
            }
            if r.y + r.h < f.y + f.h {
                new.push(Rect {
                    y: r.y + r.h,
                    h: f.y + f.h - (r.y + r.h),
                    ..*f
                });
            }
        }
        // Only the split pieces can be contained in something: the untouched free rectangles
        // were maximal before and stay so.
        let mut kept: Vec<Rect> = Vec::with_capacity(new.len());
        for (i, a) in new.iter().enumerate() {
            let inside_other_new = new
                .iter()
                .enumerate()
                .any(|(j, b)| j != i && b.contains(a) && (a != b || j < i));
            if !inside_other_new && !next.iter().any(|b| b.contains(a)) {
                kept.push(*a);
            }
        }
        next.extend(kept);
        self.free = next;
    }
}

/// Packs `sizes` (`(w, h)`, in order) into pages of `page_w x page_h`, first fit. Returns each
/// rectangle's `(page, x, y)`, or `None` for a rectangle larger than a page. Pages are opened
/// only when needed, so page `k` exists when some rectangle is on it; at most `max_pages` are
/// opened (rectangles that find no room then get `None`).
pub fn pack(
    sizes: &[(u32, u32)],
    page_w: u32,
    page_h: u32,
    max_pages: usize,
) -> Vec<Option<(usize, u32, u32)>> {
    let mut bins: Vec<Bin> = Vec::new();
    sizes
        .iter()
        .map(|&(w, h)| {
            if w == 0 || h == 0 || w > page_w || h > page_h {
                return None;
            }
            let found = bins
                .iter()
                .enumerate()
                .find_map(|(b, bin)| bin.find(w, h).map(|(at, _)| (b, at)));
            let (b, (x, y)) = match found {
                Some(f) => f,
                None if bins.len() < max_pages => {
                    bins.push(Bin::new(page_w, page_h));
                    (bins.len() - 1, (0, 0))
                }
                None => return None,
            };
            bins[b].place(Rect { x, y, w, h });
            Some((b, x, y))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn overlap_free(sizes: &[(u32, u32)], spots: &[Option<(usize, u32, u32)>]) -> bool {
        let rects: Vec<(usize, Rect)> = (sizes.iter().zip(spots))
            .filter_map(|(&(w, h), s)| s.map(|(p, x, y)| (p, Rect { x, y, w, h })))
            .collect();
        rects
            .iter()
            .enumerate()
            .all(|(i, (p, a))| rects[..i].iter().all(|(q, b)| p != q || !a.overlaps(b)))
    }

    #[test]
    fn equal_squares_fill_a_page_exactly() {
        // 16 squares of 4 in a 16x16 page: a perfect tiling, and MaxRects finds it.
        let sizes = vec![(4, 4); 16];
        let spots = pack(&sizes, 16, 16, usize::MAX);
        assert!(spots.iter().all(|s| matches!(s, Some((0, ..)))));
        assert!(overlap_free(&sizes, &spots));
        // The 17th opens a second page.
        let sizes = vec![(4, 4); 17];
        assert_eq!(pack(&sizes, 16, 16, usize::MAX)[16], Some((1, 0, 0)));
    }

    #[test]
    fn mixed_rectangles_stay_apart_inside_their_pages() {
        // A deterministic spread of sizes (an LCG), largest first as the layout orders them.
        let mut s = 12345u64;
        let mut sizes: Vec<(u32, u32)> = (0..300)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (1 + (s >> 33) as u32 % 40, 1 + (s >> 45) as u32 % 40)
            })
            .collect();
        sizes.sort_by_key(|&(w, h)| std::cmp::Reverse((w.max(h), w * h)));
        let spots = pack(&sizes, 128, 128, usize::MAX);
        assert!(overlap_free(&sizes, &spots));
        for (&(w, h), s) in sizes.iter().zip(&spots) {
            let (_, x, y) = s.unwrap();
            assert!(x + w <= 128 && y + h <= 128);
        }
        // Dense: the pages but the last hold at least 80% of their area.
        let pages = spots.iter().flatten().map(|s| s.0).max().unwrap() + 1;
        for p in 0..pages - 1 {
            let used: u32 = (sizes.iter().zip(&spots))
                .filter(|(_, s)| s.unwrap().0 == p)
                .map(|(&(w, h), _)| w * h)
                .sum();
            assert!(used as f64 >= 0.8 * 128.0 * 128.0, "page {p}: {used}");
        }
    }

    #[test]
    fn too_large_or_past_the_page_limit_is_none() {
        assert_eq!(pack(&[(9, 1)], 8, 8, 1), vec![None]);
        assert_eq!(
            pack(&[(8, 8), (8, 8)], 8, 8, 1),
            vec![Some((0, 0, 0)), None]
        );
    }
}
