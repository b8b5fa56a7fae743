//! The cone-sphere table against its analytic limits and the exact cap intersection.

use occlusion::table::closed_form_cell;
use occlusion::{
    Axis, ConeSphereTable, ErrorKind, TableSettings, cap_solid_angle, cone_cap_coverage,
};

const CONES: [f32; 3] = [0.15, 0.4, 0.9];

fn build(theta: Axis, phi: Axis) -> occlusion::TableBuild {
    let settings = TableSettings {
        target_standard_error: 0.01,
        seed: 42,
    };
    match ConeSphereTable::build(&CONES, theta, phi, &settings) {
        Ok(b) => b,
        Err(e) => panic!("build failed: {e}"),
    }
}

/// Entries at the analytic limits are exact: 1 where the sphere's cap contains the cone
/// (phi + psi <= theta), 0 where they are disjoint (phi >= theta + psi), and
/// min(1, Omega(theta)/Omega(psi)) for concentric cone and cap (phi = 0, sampled exactly by an
/// endpoint phi axis). The limit cells carry a stated error of 0.
#[test]
fn analytic_limits_exact() {
    let b = build(
        Axis::endpoints(0.05, std::f32::consts::FRAC_PI_2, 12),
        Axis::endpoints(0.0, std::f32::consts::PI, 25),
    );
    let t = &b.table;
    t.validate().unwrap();
    let (mut ones, mut zeros, mut concentric) = (0, 0, 0);
    for (s, &psi) in t.cone_angles.iter().enumerate() {
        let psi = f64::from(psi);
        for i in 0..t.theta.count {
            for j in 0..t.phi.count {
                let (th, ph) = (t.theta.value(i), t.phi.value(j));
                let idx = t.index(s, i as usize, j as usize);
                let v = t.values[idx];
                if ph + psi <= th {
                    assert_eq!(v, 1.0, "psi {psi} theta {th} phi {ph}");
                    ones += 1;
                } else if ph >= th + psi {
                    assert_eq!(v, 0.0, "psi {psi} theta {th} phi {ph}");
                    zeros += 1;
                }
                if j == 0 {
                    // phi = 0 exactly: the cap and the cone share an axis.
                    assert_eq!(t.phi.value(0), 0.0);
                    let expected = (cap_solid_angle(th) / cap_solid_angle(psi)).min(1.0) as f32;
                    assert_eq!(v, expected, "concentric psi {psi} theta {th}");
                    concentric += 1;
                }
                if closed_form_cell(psi, th, ph).is_some() {
                    assert_eq!(b.standard_errors[idx], 0.0);
                }
            }
        }
    }
    // The grid must actually exercise every limit.
    assert!(
        ones > 20 && zeros > 100 && concentric == 36,
        "{ones} {zeros} {concentric}"
    );
}

/// Interior (partially overlapping) entries are within 4 stated standard errors of the exact cap
/// intersection divided by the cone's solid angle, and every stated error meets the 0.01 target.
/// Cell-centred axes, as the runtime texture uses.
#[test]
fn interior_within_stated_error() {
    let b = build(Axis::default_theta(10), Axis::default_phi(20));
    let t = &b.table;
    t.validate().unwrap();
    assert_eq!(b.strata_per_axis, 50); // k = ceil(1 / (2 * 0.01))
    assert!(b.max_standard_error() <= 0.01);
    let mut interior = 0;
    for (s, &psi) in t.cone_angles.iter().enumerate() {
        for i in 0..t.theta.count {
            for j in 0..t.phi.count {
                let (psi, th, ph) = (f64::from(psi), t.theta.value(i), t.phi.value(j));
                if closed_form_cell(psi, th, ph).is_some() {
                    continue;
                }
                interior += 1;
                let idx = t.index(s, i as usize, j as usize);
                let exact = cone_cap_coverage(psi, th, ph);
                let err = (f64::from(t.values[idx]) - exact).abs();
                let se = f64::from(b.standard_errors[idx]);
                assert!(se > 0.0 && se <= 0.01);
                assert!(
                    err <= 4.0 * se,
                    "psi {psi} theta {th} phi {ph}: table {} exact {exact} se {se}",
                    t.values[idx]
                );
            }
        }
    }
    assert!(interior > 100, "{interior}");
}

/// The build is bit-identical on 1 and 3 threads (per-cell seeds, per-cell sums).
#[test]
fn deterministic_across_thread_counts() {
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| build(Axis::default_theta(6), Axis::default_phi(9)))
    };
    let (a, b) = (run(1), run(3));
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.table.values), bits(&b.table.values));
    assert_eq!(bits(&a.standard_errors), bits(&b.standard_errors));
}

/// Lookup at a sample position returns that entry exactly; between two phi samples it is their
/// linear blend; between two cone slices the blend of the slices; outside the ranges it clamps.
#[test]
fn lookup_interpolates_like_a_texture() {
    let b = build(Axis::default_theta(6), Axis::default_phi(9));
    let t = &b.table;
    let (th, ph0, ph1) = (
        t.theta.value(2) as f32,
        t.phi.value(4) as f32,
        t.phi.value(5) as f32,
    );
    let (v0, v1) = (t.values[t.index(1, 2, 4)], t.values[t.index(1, 2, 5)]);
    assert_eq!(t.lookup(CONES[1], th, ph0), v0);
    let mid = t.lookup(CONES[1], th, 0.5 * (ph0 + ph1));
    assert!((mid - 0.5 * (v0 + v1)).abs() < 1e-6);
    let between = t.lookup(0.5 * (CONES[0] + CONES[1]), th, ph0);
    assert!((between - 0.5 * (t.values[t.index(0, 2, 4)] + v0)).abs() < 1e-6);
    assert_eq!(t.lookup(5.0, th, ph0), t.values[t.index(2, 2, 4)]);
    assert_eq!(t.lookup(CONES[1], th, -1.0), t.values[t.index(1, 2, 0)]);
}

/// Layout: index(s, i, j) = (s * rows + i) * cols + j, columns contiguous; get() is bounds checked.
#[test]
fn layout() {
    let b = build(Axis::default_theta(4), Axis::default_phi(5));
    let t = &b.table;
    assert_eq!(t.values.len(), 3 * 4 * 5);
    assert_eq!(t.index(0, 0, 1), 1);
    assert_eq!(t.index(0, 1, 0), 5);
    assert_eq!(t.index(2, 3, 4), 59);
    assert_eq!(t.get(2, 3, 4), Some(t.values[59]));
    assert_eq!(t.get(3, 0, 0), None);
}

/// Bad inputs are errors with a kind: empty or unsorted cone angles, reversed or out-of-domain
/// axes, a zero-count axis, an impossible target, and a table whose values do not match its axes.
#[test]
fn invalid_inputs() {
    let s = TableSettings::preview();
    let (th, ph) = (Axis::default_theta(4), Axis::default_phi(4));
    let kind = |r: occlusion::Result<occlusion::TableBuild>| r.map(|_| ()).unwrap_err().kind();
    assert_eq!(
        kind(ConeSphereTable::build(&[], th, ph, &s)),
        ErrorKind::InvalidConeAngle
    );
    assert_eq!(
        kind(ConeSphereTable::build(&[0.5, 0.2], th, ph, &s)),
        ErrorKind::InvalidConeAngle
    );
    assert_eq!(
        kind(ConeSphereTable::build(&[0.0], th, ph, &s)),
        ErrorKind::InvalidConeAngle
    );
    assert_eq!(
        kind(ConeSphereTable::build(
            &[0.5],
            Axis::centered(1.0, 0.5, 4),
            ph,
            &s
        )),
        ErrorKind::InvalidAxis
    );
    assert_eq!(
        kind(ConeSphereTable::build(
            &[0.5],
            Axis::centered(0.0, 2.0, 4),
            ph,
            &s
        )),
        ErrorKind::InvalidAxis
    );
    assert_eq!(
        kind(ConeSphereTable::build(
            &[0.5],
            th,
            Axis::centered(0.0, 1.0, 0),
            &s
        )),
        ErrorKind::InvalidAxis
    );
    let bad = TableSettings {
        target_standard_error: 0.0,
        seed: 0,
    };
    assert_eq!(
        kind(ConeSphereTable::build(&[0.5], th, ph, &bad)),
        ErrorKind::InvalidSettings
    );
    let mut t = ConeSphereTable::build(&[0.5], th, ph, &s).unwrap().table;
    t.values.pop();
    assert_eq!(t.validate().unwrap_err().kind(), ErrorKind::InvalidTable);
    t.values.push(1.5);
    assert_eq!(t.validate().unwrap_err().kind(), ErrorKind::InvalidTable);
}
