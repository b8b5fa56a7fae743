//! Property tests (proptest): each test's doc comment states the property.

use glam::Vec3;
use proptest::prelude::*;
use sh::{FitDomain, Fitter, Sh9, ShAccumulator, ShRgb, basis, sphere_closed_form};

fn unit() -> impl Strategy<Value = Vec3> {
    (-1.0f32..1.0, 0.0f32..std::f32::consts::TAU).prop_map(|(z, phi)| {
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    })
}

fn radiance() -> impl Strategy<Value = ShRgb> {
    (
        unit(),
        0.1f32..1.5,
        prop::array::uniform3(0.0f32..2.0),
        prop::array::uniform3(0.0f32..1.0),
    )
        .prop_map(|(axis, angle, colour, sky)| {
            let mut sh = ShRgb::from_lobe(&Sh9::cap(axis, angle).unwrap(), colour);
            for (c, s) in sh.coeffs[0].iter_mut().zip(sky) {
                *c += s * (4.0 * std::f32::consts::PI).sqrt();
            }
            sh
        })
}

proptest! {
    /// The flat 27-float layout round-trips for any values.
    #[test]
    fn flat_layout_round_trips(values in prop::array::uniform27(-1e6f32..1e6)) {
        let sh = ShRgb::from_slice(&values).unwrap();
        prop_assert_eq!(sh.to_flat(), values);
        prop_assert_eq!(ShRgb::from_channels([sh.channel(0), sh.channel(1), sh.channel(2)]), sh);
    }

    /// Projection of a delta evaluates to |Y(d)|^2 = sum_l (2l+1)/(4 pi) = 9/(4 pi) at d (the
    /// addition theorem at angle 0), for any direction d.
    #[test]
    fn delta_self_evaluation_is_9_over_4pi(d in unit()) {
        let sh = Sh9::project_direction(d, 1.0).unwrap();
        let expected = 9.0 / (4.0 * std::f32::consts::PI);
        prop_assert!((sh.eval(d) - expected).abs() < 1e-5);
        let y = basis(d);
        prop_assert!((y.iter().map(|v| v * v).sum::<f32>() - expected).abs() < 1e-5);
    }

    /// The fit is positively homogeneous: scaling the radiance by k > 0 scales C_amb and C_dir by
    /// k and keeps the direction (the problem is linear and the bounds are cones).
    #[test]
    fn fit_is_homogeneous(sh in radiance(), n in unit(), l in unit(), k in 0.01f32..100.0) {
        let fitter = Fitter::new();
        for domain in [FitDomain::Hemisphere, FitDomain::Sphere] {
            let a = fitter.fit(&sh, n, l, domain);
            let b = fitter.fit(&sh.scaled(k), n, l, domain);
            for c in 0..3 {
                let s = 1e-5 * k * (a.ambient[c] + a.directional[c] + 1e-3);
                prop_assert!((b.ambient[c] - k * a.ambient[c]).abs() <= s);
                prop_assert!((b.directional[c] - k * a.directional[c]).abs() <= s);
            }
            prop_assert_eq!(a.direction, b.direction);
        }
    }

    /// For any radiance and direction, the sphere fit through the moments and the 2x2 normal
    /// equations equals the brief's closed form C_dir = 1.6 E_1 + 0.6 E_2,
    /// C_amb = E_0 - 0.4 E_1 - 0.15 E_2 whenever no bound is active (two independent code paths:
    /// clamped-cosine lobe projection versus the band split).
    #[test]
    fn sphere_fit_is_closed_form(sh in radiance(), l in unit()) {
        let r = Fitter::new().fit_report(&sh, Vec3::Y, l, FitDomain::Sphere);
        let (amb, dir) = sphere_closed_form(&sh, l);
        for c in 0..3 {
            if r.bounds[c] == sh::Bound::Free {
                let s = 1e-5 * (1.0 + amb[c].abs() + dir[c].abs());
                prop_assert!((r.value.ambient[c] - amb[c]).abs() <= s);
                prop_assert!((r.value.directional[c] - dir[c]).abs() <= s);
            }
        }
    }

    /// Merging two accumulators equals adding all samples to one (sums are linear).
    #[test]
    fn accumulator_merge_is_concatenation(
        samples in prop::collection::vec((unit(), prop::array::uniform3(0.0f32..10.0), 0.1f64..5.0), 1..20),
        split in 0usize..20,
    ) {
        let split = split.min(samples.len());
        let mut all = ShAccumulator::new();
        let mut a = ShAccumulator::new();
        let mut b = ShAccumulator::new();
        for (i, &(d, rgb, w)) in samples.iter().enumerate() {
            all.add(d, rgb, w);
            if i < split { a.add(d, rgb, w) } else { b.add(d, rgb, w) }
        }
        a.merge(&b);
        prop_assert_eq!(a.count(), all.count());
        for k in 0..9 {
            for c in 0..3 {
                let (x, y) = (a.mean().coeffs[k][c], all.mean().coeffs[k][c]);
                prop_assert!((x - y).abs() <= 1e-5 * (1.0 + y.abs()));
            }
        }
    }
}
