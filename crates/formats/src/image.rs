//! The plain multi-channel float image every writer of this crate takes.
//!
//! Layout:
//!
//! ```text
//! data[(y * width + x) * channels.len() + c]   = sample of channel c at column x, row y
//! row 0 = the first row of every file written = v = 0 in glTF's texture-coordinate convention
//! ```
//!
//! Why this representation? Every stage (the bake, the stitcher, the SH fit) produces
//! interleaved texels, and interleaved `f32` is what they hold in memory; a named channel list
//! keeps the meaning with the numbers (`c0.R`, ..., `c8.B` for the SH map) so a reader can find
//! channels by name whatever order a file stores them in.

use crate::error::{Error, ErrorKind, Result};

/// A `width` x `height` image of `channels.len()` named `f32` channels, interleaved, row-major,
/// row 0 first: `data[(y * width + x) * channels.len() + c]` is channel `c` at column `x`, row
/// `y`, and row 0 is the first row of every file written (glTF's v = 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Columns (pixels per row), at least 1.
    pub width: usize,
    /// Rows, at least 1.
    pub height: usize,
    /// Channel names, distinct and non-empty, in the order of the interleaved samples.
    pub channels: Vec<String>,
    /// `width * height * channels.len()` samples in the layout above.
    pub data: Vec<f32>,
}

impl Image {
    /// An image of zeros with the given channel names.
    ///
    /// Fails when a size is zero, the sample count overflows, or the names are not distinct.
    pub fn zeros(width: usize, height: usize, channels: &[&str]) -> Result<Self> {
        let count = sample_count(width, height, channels.len())?;
        Self::from_data(width, height, channels, vec![0.0; count])
    }

    /// An image from interleaved samples; checks the result with [`Image::validate`].
    pub fn from_data(
        width: usize,
        height: usize,
        channels: &[&str],
        data: Vec<f32>,
    ) -> Result<Self> {
        let image = Self {
            width,
            height,
            channels: channels.iter().map(|c| (*c).to_owned()).collect(),
            data,
        };
        image.validate()?;
        Ok(image)
    }

    /// Checks the invariants: non-zero sizes, at least one channel, distinct non-empty names and
    /// `data.len() == width * height * channels.len()`.
    pub fn validate(&self) -> Result<()> {
        let count = sample_count(self.width, self.height, self.channels.len())?;
        if self.data.len() != count {
            return Err(Error::new(
                ErrorKind::InvalidInput,
                format!(
                    "image data has {} samples but {}x{} pixels with {} channels need {count}",
                    self.data.len(),
                    self.width,
                    self.height,
                    self.channels.len()
                ),
            ));
        }
        for (i, name) in self.channels.iter().enumerate() {
            if name.is_empty() {
                return Err(Error::new(
                    ErrorKind::InvalidInput,
                    format!("channel {i} has an empty name; give every channel a name"),
                ));
            }
            if self.channels[..i].contains(name) {
                return Err(Error::new(
                    ErrorKind::InvalidInput,
                    format!("channel name '{name}' appears twice; channel names must be distinct"),
                ));
            }
        }
        Ok(())
    }

    /// Number of channels.
    pub fn channel_count(&self) -> usize {
        self.channels.len()
    }

    /// Position of the channel called `name`, if there is one.
    pub fn channel_index(&self, name: &str) -> Option<usize> {
        self.channels.iter().position(|c| c == name)
    }

    /// The samples of pixel (`x`, `y`), one per channel, or `None` outside the image.
    pub fn pixel(&self, x: usize, y: usize) -> Option<&[f32]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let n = self.channels.len();
        let start = (y * self.width + x) * n;
        self.data.get(start..start + n)
    }

    /// Channel `channel` de-interleaved into its own row-major plane.
    pub fn plane(&self, channel: usize) -> Vec<f32> {
        let n = self.channels.len();
        self.data
            .iter()
            .skip(channel)
            .step_by(n.max(1))
            .copied()
            .collect()
    }
}

/// `width * height * channels`, rejecting zero sizes and overflow.
fn sample_count(width: usize, height: usize, channels: usize) -> Result<usize> {
    if width == 0 || height == 0 {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("image is {width}x{height}; both sizes must be at least 1"),
        ));
    }
    if channels == 0 {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            "image has no channels; name at least one",
        ));
    }
    width
        .checked_mul(height)
        .and_then(|p| p.checked_mul(channels))
        .ok_or_else(|| {
            Error::new(
                ErrorKind::InvalidInput,
                format!(
                    "{width}x{height} pixels with {channels} channels overflow the address space"
                ),
            )
        })
}
