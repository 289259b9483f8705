//! The film: per-pixel averages of radiance (RGB) and coverage (A).

use anyhow::Result;
use ibl_core::Vec4;
use ibl_image::Image;

/// A finished render: RGB is the mean over the pixel's camera samples (misses contribute
/// their background, 0 for occlusion modes), A the fraction of samples that hit geometry.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major RGBA, top row first.
    pub pixels: Vec<Vec4>,
}

impl Film {
    /// The pixel at column `x`, row `y`.
    pub fn at(&self, x: u32, y: u32) -> Vec4 {
        self.pixels[(y * self.width + x) as usize]
    }

    /// The film as an image for writing.
    pub fn to_image(&self) -> Result<Image> {
        let mut img = Image::new(self.width as usize, self.height as usize)?;
        img.pixels.copy_from_slice(&self.pixels);
        Ok(img)
    }
}
