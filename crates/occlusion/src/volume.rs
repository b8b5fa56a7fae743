//! Occlusion volumes: a low-resolution 3D grid around one object, storing per voxel the cone of
//! directions the object occludes, so the runtime can darken lighting near objects too complex
//! for spheres with the same cone-cap test it uses for spheres.
//!
//! # Definition
//!
//! For a voxel centre `x`, let `V(x, w) = 1` when the ray `x + t w`, `t > 0`, meets the object.
//! With `N = k^2` directions `w_m` drawn uniformly over the sphere, one jittered sample per
//! stratum of a `k x k` grid in Archimedes' area-preserving map
//! ([`crate::sampling::sample_uniform_sphere`]), the voxel stores
//!
//! ```text
//! f     = (1/N) sum_m V(x, w_m)                       occluded fraction of the sphere
//! a     = normalize( sum_m V(x, w_m) w_m )            occluded cone axis (mean occluded direction)
//! alpha = acos(1 - 2 f)                               cone half-angle: the cap whose solid angle
//!                                                     2 pi (1 - cos alpha) equals 4 pi f
//! b     = normalize( sum_m (1 - V(x, w_m)) w_m )      average unoccluded direction
//! ```
//!
//! Sums run over the strata in a fixed order in `f64`. When the occluded directions have no mean
//! (none hit, every ray hit: the voxel is inside a closed object, or a perfectly symmetric
//! configuration) the axis is the direction from the voxel centre to the centre of the object's
//! bounds (`+z` if they coincide), so it is always a unit vector and interpolates smoothly. When
//! no ray escapes, `b` is the zero vector ("no unoccluded direction"). For a sphere of radius `r`
//! at distance `d` the occluded set is exactly a cap, so `a` points at the centre and
//! `alpha = asin(r / d)`, `f = (1 - cos alpha) / 2` (tested).
//!
//! # Grid
//!
//! ```text
//! object bounds [lo, hi], largest extent E = max_i (hi_i - lo_i), pad = margin * E
//! bounds_min = lo - pad, bounds_max = hi + pad, size = bounds_max - bounds_min
//! h = max_i size_i / resolution,  n_i = clamp(round(size_i / h), 1, resolution)
//! voxel (x, y, z) centre = bounds_min + ((x, y, z) + 0.5) * size / n
//! voxels[(z * n_y + y) * n_x + x]      (x fastest, then y, then z: the 3D texture's order)
//! ```
//!
//! # Lookup
//!
//! [`OcclusionVolume::lookup`] filters trilinearly between voxel centres with clamp-to-edge, as a
//! GPU sampler with linear filtering would: it interpolates the axis, the unoccluded direction
//! and the fraction, renormalizes the directions, and derives the half-angle from the
//! interpolated fraction. Points outside `[bounds_min, bounds_max]` get `None`: the volume does
//! not occlude there (the margin is chosen so that the occlusion left outside is small).
//!
//! # Runtime
//!
//! The occluded cone is a spherical cap of half-angle `alpha` about `a`, so it enters the
//! runtime product exactly like a sphere's cap ([`crate::runtime`]):
//!
//! ```text
//! ambient:      AO  = cosine-weighted fraction of the hemisphere (n) inside cap(a, alpha)
//!                   = F(n . a, sin alpha)                     alpha <= pi/2 (sphere form factor)
//!                   = 1 - F(-n . a, sin(pi - alpha))          alpha >  pi/2 (the complement cap)
//! directional:  O   = T(psi, alpha, angle(L, a))             alpha <= pi/2
//!                   = 1 - T(psi, pi - alpha, pi - angle(L, a)) alpha >  pi/2
//! ```
//!
//! The complement form is exact (a cap and its complement partition the sphere) and keeps the
//! table's `theta` inside its domain `[0, pi/2]`.
//!
//! # Files
//!
//! [`volume_files`] writes two Rgba16Float 3D textures (DDS and KTX2, `width = n_x`,
//! `height = n_y`, `depth = n_z`) and a JSON header:
//!
//! ```text
//! cone        R, G, B = occluded cone axis a (unit)     A = half-angle alpha, radians in [0, pi]
//! unoccluded  R, G, B = unoccluded direction b (unit, or 0 when none)   A = occluded fraction f
//! JSON        {"version", "kind", "bounds_min", "bounds_max", "resolution", "rays_per_voxel",
//!              "layout", "voxel_centres", "filtering", "textures": {"cone", "unoccluded"} each
//!              {"format", "channels": {"r", "g", "b", "a"}}}
//! ```
//!
//! # Why this representation?
//!
//! A cone (axis, half-angle) is what the talk's runtime consumes: the same cone-cap table answers
//! spheres and volumes. Deriving `alpha` from the solid angle (not from the spread of the
//! directions) makes the ambient and directional terms agree with the true occluded amount for
//! any shape. Per-voxel seeds and per-voxel sequential sums make the build bit-identical for any
//! number of threads.
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013 (occlusion volumes:
//!   "precomputed occluded cone per voxel, cone-cone test with the same table").
//! - M. Pharr, W. Jakob, G. Humphreys, "Physically Based Rendering", 4th ed., section A.5.

use crate::cone::ConeModel;
use crate::error::{Error, ErrorKind, Result};
use crate::files::{encode_error, to_json};
use crate::sampling::{jittered, sample_uniform_sphere};
use crate::sphere_ao::sphere_form_factor;
use formats::{Dimension, Texture, TextureFormat};
use glam::{DVec3, Vec3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;
use trace::{BuildQuality, Ray, Scene};

/// Version of the volume's output bytes, written in its JSON header: the volume stage's one
/// version constant, [`pipeline::OCCLUSION_VOLUME_VERSION`]. Bump that on any change of output.
pub const VOLUME_VERSION: u32 = pipeline::OCCLUSION_VOLUME_VERSION;

/// Largest voxel count along the longest side.
pub const MAX_RESOLUTION: u32 = 256;

/// Largest number of rays per voxel (`2^20`).
pub const MAX_RAYS_PER_VOXEL: u32 = 1 << 20;

/// How a volume is built.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeSettings {
    /// Voxels along the longest side of the padded bounds, in `1..=256`.
    pub resolution: u32,
    /// Padding on every side, as a fraction of the object's largest extent; finite, `>= 0`.
    pub margin: f32,
    /// Rays per voxel, in `1..=2^20`; rounded up to a square `k^2` (`k x k` strata).
    pub rays_per_voxel: u32,
    /// Seed mixed with each voxel's index to seed its generator.
    pub seed: u64,
}

impl Default for VolumeSettings {
    /// [`VolumeSettings::draft`].
    fn default() -> Self {
        Self::draft()
    }
}

impl VolumeSettings {
    /// 16 voxels along the longest side, half the largest extent of margin, 256 rays per voxel:
    /// the draft preset, and the default.
    pub const fn draft() -> Self {
        Self {
            resolution: 16,
            margin: 0.5,
            rays_per_voxel: 256,
            seed: 0x766f_6c75,
        }
    }

    /// The draft's volume with 64 rays per voxel (twice the noise, a quarter of the time).
    pub const fn preview() -> Self {
        Self {
            rays_per_voxel: 64,
            ..Self::draft()
        }
    }

    /// The draft's volume with 1024 rays per voxel (half the noise, four times the time).
    pub const fn final_quality() -> Self {
        Self {
            rays_per_voxel: 1024,
            ..Self::draft()
        }
    }

    /// Checks the ranges documented on each field.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::new(ErrorKind::InvalidVolumeSettings, m));
        if self.resolution == 0 || self.resolution > MAX_RESOLUTION {
            return bad(format!(
                "occlusion volume resolution {} must be in 1..={MAX_RESOLUTION} voxels along the longest side",
                self.resolution
            ));
        }
        if !(self.margin.is_finite() && self.margin >= 0.0) {
            return bad(format!(
                "occlusion volume margin {} must be a finite fraction >= 0 of the object's largest extent",
                self.margin
            ));
        }
        if self.rays_per_voxel == 0 || self.rays_per_voxel > MAX_RAYS_PER_VOXEL {
            return bad(format!(
                "occlusion volume rays_per_voxel {} must be in 1..={MAX_RAYS_PER_VOXEL}",
                self.rays_per_voxel
            ));
        }
        Ok(())
    }

    /// Strata per axis `k = ceil(sqrt(rays_per_voxel))`; `k^2` rays are cast per voxel.
    pub fn strata_per_axis(&self) -> u32 {
        let n = self.rays_per_voxel.max(1);
        let mut k = f64::from(n).sqrt().floor() as u32;
        while k * k < n {
            k += 1;
        }
        k
    }
}

/// What one voxel (or a lookup) holds; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Voxel {
    /// Unit axis `a` of the occluded cone.
    pub occluded_axis: Vec3,
    /// Unit average unoccluded direction `b`, or zero when no ray escapes.
    pub unoccluded_direction: Vec3,
    /// Occluded fraction `f` of the sphere of directions, in `[0, 1]`.
    pub occluded_fraction: f32,
}

impl Voxel {
    /// Half-angle `alpha = acos(1 - 2 f)` of the cap whose solid angle is the occluded one,
    /// radians in `[0, pi]`.
    pub fn half_angle(&self) -> f32 {
        half_angle_f64(f64::from(self.occluded_fraction)) as f32
    }

    /// Ambient occlusion at a point with unit normal `n` (module docs): the cosine-weighted
    /// fraction of the hemisphere inside the occluded cap. A zero normal gives 0.
    pub fn ambient_occlusion(&self, n: Vec3) -> f32 {
        let n = n.as_dvec3().normalize_or_zero();
        let a = self.occluded_axis.as_dvec3().normalize_or_zero();
        if n == DVec3::ZERO || a == DVec3::ZERO {
            return 0.0;
        }
        let alpha = half_angle_f64(f64::from(self.occluded_fraction));
        let c = n.dot(a);
        let ao = if alpha <= PI / 2.0 {
            sphere_form_factor(c, alpha.sin())
        } else {
            1.0 - sphere_form_factor(-c, (PI - alpha).sin())
        };
        ao.clamp(0.0, 1.0) as f32
    }

    /// Fraction of the cone (axis `axis`, half-angle `psi` radians) inside the occluded cap
    /// (module docs). A zero axis gives 0.
    pub fn cone_occlusion(&self, axis: Vec3, psi: f32, model: ConeModel<'_>) -> f32 {
        let l = axis.as_dvec3().normalize_or_zero();
        let a = self.occluded_axis.as_dvec3().normalize_or_zero();
        if l == DVec3::ZERO || a == DVec3::ZERO {
            return 0.0;
        }
        let alpha = half_angle_f64(f64::from(self.occluded_fraction));
        let phi = l.dot(a).clamp(-1.0, 1.0).acos();
        let psi = f64::from(psi);
        let o = if alpha <= PI / 2.0 {
            model.coverage(psi, alpha, phi)
        } else {
            1.0 - model.coverage(psi, PI - alpha, PI - phi)
        };
        o.clamp(0.0, 1.0) as f32
    }
}

fn half_angle_f64(f: f64) -> f64 {
    (1.0 - 2.0 * f.clamp(0.0, 1.0)).clamp(-1.0, 1.0).acos()
}

/// A built occlusion volume; see the module docs for the grid and layout.
#[derive(Debug, Clone, PartialEq)]
pub struct OcclusionVolume {
    /// Lower corner of the padded bounds (object space).
    pub bounds_min: Vec3,
    /// Upper corner of the padded bounds.
    pub bounds_max: Vec3,
    /// Voxels along x, y, z, each at least 1.
    pub resolution: [u32; 3],
    /// Rays cast per voxel (`k^2`).
    pub rays_per_voxel: u32,
    /// `resolution[0] * resolution[1] * resolution[2]` voxels, x fastest, then y, then z.
    pub voxels: Vec<Voxel>,
}

impl OcclusionVolume {
    /// Index of voxel `(x, y, z)` in `voxels`.
    pub fn index(&self, x: u32, y: u32, z: u32) -> usize {
        let [nx, ny, _] = self.resolution;
        ((z as usize * ny as usize) + y as usize) * nx as usize + x as usize
    }

    /// Centre of voxel `(x, y, z)`.
    pub fn voxel_centre(&self, x: u32, y: u32, z: u32) -> Vec3 {
        voxel_centre(self.bounds_min, self.bounds_max, self.resolution, [x, y, z]).as_vec3()
    }

    /// Voxel `(x, y, z)`, or `None` out of range.
    pub fn voxel(&self, x: u32, y: u32, z: u32) -> Option<&Voxel> {
        let [nx, ny, nz] = self.resolution;
        if x >= nx || y >= ny || z >= nz {
            return None;
        }
        self.voxels.get(self.index(x, y, z))
    }

    /// Whether the voxel count matches the resolution (each at least 1) and the bounds are
    /// finite and ordered: what [`OcclusionVolume::lookup`] needs; [`OcclusionVolume::validate`]
    /// checks this and the voxel data.
    pub fn has_valid_shape(&self) -> bool {
        let count = self
            .resolution
            .iter()
            .try_fold(1usize, |acc, &n| acc.checked_mul(n as usize));
        self.resolution.iter().all(|&n| n >= 1)
            && count == Some(self.voxels.len())
            && self.bounds_min.is_finite()
            && self.bounds_max.is_finite()
            && self.bounds_min.cmple(self.bounds_max).all()
    }

    /// Checks the invariants: resolution at least 1 per axis and matching the voxel count, finite
    /// ordered bounds, unit axes, unit-or-zero unoccluded directions, fractions in `[0, 1]`.
    pub fn validate(&self) -> Result<()> {
        if !self.has_valid_shape() {
            return Err(Error::new(
                ErrorKind::InvalidVolume,
                format!(
                    "occlusion volume with resolution {:?}, bounds {} .. {} and {} voxels: need every resolution >= 1, finite ordered bounds and one voxel per cell",
                    self.resolution,
                    self.bounds_min,
                    self.bounds_max,
                    self.voxels.len()
                ),
            ));
        }
        for (i, v) in self.voxels.iter().enumerate() {
            let axis_ok =
                v.occluded_axis.is_finite() && (v.occluded_axis.length() - 1.0).abs() < 1e-3;
            let free_len = v.unoccluded_direction.length();
            let free_ok = v.unoccluded_direction.is_finite()
                && (free_len == 0.0 || (free_len - 1.0).abs() < 1e-3);
            let f_ok = (0.0..=1.0).contains(&v.occluded_fraction);
            if !(axis_ok && free_ok && f_ok) {
                return Err(Error::new(
                    ErrorKind::InvalidVolume,
                    format!(
                        "occlusion volume voxel {i}: axis {} must be unit, unoccluded direction {} unit or zero, fraction {} in [0, 1]",
                        v.occluded_axis, v.unoccluded_direction, v.occluded_fraction
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Trilinear lookup at `p` (module docs); `None` outside the bounds or for a volume whose
    /// voxel count does not match its resolution.
    pub fn lookup(&self, p: Vec3) -> Option<Voxel> {
        if !self.has_valid_shape() || !p.is_finite() {
            return None;
        }
        if p.cmplt(self.bounds_min).any() || p.cmpgt(self.bounds_max).any() {
            return None;
        }
        let size = (self.bounds_max - self.bounds_min).as_dvec3();
        let rel = (p - self.bounds_min).as_dvec3();
        let mut lo = [0u32; 3];
        let mut hi = [0u32; 3];
        let mut t = [0.0f64; 3];
        for a in 0..3 {
            let n = self.resolution[a];
            let x = if size[a] > 0.0 {
                rel[a] / size[a] * f64::from(n) - 0.5
            } else {
                0.0
            };
            let x = x.clamp(0.0, f64::from(n - 1));
            let i0 = x.floor();
            lo[a] = i0 as u32;
            hi[a] = (lo[a] + 1).min(n - 1);
            t[a] = x - i0;
        }
        let mut axis = DVec3::ZERO;
        let mut free = DVec3::ZERO;
        let mut fraction = 0.0f64;
        let mut nearest = (f64::NEG_INFINITY, lo);
        for corner in 0..8u32 {
            let pick = |a: usize| corner & (1 << a) != 0;
            let mut w = 1.0;
            let mut c = [0u32; 3];
            for a in 0..3 {
                if pick(a) {
                    w *= t[a];
                    c[a] = hi[a];
                } else {
                    w *= 1.0 - t[a];
                    c[a] = lo[a];
                }
            }
            let v = &self.voxels[self.index(c[0], c[1], c[2])];
            axis += w * v.occluded_axis.as_dvec3();
            free += w * v.unoccluded_direction.as_dvec3();
            fraction += w * f64::from(v.occluded_fraction);
            if w > nearest.0 {
                nearest = (w, c);
            }
        }
        let [x, y, z] = nearest.1;
        let axis = match axis.normalize_or_zero() {
            a if a == DVec3::ZERO => self.voxels[self.index(x, y, z)].occluded_axis.as_dvec3(),
            a => a,
        };
        Some(Voxel {
            occluded_axis: axis.as_vec3(),
            unoccluded_direction: free.normalize_or_zero().as_vec3(),
            occluded_fraction: fraction.clamp(0.0, 1.0) as f32,
        })
    }
}

fn voxel_centre(lo: Vec3, hi: Vec3, res: [u32; 3], xyz: [u32; 3]) -> DVec3 {
    let (lo, size) = (lo.as_dvec3(), (hi - lo).as_dvec3());
    let cell = |a: usize| (f64::from(xyz[a]) + 0.5) / f64::from(res[a]);
    lo + size * DVec3::new(cell(0), cell(1), cell(2))
}

fn voxel_seed(seed: u64, index: u64) -> u64 {
    seed ^ index.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

/// Builds the occlusion volume of `triangles` (one object, object space) by ray casting against
/// that object alone (module docs), in parallel over voxels; bit-identical for any thread count.
///
/// Errors: [`ErrorKind::InvalidVolumeSettings`] for bad settings, [`ErrorKind::InvalidGeometry`]
/// for an empty triangle list or one with no finite, non-degenerate triangle.
pub fn build_volume(triangles: &[[Vec3; 3]], settings: &VolumeSettings) -> Result<OcclusionVolume> {
    settings.validate()?;
    if triangles.is_empty() {
        return Err(Error::new(
            ErrorKind::InvalidGeometry,
            "occlusion volume: the object has no triangles; flag a node with a mesh",
        ));
    }
    let scene = Scene::build(triangles, BuildQuality::balanced()).map_err(|e| {
        Error::new(
            ErrorKind::InvalidGeometry,
            format!("occlusion volume: {}", e.message()),
        )
    })?;
    let Some((lo, hi)) = scene.bounds() else {
        return Err(Error::new(
            ErrorKind::InvalidGeometry,
            format!(
                "occlusion volume: none of the {} triangles is finite and non-degenerate",
                triangles.len()
            ),
        ));
    };
    let (lo_d, hi_d) = (lo.as_dvec3(), hi.as_dvec3());
    let pad = f64::from(settings.margin) * (hi_d - lo_d).max_element();
    let (bmin, bmax) = ((lo_d - pad).as_vec3(), (hi_d + pad).as_vec3());
    let size = (bmax - bmin).as_dvec3();
    let h = size.max_element() / f64::from(settings.resolution);
    let resolution = [0, 1, 2].map(|a| {
        let n = if h > 0.0 { (size[a] / h).round() } else { 1.0 };
        (n as u32).clamp(1, settings.resolution)
    });
    let [nx, ny, nz] = resolution;
    let total = nx as usize * ny as usize * nz as usize;
    let k = settings.strata_per_axis();
    let object_centre = (lo_d + hi_d) * 0.5;
    let voxels: Vec<Voxel> = (0..total)
        .into_par_iter()
        .map(|idx| {
            let x = (idx % nx as usize) as u32;
            let y = ((idx / nx as usize) % ny as usize) as u32;
            let z = (idx / (nx as usize * ny as usize)) as u32;
            let centre = voxel_centre(bmin, bmax, resolution, [x, y, z]);
            let fallback = (object_centre - centre).try_normalize().unwrap_or(DVec3::Z);
            cast_voxel(
                &scene,
                centre,
                k,
                voxel_seed(settings.seed, idx as u64),
                fallback,
            )
        })
        .collect();
    Ok(OcclusionVolume {
        bounds_min: bmin,
        bounds_max: bmax,
        resolution,
        rays_per_voxel: k * k,
        voxels,
    })
}

/// The `k x k` stratified rays of one voxel (module docs).
fn cast_voxel(scene: &Scene, centre: DVec3, k: u32, seed: u64, fallback: DVec3) -> Voxel {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let origin = centre.as_vec3();
    let (mut occluded, mut free) = (DVec3::ZERO, DVec3::ZERO);
    let mut hits = 0u64;
    for i in 0..k {
        for j in 0..k {
            let w = sample_uniform_sphere(jittered(i, j, k, &mut rng));
            if scene.occluded_opaque(&Ray::new(origin, w.as_vec3()), f32::INFINITY) {
                hits += 1;
                occluded += w;
            } else {
                free += w;
            }
        }
    }
    let n = u64::from(k) * u64::from(k);
    // A mean shorter than 1e-9 of the ray count is cancellation noise, not a direction.
    let tiny = 1e-9 * n as f64;
    let axis = if occluded.length() > tiny {
        occluded.normalize()
    } else {
        fallback
    };
    let free = if free.length() > tiny {
        free.normalize()
    } else {
        DVec3::ZERO
    };
    Voxel {
        occluded_axis: axis.as_vec3(),
        unoccluded_direction: free.as_vec3(),
        occluded_fraction: (hits as f64 / n as f64) as f32,
    }
}

/// A 3D texture as DDS and KTX2 bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextureFiles {
    /// DDS with the DX10 header.
    pub dds: Vec<u8>,
    /// KTX2.
    pub ktx2: Vec<u8>,
}

/// The encoded volume: two Rgba16Float 3D textures and the JSON header (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VolumeFiles {
    /// Occluded cone: axis xyz, half-angle (radians) in alpha.
    pub cone: TextureFiles,
    /// Unoccluded direction xyz, occluded fraction in alpha.
    pub unoccluded: TextureFiles,
    /// The JSON header, pretty-printed, with a trailing newline.
    pub json: String,
}

#[derive(Debug, Serialize)]
struct ChannelsJson {
    r: &'static str,
    g: &'static str,
    b: &'static str,
    a: &'static str,
}

#[derive(Debug, Serialize)]
struct TextureJson {
    format: &'static str,
    channels: ChannelsJson,
}

#[derive(Debug, Serialize)]
struct TexturesJson {
    cone: TextureJson,
    unoccluded: TextureJson,
}

#[derive(Debug, Serialize)]
struct VolumeJson {
    version: u32,
    kind: &'static str,
    bounds_min: [f32; 3],
    bounds_max: [f32; 3],
    resolution: [u32; 3],
    rays_per_voxel: u32,
    layout: &'static str,
    voxel_centres: &'static str,
    filtering: &'static str,
    textures: TexturesJson,
}

/// Encodes `volume` as two Rgba16Float 3D textures (DDS and KTX2) and a JSON header (module
/// docs). Validates the volume first.
///
/// Errors: [`ErrorKind::InvalidVolume`] for a volume failing [`OcclusionVolume::validate`],
/// [`ErrorKind::Encode`] when a writer fails.
pub fn volume_files(volume: &OcclusionVolume) -> Result<VolumeFiles> {
    volume.validate()?;
    let [nx, ny, nz] = volume.resolution;
    let dimension = Dimension::D3 {
        width: nx,
        height: ny,
        depth: nz,
    };
    let mut cone = Vec::with_capacity(volume.voxels.len() * 4);
    let mut unoccluded = Vec::with_capacity(volume.voxels.len() * 4);
    for v in &volume.voxels {
        cone.extend_from_slice(&v.occluded_axis.to_array());
        cone.push(v.half_angle());
        unoccluded.extend_from_slice(&v.unoccluded_direction.to_array());
        unoccluded.push(v.occluded_fraction);
    }
    let encode = |values: &[f32], what: &str| -> Result<TextureFiles> {
        let data = formats::f32_to_f16_le_bytes(values);
        let texture = Texture {
            format: TextureFormat::Rgba16Float,
            dimension,
            data: &data,
        };
        Ok(TextureFiles {
            dds: formats::dds_to_bytes(&texture).map_err(|e| encode_error(what, &e))?,
            ktx2: formats::ktx2_to_bytes(&texture).map_err(|e| encode_error(what, &e))?,
        })
    };
    let header = VolumeJson {
        version: VOLUME_VERSION,
        kind: "kiln.occlusion.volume",
        bounds_min: volume.bounds_min.to_array(),
        bounds_max: volume.bounds_max.to_array(),
        resolution: volume.resolution,
        rays_per_voxel: volume.rays_per_voxel,
        layout: "3D textures, width = resolution[0] (x), height = resolution[1] (y), depth = resolution[2] (z); x fastest",
        voxel_centres: "bounds_min + (index + 0.5) * (bounds_max - bounds_min) / resolution",
        filtering: "trilinear between voxel centres, clamp to edge; no occlusion outside the bounds",
        textures: TexturesJson {
            cone: TextureJson {
                format: "Rgba16Float",
                channels: ChannelsJson {
                    r: "occluded cone axis x (unit)",
                    g: "occluded cone axis y",
                    b: "occluded cone axis z",
                    a: "occluded cone half-angle, radians, acos(1 - 2 * occluded fraction)",
                },
            },
            unoccluded: TextureJson {
                format: "Rgba16Float",
                channels: ChannelsJson {
                    r: "average unoccluded direction x (unit, or 0 when fully occluded)",
                    g: "average unoccluded direction y",
                    b: "average unoccluded direction z",
                    a: "occluded fraction of the sphere of directions, [0, 1]",
                },
            },
        },
    };
    Ok(VolumeFiles {
        cone: encode(&cone, "volume cone texture")?,
        unoccluded: encode(&unoccluded, "volume unoccluded texture")?,
        json: to_json(&header, "volume JSON")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The half-angle of the cap with the occluded solid angle: f = 0 gives 0, f = 1/2 a
    /// hemisphere (pi/2), f = 1 the whole sphere (pi).
    #[test]
    fn half_angle_limits() {
        let v = |f: f32| Voxel {
            occluded_axis: Vec3::Z,
            unoccluded_direction: Vec3::ZERO,
            occluded_fraction: f,
        };
        assert_eq!(v(0.0).half_angle(), 0.0);
        assert!((v(0.5).half_angle() - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert!((v(1.0).half_angle() - std::f32::consts::PI).abs() < 1e-6);
        // Fully occluded: all ambient and every cone blocked; empty: nothing.
        assert_eq!(v(1.0).ambient_occlusion(Vec3::X), 1.0);
        assert_eq!(v(1.0).cone_occlusion(Vec3::X, 0.3, ConeModel::Exact), 1.0);
        assert_eq!(v(0.0).ambient_occlusion(Vec3::Z), 0.0);
        assert_eq!(v(0.0).cone_occlusion(Vec3::Z, 0.3, ConeModel::Exact), 0.0);
        // A hemisphere cap about the normal blocks all of the cosine-weighted hemisphere.
        assert!((v(0.5).ambient_occlusion(Vec3::Z) - 1.0).abs() < 1e-6);
    }

    proptest! {
        /// The complement form is continuous across alpha = pi/2 and, for a cap and its
        /// complement (f and 1 - f, opposite axes), the occlusions add to one: the two caps
        /// partition the sphere.
        #[test]
        fn complement_partitions(f in 0.0..1.0f32, nz in -1.0..1.0f32, lz in -1.0..1.0f32, psi in 0.05..1.5f32) {
            let n = Vec3::new((1.0 - nz * nz).sqrt(), 0.0, nz);
            let l = Vec3::new(0.0, (1.0 - lz * lz).sqrt(), lz);
            let a = Voxel { occluded_axis: Vec3::Z, unoccluded_direction: Vec3::ZERO, occluded_fraction: f };
            let b = Voxel { occluded_axis: -Vec3::Z, unoccluded_direction: Vec3::ZERO, occluded_fraction: 1.0 - f };
            let ao = a.ambient_occlusion(n) + b.ambient_occlusion(n);
            prop_assert!((ao - 1.0).abs() < 2e-5, "ambient {}", ao);
            let co = a.cone_occlusion(l, psi, ConeModel::Exact) + b.cone_occlusion(l, psi, ConeModel::Exact);
            prop_assert!((co - 1.0).abs() < 2e-5, "cone {}", co);
        }
    }

    /// Strata: the ray count is rounded up to the next square.
    #[test]
    fn strata_round_up() {
        let s = |n| VolumeSettings {
            rays_per_voxel: n,
            ..VolumeSettings::default()
        };
        assert_eq!(s(1).strata_per_axis(), 1);
        assert_eq!(s(256).strata_per_axis(), 16);
        assert_eq!(s(257).strata_per_axis(), 17);
        assert_eq!(s(MAX_RAYS_PER_VOXEL).strata_per_axis(), 1024);
    }
}
