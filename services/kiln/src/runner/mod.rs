//! The work of each job of a level's graph ([`crate::plan`]), from its description alone.
//!
//! A runner reads nothing but its job's parameters and its inputs, by digest, from the store, and
//! writes nothing but its outputs there: no job looks at a loaded level, so any job runs in
//! another process or on another machine from the store alone (`kiln job run`, [`crate::job`]).
//! The settings a stage uses are in its parameters (the sidecar section as canonical JSON, or
//! the effective numbers), parsed back here; the data it uses are artifacts
//! ([`crate::artifact`]), decoded once per process through the runner's [`Memo`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use cas::Digest;
use pipeline::{JobContext, JobError, JobId, JobKind, JobResult, JobSpec};
use serde::{Serialize, de::DeserializeOwned};
use serde_json::{Map, Value, json};

use proto::stats as st;

mod channels;
mod package;
mod params;
mod stats;

use channels::projected_bytes;
pub use channels::{
    FRAME_CHANNELS, LIGHT_CHANNELS, PROJECTED_CHANNELS, SAMPLES_CHANNELS, sh_channels,
};
pub(crate) use params::{
    bake_settings, compress_settings, denoise_settings, restitch_settings, stitch_settings,
    volume_settings,
};
use params::{param_str, param_u32, param_u64, section};
use stats::{anchor_stats, put_stats, result, stats};

use crate::artifact::{self, Codec, Memo, NodeMesh};
use crate::layer::Layer;

/// The blocks a package job puts in containers, with their formats.
pub(crate) const COMPRESSED: [(Layer, formats::TextureFormat); 3] = [
    (Layer::AmbientBc6h, formats::TextureFormat::Bc6hUf16),
    (Layer::DirectionalBc6h, formats::TextureFormat::Bc6hUf16),
    (Layer::DirectionBc, formats::TextureFormat::Bc7Unorm),
];

/// A job failure from any displayable error.
pub(crate) fn fail(e: impl std::fmt::Display) -> JobError {
    JobError::failed(e.to_string())
}

/// The map of a JSON object (`json!({...})` literals); anything else is empty.
pub(crate) fn obj(v: Value) -> Map<String, Value> {
    match v {
        Value::Object(m) => m,
        _ => Map::new(),
    }
}

/// Does the work of a level's jobs, reading and writing blobs in `store`.
pub struct JobRunner<'a> {
    /// Where blobs live.
    pub store: &'a cas::Store,
    /// The pool every data-parallel stage runs on.
    pub pool: &'a rayon::ThreadPool,
    /// Decoded artifacts, shared by the jobs of this process.
    pub memo: &'a Memo,
    /// The level's folder, only to name its files in the import's messages as the user knows
    /// them; without one (`kiln job run`) they are named relative to it. It is not an input:
    /// the import reads its input blobs, never this folder.
    pub level_dir: Option<&'a Path>,
    /// Called with (bake tile job, texels done, the tile's covered texels) while a tile bakes.
    pub progress: &'a (dyn Fn(JobId, u64, u64) + Sync),
}

/// The sky of the sidecar's `[sky]` table, its map read through `access`.
pub(crate) fn load_sky(
    path: &Path,
    level: &scene::Scene,
    access: &scene::FileAccess,
) -> Result<bake::Sky, String> {
    bake::Sky::from_stage_table(level.settings.stages.get("sky"), |file| {
        let what = format!("[sky] exr = {file:?}");
        let file = access
            .resolve(path, file, &what)
            .map_err(|e| e.message().to_owned())?;
        let bytes = access
            .read(&file, path, &what, false)
            .map_err(|e| e.message().to_owned())?;
        let img = formats::sky_rgb_from_bytes(&bytes, &formats::ReadLimits::default())
            .map_err(|e| format!("{what}: {e}"))?;
        let texels = img
            .data
            .chunks_exact(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        Ok((img.width as u32, img.height as u32, texels))
    })
    .map_err(|e| {
        format!(
            "{}: [sky]: {e}",
            scene::settings::sidecar_path(path).display()
        )
    })
}

type Inputs = BTreeMap<String, Digest>;

impl JobRunner<'_> {
    fn put(&self, bytes: &[u8]) -> Result<Digest, JobError> {
        self.store.put(bytes).map_err(fail)
    }

    /// Stores `value` as a `codec` artifact and keeps it decoded.
    fn put_artifact<T: Serialize + Send + Sync + 'static>(
        &self,
        codec: Codec,
        value: T,
    ) -> Result<Digest, JobError> {
        let bytes = codec.encode(&value).map_err(fail)?;
        let d = self.put(&bytes)?;
        self.memo.insert(d, Arc::new(value), bytes.len() as u64);
        Ok(d)
    }

    fn digest<'i>(&self, inputs: &'i Inputs, name: &str) -> Result<&'i Digest, JobError> {
        inputs
            .get(name)
            .ok_or_else(|| fail(format!("internal: input {name:?} missing")))
    }

    fn get(&self, inputs: &Inputs, name: &str) -> Result<Vec<u8>, JobError> {
        self.store.get(self.digest(inputs, name)?).map_err(fail)
    }

    /// Input `name`, a `codec` artifact, decoded (once per process).
    fn artifact<T: DeserializeOwned + Send + Sync + 'static>(
        &self,
        inputs: &Inputs,
        name: &str,
        codec: Codec,
    ) -> Result<Arc<T>, JobError> {
        let d = *self.digest(inputs, name)?;
        let bytes = self.store.len_of(&d).map_err(fail)?;
        self.memo.get_or_make(d, bytes, || {
            let raw = self.store.get(&d).map_err(fail)?;
            codec
                .decode(&raw)
                .map_err(|e| fail(format!("input {name:?}: {e}")))
        })
    }

    /// Reads an EXR input's named channels.
    fn planes(
        &self,
        inputs: &Inputs,
        name: &str,
        channels: &[&str],
    ) -> Result<formats::Image, JobError> {
        let bytes = self.get(inputs, name)?;
        formats::exr_from_bytes(
            &bytes,
            formats::Channels::Named(channels),
            &formats::ReadLimits::default(),
        )
        .map_err(fail)
    }

    fn raster(&self, inputs: &Inputs) -> Result<Arc<texel::PageRaster>, JobError> {
        self.artifact(inputs, "raster", artifact::RASTER)
    }

    fn scene(&self, inputs: &Inputs) -> Result<Arc<scene::Scene>, JobError> {
        self.artifact(inputs, "scene", artifact::SCENE)
    }

    fn import(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let level = param_str(job, "level")?;
        let base = self.level_dir.unwrap_or(Path::new(""));
        let mut files = Vec::new();
        for (name, d) in inputs {
            files.push((PathBuf::from(name), self.store.get(d).map_err(fail)?));
        }
        let access = scene::FileAccess::in_memory(base, files);
        let path = base.join(level);
        let scene = scene::import_with(&path, &access).map_err(fail)?;
        let sky = load_sky(&path, &scene, &access).map_err(fail)?;
        let s = st::ImportStats {
            nodes: scene.nodes.len(),
            triangles: scene.triangle_count(),
            files: inputs.len(),
            warnings: scene.warnings.len(),
        };
        // The artifact holds what the scene is, not where it came from or what later stages
        // are asked to do: no file paths, and no stage sections of the sidecar (each job
        // carries the section it reads), so a `[project]` edit leaves the scene's digest, and
        // every job keyed on it, as they were.
        let mut scene = scene;
        scene.files.clear();
        scene.settings.stages.clear();
        let scene = self.put_artifact(artifact::SCENE, scene)?;
        let sky = self.put_artifact(artifact::SKY, sky)?;
        result([("scene", scene), ("sky", sky)], &s)
    }

    fn layout(&self, inputs: &Inputs) -> Result<JobResult, JobError> {
        let scene = self.scene(inputs)?;
        let layout = atlas::layout(&scene);
        let s = &scene.settings.layout;
        layout
            .validate(s.page_size, s.padding)
            .map_err(|e| fail(format!("internal: layout invariant broken: {e}")))?;
        let s = st::LayoutStats {
            pages: layout.pages.len(),
            warnings: layout.warnings.len(),
        };
        let d = self.put_artifact(artifact::LAYOUT, layout)?;
        result([("layout", d)], &s)
    }

    fn raster_job(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let scene = self.scene(inputs)?;
        let layout: Arc<atlas::Layout> = self.artifact(inputs, "layout", artifact::LAYOUT)?;
        let p = param_u64(job, "page")? as usize;
        if p >= layout.pages.len() {
            return Err(fail(format!("internal: page {p} out of range")));
        }
        let raster = self
            .pool
            .install(|| texel::rasterize_page(&scene, &layout, p));
        let s = st::RasterStats {
            covered_texels: raster.covered_texels() as u64,
            samples: raster.samples.len(),
        };
        let d = self.put_artifact(artifact::RASTER, raster)?;
        result([("raster", d)], &s)
    }

    fn seams(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let scene = self.scene(inputs)?;
        let layout: Arc<atlas::Layout> = self.artifact(inputs, "layout", artifact::LAYOUT)?;
        let settings = stitch_settings(job)?;
        let seams = self
            .pool
            .install(|| stitch::find_seams(&scene, &layout, &settings));
        let s = st::SeamsStats {
            edges: seams.edges.len(),
        };
        let d = self.put_artifact(artifact::SEAMS, seams)?;
        result([("seams", d)], &s)
    }

    fn node_mesh(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let scene = self.scene(inputs)?;
        let n = param_u64(job, "node")? as usize;
        let node = scene
            .nodes
            .get(n)
            .ok_or_else(|| fail(format!("internal: node {n} out of range")))?;
        let mesh = NodeMesh {
            name: node.name.clone(),
            triangles: node
                .indices
                .iter()
                .map(|t| t.map(|i| node.positions[i as usize]))
                .collect(),
        };
        let s = st::NodeMeshStats {
            triangles: mesh.triangles.len(),
        };
        let d = self.put_artifact(artifact::MESH, mesh)?;
        result([("mesh", d)], &s)
    }

    fn bake_tile(
        &self,
        job: &JobSpec,
        inputs: &Inputs,
        ctx: &JobContext<'_>,
    ) -> Result<JobResult, JobError> {
        let p = param_u32(job, "page")?;
        let range = match (job.params.get_u64("start"), job.params.get_u64("end")) {
            (Some(a), Some(b)) if a <= b && b <= u64::from(u32::MAX) => a as u32..b as u32,
            _ => return Err(fail("internal: a bake tile without a texel range")),
        };
        let settings = bake_settings(job)?;
        let raster = self.raster(inputs)?;
        let (scene_d, sky_d) = (*self.digest(inputs, "scene")?, *self.digest(inputs, "sky")?);
        // The ray-tracing scene (its BVH): built once per process for all of a level's tiles.
        let key = artifact::derived_key("bake-scene", &[&scene_d, &sky_d]);
        let estimate = 3 * self.store.len_of(&scene_d).map_err(fail)?;
        let bake_scene = self.memo.get_or_make(key, estimate, || {
            let scene = self.scene(inputs)?;
            let sky: Arc<bake::Sky> = self.artifact(inputs, "sky", artifact::SKY)?;
            self.pool
                .install(|| bake::BakeScene::new(&scene, (*sky).clone()))
                .map_err(fail)
        })?;
        let report = |done: u64, total: u64| {
            (self.progress)(ctx.id(), done, total);
            if total > 0 {
                ctx.progress(done as f32 / total as f32);
            }
        };
        let cancelled = || ctx.is_cancelled();
        let tile = self
            .pool
            .install(|| {
                bake::bake_tile(
                    &bake_scene,
                    &raster,
                    p,
                    &settings,
                    range,
                    &report,
                    &cancelled,
                )
            })
            .ok_or_else(JobError::cancelled)?;
        let s = st::TileStats {
            covered_texels: tile.texels.len(),
            samples: tile.texels.iter().map(|t| u64::from(t.samples)).sum(),
            rays_traced: tile.texels.iter().map(|t| t.rays).sum(),
        };
        result([("tile", self.put(&tile.to_bytes())?)], &s)
    }

    fn bake(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let p = param_u32(job, "page")?;
        let raster = self.raster(inputs)?;
        let tiles = (0..)
            .map_while(|i| inputs.get(&format!("tile{i}")))
            .map(|d| bake::TileBake::from_bytes(&self.store.get(d).map_err(fail)?).map_err(fail))
            .collect::<Result<Vec<_>, JobError>>()?;
        let baked = bake::merge_tiles(&raster, p, &tiles, &denoise_settings(job)?).map_err(fail)?;
        let (w, h) = (raster.width as usize, raster.height as usize);
        let names = sh_channels();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let sh = formats::Image::from_data(w, h, &names, baked.sh).map_err(fail)?;
        let coverage = formats::Image::from_data(
            w,
            h,
            &["Y"],
            baked
                .valid
                .iter()
                .map(|&v| if v { 1.0 } else { 0.0 })
                .collect(),
        )
        .map_err(fail)?;
        // E_N at the normal, with the coverage as alpha (the projection layers' convention).
        let irradiance = formats::Image::from_data(
            w,
            h,
            &["R", "G", "B", "A"],
            baked
                .irradiance
                .chunks_exact(bake::IRRADIANCE_FLOATS)
                .zip(&baked.valid)
                .flat_map(|(e, &v)| [e[0], e[1], e[2], if v { 1.0 } else { 0.0 }])
                .collect(),
        )
        .map_err(fail)?;
        // The dominant baked light: visible strength R G B, direction X Y Z (bake's doc).
        let light = formats::Image::from_data(w, h, &LIGHT_CHANNELS, baked.light).map_err(fail)?;
        // How well each texel converged: its samples and the standard error of its E_N.
        let samples = formats::Image::from_data(
            w,
            h,
            &SAMPLES_CHANNELS,
            (0..w * h)
                .flat_map(|t| {
                    [
                        baked.samples[t] as f32,
                        baked.std_error[t],
                        baked.relative_error[t],
                    ]
                })
                .collect(),
        )
        .map_err(fail)?;
        let (blob, layer) = (channels::BLOB, formats::ExrOptions::f32());
        let mut r = JobResult::default();
        for (name, img, options) in [
            ("light", &light, &blob),
            ("irradiance", &irradiance, &layer),
            ("radiance", &sh, &layer),
            ("coverage", &coverage, &layer),
            ("samples", &samples, &layer),
        ] {
            let bytes = formats::exr_to_bytes(img, options).map_err(fail)?;
            r.outputs.insert(name.into(), self.put(&bytes)?);
        }
        let s = &baked.stats;
        r.stats = stats(&st::BakeStats {
            charts: param_u64(job, "charts")?,
            covered_texels: s.covered_texels,
            invalid_texels: s.invalid_texels,
            samples_mean: s.samples_mean,
            samples_max: s.samples_max,
            rays_traced: s.rays_traced,
            tiles: tiles.len(),
            denoised_texels: s.denoised_texels,
        })?;
        Ok(r)
    }

    fn valid(&self, inputs: &Inputs) -> Result<Vec<bool>, JobError> {
        Ok(self
            .planes(inputs, "coverage", &["Y"])?
            .data
            .iter()
            .map(|&c| c == 1.0)
            .collect())
    }

    fn project(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let settings =
            lightmap::ProjectSettings::from_stage_table(section(job, "project")?.as_ref())
                .map_err(|e| fail(format!("[project]: {e}")))?;
        let names = sh_channels();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let sh = self.planes(inputs, "radiance", &names)?;
        let valid = self.valid(inputs)?;
        // E_N, the anchor of the fit: R G B of the bake's irradiance layer (A is the coverage).
        let irradiance: Vec<f32> = self
            .planes(inputs, "irradiance", &["R", "G", "B", "A"])?
            .data
            .chunks_exact(4)
            .flat_map(|px| [px[0], px[1], px[2]])
            .collect();
        let light = self.planes(inputs, "light", &LIGHT_CHANNELS)?;
        let raster = self.raster(inputs)?;
        let frame = lightmap::TexelFrame::from_raster(&raster, &valid);
        let projected = self
            .pool
            .install(|| {
                lightmap::project_with_lights(
                    &sh.data,
                    Some(&irradiance),
                    Some(&light.data),
                    &frame,
                    &settings,
                )
            })
            .map_err(fail)?;
        let mut r = JobResult::default();
        r.outputs.insert(
            "projected".into(),
            self.put(&projected_bytes(&projected, sh.width, sh.height)?)?,
        );
        let p = &projected.stats;
        r.stats = stats(&st::ProjectStats {
            project_seconds: p.seconds,
            project_bounded_channels: p.bounded_channels,
            project_degenerate_texels: p.degenerate_texels,
            project_anchor: p.anchor.as_ref().map(anchor_stats),
            project_lights: p.lights.as_ref().map(|l| st::LightStats {
                mode: settings.lights.as_str().to_owned(),
                lit_texels: l.lit_texels,
                exact_texels: l.exact_texels,
                blended_texels: l.blended_texels,
            }),
        })?;
        Ok(r)
    }

    /// A `projected` input and its size.
    fn read_projected(
        &self,
        inputs: &Inputs,
        name: &str,
    ) -> Result<(lightmap::Projected, [u32; 2]), JobError> {
        let img = self.planes(inputs, name, &PROJECTED_CHANNELS)?;
        let px = img.data.chunks_exact(9);
        let size = [img.width as u32, img.height as u32];
        Ok((
            lightmap::Projected {
                ambient: px.clone().map(|c| [c[0], c[1], c[2]]).collect(),
                directional: px.clone().map(|c| [c[3], c[4], c[5]]).collect(),
                direction: px.map(|c| glam::Vec3::new(c[6], c[7], c[8])).collect(),
                stats: Default::default(),
            },
            size,
        ))
    }

    fn seam_set(&self, inputs: &Inputs) -> Result<Arc<stitch::Seams>, JobError> {
        self.artifact(inputs, "seams", artifact::SEAMS)
    }

    fn stitch(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let seams = self.seam_set(inputs)?;
        let settings = stitch_settings(job)?;
        let (mut pages, sizes): (Vec<_>, Vec<_>) = (0..seams.page_sizes.len())
            .map(|p| self.read_projected(inputs, &format!("p{p}")))
            .collect::<Result<Vec<_>, _>>()?
            .into_iter()
            .unzip();
        let projected = pages.clone();
        let report = self
            .pool
            .install(|| crate::stitching::stitch_projected(&mut pages, &seams, &settings))
            .map_err(fail)?;
        let mut r = JobResult::default();
        for (p, (proj, [w, h])) in pages.iter().zip(&sizes).enumerate() {
            let bytes = projected_bytes(proj, *w as usize, *h as usize)?;
            r.outputs.insert(format!("p{p}"), self.put(&bytes)?);
        }
        // Where the seams show before and after (the `seam_error` layer's first two stages).
        let errors = self.pool.install(|| {
            let points = stitch::stitching_points(&seams, &settings);
            let mut per_page = vec![Vec::new(); sizes.len()];
            for layer in crate::stitching::SEAM_ERROR_LAYERS {
                let maps =
                    |v: &[lightmap::Projected]| crate::stitching::layer_maps(v, &sizes, layer);
                let (before, after) = (maps(&projected), maps(&pages));
                let stages = [("projected", &before[..]), ("stitched", &after[..])];
                let channels =
                    crate::stitching::seam_error_channels(&points, &sizes, layer, &after, &stages);
                for (all, page) in per_page.iter_mut().zip(channels) {
                    all.extend(page);
                }
            }
            per_page
        });
        self.put_seam_errors(&mut r, &errors, &sizes)?;
        let stats = json!({"pages": report.pages, "seconds": report.seconds});
        put_stats(self, &mut r, "stitched", stats)?;
        Ok(r)
    }

    fn compress(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let (maps, [w, h]) = self.read_projected(inputs, "maps")?;
        let (w, h) = (w as usize, h as usize);
        let q = compress_settings(job)?.quality;
        let t = std::time::Instant::now();
        let (ambient, sa) = self
            .pool
            .install(|| bcn::encode::encode_bc6h(&maps.ambient, w, h, q))
            .map_err(fail)?;
        let (directional, sd) = self
            .pool
            .install(|| bcn::encode::encode_bc6h(&maps.directional, w, h, q))
            .map_err(fail)?;
        let dirs: Vec<[f32; 3]> = maps.direction.iter().map(|d| d.to_array()).collect();
        let (direction, sl) = self
            .pool
            .install(|| bcn::encode::encode_directions(&dirs, w, h))
            .map_err(fail)?;
        let mut r = JobResult::default();
        r.outputs.insert("compressed".into(), self.put(&ambient)?);
        r.outputs
            .insert("directional".into(), self.put(&directional)?);
        r.outputs.insert("direction".into(), self.put(&direction)?);
        r.stats = stats(&st::CompressStats {
            quality: q.name.to_owned(),
            ambient_rmsle: sa.rmsle,
            directional_rmsle: sd.rmsle,
            clamped_values: sa.clamped.total() + sd.clamped.total(),
            direction_format: "BC7_UNORM xyz*0.5+0.5".to_owned(),
            direction_mean_degrees: sl.mean_degrees,
            direction_max_degrees: sl.max_degrees,
            direction_invalid: sl.invalid,
            encode_seconds: t.elapsed().as_secs_f64(),
        })?;
        Ok(r)
    }

    /// Each page's seam error channels as output `e<i>` (the stitch and restitch jobs).
    fn put_seam_errors(
        &self,
        r: &mut JobResult,
        errors: &[Vec<(String, Vec<f32>)>],
        sizes: &[[u32; 2]],
    ) -> Result<(), JobError> {
        for (p, (channels, [w, h])) in errors.iter().zip(sizes).enumerate() {
            let bytes = crate::stitching::seam_error_exr(*w, *h, channels).map_err(fail)?;
            r.outputs.insert(format!("e{p}"), self.put(&bytes)?);
        }
        Ok(())
    }

    fn restitch(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let seams = self.seam_set(inputs)?;
        let stitch = stitch_settings(job)?;
        let settings = restitch_settings(job)?;
        let n = seams.page_sizes.len();
        let sources = (0..n)
            .map(|p| self.read_projected(inputs, &format!("maps{p}")))
            .collect::<Result<Vec<_>, _>>()?;
        // One layer's pages re-stitched, on the pool.
        // The stitching points of the seam error layer, shared by both layers.
        let points = stitch::stitching_points(&seams, &stitch);
        let layer = |ambient: bool| -> Result<_, JobError> {
            let prefix = if ambient { "a" } else { "d" };
            let mut pages = Vec::with_capacity(n);
            let mut source = Vec::with_capacity(n);
            for (p, (s, [width, height])) in sources.iter().enumerate() {
                pages.push(bcn::CompressedPage {
                    width: *width,
                    height: *height,
                    blocks: self.get(inputs, &format!("{prefix}{p}"))?,
                });
                let texels = if ambient { &s.ambient } else { &s.directional };
                source.push(stitch::PageMap {
                    width: *width,
                    height: *height,
                    channels: 3,
                    data: texels.iter().flatten().copied().collect(),
                });
            }
            let plain = pages.clone();
            let s = restitch::restitch_bc6h(&mut pages, &source, &seams, &stitch, &settings)
                .map_err(fail)?;
            // Where the seams show after plain compression and after re-stitching (the
            // `seam_error` layer's last two stages), decoded as the GPU samples them.
            let decode = |v: &[bcn::CompressedPage]| -> Result<Vec<stitch::PageMap>, JobError> {
                v.iter()
                    .map(|pg| {
                        Ok(stitch::PageMap {
                            width: pg.width,
                            height: pg.height,
                            channels: 3,
                            data: pg.decode().map_err(fail)?.into_iter().flatten().collect(),
                        })
                    })
                    .collect()
            };
            let (before, after) = (decode(&plain)?, decode(&pages)?);
            let errors = crate::stitching::seam_error_channels(
                &points,
                &seams.page_sizes,
                if ambient { "ambient" } else { "directional" },
                &source,
                &[("compressed", &before[..]), ("restitched", &after[..])],
            );
            Ok((pages, s, errors))
        };
        // The two layers are independent: side by side (each also parallel over its seam
        // components), written in a fixed order.
        let (ambient, directional) = self
            .pool
            .install(|| rayon::join(|| layer(true), || layer(false)));
        let mut r = JobResult::default();
        let mut layers = BTreeMap::new();
        let mut errors = vec![Vec::new(); n];
        for (name, prefix, result) in [("ambient", "a", ambient), ("directional", "d", directional)]
        {
            let (pages, s, layer_errors) = result?;
            for (p, page) in pages.iter().enumerate() {
                r.outputs
                    .insert(format!("{prefix}{p}"), self.put(&page.blocks)?);
            }
            for (all, page) in errors.iter_mut().zip(layer_errors) {
                all.extend(page);
            }
            layers.insert(
                name.to_owned(),
                st::RestitchLayerStats {
                    seam_error_stitched: s.seam_error_source,
                    seam_error_compressed: s.seam_error_plain,
                    seam_error_restitched: s.seam_error_restitched,
                    rmsle_compressed: s.rmsle_plain,
                    rmsle_restitched: s.rmsle_restitched,
                    seam_blocks: s.seam_blocks,
                    blocks_changed: s.blocks_changed,
                    blocks_reencoded: s.blocks_reencoded,
                    blocks_clamped: s.blocks_clamped,
                    blocks_reverted: s.blocks_reverted,
                    continuous_fallback: s.continuous_fallback,
                    start: s.start.name().to_owned(),
                    restitch_seconds: s.seconds,
                },
            );
        }
        self.put_seam_errors(&mut r, &errors, &seams.page_sizes)?;
        let s = serde_json::to_value(st::RestitchStats { layers }).map_err(fail)?;
        put_stats(self, &mut r, "restitched", s)?;
        Ok(r)
    }

    fn occlusion_volume(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let mesh: Arc<NodeMesh> = self.artifact(inputs, "mesh", artifact::MESH)?;
        let s = volume_settings(job)?;
        let volume = self
            .pool
            .install(|| occlusion::build_volume(&mesh.triangles, &s))
            .map_err(|e| fail(format!("node {:?}: {e}", mesh.name)))?;
        let files = occlusion::volume_files(&volume).map_err(fail)?;
        let mut r = JobResult::default();
        for (name, bytes) in [
            ("volume", files.json.as_bytes()),
            ("cone", &files.cone.dds[..]),
            ("cone_ktx2", &files.cone.ktx2[..]),
            ("unoccluded", &files.unoccluded.dds[..]),
            ("unoccluded_ktx2", &files.unoccluded.ktx2[..]),
        ] {
            r.outputs.insert(name.to_owned(), self.put(bytes)?);
        }
        r.stats = stats(&st::VolumeStats {
            node: param_u64(job, "node")?,
            name: mesh.name.clone(),
            resolution: volume.resolution,
            bounds_min: volume.bounds_min.to_array(),
            bounds_max: volume.bounds_max.to_array(),
            rays_per_voxel: volume.rays_per_voxel,
            voxels: volume.voxels.len(),
        })?;
        Ok(r)
    }
}

impl pipeline::Runner for JobRunner<'_> {
    fn run(
        &self,
        job: &JobSpec,
        inputs: &BTreeMap<String, Digest>,
        ctx: &JobContext<'_>,
    ) -> Result<JobResult, JobError> {
        if ctx.is_cancelled() {
            return Err(JobError::cancelled());
        }
        // Every executed job leaves its description, so that it can run again anywhere.
        crate::job::record(self.store, job, inputs, &ctx.key()).map_err(fail)?;
        match job.kind {
            JobKind::Import => self.import(job, inputs),
            JobKind::Layout => self.layout(inputs),
            JobKind::Raster => self.raster_job(job, inputs),
            JobKind::Seams => self.seams(job, inputs),
            JobKind::NodeMesh => self.node_mesh(job, inputs),
            JobKind::BakeTile => self.bake_tile(job, inputs, ctx),
            JobKind::Bake => self.bake(job, inputs),
            JobKind::Project => self.project(job, inputs),
            JobKind::Stitch => self.stitch(job, inputs),
            JobKind::Compress => self.compress(job, inputs),
            JobKind::Restitch => self.restitch(job, inputs),
            JobKind::Package => self.package(job, inputs),
            JobKind::OcclusionVolume => self.occlusion_volume(job, inputs),
            other => Err(fail(format!("a level's graph has no {other} jobs"))),
        }
    }
}
