//! One sample of a texel: its start point's gather and next-event estimation, and the path
//! below it (bounces with next-event estimation, MIS against the gather, Russian roulette).
//! The estimator it computes is specified in the `integrator` module docs.

use std::f32::consts::PI;

use glam::Vec3;
use scene::{LightKind, LightMode, Material};
use trace::{Hit, Ray};

use crate::bake_scene::{BakeScene, interpolate2, interpolate3};
use crate::footprint::Start;
use crate::integrator::{GATHER_COSINE_WEIGHT, LightSums, Sums, luminance};
use crate::sampling::{
    Frame, TexelSequence, cosine_hemisphere_pdf, mixture_hemisphere_pdf, power_heuristic,
    sample_cdf, sample_cosine_hemisphere, sample_mixture_hemisphere, sample_uniform_cone,
    sample_uniform_triangle, uniform_hemisphere_pdf,
};
use crate::settings::{BakeSettings, ROUND};

/// Dimension keys (hashed, see `sampling`): the point pick, texel light samples, and per bounce
/// vertex `v` the range `(v + 1) << 16 ..`.
pub(crate) const DIM_PICK: u32 = 0;
pub(crate) const DIM_FOOTPRINT: u32 = 1;
// `TexelSequence::round_permutation` pairs the 16 samples of a round.
const _: () = assert!(ROUND == 16);
const DIM_TEXEL_EMITTER: u32 = 4;
const DIM_TEXEL_SKY: u32 = 8;
const DIM_TEXEL_LIGHTS: u32 = 16;
const DIM_EMITTER: u32 = 0;
const DIM_SKY: u32 = 4;
const DIM_BOUNCE: u32 = 6;
const DIM_ROULETTE: u32 = 8;
const DIM_LIGHTS: u32 = 16;

/// A texel's tracer: its scene, settings and sample sequence, and the rays it traced.
pub(crate) struct Tracer<'a> {
    pub scene: &'a BakeScene,
    pub settings: &'a BakeSettings,
    pub seq: TexelSequence,
    pub rays: u64,
}

/// A surface point found by a ray, oriented towards where the ray came from.
struct Surface<'a> {
    position: Vec3,
    /// Geometric normal on the ray's side.
    ng: Vec3,
    /// Shading normal on the ray's side.
    ns: Vec3,
    material: &'a Material,
    uv: glam::Vec2,
}

impl<'a> Tracer<'a> {
    fn closest(&mut self, origin: Vec3, dir: Vec3) -> Option<Hit> {
        self.rays += 1;
        let bvh = self.scene.bvh.as_ref()?;
        let ray = Ray::new(origin, dir);
        if !self.scene.masked {
            return bvh.closest_hit_opaque(&ray, f32::INFINITY);
        }
        bvh.closest_hit(&ray, f32::INFINITY, |t, u, v| {
            self.scene.alpha_pass(t, u, v)
        })
    }

    fn occluded(&mut self, origin: Vec3, dir: Vec3, t_max: f32) -> bool {
        self.rays += 1;
        let Some(bvh) = self.scene.bvh.as_ref() else {
            return false;
        };
        let ray = Ray::new(origin, dir);
        if !self.scene.masked {
            return bvh.occluded_opaque(&ray, t_max);
        }
        bvh.occluded(&ray, t_max, |t, u, v| self.scene.alpha_pass(t, u, v))
    }

    fn surface(&self, hit: &Hit, dir: Vec3) -> Surface<'a> {
        let scene = self.scene;
        let info = &scene.triangles[hit.triangle as usize];
        let b = hit.barycentrics();
        let side = if hit.front_face { 1.0 } else { -1.0 };
        let ng = hit.geometric_normal * side;
        let mut ns = interpolate3(info.normals, b).normalize_or_zero() * side;
        if ns.dot(-dir).is_nan() || ns.dot(-dir) <= 0.0 {
            ns = ng;
        }
        Surface {
            position: interpolate3(scene.positions[hit.triangle as usize], b),
            ng,
            ns,
            material: &scene.materials[info.material as usize],
            uv: interpolate2(info.uvs, b),
        }
    }

    fn emission(&self, m: &Material, uv: glam::Vec2) -> [f32; 3] {
        let mut e = m.emissive;
        if let Some(t) = m.emissive_texture {
            let s = self.scene.textures[t.texture as usize].sample(t.apply(uv));
            for c in 0..3 {
                e[c] *= s[c];
            }
        }
        e.map(|v| if v.is_finite() { v.max(0.0) } else { 0.0 })
    }

    fn albedo(&self, m: &Material, uv: glam::Vec2) -> [f32; 3] {
        let mut a = [m.base_color[0], m.base_color[1], m.base_color[2]];
        if let Some(t) = m.base_color_texture {
            let s = self.scene.textures[t.texture as usize].sample(t.apply(uv));
            for c in 0..3 {
                a[c] *= s[c];
            }
        }
        a.map(|v| {
            if v.is_finite() {
                v.clamp(0.0, 1.0)
            } else {
                0.0
            }
        })
    }

    /// A sample of light `j` seen from `p`: unit direction towards it, the shadow ray's
    /// direction and `t_max`, and the radiance integral it delivers (lux-like units: `E` for a
    /// directional light, `I / d^2` times the falloffs for a point or spot light).
    fn sample_light(
        &self,
        j: usize,
        p: Vec3,
        u: glam::Vec2,
    ) -> Option<(Vec3, Vec3, f32, [f32; 3])> {
        let l = &self.scene.lights[j];
        let power = l.color.map(|c| c * l.intensity);
        match l.kind {
            LightKind::Directional { angular_radius } => {
                let axis = (-l.direction).normalize_or(Vec3::Y);
                let wi = if angular_radius > 0.0 {
                    let local = sample_uniform_cone(u, angular_radius.cos());
                    Frame::new(axis).to_world(local).normalize()
                } else {
                    axis
                };
                Some((wi, wi, f32::INFINITY, power))
            }
            LightKind::Point | LightKind::Spot { .. } => {
                let d = l.position - p;
                let dist2 = d.length_squared();
                if !(dist2 > 0.0 && dist2.is_finite()) {
                    return None;
                }
                let dist = dist2.sqrt();
                let wi = d / dist;
                let mut f = 1.0 / dist2;
                if let Some(range) = l.range {
                    f *= (1.0 - (dist / range).powi(4)).clamp(0.0, 1.0);
                }
                if let LightKind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                } = l.kind
                {
                    let (ci, co) = (inner_cone_angle.cos(), outer_cone_angle.cos());
                    let scale = 1.0 / (ci - co).max(1e-3);
                    let a = ((l.direction.dot(-wi) - co) * scale).clamp(0.0, 1.0);
                    f *= a * a;
                }
                if f <= 0.0 {
                    return None;
                }
                Some((wi, d, 1.0 - 1e-4, power.map(|c| c * f)))
            }
        }
    }

    /// One emissive-triangle sample seen from `p` (surface normals `ns`, `ng`): direction,
    /// emitted radiance, and the solid-angle density of having sampled it; `None` when it
    /// faces away, lies below the surface or is occluded.
    fn sample_emitter(
        &mut self,
        p: Vec3,
        ns: Vec3,
        ng: Vec3,
        n: u32,
        dim: u32,
    ) -> Option<(Vec3, [f32; 3], f32)> {
        let scene = self.scene;
        if scene.emitters.is_empty() {
            return None;
        }
        let (k, _) = sample_cdf(&scene.emitter_cdf, self.seq.get(n, dim) as f64);
        let t = scene.emitters[k];
        let ti = &scene.triangles[t as usize];
        let b = sample_uniform_triangle(self.seq.get2(n, dim + 1));
        let tri = scene.positions[t as usize];
        let d = interpolate3(tri, b) - p;
        let dist2 = d.length_squared();
        if dist2.is_nan() || dist2 <= 0.0 {
            return None;
        }
        let light_m = &scene.materials[ti.material as usize];
        let light_ng = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
        let wi = d / dist2.sqrt();
        let cos_l = -light_ng.dot(wi);
        let faces = cos_l > 0.0 || (light_m.double_sided && cos_l < 0.0);
        if !faces || wi.dot(ns) <= 0.0 || wi.dot(ng) <= 0.0 {
            return None;
        }
        let pl = ti.emitter_area_pdf * dist2 / cos_l.abs();
        if !(pl > 0.0 && pl.is_finite()) || self.occluded(p, d, 1.0 - 1e-4) {
            return None;
        }
        Some((wi, self.emission(light_m, interpolate2(ti.uvs, b)), pl))
    }

    /// One sky-map sample seen from `p`: direction, radiance, solid-angle density.
    fn sample_sky(
        &mut self,
        p: Vec3,
        ns: Vec3,
        ng: Vec3,
        n: u32,
        dim: u32,
    ) -> Option<(Vec3, [f32; 3], f32)> {
        let sky = &self.scene.sky;
        if !sky.importance_sampled() {
            return None;
        }
        // At the texel (`dim == DIM_TEXEL_SKY`) the sky sample reuses the stratified gather
        // point: each estimator stays unbiased, and the map's samples get the Sobol' net's
        // stratification instead of independent numbers.
        let u = if dim == DIM_TEXEL_SKY {
            self.seq.gather(n)
        } else {
            self.seq.get2(n, dim)
        };
        let wi = sky.sample(u)?;
        let ps = sky.pdf(wi);
        if wi.dot(ns) <= 0.0
            || wi.dot(ng) <= 0.0
            || ps.is_nan()
            || ps <= 0.0
            || self.occluded(p, wi, f32::INFINITY)
        {
            return None;
        }
        Some((wi, sky.radiance(wi), ps))
    }

    /// One sample of the texel at `point`: adds its SH and `E_N` contributions to `s` and each
    /// baked light's visible deposit to `lights` (one entry per scene light); returns, when the
    /// gather ray hit a back face of single-sided geometry, the ray's share of the hemisphere's
    /// solid angle relative to a uniform ray's (`1 / (2 pi p)`), else 0.
    pub(crate) fn texel_sample(
        &mut self,
        point: &Start,
        n: u32,
        s: &mut Sums,
        lights: &mut [LightSums],
    ) -> f32 {
        let ns = point.normal;
        let ng = if point.geometric_normal.dot(ns) < 0.0 {
            -point.geometric_normal
        } else {
            point.geometric_normal
        };
        let origin = point.position + ng * self.scene.offset(point.position);
        let frame = Frame::new(ns);
        let a = GATHER_COSINE_WEIGHT;
        let local = sample_mixture_hemisphere(self.seq.gather(n), a);
        let dir = frame.to_world(local).normalize();
        // A direction above the shading hemisphere but below the triangle's own plane (smooth
        // normals on coarse geometry) would start inside the surface: trace its mirror image
        // about that plane instead, the nearest direction the surface can see, and deposit the
        // radiance along the original direction. (Zero there would darken every smooth-shaded
        // texel: 12% in the white furnace of a 12-segment sphere.)
        let cos_g = dir.dot(ng);
        let traced = if cos_g > 0.0 {
            dir
        } else {
            (dir - 2.0 * cos_g * ng).normalize()
        };
        let gather_pdf = mixture_hemisphere_pdf(local.z, a);
        // MIS against the texel's emitter and sky samples only where the gather direction is
        // the traced one (a mirrored direction estimates a different part of the integral).
        let first_pdf = (cos_g > 0.0).then_some(gather_pdf);
        let (l, back_face) = self.path(origin, traced, n, first_pdf);
        let w = 1.0 / gather_pdf as f64;
        s.deposit(dir, l.map(|v| v * w));
        // NEE of emitters and the sky map at the texel, MIS-weighted against the gather.
        if let Some((wi, le, pl)) = self.sample_emitter(origin, ns, ng, n, DIM_TEXEL_EMITTER) {
            let w = power_heuristic(pl, mixture_hemisphere_pdf(wi.dot(ns), a)) / pl;
            s.deposit(wi, le.map(|v| (v * w) as f64));
        }
        if let Some((wi, le, ps)) = self.sample_sky(origin, ns, ng, n, DIM_TEXEL_SKY) {
            let w = power_heuristic(ps, mixture_hemisphere_pdf(wi.dot(ns), a)) / ps;
            s.deposit(wi, le.map(|v| (v * w) as f64));
        }
        for j in 0..self.scene.lights.len() {
            if self.scene.lights[j].mode != LightMode::Baked {
                continue;
            }
            let u = self.seq.get2(n, DIM_TEXEL_LIGHTS + 2 * j as u32);
            let Some((wi, ray_dir, t_max, value)) = self.sample_light(j, origin, u) else {
                continue;
            };
            if wi.dot(ns) <= 0.0 || wi.dot(ng) <= 0.0 || self.occluded(origin, ray_dir, t_max) {
                continue;
            }
            let value = value.map(f64::from);
            s.deposit(wi, value);
            let (lum, dir) = (luminance(value), wi.as_dvec3());
            let l = &mut lights[j];
            for c in 0..3 {
                l.strength[c] += value[c];
            }
            l.direction += lum * dir;
            l.at_normal += lum * s.normal.dot(dir).max(0.0);
        }
        if back_face {
            uniform_hemisphere_pdf(0.0) / gather_pdf
        } else {
            0.0
        }
    }

    /// Radiance arriving at `origin` from direction `dir` (travelling along `-dir`), with
    /// `bounces` diffuse bounces; and whether the first hit was a back face of single-sided
    /// geometry (absorbed).
    fn path(
        &mut self,
        mut origin: Vec3,
        mut dir: Vec3,
        n: u32,
        first_pdf: Option<f32>,
    ) -> ([f64; 3], bool) {
        let scene = self.scene;
        let mut l = [0.0f64; 3];
        let mut beta = [1.0f32; 3];
        // Density of the direction that found the current ray, for MIS against light
        // sampling of the point it finds; `None`: no light sampling competes (weight 1).
        let mut prev_pdf: Option<f32> = first_pdf;
        let add = |l: &mut [f64; 3], beta: [f32; 3], w: f32, rgb: [f32; 3]| {
            for c in 0..3 {
                l[c] += (beta[c] * w * rgb[c]) as f64;
            }
        };
        for depth in 0..=self.settings.bounces {
            let Some(hit) = self.closest(origin, dir) else {
                let sky = scene.sky.radiance(dir);
                let w = match prev_pdf {
                    Some(pb) if scene.sky.importance_sampled() => {
                        power_heuristic(pb, scene.sky.pdf(dir))
                    }
                    _ => 1.0,
                };
                add(&mut l, beta, w, sky);
                break;
            };
            let info = scene.triangles[hit.triangle as usize];
            let surf = self.surface(&hit, dir);
            if !hit.front_face && !surf.material.double_sided {
                return (l, depth == 0);
            }
            let le = self.emission(surf.material, surf.uv);
            if le.iter().any(|&v| v > 0.0) {
                let w = match prev_pdf {
                    None => 1.0,
                    Some(pb) => {
                        let cos_l = surf.ng.dot(dir).abs();
                        let pl = info.emitter_area_pdf * hit.t * hit.t / cos_l.max(1e-12);
                        power_heuristic(pb, pl)
                    }
                };
                add(&mut l, beta, w, le);
            }
            if depth == self.settings.bounces {
                break;
            }
            let albedo = self.albedo(surf.material, surf.uv);
            if albedo.iter().all(|&a| a == 0.0) {
                break;
            }
            let vertex = (depth + 1) << 16;
            let p = surf.position + surf.ng * scene.offset(surf.position);
            let f = albedo.map(|a| a / PI);
            let bf: [f32; 3] = std::array::from_fn(|c| beta[c] * f[c]);

            // NEE: punctual and directional lights (every mode).
            for j in 0..scene.lights.len() {
                let u = self.seq.get2(n, vertex + DIM_LIGHTS + 2 * j as u32);
                let Some((wi, ray_dir, t_max, value)) = self.sample_light(j, p, u) else {
                    continue;
                };
                let cos = wi.dot(surf.ns);
                if cos <= 0.0 || wi.dot(surf.ng) <= 0.0 || self.occluded(p, ray_dir, t_max) {
                    continue;
                }
                add(&mut l, bf, cos, value);
            }
            // NEE: one emissive triangle by power (a uniform point on it), and the sky map.
            if let Some((wi, le, pl)) =
                self.sample_emitter(p, surf.ns, surf.ng, n, vertex + DIM_EMITTER)
            {
                let cos = wi.dot(surf.ns);
                let w = power_heuristic(pl, cosine_hemisphere_pdf(cos));
                add(&mut l, bf, cos * w / pl, le);
            }
            if let Some((wi, le, ps)) = self.sample_sky(p, surf.ns, surf.ng, n, vertex + DIM_SKY) {
                let cos = wi.dot(surf.ns);
                let w = power_heuristic(ps, cosine_hemisphere_pdf(cos));
                add(&mut l, bf, cos * w / ps, le);
            }
            // Continue: cosine sampling about the shading normal (f cos / pdf = albedo). A
            // direction under the triangle's plane is mirrored above it, as at the texel; it
            // then estimates a part of the integral no light sample covers: MIS weight 1.
            let local = sample_cosine_hemisphere(self.seq.get2(n, vertex + DIM_BOUNCE));
            let mut wi = Frame::new(surf.ns).to_world(local).normalize();
            let cos_g = wi.dot(surf.ng);
            let mirrored = cos_g <= 0.0;
            if mirrored {
                wi = (wi - 2.0 * cos_g * surf.ng).normalize();
                if wi.dot(surf.ng).is_nan() || wi.dot(surf.ng) <= 0.0 {
                    break;
                }
            }
            for c in 0..3 {
                beta[c] *= albedo[c];
            }
            if depth + 1 >= self.settings.russian_roulette_after {
                let q = beta.iter().fold(0.0f32, |a, &b| a.max(b)).clamp(0.05, 1.0);
                if q < 1.0 {
                    if self.seq.get(n, vertex + DIM_ROULETTE) >= q {
                        break;
                    }
                    beta = beta.map(|b| b / q);
                }
            }
            prev_pdf = (!mirrored).then(|| cosine_hemisphere_pdf(local.z));
            origin = p;
            dir = wi;
        }
        (l, false)
    }
}
