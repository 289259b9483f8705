//! PNG and JPEG: 8- and 16-bit integer images, sRGB-encoded, decoded to linear on read and
//! encoded to 8-bit sRGB on write.

use crate::buffer::{Image, MAX_PIXELS, MAX_SIDE};
use crate::format::Format;
use crate::tonemap::Tonemap;
use anyhow::{Context, Result};
use glam::{Vec3, Vec4};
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

/// A PNG's or JPEG's size from its header, checked against our limits.
pub(crate) fn dimensions(path: &Path, fmt: Format) -> Result<(usize, usize)> {
    let mut reader = ImageReader::open(path).context("cannot open the file")?;
    reader.set_format(match fmt {
        Format::Png => ImageFormat::Png,
        _ => ImageFormat::Jpeg,
    });
    let (w, h) = reader.into_dimensions().map_err(anyhow::Error::new)?;
    crate::buffer::check_size(w as usize, h as usize)?;
    Ok((w as usize, h as usize))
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

/// Writes an 8-bit sRGB PNG of `img · 2^exposure` through `tonemap`: RGB (alpha dropped: a
/// preview), or with `alpha` RGBA with *straight* alpha, the PNG convention — the film's
/// premultiplied colour is divided by its alpha before the exposure and the curve (0 where
/// alpha is 0), so that a viewer's "over" gives back the premultiplied colour.
pub(crate) fn write_png(
    out: &mut impl Write,
    img: &Image,
    exposure: f32,
    tonemap: Tonemap,
    alpha: bool,
) -> Result<()> {
    let gain = exposure.exp2();
    let channels = if alpha { 4 } else { 3 };
    let mut data = Vec::with_capacity(img.pixels.len() * channels);
    for p in &img.pixels {
        let a = p.w.clamp(0.0, 1.0);
        let rgb = if !alpha {
            p.truncate()
        } else if a > 0.0 {
            p.truncate() / a
        } else {
            Vec3::ZERO
        };
        let display = tonemap.apply(rgb * gain);
        for c in display.to_array() {
            data.push(linear_to_srgb8(c));
        }
        if alpha {
            data.push((a * 255.0).round() as u8);
        }
    }
    let enc = image::codecs::png::PngEncoder::new(out);
    let color = if alpha {
        image::ExtendedColorType::Rgba8
    } else {
        image::ExtendedColorType::Rgb8
    };
    image::ImageEncoder::write_image(enc, &data, img.width as u32, img.height as u32, color)
        .context("PNG encoder failed")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decoded(bytes: &[u8]) -> image::DynamicImage {
        image::load_from_memory_with_format(bytes, ImageFormat::Png).unwrap()
    }

    #[test]
    fn png_alpha_is_straight_and_clamp_is_the_old_encoding() {
        // Premultiplied film pixels: colour c at coverage a is stored as c·a.
        let straight = [0.8f32, 0.3, 0.05];
        let pixels: Vec<Vec4> = [1.0f32, 0.5, 0.25, 0.0]
            .iter()
            .map(|&a| Vec4::new(straight[0] * a, straight[1] * a, straight[2] * a, a))
            .collect();
        let img = Image::from_pixels(4, 1, pixels.clone()).unwrap();
        let mut rgba = Vec::new();
        write_png(&mut rgba, &img, 0.0, Tonemap::Clamp, true).unwrap();
        let back = decoded(&rgba).into_rgba8();
        for (x, p) in back.pixels().enumerate() {
            let a = pixels[x].w;
            assert_eq!(p.0[3], (a * 255.0).round() as u8);
            for (c, s) in straight.iter().enumerate() {
                let want = if a > 0.0 { linear_to_srgb8(*s) } else { 0 };
                assert_eq!(p.0[c], want, "pixel {x} channel {c}");
            }
        }
        // Without alpha and with the default curve: exactly the bytes of c·2^e per channel.
        let mut rgb = Vec::new();
        write_png(&mut rgb, &img, 1.5, Tonemap::Clamp, false).unwrap();
        let back = decoded(&rgb).into_rgb8();
        for (x, p) in back.pixels().enumerate() {
            for (c, v) in pixels[x].truncate().to_array().iter().enumerate() {
                assert_eq!(p.0[c], linear_to_srgb8(v * 1.5f32.exp2()));
            }
        }
        // A tone curve changes the bytes as the curve says.
        let mut aces = Vec::new();
        write_png(&mut aces, &img, 0.0, Tonemap::Aces, false).unwrap();
        let p = decoded(&aces).into_rgb8().pixels().next().unwrap().0;
        assert_eq!(p[0], linear_to_srgb8(crate::tonemap::aces(0.8)));
    }
}
