//! The runtime model: diffuse `I(n) = C_amb + C_dir max(n . L, 0)` and the fake specular lobe.
//!
//! # Definition
//!
//! ```text
//!   diffuse irradiance   I(n) = C_amb + C_dir max(n . L, 0)
//!   fake specular        S(n, v) = C_dir (s + 8) / (8 pi) max(n . H, 0)^s max(n . L, 0),
//!                        H = normalize(L + v),
//! ```
//!
//! with v the unit direction towards the viewer and s the Blinn-Phong exponent. S treats the
//! directional term as a distant light of irradiance C_dir (at normal incidence) and applies the
//! energy-normalized Blinn-Phong BRDF (s + 8) / (8 pi) (n . H)^s (Akenine-Möller et al.): the
//! result is outgoing radiance per unit specular reflectance (multiply by the material's Fresnel
//! term F0). Diffuse outgoing radiance is albedo / pi * I(n).
//!
//! # Why this representation?
//!
//! The talk uses the direction "for fake specular reflections, according to the surface BRDF";
//! normalized Blinn-Phong is the cheapest lobe that keeps its energy as the exponent changes, so
//! artists can vary gloss without relighting. The ambient term gets no highlight (it has no
//! direction).
//!
//! # References
//!
//! - M. Iwanicki, "Lighting Technology of The Last of Us", SIGGRAPH 2013.
//! - T. Akenine-Möller, E. Haines, N. Hoffman, "Real-Time Rendering", 3rd ed., section 7.6.

use crate::fit::AmbientDirectional;
use glam::Vec3;

impl AmbientDirectional {
    /// RGB irradiance I(n) for the (unit) shading normal `n`.
    pub fn eval(&self, n: Vec3) -> [f32; 3] {
        let c = n.dot(self.direction).max(0.0);
        std::array::from_fn(|i| self.ambient[i] + self.directional[i] * c)
    }

    /// RGB fake specular radiance per unit reflectance for unit normal `n`, unit view direction
    /// `v` (towards the viewer) and Blinn-Phong exponent `exponent` (clamped to >= 0); zero when
    /// the light is below the surface or `L + v` vanishes.
    pub fn specular(&self, n: Vec3, v: Vec3, exponent: f32) -> [f32; 3] {
        let s = if exponent.is_finite() {
            exponent.max(0.0)
        } else {
            0.0
        };
        let n_dot_l = n.dot(self.direction).max(0.0);
        let h = (self.direction + v).normalize_or_zero();
        let n_dot_h = n.dot(h).max(0.0);
        if n_dot_l <= 0.0 || h == Vec3::ZERO {
            return [0.0; 3];
        }
        let lobe = (s + 8.0) / (8.0 * std::f32::consts::PI) * n_dot_h.powf(s) * n_dot_l;
        self.directional.map(|c| c * lobe)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texel() -> AmbientDirectional {
        AmbientDirectional {
            ambient: [0.1, 0.2, 0.3],
            directional: [1.0, 2.0, 3.0],
            direction: Vec3::Y,
        }
    }

    /// I(n) at n = L is C_amb + C_dir; at n perpendicular or opposite it is C_amb.
    #[test]
    fn diffuse_model() {
        let t = texel();
        assert_eq!(t.eval(Vec3::Y), [1.1, 2.2, 3.3]);
        assert_eq!(t.eval(Vec3::X), t.ambient);
        assert_eq!(t.eval(-Vec3::Y), t.ambient);
    }

    /// Mirror configuration (n = L = v, so H = n): S = C_dir (s + 8) / (8 pi); and the lobe is
    /// zero when the light is behind the surface.
    #[test]
    fn specular_peak_and_horizon() {
        let t = texel();
        let s = t.specular(Vec3::Y, Vec3::Y, 32.0);
        let peak = 40.0 / (8.0 * std::f32::consts::PI);
        for i in 0..3 {
            assert!((s[i] - t.directional[i] * peak).abs() < 1e-5);
        }
        assert_eq!(t.specular(-Vec3::Y, Vec3::X, 32.0), [0.0; 3]);
        assert!(
            t.specular(Vec3::Y, Vec3::Y, f32::NAN)
                .iter()
                .all(|v| v.is_finite())
        );
    }
}
