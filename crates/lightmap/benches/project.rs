//! Throughput of the projection stage on a 128x128 noisy sun-and-shadow page.
//!
//! Each bench processes the whole page once; divan reports the time per page and, through
//! `ItemsCount`, texels per second, the number that sizes the stage for a 4096^2 atlas.

#[path = "../examples/fields/mod.rs"]
mod fields;

use divan::{Bencher, counter::ItemsCount};
use lightmap::{ProjectSettings, direction_and_strength, filter_directions, project};
use sh::FitDomain;

const SIDE: u32 = 128;

fn main() {
    divan::main();
}

fn settings(filter_radius: f32, refine_direction: bool) -> ProjectSettings {
    ProjectSettings {
        domain: FitDomain::Hemisphere,
        filter_radius,
        refine_direction,
        ..ProjectSettings::default_settings()
    }
}

/// The whole stage without filtering: dominant direction + hemisphere fit per texel, dilation.
/// Measures the fit's cost per texel.
#[divan::bench]
fn project_unfiltered(bencher: Bencher) {
    let field = fields::sun_scene(SIDE, SIDE, 0.3, 1);
    bencher
        .counter(ItemsCount::new(field.frame.texels()))
        .bench(|| project(&field.noisy, &field.frame, &settings(0.0, false)).unwrap());
}

/// The whole stage with the default filter (radius 2): fit plus filter.
#[divan::bench]
fn project_filtered(bencher: Bencher) {
    let field = fields::sun_scene(SIDE, SIDE, 0.3, 1);
    bencher
        .counter(ItemsCount::new(field.frame.texels()))
        .bench(|| project(&field.noisy, &field.frame, &settings(2.0, false)).unwrap());
}

/// The whole stage with filtering and the direction refinement (about 48 fits per texel).
#[divan::bench(sample_count = 10)]
fn project_refined(bencher: Bencher) {
    let field = fields::sun_scene(SIDE, SIDE, 0.3, 1);
    bencher
        .counter(ItemsCount::new(field.frame.texels()))
        .bench(|| project(&field.noisy, &field.frame, &settings(2.0, true)).unwrap());
}

/// The direction filter alone, for radii 1, 2 and 4 (9, 21 and 49 taps in the disc): its cost
/// grows with r^2, which is what the radius setting trades for steadier directions.
#[divan::bench(args = [1.0, 2.0, 4.0])]
fn filter(bencher: Bencher, radius: f32) {
    let field = fields::sun_scene(SIDE, SIDE, 0.3, 1);
    let (dirs, strength): (Vec<_>, Vec<_>) = (0..field.frame.texels())
        .map(|t| direction_and_strength(&fields::texel_sh(&field.noisy, t), field.frame.normals[t]))
        .unzip();
    bencher
        .counter(ItemsCount::new(field.frame.texels()))
        .bench(|| filter_directions(&dirs, &strength, &field.frame, radius));
}
