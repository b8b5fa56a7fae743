//! The layers of a lightmap page in the output contract: one name (the manifest's key, the
//! package job's output), one file in the page's folder, one container.
//!
//! | layer | file | what |
//! |---|---|---|
//! | `sh` | `sh.exr` | L2 SH of incoming radiance, 27 float channels |
//! | `coverage` | `coverage.exr` | Y = 1 for valid texels |
//! | `irradiance` | `irradiance.exr` | `E_N` at the normal, R G B A (A = coverage) |
//! | `samples` | `samples.exr` | per texel: `samples` taken, `std_error` of `E_N`'s luminance before the filter across texels, `relative_error` (that over the estimate) |
//! | `seam_texels` | `seam_texels.json` | the texels stitching reads (`kiln.seam-texels/1`) |
//! | `seam_error` | `seam_error.exr` | per texel, the seam error of `ambient` and `directional` before and after stitching, compressed and re-stitched (`<layer>.<stage>`, half float; levels with seams) |
//! | `ambient`, `directional` | `ambient.exr`, `directional.exr` | the pair, R G B A |
//! | `direction` | `direction.exr` | unit directions, X Y Z |
//! | `preview` | `preview.png` | the runtime model at the normal, tone-mapped |
//! | `frame` | `frame.exr` | each texel's mean position `P.X P.Y P.Z` and normal `N.X N.Y N.Z`, half float |
//! | `ambient_bc6h`, `directional_bc6h` | `*.dds` | BC6H_UF16 blocks, re-stitched |
//! | `direction_bc` | `direction_bc.dds` | BC7 blocks |
//! | `*_ktx2` | `ambient_bc6h.ktx2`, ... | the same blocks in KTX2 |
//! | `*_bc6h_exr` | `ambient_bc6h.exr`, ... | what the GPU samples, decoded, half float |

use std::fmt;

/// One layer of a page (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Layer {
    /// `sh.exr`.
    Sh,
    /// `coverage.exr`.
    Coverage,
    /// `irradiance.exr`.
    Irradiance,
    /// `samples.exr`.
    Samples,
    /// `seam_texels.json`.
    SeamTexels,
    /// `seam_error.exr`.
    SeamError,
    /// `ambient.exr`.
    Ambient,
    /// `directional.exr`.
    Directional,
    /// `direction.exr`.
    Direction,
    /// `preview.png`.
    Preview,
    /// `frame.exr`.
    Frame,
    /// `ambient_bc6h.dds`.
    AmbientBc6h,
    /// `directional_bc6h.dds`.
    DirectionalBc6h,
    /// `direction_bc.dds`.
    DirectionBc,
    /// `ambient_bc6h.ktx2`.
    AmbientBc6hKtx2,
    /// `directional_bc6h.ktx2`.
    DirectionalBc6hKtx2,
    /// `direction_bc.ktx2`.
    DirectionBcKtx2,
    /// `ambient_bc6h.exr`.
    AmbientBc6hExr,
    /// `directional_bc6h.exr`.
    DirectionalBc6hExr,
}

/// The container of a layer's file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Container {
    /// OpenEXR.
    Exr,
    /// PNG.
    Png,
    /// JSON.
    Json,
    /// DirectDraw Surface.
    Dds,
    /// Khronos KTX2.
    Ktx2,
}

impl Layer {
    /// Every layer, in the order of the module doc.
    pub const ALL: [Layer; 19] = [
        Layer::Sh,
        Layer::Coverage,
        Layer::Irradiance,
        Layer::Samples,
        Layer::SeamTexels,
        Layer::SeamError,
        Layer::Ambient,
        Layer::Directional,
        Layer::Direction,
        Layer::Preview,
        Layer::Frame,
        Layer::AmbientBc6h,
        Layer::DirectionalBc6h,
        Layer::DirectionBc,
        Layer::AmbientBc6hKtx2,
        Layer::DirectionalBc6hKtx2,
        Layer::DirectionBcKtx2,
        Layer::AmbientBc6hExr,
        Layer::DirectionalBc6hExr,
    ];

    /// The manifest's name of the layer (public interface: never change one).
    pub const fn name(self) -> &'static str {
        match self {
            Layer::Sh => "sh",
            Layer::Coverage => "coverage",
            Layer::Irradiance => "irradiance",
            Layer::Samples => "samples",
            Layer::SeamTexels => "seam_texels",
            Layer::SeamError => "seam_error",
            Layer::Ambient => "ambient",
            Layer::Directional => "directional",
            Layer::Direction => "direction",
            Layer::Preview => "preview",
            Layer::Frame => "frame",
            Layer::AmbientBc6h => "ambient_bc6h",
            Layer::DirectionalBc6h => "directional_bc6h",
            Layer::DirectionBc => "direction_bc",
            Layer::AmbientBc6hKtx2 => "ambient_bc6h_ktx2",
            Layer::DirectionalBc6hKtx2 => "directional_bc6h_ktx2",
            Layer::DirectionBcKtx2 => "direction_bc_ktx2",
            Layer::AmbientBc6hExr => "ambient_bc6h_exr",
            Layer::DirectionalBc6hExr => "directional_bc6h_exr",
        }
    }

    /// The layer of manifest name `name`.
    pub fn from_name(name: &str) -> Option<Layer> {
        Layer::ALL.into_iter().find(|l| l.name() == name)
    }

    /// The layer's file name inside its page folder.
    pub const fn file(self) -> &'static str {
        match self {
            Layer::Sh => "sh.exr",
            Layer::Coverage => "coverage.exr",
            Layer::Irradiance => "irradiance.exr",
            Layer::Samples => "samples.exr",
            Layer::SeamTexels => "seam_texels.json",
            Layer::SeamError => "seam_error.exr",
            Layer::Ambient => "ambient.exr",
            Layer::Directional => "directional.exr",
            Layer::Direction => "direction.exr",
            Layer::Preview => "preview.png",
            Layer::Frame => "frame.exr",
            Layer::AmbientBc6h => "ambient_bc6h.dds",
            Layer::DirectionalBc6h => "directional_bc6h.dds",
            Layer::DirectionBc => "direction_bc.dds",
            Layer::AmbientBc6hKtx2 => "ambient_bc6h.ktx2",
            Layer::DirectionalBc6hKtx2 => "directional_bc6h.ktx2",
            Layer::DirectionBcKtx2 => "direction_bc.ktx2",
            Layer::AmbientBc6hExr => "ambient_bc6h.exr",
            Layer::DirectionalBc6hExr => "directional_bc6h.exr",
        }
    }

    /// The container of the layer's file.
    pub const fn container(self) -> Container {
        match self {
            Layer::SeamTexels => Container::Json,
            Layer::Preview => Container::Png,
            Layer::AmbientBc6h | Layer::DirectionalBc6h | Layer::DirectionBc => Container::Dds,
            Layer::AmbientBc6hKtx2 | Layer::DirectionalBc6hKtx2 | Layer::DirectionBcKtx2 => {
                Container::Ktx2
            }
            _ => Container::Exr,
        }
    }

    /// For a DDS layer of compressed blocks, the KTX2 layer with the same blocks.
    pub const fn ktx2_twin(self) -> Option<Layer> {
        match self {
            Layer::AmbientBc6h => Some(Layer::AmbientBc6hKtx2),
            Layer::DirectionalBc6h => Some(Layer::DirectionalBc6hKtx2),
            Layer::DirectionBc => Some(Layer::DirectionBcKtx2),
            _ => None,
        }
    }

    /// For a BC6H layer, the layer of its blocks decoded as the GPU samples them.
    pub const fn decoded(self) -> Option<Layer> {
        match self {
            Layer::AmbientBc6h => Some(Layer::AmbientBc6hExr),
            Layer::DirectionalBc6h => Some(Layer::DirectionalBc6hExr),
            _ => None,
        }
    }
}

impl fmt::Display for Layer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Names and files are distinct, names round-trip, and each file's extension is its
    /// container's.
    #[test]
    fn names_files_and_containers_agree() {
        let mut names: Vec<_> = Layer::ALL.iter().map(|l| l.name()).collect();
        let mut files: Vec<_> = Layer::ALL.iter().map(|l| l.file()).collect();
        names.sort_unstable();
        names.dedup();
        files.sort_unstable();
        files.dedup();
        assert_eq!(names.len(), Layer::ALL.len());
        assert_eq!(files.len(), Layer::ALL.len());
        for l in Layer::ALL {
            assert_eq!(Layer::from_name(l.name()), Some(l));
            let ext = match l.container() {
                Container::Exr => ".exr",
                Container::Png => ".png",
                Container::Json => ".json",
                Container::Dds => ".dds",
                Container::Ktx2 => ".ktx2",
            };
            assert!(l.file().ends_with(ext), "{l}");
            if let Some(t) = l.ktx2_twin() {
                assert_eq!(t.container(), Container::Ktx2);
                assert_eq!(t.name(), format!("{}_ktx2", l.name()));
            }
            if let Some(d) = l.decoded() {
                assert_eq!(d.name(), format!("{}_exr", l.name()));
            }
        }
        assert_eq!(Layer::from_name("bogus"), None);
    }
}
