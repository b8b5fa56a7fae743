//! Brute-force ground truth by ray casting: the visibility the analytic models approximate.
//!
//! ```text
//! ambient visibility   V_a = (1/pi) ∫_hemisphere(n) [no occluder hit along v] (n . v) dv
//! cone visibility      V_c = (1/Omega(psi)) ∫_cone(L, psi) [no occluder hit along v] dv
//! ```
//!
//! Both are estimated with `k x k` jittered strata ([`crate::sampling`]): cosine-weighted
//! hemisphere samples for `V_a`, uniform cone samples for `V_c`, each tested against every
//! occluder with its exact ray test. A ray "hits" when any occluder meets it at `t > 0`, so the
//! union of occluders is handled exactly, unlike the runtime's product of per-occluder factors.
//! Standard error at most `1 / (2k)` (see [`crate::table`]). Deterministic for a given `seed`.

use crate::occluder::Occluder;
use crate::sampling::{Frame, jittered, sample_cosine_hemisphere, sample_uniform_cone};
use glam::{DVec3, Vec3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

/// Cosine-weighted fraction of the hemisphere about `n` that no occluder blocks, seen from `p`.
/// A zero normal gives 1 (nothing to occlude).
pub fn ambient_visibility(p: Vec3, n: Vec3, occluders: &[Occluder], k: u32, seed: u64) -> f64 {
    let n = n.as_dvec3().normalize_or_zero();
    if n == DVec3::ZERO {
        return 1.0;
    }
    visible_fraction(
        p.as_dvec3(),
        Frame::from_normal(n),
        k,
        seed,
        occluders,
        sample_cosine_hemisphere,
    )
}

/// Fraction of the cone (apex `p`, axis `axis`, half-angle `psi`) that no occluder blocks.
/// A zero axis gives 1.
pub fn cone_visibility(
    p: Vec3,
    axis: Vec3,
    psi: f32,
    occluders: &[Occluder],
    k: u32,
    seed: u64,
) -> f64 {
    let axis = axis.as_dvec3().normalize_or_zero();
    if axis == DVec3::ZERO {
        return 1.0;
    }
    let cos_psi = f64::from(psi).cos();
    visible_fraction(
        p.as_dvec3(),
        Frame::from_normal(axis),
        k,
        seed,
        occluders,
        |u| sample_uniform_cone(u, cos_psi),
    )
}

fn visible_fraction(
    p: DVec3,
    frame: Frame,
    k: u32,
    seed: u64,
    occluders: &[Occluder],
    sample: impl Fn([f64; 2]) -> DVec3,
) -> f64 {
    let k = k.max(1);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut visible = 0u64;
    for i in 0..k {
        for j in 0..k {
            let dir = frame.to_world(sample(jittered(i, j, k, &mut rng)));
            visible += u64::from(!occluders.iter().any(|o| o.hits_ray(p, dir)));
        }
    }
    visible as f64 / (f64::from(k) * f64::from(k))
}
