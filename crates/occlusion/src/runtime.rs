//! A CPU reference of the runtime's occluder evaluation: ambient and directional attenuation.
//!
//! # Definition
//!
//! A shaded point has position `p`, normal `n` and the baked lighting model
//! `I(n) = C_amb + C_dir max(n . L, 0)` (RGB `C_amb`, `C_dir`, unit dominant direction `L`). Given
//! occluders `o_1 .. o_m`, the runtime computes (the talk, "Occluders" and "Multiple occluders")
//!
//! ```text
//! V_amb = prod_i (1 - AO_i(p, n))              AO_i: cosine-weighted hemisphere occlusion
//! V_dir = prod_i (1 - O_i(p, L, psi))          O_i: fraction of the cone (L, psi) covered
//! C_amb' = V_amb C_amb,   C_dir' = V_dir C_dir,   I'(n) = C_amb' + C_dir' max(n . L, 0)
//! ```
//!
//! `psi` is the cone half-angle ([`RuntimeSettings::cone_half_angle`]): the talk traces a cone,
//! not a ray, toward the dominant direction to stand for the directional light's angular spread;
//! it sets the penumbra width and is exposed to artists per level.
//!
//! # Accuracy of the product
//!
//! Multiplying per-occluder factors treats the occluders as independent. Where their projected
//! caps overlap, the overlap is occluded twice, so the product OVERESTIMATES occlusion ("double
//! occlusion" in the talk). Where the caps are disjoint the true visibility is `1 - sum O_i`,
//! which is below `prod (1 - O_i)`, so there the product slightly UNDERESTIMATES occlusion. The
//! tests measure both against ray casting ([`crate::reference`]).
//!
//! # Why this representation?
//!
//! [`Occluder`] holds the analytic shapes (small, `Copy`); occlusion volumes, which own a voxel
//! grid, are passed beside them to [`attenuate_with_volumes`] and enter the same products through
//! the occluded cone looked up at the shading point ([`crate::volume`]). [`ConeModel`] selects the
//! exact cap formula or a built table.
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013.

use crate::cone::{ConeModel, sphere_cone_occlusion};
use crate::ellipsoid::{ellipsoid_ambient_occlusion, ellipsoid_cone_occlusion};
use crate::error::{Error, ErrorKind, Result};
use crate::occluder::Occluder;
use crate::sphere_ao::sphere_ambient_occlusion;
use crate::volume::OcclusionVolume;
use glam::Vec3;

/// The lighting at a shaded point, before occlusion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShadingPoint {
    /// World position.
    pub position: Vec3,
    /// Surface normal (normalized here).
    pub normal: Vec3,
    /// Ambient colour `C_amb`, linear RGB.
    pub ambient: Vec3,
    /// Directional colour `C_dir`, linear RGB.
    pub directional: Vec3,
    /// Dominant direction `L`, toward the light (normalized here).
    pub direction: Vec3,
}

/// Runtime parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RuntimeSettings {
    /// Half-angle `psi` of the cone traced toward `L`, radians, in `(0, pi/2]`: the directional
    /// light's modelled angular spread (wider gives softer, wider penumbrae).
    pub cone_half_angle: f32,
}

impl Default for RuntimeSettings {
    /// A 20-degree half-angle: a soft but recognisable penumbra.
    fn default() -> Self {
        Self {
            cone_half_angle: 20f32.to_radians(),
        }
    }
}

/// The attenuated lighting and the two visibility factors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attenuated {
    /// `V_amb`, in `[0, 1]`.
    pub ambient_visibility: f32,
    /// `V_dir`, in `[0, 1]`.
    pub directional_visibility: f32,
    /// `V_amb C_amb`.
    pub ambient: Vec3,
    /// `V_dir C_dir`.
    pub directional: Vec3,
    /// The normalized dominant direction `L`.
    pub direction: Vec3,
}

impl Attenuated {
    /// The attenuated irradiance model at normal `n`: `C_amb' + C_dir' max(n . L, 0)`.
    pub fn irradiance(&self, n: Vec3) -> Vec3 {
        self.ambient + self.directional * n.normalize_or_zero().dot(self.direction).max(0.0)
    }
}

/// Ambient occlusion `AO_i` of one occluder.
pub fn ambient_occlusion(p: Vec3, n: Vec3, occluder: &Occluder) -> f32 {
    match occluder {
        Occluder::Sphere(s) => sphere_ambient_occlusion(p, n, s),
        Occluder::Ellipsoid(e) => ellipsoid_ambient_occlusion(p, n, e),
    }
}

/// Cone occlusion `O_i` of one occluder for the cone (`p`, `axis`, `psi`).
pub fn cone_occlusion(
    p: Vec3,
    axis: Vec3,
    psi: f32,
    occluder: &Occluder,
    model: ConeModel<'_>,
) -> f32 {
    match occluder {
        Occluder::Sphere(s) => sphere_cone_occlusion(p, axis, psi, s, model),
        Occluder::Ellipsoid(e) => ellipsoid_cone_occlusion(p, axis, psi, e, model),
    }
}

/// Evaluates the runtime's attenuation of `point` by `occluders` (module docs). Products run in
/// list order in `f64`, so the result does not depend on anything but the inputs.
///
/// Errors: a non-finite input, a zero normal or direction, a cone angle outside `(0, pi/2]`, or an
/// invalid occluder (its index is in the message).
pub fn attenuate(
    point: &ShadingPoint,
    occluders: &[Occluder],
    settings: &RuntimeSettings,
    model: ConeModel<'_>,
) -> Result<Attenuated> {
    attenuate_with_volumes(point, occluders, &[], settings, model)
}

/// [`attenuate`] with occlusion volumes in the occluder list: each volume is looked up at the
/// shading point ([`OcclusionVolume::lookup`], trilinear) and its occluded cone multiplies in like
/// a sphere's cap, `1 - AO` into the ambient and `1 - O` into the directional factor
/// ([`crate::volume`] module docs). A point outside a volume's bounds is not occluded by it. The
/// spheres and ellipsoids come first in the product, then the volumes, each in list order.
///
/// Errors: those of [`attenuate`], and [`ErrorKind::InvalidVolume`] for a volume whose voxel
/// count does not match its resolution or whose bounds are not finite and ordered (its index is
/// in the message).
pub fn attenuate_with_volumes(
    point: &ShadingPoint,
    occluders: &[Occluder],
    volumes: &[OcclusionVolume],
    settings: &RuntimeSettings,
    model: ConeModel<'_>,
) -> Result<Attenuated> {
    let finite = [
        point.position,
        point.normal,
        point.ambient,
        point.directional,
        point.direction,
    ]
    .iter()
    .all(|v| v.is_finite());
    let n = point.normal.normalize_or_zero();
    let l = point.direction.normalize_or_zero();
    if !finite || n == Vec3::ZERO || l == Vec3::ZERO {
        return Err(Error::new(
            ErrorKind::InvalidShadingInput,
            format!(
                "shading point at {}: position, colours, normal {} and direction {} must be finite, and the directions non-zero",
                point.position, point.normal, point.direction
            ),
        ));
    }
    let psi = settings.cone_half_angle;
    if !(psi.is_finite() && psi > 0.0 && psi <= std::f32::consts::FRAC_PI_2) {
        return Err(Error::new(
            ErrorKind::InvalidConeAngle,
            format!("runtime cone_half_angle {psi} must be in (0, pi/2] radians"),
        ));
    }
    let mut v_amb = 1.0f64;
    let mut v_dir = 1.0f64;
    for (i, o) in occluders.iter().enumerate() {
        o.validate()
            .map_err(|e| Error::new(e.kind(), format!("occluder {i}: {}", e.message())))?;
        v_amb *= 1.0 - f64::from(ambient_occlusion(point.position, n, o));
        v_dir *= 1.0 - f64::from(cone_occlusion(point.position, l, psi, o, model));
    }
    for (i, volume) in volumes.iter().enumerate() {
        if !volume.has_valid_shape() {
            return Err(Error::new(
                ErrorKind::InvalidVolume,
                format!(
                    "volume {i}: resolution {:?} with {} voxels and bounds {} .. {}; need one voxel per cell and finite ordered bounds",
                    volume.resolution,
                    volume.voxels.len(),
                    volume.bounds_min,
                    volume.bounds_max
                ),
            ));
        }
        if let Some(cone) = volume.lookup(point.position) {
            v_amb *= 1.0 - f64::from(cone.ambient_occlusion(n));
            v_dir *= 1.0 - f64::from(cone.cone_occlusion(l, psi, model));
        }
    }
    let (v_amb, v_dir) = (v_amb.clamp(0.0, 1.0) as f32, v_dir.clamp(0.0, 1.0) as f32);
    Ok(Attenuated {
        ambient_visibility: v_amb,
        directional_visibility: v_dir,
        ambient: point.ambient * v_amb,
        directional: point.directional * v_dir,
        direction: l,
    })
}
