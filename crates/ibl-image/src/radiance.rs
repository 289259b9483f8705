//! Radiance RGBE (`.hdr`) files, through the `image` crate, with dimension limits checked by
//! the decoder before it allocates.

use crate::buffer::{Image, MAX_SIDE};
use anyhow::{Context, Result};
use glam::Vec4;
use std::io::Write;
use std::path::Path;

/// Reads a Radiance file as linear RGB (alpha 1).
pub(crate) fn read(path: &Path) -> Result<Image> {
    let img = crate::ldr::decode_with_limits(path, image::ImageFormat::Hdr)?;
    let rgb = img.into_rgb32f();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let pixels = rgb
        .pixels()
        .map(|p| Vec4::new(p.0[0], p.0[1], p.0[2], 1.0))
        .collect();
    Image::from_pixels(w, h, pixels)
}

/// Writes RGB as Radiance RGBE (alpha dropped; negative and non-finite values become 0, as
/// RGBE cannot hold them).
pub(crate) fn write(out: &mut impl Write, img: &Image) -> Result<()> {
    debug_assert!(img.width <= MAX_SIDE);
    let clean = |v: f32| if v.is_finite() && v > 0.0 { v } else { 0.0 };
    let data: Vec<image::Rgb<f32>> = img
        .pixels
        .iter()
        .map(|p| image::Rgb([clean(p.x), clean(p.y), clean(p.z)]))
        .collect();
    image::codecs::hdr::HdrEncoder::new(out)
        .encode(&data, img.width, img.height)
        .context("Radiance encoder failed")
}
