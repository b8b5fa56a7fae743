//! The package job: a page's published layers (the projected pair and direction, the preview,
//! the frame, the seam errors, and the compressed blocks in their containers and decoded).

use std::collections::BTreeMap;

use pipeline::{JobError, JobResult, JobSpec};

use super::channels::frame_bytes;
use super::{COMPRESSED, Inputs, JobRunner, fail};
use crate::layer::Layer;

impl JobRunner<'_> {
    pub(super) fn package(&self, job: &JobSpec, inputs: &Inputs) -> Result<JobResult, JobError> {
        let (maps, [width, height]) = self.read_projected(inputs, "maps")?;
        let (w, h) = (width as usize, height as usize);
        let valid = self.valid(inputs)?;
        let raster = self.raster(inputs)?;
        let mut r = JobResult::default();
        let f32 = formats::ExrOptions::f32();
        let cov = |i: usize| if valid[i] { 1.0 } else { 0.0 };
        let rgba = |v: &[[f32; 3]]| {
            v.iter()
                .enumerate()
                .flat_map(|(i, c)| [c[0], c[1], c[2], cov(i)])
                .collect::<Vec<f32>>()
        };
        let mut files: Vec<(Layer, Vec<u8>)> = Vec::new();
        for (name, data) in [
            (Layer::Ambient, rgba(&maps.ambient)),
            (Layer::Directional, rgba(&maps.directional)),
        ] {
            let img = formats::Image::from_data(w, h, &["R", "G", "B", "A"], data).map_err(fail)?;
            files.push((name, formats::exr_to_bytes(&img, &f32).map_err(fail)?));
        }
        let dir = formats::Image::from_data(
            w,
            h,
            &["X", "Y", "Z"],
            maps.direction.iter().flat_map(|d| d.to_array()).collect(),
        )
        .map_err(fail)?;
        files.push((
            Layer::Direction,
            formats::exr_to_bytes(&dir, &f32).map_err(fail)?,
        ));
        // A thumbnail for editors: the runtime model's irradiance at each texel's normal.
        let frame = lightmap::TexelFrame::from_raster(&raster, &valid);
        let preview: Vec<f32> = (0..w * h)
            .flat_map(|i| maps.texel(i).map_or([0.0; 3], |t| t.eval(frame.normals[i])))
            .collect();
        let preview = formats::Image::from_data(w, h, &["R", "G", "B"], preview).map_err(fail)?;
        files.push((
            Layer::Preview,
            formats::png_preview_to_bytes(
                &preview,
                &["R", "G", "B"],
                &formats::PreviewSettings::default(),
            )
            .map_err(fail)?,
        ));
        if job.declares_output(Layer::Frame.name()) {
            files.push((Layer::Frame, frame_bytes(&raster, &frame)?));
        }
        if job.declares_output(Layer::SeamError.name()) {
            files.push((
                Layer::SeamError,
                self.seam_error_layer(inputs, width, height)?,
            ));
        }
        if inputs.contains_key(Layer::AmbientBc6h.name()) {
            // The containers and decoded copies the plan asked for (its declared outputs).
            for (layer, format) in COMPRESSED {
                let blocks = self.get(inputs, layer.name())?;
                let texture = formats::Texture {
                    format,
                    dimension: formats::Dimension::D2 { width, height },
                    data: &blocks,
                };
                if job.declares_output(layer.name()) {
                    files.push((layer, formats::dds_to_bytes(&texture).map_err(fail)?));
                }
                if let Some(twin) = layer.ktx2_twin().filter(|t| job.declares_output(t.name())) {
                    files.push((twin, formats::ktx2_to_bytes(&texture).map_err(fail)?));
                }
                if let Some(name) = layer.decoded().filter(|d| job.declares_output(d.name())) {
                    // What the GPU will sample, as a half-float EXR any tool opens.
                    let decoded = bcn::CompressedPage {
                        width,
                        height,
                        blocks,
                    }
                    .decode()
                    .map_err(fail)?;
                    let img = formats::Image::from_data(
                        w,
                        h,
                        &["R", "G", "B"],
                        decoded.iter().flatten().copied().collect(),
                    )
                    .map_err(fail)?;
                    files.push((
                        name,
                        formats::exr_to_bytes(&img, &formats::ExrOptions::f16()).map_err(fail)?,
                    ));
                }
            }
        }
        let mut names = Vec::new();
        for (layer, bytes) in files {
            let name = layer.name();
            if !job.declares_output(name) {
                return Err(fail(format!(
                    "internal: package wrote undeclared layer {name}"
                )));
            }
            r.outputs.insert(name.to_owned(), self.put(&bytes)?);
            names.push(name);
        }
        r.outputs.insert(
            "manifest".into(),
            self.put(&serde_json::to_vec(&names).map_err(fail)?)?,
        );
        Ok(r)
    }

    /// The `seam_error` layer: the stitch and restitch jobs' seam error channels of the page,
    /// merged in the order of `SEAM_ERROR_LAYERS` and `SEAM_ERROR_STAGES`.
    fn seam_error_layer(&self, inputs: &Inputs, w: u32, h: u32) -> Result<Vec<u8>, JobError> {
        let mut found: BTreeMap<String, Vec<f32>> = BTreeMap::new();
        for input in ["seam_error_stitch", "seam_error_restitch"] {
            if !inputs.contains_key(input) {
                continue;
            }
            let bytes = self.get(inputs, input)?;
            let img = formats::exr_from_bytes(
                &bytes,
                formats::Channels::All,
                &formats::ReadLimits::default(),
            )
            .map_err(fail)?;
            if (img.width, img.height) != (w as usize, h as usize) {
                return Err(fail(format!(
                    "internal: {input} is {}x{}, the page {w}x{h}",
                    img.width, img.height
                )));
            }
            for (c, name) in img.channels.iter().enumerate() {
                found.insert(name.clone(), img.plane(c));
            }
        }
        let mut channels = Vec::new();
        for layer in crate::stitching::SEAM_ERROR_LAYERS {
            for stage in crate::stitching::SEAM_ERROR_STAGES {
                let name = format!("{layer}.{stage}");
                if let Some(v) = found.remove(&name) {
                    channels.push((name, v));
                }
            }
        }
        crate::stitching::seam_error_exr(w, h, &channels).map_err(fail)
    }
}
