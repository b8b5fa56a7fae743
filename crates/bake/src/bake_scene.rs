//! The level prepared for baking: BVH, per-triangle attributes, emitters, lights, sky.

use glam::{Vec2, Vec3};
use scene::{AlphaMode, Light, LightKind, Material, Texture};

use crate::error::{Error, ErrorKind};
use crate::sky::{Sky, SkySampler};

/// Attributes of one traced triangle (indexed like the BVH's input slice).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TriangleInfo {
    /// Index into [`BakeScene::materials`].
    pub material: u32,
    /// Unit shading normals at the corners.
    pub normals: [Vec3; 3],
    /// Material UVs (`TEXCOORD_0`) at the corners, zero when the mesh has none.
    pub uvs: [Vec2; 3],
    /// Area in world units squared.
    pub area: f32,
    /// Probability that emitter next-event estimation picks this triangle, divided by its area
    /// (the area density of a light sample on it); 0 for triangles that do not emit.
    pub emitter_area_pdf: f32,
}

/// A level, prepared once for every page's bake.
///
/// Holds the BVH over every triangle of every node with `cast = true` (in scene order), the
/// material and interpolation attributes per triangle, the emissive triangles with a CDF by
/// emitted power (area times luminance of the emissive factor times the texture's mean), the
/// punctual lights, and the sky with its importance-sampling CDF.
#[derive(Debug)]
pub struct BakeScene {
    pub(crate) bvh: Option<trace::Scene>,
    /// World corners per triangle: the traced ones first (the BVH's input, its triangle ids),
    /// then those of nodes with `cast = false` (baked, never hit).
    pub(crate) positions: Vec<[Vec3; 3]>,
    /// Attributes, indexed like `positions`.
    pub(crate) triangles: Vec<TriangleInfo>,
    /// Per scene-wide triangle id ([`scene::Scene::triangle_offsets`], what the raster's sample
    /// points name), its index in `positions` and `triangles`.
    pub(crate) corners: Vec<u32>,
    pub(crate) materials: Vec<Material>,
    pub(crate) textures: Vec<Texture>,
    /// Emissive triangle indices and the CDF over them (`emitters.len() + 1` entries).
    pub(crate) emitters: Vec<u32>,
    pub(crate) emitter_cdf: Vec<f64>,
    pub(crate) lights: Vec<Light>,
    pub(crate) sky: SkySampler,
    /// Ray origin offset at the origin of world space; grows with `|p|` (see `offset`).
    pub(crate) epsilon: f32,
    pub(crate) traced_triangles: usize,
    /// Whether any material is alpha-masked. Without one every hit is accepted, and the
    /// tracer skips the test per candidate hit ([`BakeScene::alpha_pass`] reads the
    /// triangle's and the material's records: 1.3% of a CPU profile of the 2CylinderEngine's
    /// preview, plus the cache misses they cause). The same hits either way.
    pub(crate) masked: bool,
}

impl BakeScene {
    /// Prepares `level` lit by `sky`.
    ///
    /// Errors: indices, materials or textures out of range, non-finite light parameters, an
    /// invalid sky, a BVH build failure.
    pub fn new(level: &scene::Scene, sky: Sky) -> Result<Self, Error> {
        let sky = SkySampler::new(&sky)?;
        let texture_means = check_textures(level)?;
        let Gathered {
            mut positions,
            mut triangles,
            powers,
            receiver_positions,
            receiver_triangles,
            corners,
        } = gather_triangles(level, &texture_means)?;
        let (emitters, emitter_cdf) = emitter_distribution(&powers, &mut triangles);
        let traced = positions.len();
        let corners = corners
            .into_iter()
            .map(|c: Result<u32, u32>| c.unwrap_or_else(|k| traced as u32 + k))
            .collect();
        check_lights(&level.lights)?;
        let extent = level
            .bounds()
            .map_or(1.0, |(lo, hi)| (hi - lo).max_element())
            .max(1e-6);
        let bvh = if traced == 0 {
            None
        } else {
            Some(
                trace::Scene::build(&positions, trace::BuildQuality::balanced()).map_err(|e| {
                    Error::new(ErrorKind::Trace, format!("building the BVH failed: {e}"))
                })?,
            )
        };
        positions.extend(receiver_positions);
        triangles.extend(receiver_triangles);
        Ok(BakeScene {
            bvh,
            traced_triangles: traced,
            positions,
            triangles,
            corners,
            materials: level.materials.clone(),
            textures: level.textures.clone(),
            emitters,
            emitter_cdf,
            lights: level.lights.clone(),
            sky,
            epsilon: extent * 1e-5,
            masked: level
                .materials
                .iter()
                .any(|m| matches!(m.alpha_mode, AlphaMode::Mask { .. })),
        })
    }

    /// World corners and unit shading normals of scene-wide triangle `t`, or `None` past the
    /// scene's triangles.
    pub(crate) fn corners(&self, t: u32) -> Option<([Vec3; 3], [Vec3; 3])> {
        let i = *self.corners.get(t as usize)? as usize;
        Some((*self.positions.get(i)?, self.triangles.get(i)?.normals))
    }

    /// Triangles in the BVH (those of nodes with `cast = true`).
    pub fn traced_triangle_count(&self) -> usize {
        self.traced_triangles
    }

    /// Emissive triangles that next-event estimation samples.
    pub fn emitter_count(&self) -> usize {
        self.emitters.len()
    }

    /// The sky sampler.
    pub fn sky(&self) -> &SkySampler {
        &self.sky
    }

    /// Whether triangle `t` is visible at barycentrics `(u, v)` (alpha mask test).
    pub(crate) fn alpha_pass(&self, t: u32, u: f32, v: f32) -> bool {
        let info = &self.triangles[t as usize];
        let m = &self.materials[info.material as usize];
        let AlphaMode::Mask { cutoff } = m.alpha_mode else {
            return true;
        };
        let mut alpha = m.base_color[3];
        if let Some(tr) = m.base_color_texture {
            let uv = interpolate2(info.uvs, [1.0 - u - v, u, v]);
            alpha *= self.textures[tr.texture as usize].sample(tr.apply(uv))[3];
        }
        alpha >= cutoff
    }

    /// Offset of a ray origin at `p` off its surface: scale-aware, `1e-5` of the scene's extent
    /// plus `2^-16` of the position's magnitude (far above f32 rounding at that magnitude).
    pub(crate) fn offset(&self, p: Vec3) -> f32 {
        self.epsilon + p.abs().max_element() * (1.0 / 65536.0)
    }
}

pub(crate) fn interpolate2(v: [Vec2; 3], b: [f32; 3]) -> Vec2 {
    v[0] * b[0] + v[1] * b[1] + v[2] * b[2]
}

pub(crate) fn interpolate3(v: [Vec3; 3], b: [f32; 3]) -> Vec3 {
    v[0] * b[0] + v[1] * b[1] + v[2] * b[2]
}

/// Checks that every texture a material names exists and every texture's size matches its
/// texels; returns each texture's mean texel (for the emitters' power).
fn check_textures(level: &scene::Scene) -> Result<Vec<[f32; 4]>, Error> {
    for (k, m) in level.materials.iter().enumerate() {
        for t in [m.base_color_texture, m.emissive_texture]
            .into_iter()
            .flatten()
        {
            if t.texture as usize >= level.textures.len() {
                return Err(Error::new(
                    ErrorKind::InvalidScene,
                    format!(
                        "material {k} ({:?}) names texture {} of {}",
                        m.name,
                        t.texture,
                        level.textures.len()
                    ),
                ));
            }
        }
    }
    for (k, t) in level.textures.iter().enumerate() {
        if t.width == 0 || t.height == 0 || t.texels.len() != t.width as usize * t.height as usize {
            return Err(Error::new(
                ErrorKind::InvalidScene,
                format!(
                    "texture {k} is {}x{} with {} texels",
                    t.width,
                    t.height,
                    t.texels.len()
                ),
            ));
        }
    }
    let texture_means: Vec<[f32; 4]> = level
        .textures
        .iter()
        .map(|t| {
            let mut s = [0.0f64; 4];
            for px in &t.texels {
                for c in 0..4 {
                    s[c] += px[c] as f64;
                }
            }
            s.map(|v| (v / t.texels.len() as f64) as f32)
        })
        .collect();
    Ok(texture_means)
}

/// The scene's triangles in the order the bake numbers them: traced (casting) ones first, then
/// those of nodes that only receive.
struct Gathered {
    positions: Vec<[Vec3; 3]>,
    triangles: Vec<TriangleInfo>,
    /// Emissive traced triangles: index and power (luminance times area).
    powers: Vec<(u32, f64)>,
    receiver_positions: Vec<[Vec3; 3]>,
    receiver_triangles: Vec<TriangleInfo>,
    /// Per scene triangle: `Ok(traced index)` or `Err(index among the receivers)`.
    corners: Vec<Result<u32, u32>>,
}

/// Every node's triangles with their shading data, checking indices, materials and attribute
/// lengths.
fn gather_triangles(level: &scene::Scene, texture_means: &[[f32; 4]]) -> Result<Gathered, Error> {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut powers: Vec<(u32, f64)> = Vec::new();
    // Triangles of nodes that do not cast: not traced, but their texels are baked, so their
    // corners are kept after the traced ones (`corners`).
    let (mut receiver_positions, mut receiver_triangles) = (Vec::new(), Vec::new());
    let mut corners = Vec::new();
    for node in &level.nodes {
        let nv = node.positions.len();
        if node.normals.len() != nv
            || node.material_uvs.as_ref().is_some_and(|u| u.len() != nv)
            || node.materials.len() != node.indices.len()
        {
            return Err(Error::new(
                ErrorKind::InvalidScene,
                format!(
                    "node {:?}: attribute arrays have different lengths",
                    node.name
                ),
            ));
        }
        for (k, tri) in node.indices.iter().enumerate() {
            if tri.iter().any(|&i| i as usize >= nv) {
                return Err(Error::new(
                    ErrorKind::InvalidScene,
                    format!(
                        "node {:?}: triangle {k} has a vertex index past {nv} vertices",
                        node.name
                    ),
                ));
            }
            let material = node.materials[k];
            let Some(m) = level.materials.get(material as usize) else {
                return Err(Error::new(
                    ErrorKind::InvalidScene,
                    format!(
                        "node {:?}: triangle {k} names material {material} of {}",
                        node.name,
                        level.materials.len()
                    ),
                ));
            };
            let p = tri.map(|i| node.positions[i as usize]);
            let area = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
            let uvs = match &node.material_uvs {
                Some(uv) => tri.map(|i| uv[i as usize]),
                None => [Vec2::ZERO; 3],
            };
            let info = TriangleInfo {
                material,
                normals: tri.map(|i| node.normals[i as usize]),
                uvs,
                area,
                emitter_area_pdf: 0.0,
            };
            if !node.settings.cast {
                corners.push(Err(receiver_positions.len() as u32));
                receiver_positions.push(p);
                receiver_triangles.push(info);
                continue;
            }
            let index = positions.len() as u32;
            corners.push(Ok(index));
            let mean = m
                .emissive_texture
                .map_or([1.0; 4], |t| texture_means[t.texture as usize]);
            let lum = sh::luminance(std::array::from_fn(|c| m.emissive[c] * mean[c]));
            if lum.is_finite() && lum > 0.0 && area.is_finite() && area > 0.0 {
                powers.push((index, lum as f64 * area as f64));
            }
            positions.push(p);
            triangles.push(info);
        }
    }
    Ok(Gathered {
        positions,
        triangles,
        powers,
        receiver_positions,
        receiver_triangles,
        corners,
    })
}

/// The emitters' indices and the CDF over their powers (`emitters.len() + 1` entries, last
/// exactly 1), with each emitter's area pdf written into its triangle.
fn emitter_distribution(
    powers: &[(u32, f64)],
    triangles: &mut [TriangleInfo],
) -> (Vec<u32>, Vec<f64>) {
    let total: f64 = powers.iter().map(|p| p.1).sum();
    let mut emitter_cdf = vec![0.0];
    let mut acc = 0.0;
    for &(index, power) in powers {
        acc += power;
        emitter_cdf.push(acc / total);
        let t = &mut triangles[index as usize];
        t.emitter_area_pdf = (power / total / t.area as f64) as f32;
    }
    if let Some(last) = emitter_cdf.last_mut()
        && !powers.is_empty()
    {
        *last = 1.0;
    }
    let emitters = powers.iter().map(|p| p.0).collect();
    (emitters, emitter_cdf)
}

/// Every light's parameters are finite and in range.
fn check_lights(lights: &[Light]) -> Result<(), Error> {
    for l in lights {
        let shape_ok = match l.kind {
            LightKind::Directional { angular_radius } => {
                angular_radius.is_finite() && (0.0..1.5).contains(&angular_radius)
            }
            LightKind::Point => true,
            LightKind::Spot {
                inner_cone_angle,
                outer_cone_angle,
            } => inner_cone_angle.is_finite() && outer_cone_angle.is_finite(),
        };
        if !(shape_ok
            && l.intensity.is_finite()
            && l.intensity >= 0.0
            && l.color.iter().all(|c| c.is_finite() && *c >= 0.0)
            && l.position.is_finite()
            && l.direction.is_finite())
        {
            return Err(Error::new(
                ErrorKind::InvalidLight,
                format!(
                    "light {:?}: intensity, colour, position, direction and shape must be \
                     finite (intensity and colour >= 0, angular radius below 1.5 rad)",
                    l.name
                ),
            ));
        }
    }
    Ok(())
}
