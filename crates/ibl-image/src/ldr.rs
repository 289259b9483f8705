//! PNG and JPEG: 8- and 16-bit integer images, sRGB-encoded, decoded to linear on read and
//! encoded to 8-bit sRGB on write.

use crate::buffer::{Image, MAX_PIXELS, MAX_SIDE};
use crate::format::Format;
use anyhow::{Context, Result};
use glam::Vec4;
use ibl_core::color::{linear_to_srgb8, srgb_to_linear, srgb8_to_linear_table};
use image::{DynamicImage, ImageFormat, ImageReader, Limits};
use rayon::prelude::*;
use std::io::Write;
use std::path::Path;

/// Decodes a file with the `image` crate, refusing dimensions beyond our limits before the
/// decoder allocates pixel memory.
pub(crate) fn decode_with_limits(path: &Path, format: ImageFormat) -> Result<DynamicImage> {
    let mut reader = ImageReader::open(path).context("cannot open the file")?;
    reader.set_format(format);
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_SIDE as u32);
    limits.max_image_height = Some(MAX_SIDE as u32);
    // 16 bytes per pixel covers the widest decoded type (RGBA f32), plus conversion copies.
    limits.max_alloc = Some(MAX_PIXELS as u64 * 16);
    reader.limits(limits);
    reader.decode().map_err(anyhow::Error::new)
}

/// Reads a PNG or JPEG file. 8- and 16-bit colour channels are decoded from sRGB to linear;
/// alpha is linear already (1 when absent); float PNGs do not exist.
pub(crate) fn read(path: &Path, fmt: Format) -> Result<Image> {
    let format = match fmt {
        Format::Png => ImageFormat::Png,
        _ => ImageFormat::Jpeg,
    };
    let img = decode_with_limits(path, format)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let is16 = matches!(
        img,
        DynamicImage::ImageLuma16(_)
            | DynamicImage::ImageLumaA16(_)
            | DynamicImage::ImageRgb16(_)
            | DynamicImage::ImageRgba16(_)
    );
    let pixels: Vec<Vec4> = if is16 {
        let rgba = img.into_rgba16();
        rgba.pixels()
            .map(|p| {
                let c = |v: u16| srgb_to_linear(v as f32 / 65535.0);
                Vec4::new(c(p.0[0]), c(p.0[1]), c(p.0[2]), p.0[3] as f32 / 65535.0)
            })
            .collect()
    } else {
        match img {
            // A photo: decoded straight from the decoder's RGB buffer (no RGBA copy).
            DynamicImage::ImageRgb8(b) => decode8(b.as_raw(), 3),
            DynamicImage::ImageRgba8(b) => decode8(b.as_raw(), 4),
            other => decode8(other.into_rgba8().as_raw(), 4),
        }
    };
    Image::from_pixels(w, h, pixels)
}

/// Linear RGBA of interleaved 8-bit sRGB samples, `n` (3 or 4, alpha last) per pixel, in
/// parallel (a 4096² photo is 16 M pixels).
fn decode8(raw: &[u8], n: usize) -> Vec<Vec4> {
    let table = srgb8_to_linear_table();
    raw.par_chunks_exact(n)
        .map(|p| {
            let a = if n == 4 { p[3] as f32 / 255.0 } else { 1.0 };
            Vec4::new(
                table[p[0] as usize],
                table[p[1] as usize],
                table[p[2] as usize],
                a,
            )
        })
        .collect()
}

/// Writes an 8-bit sRGB RGB PNG of `img · 2^exposure` (alpha dropped: PNG output is a preview).
pub(crate) fn write_png(out: &mut impl Write, img: &Image, exposure: f32) -> Result<()> {
    let gain = exposure.exp2();
    let mut data = Vec::with_capacity(img.pixels.len() * 3);
    for p in &img.pixels {
        for c in [p.x, p.y, p.z] {
            data.push(linear_to_srgb8(c * gain));
        }
    }
    let enc = image::codecs::png::PngEncoder::new(out);
    image::ImageEncoder::write_image(
        enc,
        &data,
        img.width as u32,
        img.height as u32,
        image::ExtendedColorType::Rgb8,
    )
    .context("PNG encoder failed")
}
