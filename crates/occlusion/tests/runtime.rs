//! The runtime reference against ray-cast ground truth for random sphere sets.

use glam::Vec3;
use occlusion::reference::{ambient_visibility, cone_visibility};
use occlusion::{
    Axis, ConeModel, ConeSphereTable, ErrorKind, Occluder, RuntimeSettings, ShadingPoint, Sphere,
    TableSettings, attenuate,
};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, SeedableRng};

fn uniform(rng: &mut Xoshiro256PlusPlus, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * ((rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32)
}

fn point(direction: Vec3) -> ShadingPoint {
    ShadingPoint {
        position: Vec3::ZERO,
        normal: Vec3::Z,
        ambient: Vec3::new(0.2, 0.3, 0.4),
        directional: Vec3::new(1.0, 0.9, 0.8),
        direction,
    }
}

/// Random scenes (fixed seed) of 1 to 4 spheres, radius 0.3 to 1, centres above a floor point
/// (|x|, |y| <= 2, z in [-0.5, 3], so some straddle the horizon); light direction random in the
/// upper hemisphere; cone half-angle 15 degrees; exact cap model. Ground truth: ray casting the
/// union of the spheres with 4096 stratified rays. The product of per-sphere factors
/// double-counts where caps overlap (overestimating occlusion) and undercounts where they are
/// disjoint (true visibility 1 - sum O_i is below prod (1 - O_i)). Measured at this seed over 80
/// scenes: mean |error| of V_amb 0.0084 (max 0.054), of V_dir 0.0042 (max 0.13, overlapping spheres
/// inside the narrow cone). Bounds: V_amb mean below 0.02 and max below 0.15; V_dir mean below
/// 0.015 and max below 0.25. Single-sphere scenes have no product error, so there the only error
/// is the ray-cast noise: mean below 0.003 (measured 0.0008).
#[test]
fn matches_ray_casting_for_random_spheres() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(77);
    let settings = RuntimeSettings {
        cone_half_angle: 15f32.to_radians(),
    };
    let (mut amb, mut dir, mut single) = (Vec::new(), Vec::new(), Vec::new());
    let mut case = 0u64;
    while amb.len() < 80 {
        let count = 1 + (rng.next_u32() % 4) as usize;
        let spheres: Vec<Occluder> = (0..count)
            .map(|_| {
                let c = Vec3::new(
                    uniform(&mut rng, -2.0, 2.0),
                    uniform(&mut rng, -2.0, 2.0),
                    uniform(&mut rng, -0.5, 3.0),
                );
                Occluder::Sphere(Sphere::new(c, uniform(&mut rng, 0.3, 1.0)).unwrap())
            })
            .collect();
        let l = Vec3::new(
            uniform(&mut rng, -1.0, 1.0),
            uniform(&mut rng, -1.0, 1.0),
            uniform(&mut rng, 0.2, 1.0),
        )
        .normalize();
        if spheres
            .iter()
            .any(|o| matches!(o, Occluder::Sphere(s) if s.center.length() <= s.radius))
        {
            continue; // the point is inside a sphere: both answers are trivially 0
        }
        case += 1;
        let p = point(l);
        let out = attenuate(&p, &spheres, &settings, ConeModel::Exact).unwrap();
        let truth_amb = ambient_visibility(p.position, p.normal, &spheres, 64, case);
        let truth_dir = cone_visibility(
            p.position,
            l,
            settings.cone_half_angle,
            &spheres,
            64,
            5000 + case,
        );
        let (ea, ed) = (
            (f64::from(out.ambient_visibility) - truth_amb).abs(),
            (f64::from(out.directional_visibility) - truth_dir).abs(),
        );
        amb.push(ea);
        dir.push(ed);
        if count == 1 {
            single.push(ea.max(ed));
        }
        // The colours are the visibilities times the inputs.
        assert!((out.ambient - p.ambient * out.ambient_visibility).length() < 1e-6);
        assert!((out.directional - p.directional * out.directional_visibility).length() < 1e-6);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    println!(
        "ambient mean {:.4} max {:.4}; directional mean {:.4} max {:.4}; single-sphere mean {:.5} (n={})",
        mean(&amb),
        max(&amb),
        mean(&dir),
        max(&dir),
        mean(&single),
        single.len()
    );
    assert!(mean(&amb) < 0.02 && max(&amb) < 0.15);
    assert!(mean(&dir) < 0.015 && max(&dir) < 0.25);
    assert!(!single.is_empty() && mean(&single) < 0.003);
}

/// Through a preview table (stated error 0.01 per cell, 16 x 32 cells) the directional visibility
/// stays within 0.03 of the exact-cap model on average (measured 0.011): the table's Monte Carlo
/// error plus bilinear interpolation over 5.6-degree phi cells, which dominates for a 15-degree
/// cone. Ambient visibility does not use the table and is identical.
#[test]
fn table_model_close_to_exact_model() {
    let cones = [0.15f32, 0.26, 0.4];
    let table = ConeSphereTable::build(
        &cones,
        Axis::default_theta(16),
        Axis::default_phi(32),
        &TableSettings::preview(),
    )
    .unwrap()
    .table;
    let settings = RuntimeSettings {
        cone_half_angle: 15f32.to_radians(),
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut total = 0.0;
    let n = 200;
    for _ in 0..n {
        let c = Vec3::new(
            uniform(&mut rng, -2.0, 2.0),
            uniform(&mut rng, -2.0, 2.0),
            uniform(&mut rng, 0.5, 4.0),
        );
        let s = [Occluder::Sphere(
            Sphere::new(c, uniform(&mut rng, 0.2, 0.8)).unwrap(),
        )];
        let l = (c.normalize()
            + Vec3::new(
                uniform(&mut rng, -0.3, 0.3),
                uniform(&mut rng, -0.3, 0.3),
                0.0,
            ))
        .normalize();
        let exact = attenuate(&point(l), &s, &settings, ConeModel::Exact).unwrap();
        let tabled = attenuate(&point(l), &s, &settings, ConeModel::Table(&table)).unwrap();
        assert_eq!(exact.ambient_visibility, tabled.ambient_visibility);
        total += f64::from((exact.directional_visibility - tabled.directional_visibility).abs());
    }
    println!(
        "table vs exact directional mean |diff| {:.4}",
        total / f64::from(n)
    );
    assert!(total / f64::from(n) < 0.03);
}

/// No occluders: visibility exactly 1 and the lighting unchanged; irradiance follows the model.
#[test]
fn no_occluders_is_identity() {
    let p = point(Vec3::new(0.0, 0.6, 0.8));
    let out = attenuate(&p, &[], &RuntimeSettings::default(), ConeModel::Exact).unwrap();
    assert_eq!(
        (out.ambient_visibility, out.directional_visibility),
        (1.0, 1.0)
    );
    assert_eq!(out.ambient, p.ambient);
    let e = out.irradiance(Vec3::Z);
    assert!((e - (p.ambient + p.directional * 0.8)).length() < 1e-6);
}

/// Bad inputs are errors: zero normal, NaN colour, cone angle out of range, invalid occluder.
#[test]
fn invalid_inputs() {
    let ok = point(Vec3::Z);
    let s = RuntimeSettings::default();
    let mut p = ok;
    p.normal = Vec3::ZERO;
    assert_eq!(
        attenuate(&p, &[], &s, ConeModel::Exact).unwrap_err().kind(),
        ErrorKind::InvalidShadingInput
    );
    let mut p = ok;
    p.ambient.x = f32::NAN;
    assert_eq!(
        attenuate(&p, &[], &s, ConeModel::Exact).unwrap_err().kind(),
        ErrorKind::InvalidShadingInput
    );
    let wide = RuntimeSettings {
        cone_half_angle: 2.0,
    };
    assert_eq!(
        attenuate(&ok, &[], &wide, ConeModel::Exact)
            .unwrap_err()
            .kind(),
        ErrorKind::InvalidConeAngle
    );
    let bad = [Occluder::Sphere(Sphere {
        center: Vec3::Z,
        radius: -1.0,
    })];
    let err = attenuate(&ok, &bad, &s, ConeModel::Exact).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::InvalidOccluder);
    assert!(err.message().starts_with("occluder 0"));
}
