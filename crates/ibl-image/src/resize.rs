//! Resampling an image to another size by area averaging: each output pixel is the mean of the
//! input over its footprint (the box of the input that maps onto it), fractional input pixels
//! weighted by the part of them inside. Separable (rows, then columns), accumulated in f64.
//!
//! Why this filter: it keeps the mean of any region (radiance is conserved, a plate's
//! exposure does not shift), it is an exact box filter for integer reduction factors, it never
//! rings or goes negative on HDR data (Lanczos does around a sun), and it reproduces linear
//! gradients exactly. Enlarging with it is close to nearest-neighbour with blended seams, which
//! is acceptable for a background plate that is normally reduced.

use crate::buffer::{Image, check_size};
use anyhow::Result;
use glam::{DVec4, Vec4};

/// Per output index, the input indices and weights (summing to 1) of its footprint.
fn footprints(from: usize, to: usize) -> Vec<Vec<(usize, f64)>> {
    let scale = from as f64 / to as f64;
    (0..to)
        .map(|o| {
            let (lo, hi) = (o as f64 * scale, (o + 1) as f64 * scale);
            let first = lo.floor() as usize;
            let last = (hi.ceil() as usize).min(from);
            (first..last)
                .map(|i| {
                    let overlap = (hi.min(i as f64 + 1.0) - lo.max(i as f64)).max(0.0);
                    (i, overlap / scale)
                })
                .filter(|&(_, w)| w > 0.0)
                .collect()
        })
        .collect()
}

/// `img` resampled to `width × height` by area averaging (RGBA alike; the alpha of a plate is
/// normally 1 everywhere). The same size returns a copy.
pub fn resize_area(img: &Image, width: usize, height: usize) -> Result<Image> {
    check_size(width, height)?;
    if (width, height) == (img.width, img.height) {
        return Ok(img.clone());
    }
    let fx = footprints(img.width, width);
    let fy = footprints(img.height, height);
    // Rows first: img.height rows of `width` values.
    let mut rows = vec![DVec4::ZERO; width * img.height];
    for y in 0..img.height {
        let src = &img.pixels[y * img.width..(y + 1) * img.width];
        for (x, taps) in fx.iter().enumerate() {
            rows[y * width + x] = taps.iter().map(|&(i, w)| src[i].as_dvec4() * w).sum();
        }
    }
    let mut pixels = Vec::with_capacity(width * height);
    for taps in &fy {
        for x in 0..width {
            let v: DVec4 = taps.iter().map(|&(i, w)| rows[i * width + x] * w).sum();
            pixels.push(Vec4::new(v.x as f32, v.y as f32, v.z as f32, v.w as f32));
        }
    }
    Image::from_pixels(width, height, pixels)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: usize, h: usize, f: impl Fn(usize, usize) -> Vec4) -> Image {
        let pixels = (0..w * h).map(|k| f(k % w, k / w)).collect();
        Image::from_pixels(w, h, pixels).unwrap()
    }

    #[test]
    fn integer_factors_are_box_means_exactly() {
        // Dyadic values: the 2×3 box means are exact in f32, so equality is exact.
        let src = image(12, 9, |x, y| {
            let v = ((x * 7 + y * 13) % 16) as f32 / 8.0;
            Vec4::new(v, 2.0 * v, -v, 1.0)
        });
        let out = resize_area(&src, 6, 3).unwrap();
        for oy in 0..3 {
            for ox in 0..6 {
                let mut sum = Vec4::ZERO;
                for y in 3 * oy..3 * oy + 3 {
                    for x in 2 * ox..2 * ox + 2 {
                        sum += src.pixels[y * 12 + x];
                    }
                }
                assert_eq!(out.pixels[oy * 6 + ox] * 6.0, sum, "pixel {ox},{oy}");
            }
        }
    }

    #[test]
    fn integrals_are_kept_for_any_factor() {
        // A row image: the sum of the first k output pixels times the footprint width is the
        // integral of the piecewise-constant input over [0, k·scale), for every k.
        let w = 41usize;
        let v = |i: usize| ((i * 37) % 11) as f64 - 3.0;
        let src = image(w, 1, |x, _| Vec4::splat(v(x) as f32));
        for nw in [17usize, 40, 64, 5] {
            let out = resize_area(&src, nw, 1).unwrap();
            let scale = w as f64 / nw as f64;
            let mut sum = 0.0;
            for k in 1..=nw {
                sum += out.pixels[k - 1].x as f64 * scale;
                let end = k as f64 * scale;
                let whole = (end.floor() as usize).min(w);
                let mut want: f64 = (0..whole).map(v).sum();
                if whole < w {
                    want += (end - whole as f64) * v(whole);
                }
                assert!(
                    (sum - want).abs() < 1e-4,
                    "{nw}: first {k}: {sum} vs {want}"
                );
            }
        }
        // Weights sum to 1: a constant image stays that constant at any size.
        let flat = image(13, 7, |_, _| Vec4::new(0.75, 0.5, 0.25, 1.0));
        for (nw, nh) in [(5, 3), (20, 9), (13, 1)] {
            let out = resize_area(&flat, nw, nh).unwrap();
            assert!(
                out.pixels
                    .iter()
                    .all(|p| (*p - flat.pixels[0]).abs().max_element() < 1e-6)
            );
        }
        assert_eq!(resize_area(&src, w, 1).unwrap(), src);
        assert!(resize_area(&src, 0, 1).is_err());
    }
}
