//! Batched queries, optionally reordered for coherence.
//!
//! # Definition
//!
//! A batch traces rays in an internal order and writes each result at its ray's input index,
//! so the output never depends on the order. [`BatchOrder::Sorted`] sorts by the key
//!
//! ```text
//!   key = octant(d) << 30 | morton(q(o))        q(o) = 10-bit grid cell of o in the scene bounds
//!   octant(d) = [d.x < 0] << 2 | [d.y < 0] << 1 | [d.z < 0]
//!   morton(x, y, z) = bits of x, y, z interleaved (30 bits)
//! ```
//!
//! with ties broken by input index, so the order is a pure function of the rays.
//!
//! # Why this representation?
//!
//! Rays with nearby origins and the same direction octant visit the same BVH nodes in the same
//! child order, so tracing them one after another keeps those nodes in cache. The octant goes in
//! the high bits because it decides the traversal order at every node; the Morton code keeps
//! nearby origins close in the sequence. On 100k incoherent GI rays in random order over the
//! 584k-triangle benchmark room (`QUALITY.md`) sorting, its cost included, gains 10-14% for
//! closest hits and 6-21% for shadow rays per CPU-second: modest, but it pays. Rays that are
//! already coherent (generated in texel order) gain less and can keep [`BatchOrder::Input`].
//!
//! # References
//!
//! - G. M. Morton, "A computer oriented geodetic data base and a new technique in file
//!   sequencing", IBM 1966.
//! - B. Moon et al., "Cache-Oblivious Ray Reordering", ACM TOG 29(3), 2010.

use glam::Vec3;

use crate::{Error, ErrorKind, Hit, Ray, Scene};

/// In which order a batch traces its rays (results are always in input order).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum BatchOrder {
    /// Trace in input order: best when the caller's rays are already coherent (texel order).
    #[default]
    Input,
    /// Sort by direction octant, then by the Morton code of the origin, then trace.
    Sorted,
}

/// Spreads the low 10 bits of `x` so that there are two zero bits between each.
fn spread_bits(x: u32) -> u32 {
    let mut x = x & 0x3ff;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    x = (x | (x << 2)) & 0x0924_9249;
    x
}

/// 30-bit Morton code of a point given in grid cells `0..1024` per axis.
fn morton3(cell: [u32; 3]) -> u32 {
    spread_bits(cell[0]) << 2 | spread_bits(cell[1]) << 1 | spread_bits(cell[2])
}

/// The sort key of the module doc.
fn sort_key(ray: &Ray, min: Vec3, scale: Vec3) -> u32 {
    let d = ray.direction;
    let octant = u32::from(d.x < 0.0) << 2 | u32::from(d.y < 0.0) << 1 | u32::from(d.z < 0.0);
    // NaN origins map to cell 0 (`as` saturates NaN to 0); such rays miss anyway.
    let q = ((ray.origin - min) * scale).clamp(Vec3::ZERO, Vec3::splat(1023.0));
    octant << 30 | morton3([q.x as u32, q.y as u32, q.z as u32])
}

impl Scene {
    /// The order in which a batch traces `rays`.
    fn batch_order(&self, rays: &[Ray], order: BatchOrder) -> Vec<usize> {
        let mut indices: Vec<usize> = (0..rays.len()).collect();
        if order == BatchOrder::Sorted
            && let Some((min, max)) = self.bounds()
        {
            let extent = (max - min).max(Vec3::splat(f32::MIN_POSITIVE));
            let scale = Vec3::splat(1024.0) / extent;
            let mut keyed: Vec<(u32, usize)> = indices
                .iter()
                .map(|&i| (sort_key(&rays[i], min, scale), i))
                .collect();
            keyed.sort_unstable();
            indices = keyed.into_iter().map(|(_, i)| i).collect();
        }
        indices
    }

    fn check_lengths(rays: usize, out: usize) -> Result<(), Error> {
        if rays == out {
            Ok(())
        } else {
            Err(Error::new(
                ErrorKind::LengthMismatch,
                format!("batch of {rays} rays was given an output slice of {out} entries"),
            ))
        }
    }

    /// [`Scene::closest_hit`] for every ray, results in `out[i]` for `rays[i]`.
    ///
    /// One `t_max` serves all rays: with unnormalized directions (`direction = target - origin`)
    /// a shared `t_max` of `1 - eps` stops each ray at its own target.
    ///
    /// # Errors
    ///
    /// [`ErrorKind::LengthMismatch`] when `out.len() != rays.len()` (nothing is written).
    pub fn closest_hit_batch(
        &self,
        rays: &[Ray],
        t_max: f32,
        filter: impl Fn(u32, f32, f32) -> bool,
        order: BatchOrder,
        out: &mut [Option<Hit>],
    ) -> Result<(), Error> {
        Self::check_lengths(rays.len(), out.len())?;
        for i in self.batch_order(rays, order) {
            out[i] = self.closest_hit(&rays[i], t_max, &filter);
        }
        Ok(())
    }

    /// [`Scene::occluded`] for every ray, results in `out[i]` for `rays[i]` (see
    /// [`Scene::closest_hit_batch`] for `t_max`).
    ///
    /// # Errors
    ///
    /// [`ErrorKind::LengthMismatch`] when `out.len() != rays.len()` (nothing is written).
    pub fn occluded_batch(
        &self,
        rays: &[Ray],
        t_max: f32,
        filter: impl Fn(u32, f32, f32) -> bool,
        order: BatchOrder,
        out: &mut [bool],
    ) -> Result<(), Error> {
        Self::check_lengths(rays.len(), out.len())?;
        for i in self.batch_order(rays, order) {
            out[i] = self.occluded(&rays[i], t_max, &filter);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spreading puts bit k of the input at bit 3k: 0b1011 -> bits 0, 3, 9.
    #[test]
    fn spread_bits_interleaves() {
        assert_eq!(spread_bits(0b1011), 1 | 1 << 3 | 1 << 9);
        assert_eq!(spread_bits(0x3ff), 0x0924_9249);
        // x is the most significant of each triple.
        assert_eq!(morton3([1, 0, 0]), 0b100);
        assert_eq!(morton3([0, 1, 0]), 0b010);
        assert_eq!(morton3([1023, 1023, 1023]), (1 << 30) - 1);
    }
}
