//! A job's stats: typed (`proto::stats`) into the result's JSON object, and a level-wide job's
//! stats also stored as an output blob without its timings.

use cas::Digest;
use pipeline::{JobError, JobResult};
use proto::stats as st;
use serde::Serialize;
use serde_json::{Map, Value};

use super::{JobRunner, fail, obj};

/// Typed stats (`proto::stats`) as a job result's JSON object.
pub(super) fn stats(s: &impl Serialize) -> Result<Map<String, Value>, JobError> {
    Ok(obj(serde_json::to_value(s).map_err(fail)?))
}

/// A job's result: its outputs by name, and its stats.
pub(super) fn result<const N: usize>(
    outputs: [(&str, Digest); N],
    s: &impl Serialize,
) -> Result<JobResult, JobError> {
    Ok(JobResult {
        outputs: outputs.map(|(n, d)| (n.to_owned(), d)).into(),
        stats: stats(s)?,
        ..Default::default()
    })
}

/// A level-wide job's stats: stored as its output `name` (a JSON blob, without the timings,
/// so that its bytes depend on the inputs alone) and as its stats.
pub(super) fn put_stats(
    runner: &JobRunner<'_>,
    r: &mut JobResult,
    name: &str,
    stats: Value,
) -> Result<(), JobError> {
    let bytes = serde_json::to_vec(&without_timings(&stats)).map_err(fail)?;
    r.outputs.insert(name.to_owned(), runner.put(&bytes)?);
    r.stats = obj(stats);
    Ok(())
}

/// `v` without the fields that are timings (`seconds`, `*_seconds`), at any depth.
pub(super) fn without_timings(v: &Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .filter(|(k, _)| !(*k == "seconds" || k.ends_with("_seconds")))
                .map(|(k, v)| (k.clone(), without_timings(v)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(without_timings).collect()),
        other => other.clone(),
    }
}

/// The `project_anchor` stats of a page: the fit's errors at the normal (against the bake's
/// E_N) and over the hemisphere (against the SH), before and after the anchor, and the texels
/// whose anchor was rejected, by reason (see `lightmap::project`).
pub(super) fn anchor_stats(a: &lightmap::AnchorStats) -> st::AnchorStats {
    let errors = |e: &lightmap::FitErrors| st::FitErrors {
        normal_error_mean: e.normal_mean,
        normal_error_max: e.normal_max,
        hemisphere_error: e.hemisphere,
    };
    st::AnchorStats {
        anchor: a.anchor.as_str().to_owned(),
        measured_texels: a.measured_texels,
        before: errors(&a.before),
        after: errors(&a.after),
        rejected: st::RejectedAnchors {
            texels: a.rejected_negative + a.rejected_non_finite,
            negative_irradiance: a.rejected_negative,
            non_finite_irradiance: a.rejected_non_finite,
        },
    }
}
