//! Occlusion volumes of a sphere mesh against the sphere's analytic cone, determinism, files and
//! bad settings.

use glam::Vec3;
use occlusion::mesh::icosphere;
use occlusion::{
    ConeModel, ErrorKind, OcclusionVolume, RuntimeSettings, ShadingPoint, Sphere, VolumeSettings,
    Voxel, attenuate, attenuate_with_volumes, build_volume, volume_files,
};
use std::sync::OnceLock;

const CENTRE: Vec3 = Vec3::new(0.5, -0.25, 1.0);
const RADIUS: f32 = 1.0;

fn sphere_settings() -> VolumeSettings {
    VolumeSettings {
        resolution: 8,
        margin: 1.0,
        rays_per_voxel: 1024,
        seed: 9,
    }
}

/// The level-3 icosphere's volume, built once and shared by the tests.
fn sphere_volume() -> &'static OcclusionVolume {
    static VOLUME: OnceLock<OcclusionVolume> = OnceLock::new();
    VOLUME.get_or_init(|| build_volume(&icosphere(CENTRE, RADIUS, 3), &sphere_settings()).unwrap())
}

/// The analytic cone of the sphere seen from `p`: (axis, half-angle asin(r/d), cap fraction
/// (1 - cos alpha) / 2).
fn analytic(p: Vec3) -> (Vec3, f32, f32) {
    let to_c = CENTRE - p;
    let alpha = (RADIUS / to_c.length()).asin();
    (to_c.normalize(), alpha, (1.0 - alpha.cos()) / 2.0)
}

/// The grid: a unit sphere (extent 2) with margin 1.0 (pad 2 per side) spans 6 units per axis,
/// 8 voxels each, bounds centred on the sphere.
#[test]
fn grid_around_bounds() {
    let v = sphere_volume();
    v.validate().unwrap();
    assert_eq!(v.resolution, [8, 8, 8]);
    assert_eq!(v.rays_per_voxel, 1024);
    assert_eq!(v.voxels.len(), 512);
    let size = v.bounds_max - v.bounds_min;
    // The icosphere's bounds are within 1e-5 of the sphere's (its 12 vertices hit the axes'
    // extremes only approximately), so size 6 +- 1e-4.
    assert!(
        (size - Vec3::splat(6.0)).abs().max_element() < 1e-3,
        "{size}"
    );
    assert!(((v.bounds_min + v.bounds_max) * 0.5 - CENTRE).length() < 1e-3);
    // A flat object gets one voxel across its thin axis when the margin is 0.
    let quad = [
        [Vec3::ZERO, Vec3::X, Vec3::Y],
        [Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
    ];
    let flat = build_volume(
        &quad,
        &VolumeSettings {
            margin: 0.0,
            rays_per_voxel: 4,
            ..sphere_settings()
        },
    )
    .unwrap();
    assert_eq!(flat.resolution, [8, 8, 1]);
}

/// Voxels outside the sphere (d >= 1.2 r) see a cap: the stored axis points at the centre and
/// the half-angle is asin(r/d). Error sources: 1024 stratified rays (ray spacing sqrt(4 pi /
/// 1024) = 0.11 rad; the far voxels' caps of 0.3 rad hold only about 20 rays, so the cap's
/// boundary strata make the mean direction wander by a fraction of that spacing), and the level-3
/// icosphere being inscribed (faces up to 0.3% inside the sphere). Measured at this seed over
/// 504 voxels: axis error max 0.064 rad, RMS 0.021; half-angle error max 0.039, RMS 0.011.
/// Bounds: axis max 0.1 and RMS 0.03; half-angle max 0.06 and RMS 0.02. Voxels inside (d <
/// 0.95 r) are fully occluded with a unit axis and no unoccluded direction.
#[test]
fn sphere_voxels_match_analytic_cone() {
    let v = sphere_volume();
    let (mut axis_max, mut angle_max, mut axis_sq, mut angle_sq) = (0.0f32, 0.0f32, 0.0f64, 0.0f64);
    let (mut outside, mut inside) = (0, 0);
    for z in 0..8 {
        for y in 0..8 {
            for x in 0..8 {
                let p = v.voxel_centre(x, y, z);
                let vox = v.voxel(x, y, z).unwrap();
                let d = (p - CENTRE).length();
                if d >= 1.2 * RADIUS {
                    let (axis, alpha, _) = analytic(p);
                    let ea = vox.occluded_axis.angle_between(axis);
                    let eh = (vox.half_angle() - alpha).abs();
                    axis_max = axis_max.max(ea);
                    angle_max = angle_max.max(eh);
                    axis_sq += f64::from(ea * ea);
                    angle_sq += f64::from(eh * eh);
                    outside += 1;
                } else if d < 0.95 * RADIUS {
                    assert_eq!(vox.occluded_fraction, 1.0, "voxel {x} {y} {z}");
                    assert!((vox.occluded_axis.length() - 1.0).abs() < 1e-5);
                    assert_eq!(vox.unoccluded_direction, Vec3::ZERO);
                    inside += 1;
                }
            }
        }
    }
    let (axis_rms, angle_rms) = (
        (axis_sq / f64::from(outside)).sqrt(),
        (angle_sq / f64::from(outside)).sqrt(),
    );
    println!(
        "outside {outside}: axis err max {axis_max:.4} rms {axis_rms:.4} rad, half-angle err max {angle_max:.4} rms {angle_rms:.4} rad"
    );
    // 8^3 voxels of side 0.75: the 8 around the centre are inside, the other 504 at d >= 1.24.
    assert_eq!((outside, inside), (504, 8));
    assert!(
        axis_max < 0.1 && axis_rms < 0.03,
        "axis {axis_max} {axis_rms}"
    );
    assert!(
        angle_max < 0.06 && angle_rms < 0.02,
        "half-angle {angle_max} {angle_rms}"
    );
}

/// Far voxels (the 8 corners, d = 2.625 sqrt(3) = 4.55 r) are nearly unoccluded: the fraction
/// matches the analytic cap fraction (1 - cos asin(r/d)) / 2 = 0.0122 within 0.005 (the
/// simple-sampling standard error sqrt(f (1 - f) / 1024) is 0.0034 and bounds the stratified one;
/// measured max 0.0025) and is below 0.02; the unoccluded direction points away from the sphere.
#[test]
fn far_voxels_nearly_unoccluded() {
    let v = sphere_volume();
    let mut worst = 0.0f32;
    for z in [0, 7] {
        for y in [0, 7] {
            for x in [0, 7] {
                let p = v.voxel_centre(x, y, z);
                let vox = v.voxel(x, y, z).unwrap();
                let (axis, _, f) = analytic(p);
                assert!(
                    (vox.occluded_fraction - f).abs() < 0.005,
                    "corner {x} {y} {z}: {} vs {f}",
                    vox.occluded_fraction
                );
                worst = worst.max((vox.occluded_fraction - f).abs());
                assert!(vox.occluded_fraction < 0.02);
                assert!(vox.unoccluded_direction.dot(axis) < -0.95);
            }
        }
    }
    println!("corner fraction error max {worst:.5}");
}

/// The same build on 1 and 4 threads gives identical voxels and identical file bytes.
#[test]
fn deterministic_across_threads() {
    let mesh = icosphere(CENTRE, RADIUS, 2);
    let settings = VolumeSettings {
        resolution: 6,
        rays_per_voxel: 64,
        ..sphere_settings()
    };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| build_volume(&mesh, &settings).unwrap())
    };
    let (one, four) = (run(1), run(4));
    assert_eq!(one, four);
    assert_eq!(volume_files(&one).unwrap(), volume_files(&four).unwrap());
}

/// Files: both textures parse (this crate's reader and `ddsfile`) as 3D Rgba16Float of the
/// volume's size; texel (x, y, z) holds the voxel's axis and half-angle, and its unoccluded
/// direction and fraction, to half precision (relative 2^-11); the JSON has the header keys.
#[test]
fn files_round_trip() {
    let v = sphere_volume();
    let files = volume_files(v).unwrap();
    for (tex, which) in [(&files.cone, 0), (&files.unoccluded, 1)] {
        let info = formats::parse_dds(&tex.dds).unwrap();
        assert_eq!(info.format, formats::TextureFormat::Rgba16Float);
        assert_eq!(
            info.dimension,
            formats::Dimension::D3 {
                width: 8,
                height: 8,
                depth: 8
            }
        );
        let dds = ddsfile::Dds::read(&tex.dds[..]).unwrap();
        assert_eq!(
            dds.get_dxgi_format(),
            Some(ddsfile::DxgiFormat::R16G16B16A16_Float)
        );
        assert_eq!(
            (dds.get_width(), dds.get_height(), dds.get_depth()),
            (8, 8, 8)
        );
        let k = formats::parse_ktx2(&tex.ktx2).unwrap();
        assert_eq!(k.dimension, info.dimension);
        assert_eq!(k.data, info.data);
        let texel = |x: u32, y: u32, z: u32, c: usize| {
            let o = (v.index(x, y, z) * 4 + c) * 2;
            half::f16::from_le_bytes([info.data[o], info.data[o + 1]]).to_f32()
        };
        for (x, y, z) in [(0, 0, 0), (7, 3, 1), (2, 5, 6), (4, 4, 4)] {
            let vox = v.voxel(x, y, z).unwrap();
            let expect: [f32; 4] = if which == 0 {
                let a = vox.occluded_axis;
                [a.x, a.y, a.z, vox.half_angle()]
            } else {
                let b = vox.unoccluded_direction;
                [b.x, b.y, b.z, vox.occluded_fraction]
            };
            for (c, e) in expect.iter().enumerate() {
                let got = texel(x, y, z, c);
                assert!(
                    (got - e).abs() <= e.abs() * 2f32.powi(-11) + 1e-7,
                    "{which} {x} {y} {z} {c}: {got} vs {e}"
                );
            }
        }
    }
    let json: serde_json::Value = serde_json::from_str(&files.json).unwrap();
    for key in [
        "version",
        "bounds_min",
        "bounds_max",
        "resolution",
        "rays_per_voxel",
        "textures",
    ] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    assert_eq!(json["resolution"], serde_json::json!([8, 8, 8]));
    assert_eq!(json["version"], occlusion::VOLUME_VERSION);
    assert_eq!(json["textures"]["cone"]["format"], "Rgba16Float");
}

/// Lookup: at a voxel centre it returns that voxel (to f32 rounding), between centres it blends
/// the fractions, outside the bounds it is `None`.
#[test]
fn lookup_trilinear() {
    let v = sphere_volume();
    let c = v.voxel_centre(6, 2, 5);
    let at = v.lookup(c).unwrap();
    let vox = v.voxel(6, 2, 5).unwrap();
    assert!((at.occluded_fraction - vox.occluded_fraction).abs() < 1e-5);
    assert!(at.occluded_axis.angle_between(vox.occluded_axis) < 1e-3);
    let c2 = v.voxel_centre(7, 2, 5);
    let mid = v.lookup((c + c2) * 0.5).unwrap();
    let f2 = v.voxel(7, 2, 5).unwrap().occluded_fraction;
    assert!((mid.occluded_fraction - 0.5 * (vox.occluded_fraction + f2)).abs() < 1e-5);
    assert!(v.lookup(v.bounds_max + Vec3::splat(0.01)).is_none());
    assert!(v.lookup(Vec3::NAN).is_none());
}

/// In the runtime, the volume of a sphere mesh stands in for the analytic sphere: at points on
/// a floor below and beside the sphere, the ambient and directional visibilities with the volume
/// match those with the exact sphere: the approximations are the trilinear blend of the voxel
/// cones (voxels of 0.75 r) and the per-voxel ray noise in the axis, which shifts the 0.3 rad
/// penumbra. Measured over 100 points: ambient max 0.041, mean 0.006; directional max 0.066,
/// mean 0.019. Bounds: max 0.1 and mean 0.03 for both. Outside the bounds the volume leaves the
/// lighting unchanged.
#[test]
fn runtime_volume_matches_sphere() {
    let v = sphere_volume();
    let sphere = [occlusion::Occluder::Sphere(
        Sphere::new(CENTRE, RADIUS).unwrap(),
    )];
    let settings = RuntimeSettings {
        cone_half_angle: 0.3,
    };
    let (mut ea, mut ed, mut sa, mut sd) = (0.0f32, 0.0f32, 0.0f64, 0.0f64);
    for i in 0..10 {
        for j in 0..10 {
            let p = Vec3::new(
                CENTRE.x - 2.4 + 0.48 * i as f32,
                CENTRE.y - 2.4 + 0.48 * j as f32,
                CENTRE.z - 1.3,
            );
            let point = ShadingPoint {
                position: p,
                normal: Vec3::Z,
                ambient: Vec3::ONE,
                directional: Vec3::ONE,
                direction: (CENTRE + Vec3::new(0.5, 0.0, 1.5) - p).normalize(),
            };
            let exact = attenuate(&point, &sphere, &settings, ConeModel::Exact).unwrap();
            let vol = attenuate_with_volumes(
                &point,
                &[],
                std::slice::from_ref(v),
                &settings,
                ConeModel::Exact,
            )
            .unwrap();
            let a = (exact.ambient_visibility - vol.ambient_visibility).abs();
            let d = (exact.directional_visibility - vol.directional_visibility).abs();
            (ea, ed, sa, sd) = (ea.max(a), ed.max(d), sa + f64::from(a), sd + f64::from(d));
        }
    }
    let (ma, md) = (sa / 100.0, sd / 100.0);
    println!(
        "volume vs sphere: ambient max {ea:.4} mean {ma:.4}, directional max {ed:.4} mean {md:.4}"
    );
    assert!(ea < 0.1 && ed < 0.1, "max {ea} {ed}");
    assert!(ma < 0.03 && md < 0.03, "mean {ma} {md}");
    let far = ShadingPoint {
        position: Vec3::splat(100.0),
        normal: Vec3::Z,
        ambient: Vec3::ONE,
        directional: Vec3::ONE,
        direction: Vec3::Z,
    };
    let out = attenuate_with_volumes(
        &far,
        &[],
        std::slice::from_ref(v),
        &settings,
        ConeModel::Exact,
    )
    .unwrap();
    assert_eq!(
        (out.ambient_visibility, out.directional_visibility),
        (1.0, 1.0)
    );
}

/// Bad settings and geometry are errors with the right kind; a broken volume is rejected by
/// validate, volume_files and the runtime.
#[test]
fn bad_inputs() {
    let mesh = icosphere(Vec3::ZERO, 1.0, 0);
    let ok = VolumeSettings {
        resolution: 4,
        rays_per_voxel: 4,
        ..sphere_settings()
    };
    let kind = |s: VolumeSettings| build_volume(&mesh, &s).unwrap_err().kind();
    for s in [
        VolumeSettings {
            resolution: 0,
            ..ok
        },
        VolumeSettings {
            resolution: 257,
            ..ok
        },
        VolumeSettings { margin: -0.1, ..ok },
        VolumeSettings {
            margin: f32::NAN,
            ..ok
        },
        VolumeSettings {
            rays_per_voxel: 0,
            ..ok
        },
    ] {
        assert_eq!(kind(s), ErrorKind::InvalidVolumeSettings, "{s:?}");
    }
    assert_eq!(
        build_volume(&[], &ok).unwrap_err().kind(),
        ErrorKind::InvalidGeometry
    );
    let degenerate = [[Vec3::ZERO, Vec3::X, Vec3::X * 2.0]];
    assert_eq!(
        build_volume(&degenerate, &ok).unwrap_err().kind(),
        ErrorKind::InvalidGeometry
    );
    let mut broken = build_volume(&mesh, &ok).unwrap();
    broken.voxels.pop();
    assert_eq!(
        broken.validate().unwrap_err().kind(),
        ErrorKind::InvalidVolume
    );
    assert_eq!(
        volume_files(&broken).unwrap_err().kind(),
        ErrorKind::InvalidVolume
    );
    let point = ShadingPoint {
        position: Vec3::ZERO,
        normal: Vec3::Z,
        ambient: Vec3::ONE,
        directional: Vec3::ONE,
        direction: Vec3::Z,
    };
    let err = attenuate_with_volumes(
        &point,
        &[],
        &[broken],
        &RuntimeSettings::default(),
        ConeModel::Exact,
    )
    .unwrap_err();
    assert_eq!(err.kind(), ErrorKind::InvalidVolume);
    assert!(err.message().starts_with("volume 0"));
    let mut nan = build_volume(&mesh, &ok).unwrap();
    nan.voxels[0] = Voxel {
        occluded_axis: Vec3::NAN,
        ..nan.voxels[0]
    };
    assert_eq!(nan.validate().unwrap_err().kind(), ErrorKind::InvalidVolume);
}
