//! A job's parameters read back into the stage settings it runs with: the one place that knows
//! how each setting is spelled in a `JobSpec` (`plan.rs` writes them).

use pipeline::{JobError, JobSpec};

use super::fail;

/// The job's parameter `name` as a string, or an error naming it.
pub(super) fn param_str<'j>(job: &'j JobSpec, name: &str) -> Result<&'j str, JobError> {
    job.params
        .get_str(name)
        .ok_or_else(|| fail(format!("internal: {} has no parameter {name:?}", job.kind)))
}

pub(super) fn param_u64(job: &JobSpec, name: &str) -> Result<u64, JobError> {
    job.params
        .get_u64(name)
        .ok_or_else(|| fail(format!("internal: {} has no parameter {name:?}", job.kind)))
}

pub(super) fn param_u32(job: &JobSpec, name: &str) -> Result<u32, JobError> {
    u32::try_from(param_u64(job, name)?).map_err(|_| {
        fail(format!(
            "internal: {} parameter {name:?} over u32",
            job.kind
        ))
    })
}

pub(super) fn param_f64(job: &JobSpec, name: &str) -> Result<f64, JobError> {
    job.params
        .get_f64(name)
        .ok_or_else(|| fail(format!("internal: {} has no parameter {name:?}", job.kind)))
}

pub(super) fn param_bool(job: &JobSpec, name: &str) -> Result<bool, JobError> {
    job.params
        .get_bool(name)
        .ok_or_else(|| fail(format!("internal: {} has no parameter {name:?}", job.kind)))
}

/// The sidecar section a job carries as canonical JSON in parameter `name` (`""`: absent).
pub(super) fn section(job: &JobSpec, name: &str) -> Result<Option<toml::Value>, JobError> {
    match param_str(job, name)? {
        "" => Ok(None),
        text => serde_json::from_str(text).map(Some).map_err(|e| {
            fail(format!(
                "internal: parameter {name:?} is not a section: {e}"
            ))
        }),
    }
}

pub(super) fn quality(job: &JobSpec, name: &str) -> Result<bcn::encode::Quality, JobError> {
    let q = param_str(job, name)?;
    bcn::settings::quality_by_name(q)
        .ok_or_else(|| fail(format!("internal: unknown BC6H quality {q:?}")))
}

/// The effective bake settings of a tile job. (The filter across texels is the merge's,
/// [`denoise_settings`]: a tile does not filter.)
pub(crate) fn bake_settings(job: &JobSpec) -> Result<bake::BakeSettings, JobError> {
    Ok(bake::BakeSettings {
        min_samples: param_u32(job, "min_samples")?,
        max_samples: param_u32(job, "max_samples")?,
        bounces: param_u32(job, "bounces")?,
        seed: param_u64(job, "seed")?,
        error_target: param_f64(job, "error_target")? as f32,
        russian_roulette_after: param_u32(job, "russian_roulette_after")?,
        stop_black_texels: param_bool(job, "stop_black_texels")?,
        denoise: bake::DenoiseSettings::OFF,
    })
}

/// The filter of a bake (merge) job.
pub(crate) fn denoise_settings(job: &JobSpec) -> Result<bake::DenoiseSettings, JobError> {
    Ok(bake::DenoiseSettings {
        radius: param_u32(job, "denoise_radius")?,
        k: param_f64(job, "denoise_k")? as f32,
    })
}

/// The `[stitch]` settings of a job that carries the section as `stitch`.
pub(crate) fn stitch_settings(job: &JobSpec) -> Result<stitch::StitchSettings, JobError> {
    stitch::StitchSettings::from_stage_table(section(job, "stitch")?.as_ref())
        .map_err(|e| fail(format!("[stitch]: {}", e.message)))
}

/// The `[compress]` settings of a compress or restitch job, with its effective preset.
pub(crate) fn compress_settings(
    job: &JobSpec,
) -> Result<bcn::settings::CompressSettings, JobError> {
    let mut c = bcn::settings::CompressSettings::from_stage_table(
        bcn::settings::CompressSettings::DEFAULT,
        section(job, "compress")?.as_ref(),
    )
    .map_err(|e| fail(format!("[compress]: {}", e.message())))?;
    c.quality = quality(job, "quality")?;
    Ok(c)
}

/// The re-stitch settings of a restitch job.
pub(crate) fn restitch_settings(job: &JobSpec) -> Result<restitch::RestitchSettings, JobError> {
    Ok(restitch::RestitchSettings {
        endpoint_weight: param_f64(job, "endpoint_weight")?,
        source_weight: param_f64(job, "source_weight")?,
        iterations: param_u32(job, "iterations")?,
        search_sweeps: param_u32(job, "search_sweeps")?,
        reencode: param_bool(job, "reencode")?,
        reencode_quality: quality(job, "reencode_quality")?,
        max_rmsle_rise: param_f64(job, "max_rmsle_rise")?,
    })
}

/// The volume settings of an occlusion volume job.
pub(crate) fn volume_settings(job: &JobSpec) -> Result<occlusion::VolumeSettings, JobError> {
    Ok(occlusion::VolumeSettings {
        resolution: param_u32(job, "resolution")?,
        margin: param_f64(job, "margin")? as f32,
        rays_per_voxel: param_u32(job, "rays_per_voxel")?,
        seed: param_u64(job, "seed")?,
    })
}
