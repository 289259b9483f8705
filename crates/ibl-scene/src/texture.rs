//! Colour textures (glTF base colour, OBJ `map_Kd`), stored linear, looked up bilinearly.
//!
//! Texture coordinates follow glTF: (0, 0) is the top-left of the image, u to the right, v
//! down, repeating outside [0, 1). OBJ's bottom-left convention is converted at import.

use anyhow::{Context, Result};
use ibl_core::{Rgb, Vec2, Vec3};
use std::path::Path;

/// Index of a texture in [`crate::Scene::textures`].
pub type TextureId = u32;

/// A linear RGB texture with repeat wrapping.
#[derive(Clone, Debug)]
pub struct Texture {
    width: usize,
    height: usize,
    texels: Vec<Rgb>,
}

impl Texture {
    /// A texture from linear texels, row-major, top row first.
    pub fn new(width: usize, height: usize, texels: Vec<Rgb>) -> Result<Texture> {
        anyhow::ensure!(
            width > 0 && height > 0 && texels.len() == width * height,
            "texture of {width}x{height} with {} texels",
            texels.len()
        );
        let texels = texels
            .into_iter()
            .map(|c| {
                if c.is_finite() {
                    c.max(Vec3::ZERO)
                } else {
                    Vec3::ZERO
                }
            })
            .collect();
        Ok(Texture {
            width,
            height,
            texels,
        })
    }

    /// Loads an image file as a texture (8-bit files are decoded from sRGB to linear).
    pub fn load(path: &Path) -> Result<Texture> {
        let loaded = ibl_image::read(path)
            .with_context(|| format!("cannot load texture {}", path.display()))?;
        let img = loaded.image;
        Texture::new(
            img.width,
            img.height,
            img.pixels.iter().map(|p| p.truncate()).collect(),
        )
    }

    /// Decodes an encoded image held in memory (a glTF image in a buffer view or a data:
    /// URI): PNG or JPEG, decoded from sRGB to linear (16-bit too), or Radiance HDR, linear
    /// already. Dimensions are checked against ibl-image's limits before pixels are allocated.
    pub fn decode(bytes: &[u8]) -> Result<Texture> {
        use image::{DynamicImage, ImageReader, Limits};
        let mut reader = ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .context("cannot read the image bytes")?;
        if reader.format().is_none() {
            anyhow::bail!("the image bytes are not PNG, JPEG or HDR");
        }
        let mut limits = Limits::default();
        limits.max_image_width = Some(ibl_image::MAX_SIDE as u32);
        limits.max_image_height = Some(ibl_image::MAX_SIDE as u32);
        limits.max_alloc = Some(ibl_image::MAX_PIXELS as u64 * 16);
        reader.limits(limits);
        let img = reader.decode().context("cannot decode the image")?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        ibl_image::check_size(w, h)?;
        let texels: Vec<Rgb> = match img {
            DynamicImage::ImageRgb32F(_) | DynamicImage::ImageRgba32F(_) => {
                img.into_rgb32f().pixels().map(|p| Rgb::from(p.0)).collect()
            }
            DynamicImage::ImageLuma16(_)
            | DynamicImage::ImageLumaA16(_)
            | DynamicImage::ImageRgb16(_)
            | DynamicImage::ImageRgba16(_) => {
                let c = |v: u16| ibl_core::color::srgb_to_linear(v as f32 / 65535.0);
                img.into_rgb16()
                    .pixels()
                    .map(|p| Rgb::new(c(p.0[0]), c(p.0[1]), c(p.0[2])))
                    .collect()
            }
            _ => {
                let lut = ibl_core::color::srgb8_to_linear_table();
                img.into_rgb8()
                    .pixels()
                    .map(|p| p.0.map(|v| lut[v as usize]).into())
                    .collect()
            }
        };
        Texture::new(w, h, texels)
    }

    /// Width in texels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in texels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Bilinear lookup with repeat wrapping; texel centres sit at half-integer positions.
    pub fn sample(&self, uv: Vec2) -> Rgb {
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        if !(x.is_finite() && y.is_finite()) {
            return Rgb::ZERO;
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let wrap = |v: f32, n: usize| (v as i64).rem_euclid(n as i64) as usize;
        let (xa, xb) = (wrap(x0, self.width), wrap(x0 + 1.0, self.width));
        let (ya, yb) = (wrap(y0, self.height), wrap(y0 + 1.0, self.height));
        let t = |x: usize, y: usize| self.texels[y * self.width + x];
        let top = t(xa, ya) * (1.0 - fx) + t(xb, ya) * fx;
        let bottom = t(xa, yb) * (1.0 - fx) + t(xb, yb) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_hits_texel_centres_and_wraps() {
        let t = Texture::new(2, 1, vec![Rgb::ZERO, Rgb::ONE]).unwrap();
        assert_eq!(t.sample(Vec2::new(0.25, 0.5)), Rgb::ZERO);
        assert_eq!(t.sample(Vec2::new(0.75, 0.5)), Rgb::ONE);
        assert!((t.sample(Vec2::new(0.5, 0.5)) - Rgb::splat(0.5)).length() < 1e-6);
        // u = 0 sits between the last and the first texel (repeat).
        assert!((t.sample(Vec2::new(0.0, 0.5)) - Rgb::splat(0.5)).length() < 1e-6);
        assert_eq!(t.sample(Vec2::new(1.25, 7.5)), Rgb::ZERO);
    }
}
