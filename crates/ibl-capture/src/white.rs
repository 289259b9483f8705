//! White balance from a region that should be neutral (a grey card, a white wall in the
//! photo): each channel is scaled so that the region's mean becomes grey of the same
//! luminance, so exposure-related quantities (the mean luminance there) are unchanged.

use anyhow::{Result, bail};
use glam::Vec4;
use ibl_image::Image;

/// A rectangle of pixels, `x, y` its top-left corner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    /// Left column.
    pub x: usize,
    /// Top row.
    pub y: usize,
    /// Width.
    pub w: usize,
    /// Height.
    pub h: usize,
}

/// Scales the channels of `img` so that the mean of `region` is neutral; returns the gains
/// (R, G, B). Errors when the region is empty, outside the image, or not positive in a channel.
pub fn white_balance(img: &mut Image, region: Rect) -> Result<[f32; 3]> {
    let Rect { x, y, w, h } = region;
    if w == 0 || h == 0 || x + w > img.width || y + h > img.height {
        bail!(
            "white region {w}×{h} at ({x}, {y}) is empty or outside the {}×{} image",
            img.width,
            img.height
        );
    }
    let mut sum = [0.0f64; 3];
    for row in y..y + h {
        for p in &img.pixels[row * img.width + x..row * img.width + x + w] {
            for (s, v) in sum.iter_mut().zip([p.x, p.y, p.z]) {
                *s += v as f64;
            }
        }
    }
    let mean = sum.map(|s| s / (w * h) as f64);
    if mean.iter().any(|m| !(m.is_finite() && *m > 0.0)) {
        bail!("white region mean {mean:?} is not positive in every channel");
    }
    let lum = ibl_core::luminance(glam::Vec3::new(
        mean[0] as f32,
        mean[1] as f32,
        mean[2] as f32,
    ));
    let gains = mean.map(|m| (lum as f64 / m) as f32);
    let g = Vec4::new(gains[0], gains[1], gains[2], 1.0);
    for p in &mut img.pixels {
        *p *= g;
    }
    Ok(gains)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_region_becomes_neutral_at_its_own_luminance() {
        let mut img = Image::new(4, 3).unwrap();
        for p in &mut img.pixels {
            *p = Vec4::new(2.0, 1.0, 0.5, 1.0);
        }
        img.set(3, 2, Vec4::new(4.0, 1.0, 1.0, 1.0));
        let before = ibl_core::luminance(glam::Vec3::new(2.0, 1.0, 0.5));
        let g = white_balance(
            &mut img,
            Rect {
                x: 0,
                y: 0,
                w: 2,
                h: 2,
            },
        )
        .unwrap();
        let p = img.get(1, 1);
        assert!((p.x - before).abs() < 1e-6 && (p.y - before).abs() < 1e-6);
        assert!((p.z - before).abs() < 1e-6);
        assert!((img.get(3, 2).x - 4.0 * g[0]).abs() < 1e-6);
        let r = Rect {
            x: 3,
            y: 0,
            w: 2,
            h: 1,
        };
        assert!(white_balance(&mut img, r).is_err());
    }
}
