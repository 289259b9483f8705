//! The in-memory image: linear RGBA `f32`, row-major, top row first.

use anyhow::{Result, bail};
use glam::Vec4;

/// The largest accepted width or height. Checked before allocating, so a corrupt or hostile
/// header cannot make us allocate terabytes.
pub const MAX_SIDE: usize = 65_536;
/// The largest accepted pixel count (2^28 pixels = 4 GiB of RGBA f32).
pub const MAX_PIXELS: usize = 1 << 28;

/// Checks that `width × height` is a sane image size (non-zero, at most [`MAX_SIDE`] per side
/// and [`MAX_PIXELS`] in all). Decoders call it on header dimensions before allocating.
pub fn check_size(width: usize, height: usize) -> Result<()> {
    if width == 0 || height == 0 {
        bail!("image size {width}×{height} is empty");
    }
    if width > MAX_SIDE || height > MAX_SIDE {
        bail!("image size {width}×{height} exceeds the limit of {MAX_SIDE} pixels per side");
    }
    if width * height > MAX_PIXELS {
        bail!("image size {width}×{height} exceeds the limit of {MAX_PIXELS} pixels");
    }
    Ok(())
}

/// A linear RGBA float image, row-major, top row first: pixel `(x, y)` is
/// `pixels[y * width + x]`, `x` to the right, `y` down.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` linear RGBA values.
    pub pixels: Vec<Vec4>,
}

impl Image {
    /// A black, fully transparent image. Errors on empty or absurd sizes (see [`check_size`]).
    pub fn new(width: usize, height: usize) -> Result<Image> {
        check_size(width, height)?;
        Ok(Image {
            width,
            height,
            pixels: vec![Vec4::ZERO; width * height],
        })
    }

    /// Wraps existing pixels; errors if the size is absurd or does not match.
    pub fn from_pixels(width: usize, height: usize, pixels: Vec<Vec4>) -> Result<Image> {
        check_size(width, height)?;
        if pixels.len() != width * height {
            bail!("{} pixels given for a {width}×{height} image", pixels.len());
        }
        Ok(Image {
            width,
            height,
            pixels,
        })
    }

    /// The pixel at column `x`, row `y` (row 0 is the top).
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Vec4 {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {}×{}",
            self.width,
            self.height
        );
        self.pixels[y * self.width + x]
    }

    /// Sets the pixel at column `x`, row `y`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the image.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, v: Vec4) {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {}×{}",
            self.width,
            self.height
        );
        self.pixels[y * self.width + x] = v;
    }

    /// The rectangle `[x0, x0 + w) × [y0, y0 + h)` as a new image; errors if it does not fit.
    pub fn crop(&self, x0: usize, y0: usize, w: usize, h: usize) -> Result<Image> {
        if x0 + w > self.width || y0 + h > self.height {
            bail!(
                "crop {w}×{h} at ({x0}, {y0}) does not fit in a {}×{} image",
                self.width,
                self.height
            );
        }
        let mut out = Image::new(w, h)?;
        for y in 0..h {
            let src = &self.pixels[(y0 + y) * self.width + x0..][..w];
            out.pixels[y * w..(y + 1) * w].copy_from_slice(src);
        }
        Ok(out)
    }

    /// Whether every alpha value is exactly 1.
    pub fn is_opaque(&self) -> bool {
        self.pixels.iter().all(|p| p.w == 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_checked_before_allocation() {
        assert!(Image::new(0, 5).is_err());
        assert!(Image::new(5, 0).is_err());
        assert!(Image::new(MAX_SIDE + 1, 1).is_err());
        assert!(Image::new(MAX_SIDE, MAX_SIDE).is_err()); // 2^32 pixels
        let mut img = Image::new(3, 2).unwrap();
        img.set(2, 1, Vec4::new(1.0, 2.0, 3.0, 4.0));
        assert_eq!(img.pixels[5], Vec4::new(1.0, 2.0, 3.0, 4.0));
        assert_eq!(img.get(2, 1), Vec4::new(1.0, 2.0, 3.0, 4.0));
        let c = img.crop(1, 1, 2, 1).unwrap();
        assert_eq!(c.get(1, 0), Vec4::new(1.0, 2.0, 3.0, 4.0));
        assert!(img.crop(2, 0, 2, 1).is_err());
    }
}
