//! The channels of the EXR blobs and layers the jobs write, and the encoders of the two that
//! are computed here (`frame`, `projected`).

use pipeline::JobError;

use super::fail;

/// How the EXR blobs that only later jobs read (`light`, `projected`, a stitch's pages) are
/// written: 32-bit float, uncompressed. The store compresses every blob with zstd already
/// (`cas`), which takes the empty texels as well as ZIP does; ZIP's deflate on top writes 7x
/// slower than none and keeps 93% of noisy float data (`crates/formats/QUALITY.md`). Deflate
/// was 5.6% of the 2CylinderEngine preview's CPU, its third cost after the bake and the
/// re-stitch; without it on these blobs that preview took 139.0 s instead of 142.0 (259.9
/// CPU s instead of 267.0), with the same output files. The layers a user gets (the bake's
/// and the package's) stay ZIP: they are files in the output folder.
pub(super) const BLOB: formats::ExrOptions =
    formats::ExrOptions::f32().with_compression(formats::ExrCompression::None);

/// The channels of a bake's `light` blob, in order: the dominant baked light's visible strength
/// and its direction (`bake::PageBake::light`).
pub const LIGHT_CHANNELS: [&str; 6] = [
    "strength.R",
    "strength.G",
    "strength.B",
    "direction.X",
    "direction.Y",
    "direction.Z",
];

/// The channels of a page's `samples` layer: samples taken per texel, the standard error of
/// its `E_N` luminance before the filter across texels, and that error relative to the
/// estimate (what adaptive sampling stops on).
pub const SAMPLES_CHANNELS: [&str; 3] = ["samples", "std_error", "relative_error"];

/// The channels of a `projected` blob, in order.
pub const PROJECTED_CHANNELS: [&str; 9] = [
    "ambient.R",
    "ambient.G",
    "ambient.B",
    "directional.R",
    "directional.G",
    "directional.B",
    "direction.X",
    "direction.Y",
    "direction.Z",
];

/// The channel names of the `sh` layer, in the contract's order.
pub fn sh_channels() -> Vec<String> {
    (0..9)
        .flat_map(|c| ["R", "G", "B"].map(|ch| format!("c{c}.{ch}")))
        .collect()
}

/// The channels of a page's `frame` layer: each texel's mean position (its sample points'
/// weighted mean, world space) and the normal the projection fits at (`lightmap::TexelFrame`).
pub const FRAME_CHANNELS: [&str; 6] = ["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z"];

/// A page's `frame` layer: [`FRAME_CHANNELS`] per texel as half floats (positions to 11
/// significant bits, enough to find a texel in the level; 0 where uncovered).
pub(super) fn frame_bytes(
    raster: &texel::PageRaster,
    frame: &lightmap::TexelFrame,
) -> Result<Vec<u8>, JobError> {
    let (w, h) = (raster.width, raster.height);
    let mut data = Vec::with_capacity(w as usize * h as usize * FRAME_CHANNELS.len());
    for y in 0..h {
        for x in 0..w {
            let t = (y * w + x) as usize;
            let Some(p) = raster.mean_position(x, y) else {
                data.extend([0.0; 6]);
                continue;
            };
            data.extend(p.to_array());
            data.extend(frame.normals[t].to_array());
        }
    }
    let img =
        formats::Image::from_data(w as usize, h as usize, &FRAME_CHANNELS, data).map_err(fail)?;
    formats::exr_to_bytes(&img, &formats::ExrOptions::f16()).map_err(fail)
}

/// A projected page as a `projected` blob.
pub(super) fn projected_bytes(
    p: &lightmap::Projected,
    w: usize,
    h: usize,
) -> Result<Vec<u8>, JobError> {
    let data: Vec<f32> = (0..w * h)
        .flat_map(|i| {
            let (a, d, l) = (p.ambient[i], p.directional[i], p.direction[i]);
            [a[0], a[1], a[2], d[0], d[1], d[2], l.x, l.y, l.z]
        })
        .collect();
    let img = formats::Image::from_data(w, h, &PROJECTED_CHANNELS, data).map_err(fail)?;
    formats::exr_to_bytes(&img, &BLOB).map_err(fail)
}
