//! The sidecar (`<level>.kiln.toml`): `scene::LevelSettings::parse` on any text, then every
//! stage table read the way `kiln bake` reads it (bake, sky and its sampler, project, stitch,
//! compress). The sky's `exr` loader is stubbed with a small 4x2 map (EXR bytes have their own
//! target).
//!
//! Property: no input panics; every failure is an error naming the setting.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let mut warnings: Vec<scene::Warning> = Vec::new();
    let Ok(settings) =
        scene::LevelSettings::parse(text, Path::new("level.kiln.toml"), &mut warnings)
    else {
        return;
    };
    let stage = |name: &str| settings.stages.get(name);
    for base in [
        bake::BakeSettings::preview(),
        bake::BakeSettings::final_quality(),
    ] {
        if let Ok(s) = bake::BakeSettings::from_stage_table(base, stage("bake")) {
            let _ = s.validate();
        }
    }
    let sky = bake::Sky::from_stage_table(stage("sky"), |_file| {
        let texels = (0..8).map(|i| [i as f32, 1.0, 0.5]).collect();
        Ok((4, 2, texels))
    });
    if let Ok(sky) = sky {
        let _ = bake::SkySampler::new(&sky);
    }
    if let Ok(p) = lightmap::ProjectSettings::from_stage_table(stage("project")) {
        let _ = p.validate();
    }
    let _ = stitch::StitchSettings::from_stage_table(stage("stitch"));
    let _ = bcn::settings::CompressSettings::from_stage_table(stage("compress"));
});
