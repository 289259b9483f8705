//! Portable float maps (`PF` = RGB, `Pf` = grey): a text header `PF\nW H\nSCALE\n`, then raw
//! f32 samples, rows from the *bottom* up; a negative scale means little-endian.

use crate::buffer::{Image, check_size};
use anyhow::{Context, Result, bail};
use glam::Vec4;
use std::io::Write;
use std::path::Path;

/// Parses the header; returns (channels, width, height, little_endian, data offset).
fn parse_header(bytes: &[u8]) -> Result<(usize, usize, usize, bool, usize)> {
    // Three whitespace-separated tokens after the magic, then exactly one whitespace byte.
    let mut pos = 0;
    let token = |pos: &mut usize| -> Result<String> {
        while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
            *pos += 1;
        }
        let start = *pos;
        while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() && *pos - start < 64 {
            *pos += 1;
        }
        if start == *pos || *pos >= bytes.len() {
            bail!("truncated PFM header");
        }
        Ok(String::from_utf8_lossy(&bytes[start..*pos]).into_owned())
    };
    let magic = token(&mut pos)?;
    let channels = match magic.as_str() {
        "PF" => 3,
        "Pf" => 1,
        _ => bail!("not a PFM file (magic {magic:?}, expected PF or Pf)"),
    };
    let w: usize = token(&mut pos)?.parse().context("bad PFM width")?;
    let h: usize = token(&mut pos)?.parse().context("bad PFM height")?;
    let scale: f32 = token(&mut pos)?.parse().context("bad PFM scale")?;
    if !scale.is_finite() || scale == 0.0 {
        bail!("bad PFM scale {scale}");
    }
    pos += 1; // the single whitespace byte ending the header
    check_size(w, h)?;
    Ok((channels, w, h, scale < 0.0, pos))
}

/// Reads a PFM file.
pub(crate) fn read(path: &Path) -> Result<Image> {
    let bytes = std::fs::read(path).context("cannot read the file")?;
    let (channels, w, h, little, offset) = parse_header(&bytes)?;
    let need = w * h * channels * 4;
    let data = &bytes[offset.min(bytes.len())..];
    if data.len() < need {
        bail!(
            "truncated PFM data: {w}×{h}×{channels} floats need {need} bytes, the file has {}",
            data.len()
        );
    }
    let mut img = Image::new(w, h)?;
    let f = |i: usize| {
        let b: [u8; 4] = data[i * 4..i * 4 + 4].try_into().expect("4 bytes");
        if little {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        }
    };
    for row in 0..h {
        // File row 0 is the bottom of the picture.
        let y = h - 1 - row;
        for x in 0..w {
            let i = (row * w + x) * channels;
            let v = if channels == 3 {
                Vec4::new(f(i), f(i + 1), f(i + 2), 1.0)
            } else {
                let g = f(i);
                Vec4::new(g, g, g, 1.0)
            };
            img.pixels[y * w + x] = v;
        }
    }
    Ok(img)
}

/// Writes a 3-channel little-endian PFM (alpha is dropped).
pub(crate) fn write(out: &mut impl Write, img: &Image) -> Result<()> {
    write!(out, "PF\n{} {}\n-1.0\n", img.width, img.height)?;
    let mut row = Vec::with_capacity(img.width * 12);
    for y in (0..img.height).rev() {
        row.clear();
        for p in &img.pixels[y * img.width..(y + 1) * img.width] {
            for c in [p.x, p.y, p.z] {
                row.extend_from_slice(&c.to_le_bytes());
            }
        }
        out.write_all(&row)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_dimensions_are_checked_before_allocation() {
        let e = parse_header(b"PF\n100000 100000\n-1\n").unwrap_err();
        assert!(e.to_string().contains("exceeds"), "{e}");
        assert!(parse_header(b"PF\n4 4").is_err());
        assert!(parse_header(b"P6\n4 4\n255\n").is_err());
        let (c, w, h, le, off) = parse_header(b"Pf\n3 2\n1.0\nxxxx").unwrap();
        assert_eq!((c, w, h, le, off), (1, 3, 2, false, 11));
    }
}
