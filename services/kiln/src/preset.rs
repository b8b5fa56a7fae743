//! The quality presets (`--preset`, and the daemon's preview and final passes): the one map from
//! a [`Preset`] to every stage's settings, before the sidecar's sections override them.
//!
//! | stage | preview | draft | final |
//! |---|---|---|---|
//! | bake (`bake::BakeSettings`) | 32..64 samples, 2 bounces, target 5% | 64..256, 3, 2% | 256..1024, 5, 1% |
//! | project (`lightmap::ProjectSettings`) | the defaults | the defaults | the defaults |
//! | stitch (`stitch::StitchSettings`) | the defaults | the defaults | the defaults |
//! | compress (`bcn::settings::CompressSettings`) | BC6H `very_fast` | `basic` | `basic` |
//! | re-stitch (`RestitchSettings`) | no re-encode of changed blocks | re-encode | re-encode |
//! | occlusion volumes (`occlusion::VolumeSettings`) | 64 rays per voxel | 256 | 1024 |
//!
//! Projection and stitching are the same at every preset: both are exact solves that cost a
//! small part of a bake, so a preview gains nothing by cutting them. Each stage's crate defines
//! its presets as `const fn`s (`preview`, `draft`, `final_quality`, or one `DEFAULT` where they
//! agree); this module only chooses among them.

/// Quality presets of `--preset` (and the daemon's preview and final passes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// Seconds: for the first look after a save.
    Preview,
    /// Minutes: iteration.
    Draft,
    /// Converged: what ships.
    Final,
}

/// Every stage's settings at one preset.
#[derive(Debug, Clone, PartialEq)]
pub struct Stages {
    /// The bake (`[bake]`).
    pub bake: bake::BakeSettings,
    /// The projection (`[project]`).
    pub project: lightmap::ProjectSettings,
    /// Seam stitching (`[stitch]`).
    pub stitch: stitch::StitchSettings,
    /// Block compression (`[compress]`).
    pub compress: bcn::settings::CompressSettings,
    /// Re-stitching on the block endpoints.
    pub restitch: restitch::RestitchSettings,
    /// Occlusion volumes of flagged nodes (their resolution and margin come from the node).
    pub volume: occlusion::VolumeSettings,
}

impl Preset {
    /// The lower-case name, as on the command line.
    pub const fn name(self) -> &'static str {
        match self {
            Preset::Preview => "preview",
            Preset::Draft => "draft",
            Preset::Final => "final",
        }
    }

    /// Every stage's settings at this preset (the table of the module docs).
    pub const fn stages(self) -> Stages {
        match self {
            Preset::Preview => Stages {
                bake: bake::BakeSettings::preview(),
                project: lightmap::ProjectSettings::default_settings(),
                stitch: stitch::StitchSettings::DEFAULT,
                compress: bcn::settings::CompressSettings::preview(),
                restitch: restitch::RestitchSettings::preview(),
                volume: occlusion::VolumeSettings::preview(),
            },
            Preset::Draft => Stages {
                bake: bake::BakeSettings::draft(),
                project: lightmap::ProjectSettings::default_settings(),
                stitch: stitch::StitchSettings::DEFAULT,
                compress: bcn::settings::CompressSettings::draft(),
                restitch: restitch::RestitchSettings::draft(),
                volume: occlusion::VolumeSettings::draft(),
            },
            Preset::Final => Stages {
                bake: bake::BakeSettings::final_quality(),
                project: lightmap::ProjectSettings::default_settings(),
                stitch: stitch::StitchSettings::DEFAULT,
                compress: bcn::settings::CompressSettings::final_quality(),
                restitch: restitch::RestitchSettings::final_quality(),
                volume: occlusion::VolumeSettings::final_quality(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Preset; 3] = [Preset::Preview, Preset::Draft, Preset::Final];

    /// The project and stitch jobs rebuild their settings from their sidecar section over the
    /// stage's defaults, and the compress job from its section and its `quality` parameter
    /// (`runner/params.rs`): that is only right while the presets agree on everything else. A preset
    /// that changes one of them must also put it in those jobs' parameters.
    #[test]
    fn what_the_jobs_do_not_carry_is_the_same_at_every_preset() {
        for p in ALL {
            let s = p.stages();
            assert_eq!(
                s.project,
                lightmap::ProjectSettings::default_settings(),
                "{p:?}"
            );
            assert_eq!(s.stitch, stitch::StitchSettings::DEFAULT, "{p:?}");
            let c = s.compress;
            assert_eq!(
                bcn::settings::CompressSettings::with_quality(c.quality),
                c,
                "{p:?}: compress differs from the defaults in more than its quality"
            );
        }
    }

    /// Presets order the work: more samples, bounces and rays from preview to final.
    #[test]
    fn presets_grow_from_preview_to_final() {
        let [p, d, f] = ALL.map(|p| p.stages());
        assert!(p.bake.max_samples < d.bake.max_samples && d.bake.max_samples < f.bake.max_samples);
        assert!(p.bake.bounces < d.bake.bounces && d.bake.bounces < f.bake.bounces);
        assert!(p.volume.rays_per_voxel < d.volume.rays_per_voxel);
        assert!(d.volume.rays_per_voxel < f.volume.rays_per_voxel);
        assert!(!p.restitch.reencode && d.restitch.reencode && f.restitch.reencode);
        assert_eq!(
            ALL.map(Preset::name),
            bake::BakeSettings::all().map(|(n, _)| n)
        );
    }
}
