//! Coefficient types: [`Sh9`] (one channel), [`ShRgb`] (RGB) and [`ShAccumulator`] (f64 sums).
//!
//! # Layout
//!
//! ```text
//!   Sh9    [f32; 9]         coefficient k = 0..9 in the (l, m) order of `basis`
//!   ShRgb  [[f32; 3]; 9]    coefficient-major, then R, G, B:
//!                           c0.R c0.G c0.B c1.R c1.G c1.B ... c8.B   (27 f32, 108 bytes)
//! ```
//!
//! The stored coefficients are those of incoming RADIANCE (W sr^-1 m^-2 or the scene's unit), not
//! irradiance; [`ShRgb::eval`] reconstructs radiance and [`ShRgb::eval_irradiance`] applies the
//! cosine convolution.

use crate::basis::{self, COEFFS, basis_f64, rotate_zonal, unit_or_zero};
use crate::error::{Error, ErrorKind};
use crate::irradiance::{self, CONVOLUTION, IrradianceBands};
use crate::lobes;
use glam::{DVec3, Vec3};

/// Rec. 709 / sRGB luminance weights for linear RGB.
pub const REC709_LUMINANCE: [f32; 3] = [0.2126, 0.7152, 0.0722];

/// Luminance of a linear RGB triple (Rec. 709 weights).
pub fn luminance(rgb: [f32; 3]) -> f32 {
    (REC709_LUMINANCE[0] as f64 * rgb[0] as f64
        + REC709_LUMINANCE[1] as f64 * rgb[1] as f64
        + REC709_LUMINANCE[2] as f64 * rgb[2] as f64) as f32
}

fn valid_axis(axis: Vec3, what: &str) -> Result<DVec3, Error> {
    let a = unit_or_zero(axis);
    if a == DVec3::ZERO {
        return Err(Error::new(
            ErrorKind::InvalidDirection,
            format!("{what} {axis} cannot be normalized; pass a finite, nonzero vector"),
        ));
    }
    Ok(a)
}

/// Real L2 SH coefficients of one channel of radiance, f32.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sh9 {
    /// The 9 coefficients in (l, m) order.
    pub coeffs: [f32; COEFFS],
}

impl Sh9 {
    /// All coefficients zero.
    pub const ZERO: Sh9 = Sh9 {
        coeffs: [0.0; COEFFS],
    };

    /// From a slice of exactly 9 values.
    pub fn from_slice(values: &[f32]) -> Result<Self, Error> {
        let coeffs = values.try_into().map_err(|_| {
            Error::new(
                ErrorKind::WrongLength,
                format!("Sh9 needs 9 coefficients, got {}", values.len()),
            )
        })?;
        Ok(Self { coeffs })
    }

    fn from_f64(c: [f64; COEFFS]) -> Self {
        Self {
            coeffs: c.map(|v| v as f32),
        }
    }

    pub(crate) fn to_f64(self) -> [f64; COEFFS] {
        self.coeffs.map(|v| v as f64)
    }

    /// Delta lobe: a unit-solid-angle impulse of `value` from `dir`: coefficients Y_lm(dir) value.
    pub fn project_direction(dir: Vec3, value: f32) -> Result<Self, Error> {
        let d = valid_axis(dir, "direction")?;
        Ok(Self::from_f64(basis_f64(d).map(|y| y * value as f64)))
    }

    /// The clamped cosine max(dot(d, axis), 0) (see `lobes` for its coefficients).
    pub fn clamped_cosine(axis: Vec3) -> Result<Self, Error> {
        let a = valid_axis(axis, "lobe axis")?;
        Ok(Self::from_f64(rotate_zonal(
            lobes::clamped_cosine_zonal(),
            a,
        )))
    }

    /// The indicator of the spherical cap of `half_angle` radians (in [0, pi]) about `axis`;
    /// `half_angle = pi / 2` is the hemisphere.
    pub fn cap(axis: Vec3, half_angle: f32) -> Result<Self, Error> {
        let a = valid_axis(axis, "cap axis")?;
        if !(0.0..=std::f32::consts::PI).contains(&half_angle) {
            return Err(Error::new(
                ErrorKind::InvalidAngle,
                format!("cap half-angle {half_angle} rad is outside [0, pi]"),
            ));
        }
        Ok(Self::from_f64(rotate_zonal(
            lobes::cap_zonal((half_angle as f64).cos()),
            a,
        )))
    }

    /// Reconstructed radiance sum_k c_k Y_k(dir) (`dir` normalized first).
    pub fn eval(&self, dir: Vec3) -> f32 {
        dot9(&self.to_f64(), &basis_f64(unit_or_zero(dir))) as f32
    }

    /// Irradiance coefficients A_l c_lm (the cosine convolution of this radiance).
    pub fn convolve_irradiance(&self) -> Sh9 {
        Self::from_f64(convolve(&self.to_f64()))
    }

    /// Irradiance E(n) = sum A_l c_lm Y_lm(n) at the normal `n` (normalized first).
    pub fn eval_irradiance(&self, n: Vec3) -> f32 {
        dot9(&convolve(&self.to_f64()), &basis_f64(unit_or_zero(n))) as f32
    }

    /// E_0, E_1(n), E_2(n): the L0, L1, L2 parts of the irradiance at `n`.
    pub fn irradiance_bands(&self, n: Vec3) -> IrradianceBands {
        let [e0, e1, e2] = irradiance::bands_f64(&self.to_f64(), &basis_f64(unit_or_zero(n)));
        IrradianceBands {
            e0: e0 as f32,
            e1: e1 as f32,
            e2: e2 as f32,
        }
    }

    /// The L1 vector (c_(1,1), c_(1,-1), c_(1,0)) as (x, y, z).
    pub fn l1_vector(&self) -> Vec3 {
        Vec3::new(self.coeffs[3], self.coeffs[1], self.coeffs[2])
    }

    /// Integral of the product of two functions over the sphere: the dot product of coefficients.
    pub fn dot(&self, other: &Sh9) -> f32 {
        dot9(&self.to_f64(), &other.to_f64()) as f32
    }

    /// Every coefficient multiplied by `s`.
    pub fn scaled(&self, s: f32) -> Sh9 {
        Sh9 {
            coeffs: self.coeffs.map(|c| c * s),
        }
    }

    /// Coefficient-wise sum.
    pub fn add(&self, other: &Sh9) -> Sh9 {
        Sh9 {
            coeffs: std::array::from_fn(|k| self.coeffs[k] + other.coeffs[k]),
        }
    }

    /// True when every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.coeffs.iter().all(|c| c.is_finite())
    }
}

pub(crate) fn dot9(a: &[f64; COEFFS], b: &[f64; COEFFS]) -> f64 {
    let mut s = 0.0;
    for k in 0..COEFFS {
        s += a[k] * b[k];
    }
    s
}

pub(crate) fn convolve(c: &[f64; COEFFS]) -> [f64; COEFFS] {
    std::array::from_fn(|k| c[k] * CONVOLUTION[basis::BAND[k]])
}

/// Real L2 SH of RGB radiance: 9 coefficients x (R, G, B), f32, coefficient-major (see the
/// module docs for the 108-byte layout).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct ShRgb {
    /// `coeffs[k][channel]`: coefficient k of channel R (0), G (1), B (2).
    pub coeffs: [[f32; 3]; COEFFS],
}

const _: () = assert!(std::mem::size_of::<ShRgb>() == 27 * 4);

impl ShRgb {
    /// All coefficients zero.
    pub const ZERO: ShRgb = ShRgb {
        coeffs: [[0.0; 3]; COEFFS],
    };

    /// From the 27 floats of the `sh.exr` layer order (c0.R c0.G c0.B c1.R ...).
    pub fn from_slice(values: &[f32]) -> Result<Self, Error> {
        if values.len() != 27 {
            return Err(Error::new(
                ErrorKind::WrongLength,
                format!(
                    "ShRgb needs 27 floats (9 coefficients x RGB), got {}",
                    values.len()
                ),
            ));
        }
        Ok(Self {
            coeffs: std::array::from_fn(|k| std::array::from_fn(|c| values[3 * k + c])),
        })
    }

    /// The 27 floats in layer order (c0.R c0.G c0.B c1.R ...).
    pub fn to_flat(&self) -> [f32; 27] {
        std::array::from_fn(|i| self.coeffs[i / 3][i % 3])
    }

    /// Build from three channels.
    pub fn from_channels(ch: [Sh9; 3]) -> Self {
        Self {
            coeffs: std::array::from_fn(|k| std::array::from_fn(|c| ch[c].coeffs[k])),
        }
    }

    /// One channel (0 = R, 1 = G, 2 = B; others are clamped to B).
    pub fn channel(&self, c: usize) -> Sh9 {
        let c = c.min(2);
        Sh9 {
            coeffs: std::array::from_fn(|k| self.coeffs[k][c]),
        }
    }

    /// A monochrome lobe times an RGB colour.
    pub fn from_lobe(lobe: &Sh9, rgb: [f32; 3]) -> Self {
        Self {
            coeffs: std::array::from_fn(|k| {
                std::array::from_fn(|c| (lobe.coeffs[k] as f64 * rgb[c] as f64) as f32)
            }),
        }
    }

    /// Delta lobe of RGB `value` from `dir` (see [`Sh9::project_direction`]).
    pub fn project_direction(dir: Vec3, value: [f32; 3]) -> Result<Self, Error> {
        let d = valid_axis(dir, "direction")?;
        let y = basis_f64(d);
        Ok(Self {
            coeffs: std::array::from_fn(|k| {
                std::array::from_fn(|c| (y[k] * value[c] as f64) as f32)
            }),
        })
    }

    /// Channel `c` as f64 coefficients.
    pub(crate) fn channel_f64(&self, c: usize) -> [f64; COEFFS] {
        std::array::from_fn(|k| self.coeffs[k][c] as f64)
    }

    /// Reconstructed RGB radiance at `dir`.
    pub fn eval(&self, dir: Vec3) -> [f32; 3] {
        let y = basis_f64(unit_or_zero(dir));
        std::array::from_fn(|c| dot9(&self.channel_f64(c), &y) as f32)
    }

    /// Irradiance coefficients A_l c_lm per channel.
    pub fn convolve_irradiance(&self) -> ShRgb {
        let ch = [0, 1, 2].map(|c| self.channel(c).convolve_irradiance());
        Self::from_channels(ch)
    }

    /// RGB irradiance E(n) at the normal `n`.
    pub fn eval_irradiance(&self, n: Vec3) -> [f32; 3] {
        let y = basis_f64(unit_or_zero(n));
        std::array::from_fn(|c| dot9(&convolve(&self.channel_f64(c)), &y) as f32)
    }

    /// E_0, E_1(n), E_2(n) per channel.
    pub fn irradiance_bands(&self, n: Vec3) -> [IrradianceBands; 3] {
        std::array::from_fn(|c| self.channel(c).irradiance_bands(n))
    }

    /// The luminance channel (Rec. 709 weights), a linear function of the coefficients.
    pub fn luminance(&self) -> Sh9 {
        Sh9 {
            coeffs: std::array::from_fn(|k| luminance(self.coeffs[k])),
        }
    }

    /// Coefficient-wise sum.
    pub fn add(&self, other: &ShRgb) -> ShRgb {
        Self {
            coeffs: std::array::from_fn(|k| {
                std::array::from_fn(|c| self.coeffs[k][c] + other.coeffs[k][c])
            }),
        }
    }

    /// Every coefficient multiplied by `s`.
    pub fn scaled(&self, s: f32) -> ShRgb {
        Self {
            coeffs: self.coeffs.map(|rgb| rgb.map(|v| v * s)),
        }
    }

    /// True when every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        self.coeffs.iter().flatten().all(|v| v.is_finite())
    }

    /// A copy with every NaN or infinite coefficient replaced by 0, and whether any was replaced.
    pub fn sanitized(&self) -> (ShRgb, bool) {
        let mut any = false;
        let coeffs = self.coeffs.map(|rgb| {
            rgb.map(|v| {
                if v.is_finite() {
                    v
                } else {
                    any = true;
                    0.0
                }
            })
        });
        (Self { coeffs }, any)
    }
}

/// Sums of weighted radiance samples projected on the basis, in f64.
///
/// Each [`ShAccumulator::add`] adds `weight * rgb * Y_k(dir)` to coefficient k. For Monte Carlo
/// projection with samples drawn from a pdf p, pass `weight = 1 / p(dir)` and finish with
/// [`ShAccumulator::mean`] (divides by the number of samples); for a quadrature, pass the
/// quadrature weight and finish with [`ShAccumulator::sum`]. Samples are summed in the order they
/// are added, so the result is deterministic for a fixed order; merge partial accumulators in a
/// fixed order too.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShAccumulator {
    sums: [[f64; 3]; COEFFS],
    count: u64,
    rejected: u64,
}

impl ShAccumulator {
    /// An empty accumulator.
    pub fn new() -> Self {
        Self::default()
    }

    /// Add one sample of RGB radiance `rgb` arriving from `dir` with `weight`. The direction is
    /// normalized; a sample with a zero or non-finite direction, radiance or weight counts as a
    /// sample of zero radiance (it still counts in [`Self::count`]) and in [`Self::rejected`].
    pub fn add(&mut self, dir: Vec3, rgb: [f32; 3], weight: f64) {
        self.count += 1;
        let d = unit_or_zero(dir);
        if d == DVec3::ZERO || !weight.is_finite() || !rgb.iter().all(|v| v.is_finite()) {
            self.rejected += 1;
            return;
        }
        let y = basis_f64(d);
        let wrgb = rgb.map(|v| v as f64 * weight);
        for k in 0..COEFFS {
            for c in 0..3 {
                self.sums[k][c] += y[k] * wrgb[c];
            }
        }
    }

    /// Add the sums and counts of another accumulator.
    pub fn merge(&mut self, other: &ShAccumulator) {
        for k in 0..COEFFS {
            for c in 0..3 {
                self.sums[k][c] += other.sums[k][c];
            }
        }
        self.count += other.count;
        self.rejected += other.rejected;
    }

    /// Samples added (including rejected ones).
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Samples rejected for a non-finite or zero direction, non-finite radiance or weight.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The raw weighted sums as coefficients (quadrature-style projection).
    pub fn sum(&self) -> ShRgb {
        self.scaled_by(1.0)
    }

    /// The sums divided by the number of samples (Monte Carlo projection); zero when empty.
    pub fn mean(&self) -> ShRgb {
        if self.count == 0 {
            ShRgb::ZERO
        } else {
            self.scaled_by(1.0 / self.count as f64)
        }
    }

    fn scaled_by(&self, s: f64) -> ShRgb {
        ShRgb {
            coeffs: self.sums.map(|rgb| rgb.map(|v| (v * s) as f32)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quadrature::SphereRule;
    use std::f64::consts::PI;

    /// The 27-float layout is coefficient-major then RGB, and round-trips.
    #[test]
    fn flat_layout_is_coefficient_major() {
        let values: Vec<f32> = (0..27).map(|i| i as f32).collect();
        let sh = ShRgb::from_slice(&values).unwrap();
        assert_eq!(sh.coeffs[1], [3.0, 4.0, 5.0]);
        assert_eq!(sh.channel(2).coeffs[8], 26.0);
        assert_eq!(sh.to_flat().to_vec(), values);
        assert_eq!(
            ShRgb::from_slice(&values[..26]).unwrap_err().kind(),
            ErrorKind::WrongLength
        );
        assert_eq!(
            Sh9::from_slice(&[0.0; 8]).unwrap_err().kind(),
            ErrorKind::WrongLength
        );
    }

    /// Projecting a delta then convolving gives the L2 approximation of max(cos, 0): with the
    /// light 60 degrees from the normal, E = 1/4 + (1/2)(1/2) + (5/16) P_2(1/2) = 0.4609375
    /// (P_2(1/2) = -1/8), not the cosine law's 0.5.
    #[test]
    fn delta_irradiance_at_60_degrees_is_0_4609375() {
        let light = Vec3::new(0.0, 0.5, 0.75f32.sqrt());
        let sh = Sh9::project_direction(light, 1.0).unwrap();
        let e = sh.eval_irradiance(Vec3::Y);
        assert!((e as f64 - 0.460_937_5).abs() < 1e-6, "E = {e}");
        // And it equals the clamped-cosine lobe about the normal evaluated as radiance at the
        // light direction (both are sum_l A_l (2l+1)/(4 pi) P_l(cos g)).
        let lobe = Sh9::clamped_cosine(Vec3::Y).unwrap();
        assert!((lobe.eval(light) - e).abs() < 1e-6);
    }

    /// The clamped cosine about +z has coefficients (sqrt(pi)/2, 0, sqrt(pi/3), 0, 0, 0,
    /// sqrt(5 pi)/8, 0, 0), i.e. 0.886227 = pi / sqrt(4 pi) at (0,0), 1.023327 at (1,0) and
    /// 0.495416 at (2,0); they also equal the integral of max(z, 0) Y_k over the sphere, computed
    /// here by a sphere rule on each hemisphere (exact: polynomials of degree <= 3 there).
    #[test]
    fn clamped_cosine_lobe_coefficients() {
        let lobe = Sh9::clamped_cosine(Vec3::Z).unwrap();
        let expected = [
            PI.sqrt() / 2.0,
            0.0,
            (PI / 3.0).sqrt(),
            0.0,
            0.0,
            0.0,
            (5.0 * PI).sqrt() / 8.0,
            0.0,
            0.0,
        ];
        let rule = SphereRule::new(64).unwrap();
        for k in 0..COEFFS {
            assert!((lobe.coeffs[k] as f64 - expected[k]).abs() < 1e-6, "k={k}");
            let num = rule.integrate(|d| d.z.max(0.0) * basis_f64(d)[k]);
            assert!((num - expected[k]).abs() < 1e-3, "numeric k={k}: {num}");
        }
    }

    /// Integrating the cap's SH reconstruction over the sphere (sphere rule, exact for the
    /// degree-2 reconstruction) gives the cap's solid angle 2 pi (1 - cos a).
    #[test]
    fn cap_reconstruction_integrates_to_solid_angle() {
        let rule = SphereRule::new(4).unwrap();
        let axis = Vec3::new(0.2, 0.9, -0.3);
        for a in [
            0.0f32,
            0.1,
            0.5,
            1.0,
            std::f32::consts::FRAC_PI_2,
            2.5,
            std::f32::consts::PI,
        ] {
            let cap = Sh9::cap(axis, a).unwrap();
            let area = rule.integrate(|d| cap.eval(d.as_vec3()) as f64);
            let expected = 2.0 * PI * (1.0 - (a as f64).cos());
            assert!(
                (area - expected).abs() < 1e-5,
                "a={a}: {area} vs {expected}"
            );
        }
        assert_eq!(
            Sh9::cap(axis, 4.0).unwrap_err().kind(),
            ErrorKind::InvalidAngle
        );
        assert_eq!(
            Sh9::cap(axis, f32::NAN).unwrap_err().kind(),
            ErrorKind::InvalidAngle
        );
        assert_eq!(
            Sh9::cap(Vec3::ZERO, 1.0).unwrap_err().kind(),
            ErrorKind::InvalidDirection
        );
    }

    /// Uniform sky of radiance 1: L_00 = sqrt(4 pi) and E(n) = pi for every n.
    #[test]
    fn uniform_sky_irradiance_is_pi() {
        let sky = Sh9 {
            coeffs: [
                (4.0 * PI).sqrt() as f32,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
        };
        for n in [Vec3::X, Vec3::Y, -Vec3::Z, Vec3::new(1.0, -2.0, 3.0)] {
            assert!((sky.eval_irradiance(n) as f64 - PI).abs() < 1e-6);
            assert!((sky.eval(n) - 1.0).abs() < 1e-6);
        }
    }

    /// An open plane under a sky of radiance 1 on the upper hemisphere (the cap of half-angle
    /// pi/2 about +Y) gets irradiance pi at its normal +Y, exactly even in L2: E_0 = pi/2,
    /// E_1(+Y) = pi/2, E_2 = 0 (the hemisphere has no L2 part). Hemisphere minus an occluder's
    /// cap of half-angle a about the zenith: the visible solid angle sqrt(4 pi) L_00 is
    /// 2 pi - 2 pi (1 - cos a) = 2 pi cos a.
    #[test]
    fn hemisphere_sky_minus_cap() {
        let sky = Sh9::cap(Vec3::Y, std::f32::consts::FRAC_PI_2).unwrap();
        assert!((sky.eval_irradiance(Vec3::Y) as f64 - PI).abs() < 1e-6);
        let b = sky.irradiance_bands(Vec3::Y);
        assert!((b.e0 as f64 - PI / 2.0).abs() < 1e-6 && (b.e1 as f64 - PI / 2.0).abs() < 1e-6);
        assert!(b.e2.abs() < 1e-6);
        let a = 0.4f32;
        let visible = sky.add(&Sh9::cap(Vec3::Y, a).unwrap().scaled(-1.0));
        let solid_angle = visible.coeffs[0] as f64 * (4.0 * PI).sqrt();
        assert!((solid_angle - 2.0 * PI * (a as f64).cos()).abs() < 1e-5);
    }

    /// Accumulating a radiance function on the sphere rule with its weights reproduces its
    /// coefficients (projection is exact for a band-limited function under an exact rule).
    #[test]
    fn accumulator_projects_exactly_with_a_quadrature() {
        let truth = ShRgb::from_lobe(
            &Sh9::clamped_cosine(Vec3::new(1.0, 1.0, 0.0)).unwrap(),
            [1.0, 0.5, 2.0],
        )
        .add(&ShRgb::from_lobe(
            &Sh9::cap(Vec3::Y, 0.7).unwrap(),
            [0.3, 0.2, 0.1],
        ));
        let rule = SphereRule::new(4).unwrap();
        let mut acc = ShAccumulator::new();
        for &(d, w) in rule.points() {
            acc.add(d.as_vec3(), truth.eval(d.as_vec3()), w);
        }
        acc.add(Vec3::NAN, [1.0; 3], 1.0);
        let got = acc.sum();
        for k in 0..COEFFS {
            for c in 0..3 {
                assert!(
                    (got.coeffs[k][c] - truth.coeffs[k][c]).abs() < 1e-5,
                    "k={k} c={c}"
                );
            }
        }
        assert_eq!(acc.rejected(), 1);
        assert_eq!(acc.count(), rule.points().len() as u64 + 1);
    }

    /// Band split sums to the total and the L0 part is pi L_00 Y_00.
    #[test]
    fn bands_sum_to_irradiance() {
        let sh = Sh9 {
            coeffs: [1.0, -0.3, 0.5, 0.2, 0.1, -0.2, 0.3, 0.05, -0.1],
        };
        let n = Vec3::new(0.3, 0.4, -0.5);
        let b = sh.irradiance_bands(n);
        assert!((b.total() - sh.eval_irradiance(n)).abs() < 1e-6);
        assert!((b.e0 as f64 - PI * crate::basis::K00).abs() < 1e-6);
    }
}
