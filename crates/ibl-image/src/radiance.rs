//! Radiance RGBE (`.hdr`) files, through the `image` crate, with dimension limits checked by
//! the decoder before it allocates.

use crate::attributes::{Attributes, from_radiance_line, to_radiance_lines};
use crate::buffer::{Image, MAX_SIDE};
use anyhow::{Context, Result, bail};
use glam::Vec4;
use std::io::{Read, Write};
use std::path::Path;

/// The longest text header read for attributes; Radiance headers are a few lines.
const MAX_HEADER: u64 = 64 * 1024;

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

/// Reads the attributes in a Radiance file's text header (the lines before the first empty
/// line); lines that are not ours are skipped.
pub(crate) fn read_attributes(path: &Path) -> Result<Attributes> {
    let mut head = Vec::new();
    std::fs::File::open(path)
        .context("cannot open the file")?
        .take(MAX_HEADER)
        .read_to_end(&mut head)
        .context("cannot read the header")?;
    let mut attrs = Attributes::new();
    for line in head.split(|&b| b == b'\n').skip(1) {
        if line.is_empty() {
            return Ok(attrs);
        }
        if let Some((name, value)) = std::str::from_utf8(line).ok().and_then(from_radiance_line) {
            attrs.set(&name, value)?;
        }
    }
    bail!("the Radiance header has no end within its first {MAX_HEADER} bytes")
}

/// Writes RGB as Radiance RGBE (alpha dropped; negative and non-finite values become 0, as
/// RGBE cannot hold them), with `attrs` as header variables after the magic line.
pub(crate) fn write(out: &mut impl Write, img: &Image, attrs: &Attributes) -> Result<()> {
    debug_assert!(img.width <= MAX_SIDE);
    let clean = |v: f32| if v.is_finite() && v > 0.0 { v } else { 0.0 };
    let data: Vec<image::Rgb<f32>> = img
        .pixels
        .iter()
        .map(|p| image::Rgb([clean(p.x), clean(p.y), clean(p.z)]))
        .collect();
    let mut encoded = Vec::new();
    image::codecs::hdr::HdrEncoder::new(&mut encoded)
        .encode(&data, img.width, img.height)
        .context("Radiance encoder failed")?;
    // The encoder writes the magic line first; our variables go right after it.
    let magic_end = encoded
        .iter()
        .position(|&b| b == b'\n')
        .context("Radiance encoder wrote no header")?
        + 1;
    out.write_all(&encoded[..magic_end])?;
    out.write_all(to_radiance_lines(attrs).as_bytes())?;
    out.write_all(&encoded[magic_end..])?;
    Ok(())
}
