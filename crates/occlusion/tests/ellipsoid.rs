//! Ellipsoid occluders: exact on spheres, and the scaled-sphere approximation's error against
//! ray casting.

use glam::{Quat, Vec3};
use occlusion::reference::{ambient_visibility, cone_visibility};
use occlusion::{
    ConeModel, Ellipsoid, Occluder, Sphere, ellipsoid_ambient_occlusion, ellipsoid_cone_occlusion,
    sphere_ambient_occlusion, sphere_cone_occlusion,
};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, SeedableRng};

fn uniform(rng: &mut Xoshiro256PlusPlus, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * ((rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32)
}

fn random_unit(rng: &mut Xoshiro256PlusPlus) -> Vec3 {
    loop {
        let v = Vec3::new(
            uniform(rng, -1.0, 1.0),
            uniform(rng, -1.0, 1.0),
            uniform(rng, -1.0, 1.0),
        );
        if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
            return v.normalize();
        }
    }
}

/// A sphere written as an ellipsoid (equal radii, identity rotation) gives exactly the sphere's
/// ambient and cone occlusion (the squash map is the identity with no rounding); with an arbitrary
/// rotation it agrees to rounding (1e-6).
#[test]
fn sphere_as_ellipsoid_is_exact() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    for _ in 0..200 {
        let s = Sphere::new(
            random_unit(&mut rng) * uniform(&mut rng, 0.5, 4.0),
            uniform(&mut rng, 0.2, 1.5),
        )
        .unwrap();
        let e = Ellipsoid::from_sphere(&s);
        let (p, n, l) = (Vec3::ZERO, random_unit(&mut rng), random_unit(&mut rng));
        let psi = uniform(&mut rng, 0.05, 1.5);
        let m = ConeModel::Exact;
        assert_eq!(
            ellipsoid_ambient_occlusion(p, n, &e).to_bits(),
            sphere_ambient_occlusion(p, n, &s).to_bits()
        );
        assert_eq!(
            ellipsoid_cone_occlusion(p, l, psi, &e, m).to_bits(),
            sphere_cone_occlusion(p, l, psi, &s, m).to_bits()
        );
        let rotated = Ellipsoid::new(
            s.center,
            Quat::from_axis_angle(random_unit(&mut rng), 1.234),
            e.radii,
        )
        .unwrap();
        assert!(
            (ellipsoid_ambient_occlusion(p, n, &rotated) - sphere_ambient_occlusion(p, n, &s))
                .abs()
                < 1e-6
        );
        assert!(
            (ellipsoid_cone_occlusion(p, l, psi, &rotated, m)
                - sphere_cone_occlusion(p, l, psi, &s, m))
            .abs()
                < 1e-6
        );
    }
}

/// Exact cases that survive the approximation: inside the ellipsoid both occlusions are 1; an
/// ellipsoid wholly below the horizon has ambient occlusion 0.
#[test]
fn inside_and_below_horizon() {
    let e = Ellipsoid::new(
        Vec3::ZERO,
        Quat::from_rotation_y(0.7),
        Vec3::new(3.0, 0.5, 1.0),
    )
    .unwrap();
    let inside = Quat::from_rotation_y(0.7) * Vec3::new(2.5, 0.0, 0.0);
    assert_eq!(ellipsoid_ambient_occlusion(inside, Vec3::Z, &e), 1.0);
    assert_eq!(
        ellipsoid_cone_occlusion(inside, Vec3::X, 0.3, &e, ConeModel::Exact),
        1.0
    );
    let below = Ellipsoid::new(
        Vec3::new(0.0, 0.0, -2.0),
        Quat::from_rotation_z(0.3),
        Vec3::new(3.0, 1.5, 1.0),
    )
    .unwrap();
    assert_eq!(
        ellipsoid_ambient_occlusion(Vec3::ZERO, Vec3::Z, &below),
        0.0
    );
}

struct Stats {
    mean: f64,
    max: f64,
}

fn stats(errors: &[f64]) -> Stats {
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    Stats {
        mean,
        max: errors.iter().copied().fold(0.0, f64::max),
    }
}

/// Mean and max absolute error of the scaled-sphere cone occlusion (20-degree cones aimed near
/// the centre) and ambient occlusion (random normals) against ray casting (4096 stratified rays,
/// noise below 0.002 in practice), over 96 random ellipsoids with radii in `[lo, 1.2]`, random
/// rotations, centres 2.5 to 5 units away.
fn scaled_sphere_errors(lo: f32, seed: u64) -> (Stats, Stats) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let psi = 20f32.to_radians();
    let (mut cone_err, mut ao_err) = (Vec::new(), Vec::new());
    for case in 0..96 {
        let radii = Vec3::new(
            uniform(&mut rng, lo, 1.2),
            uniform(&mut rng, lo, 1.2),
            uniform(&mut rng, lo, 1.2),
        );
        let rotation = Quat::from_axis_angle(
            random_unit(&mut rng),
            uniform(&mut rng, 0.0, std::f32::consts::TAU),
        );
        let dir = random_unit(&mut rng);
        let center = dir * uniform(&mut rng, 2.5, 5.0);
        let e = Ellipsoid::new(center, rotation, radii).unwrap();
        let axis = (dir + random_unit(&mut rng) * uniform(&mut rng, 0.0, 0.4)).normalize();
        let normal = random_unit(&mut rng);
        let occ = [Occluder::Ellipsoid(e)];
        let truth_cone = 1.0 - cone_visibility(Vec3::ZERO, axis, psi, &occ, 64, case);
        let approx_cone = f64::from(ellipsoid_cone_occlusion(
            Vec3::ZERO,
            axis,
            psi,
            &e,
            ConeModel::Exact,
        ));
        cone_err.push((truth_cone - approx_cone).abs());
        let truth_ao = 1.0 - ambient_visibility(Vec3::ZERO, normal, &occ, 64, 1000 + case);
        let approx_ao = f64::from(ellipsoid_ambient_occlusion(Vec3::ZERO, normal, &e));
        ao_err.push((truth_ao - approx_ao).abs());
    }
    (stats(&cone_err), stats(&ao_err))
}

/// Mild ellipsoids (aspect ratio at most 1.5, radii in [0.8, 1.2]): measured at this seed cone
/// mean |error| 0.035 and max 0.20, ambient mean 0.0031 and max 0.046. Even a 1.5:1 squash bends
/// world angles by up to atan(1.5 tan a) - a, and a cone whose edge lies near the silhouette turns
/// that into a few percent of coverage. Bounds: cone mean below 0.05, max below 0.3; ambient mean
/// below 0.005, max below 0.06.
#[test]
fn scaled_sphere_error_mild_ellipsoids() {
    let (c, a) = scaled_sphere_errors(0.8, 2026);
    println!(
        "mild: cone mean {:.4} max {:.4}; ambient mean {:.4} max {:.4}",
        c.mean, c.max, a.mean, a.max
    );
    assert!(
        c.mean < 0.05 && c.max < 0.3,
        "cone mean {} max {}",
        c.mean,
        c.max
    );
    assert!(
        a.mean < 0.005 && a.max < 0.06,
        "ambient mean {} max {}",
        a.mean,
        a.max
    );
}

/// Elongated ellipsoids (aspect ratio up to 3, radii in [0.4, 1.2]): measured at this seed cone
/// mean |error| 0.078 and max 0.42, ambient mean 0.0052 and max 0.074. The cone error is large for
/// an elongated ellipsoid seen near end-on: the squash shortens the view axis, so the round cone of
/// unchanged angle in squashed space stands for a much wider cone in world space (for a 3:1
/// ellipsoid end-on, a world 7.7-degree silhouette becomes 22 degrees). That is the talk's stated
/// inaccuracy of keeping the cone round. Bounds: cone mean below 0.1, max below 0.5; ambient mean
/// below 0.01, max below 0.1.
#[test]
fn scaled_sphere_error_elongated_ellipsoids() {
    let (c, a) = scaled_sphere_errors(0.4, 2026);
    println!(
        "elongated: cone mean {:.4} max {:.4}; ambient mean {:.4} max {:.4}",
        c.mean, c.max, a.mean, a.max
    );
    assert!(
        c.mean < 0.1 && c.max < 0.5,
        "cone mean {} max {}",
        c.mean,
        c.max
    );
    assert!(
        a.mean < 0.01 && a.max < 0.1,
        "ambient mean {} max {}",
        a.mean,
        a.max
    );
}
