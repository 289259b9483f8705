//! Raw integer code values of 8/16-bit photographs (PNG, JPEG, TIFF), *not* sRGB-decoded:
//! what a camera-response recovery needs, since the response is the unknown that maps codes to
//! light. [`crate::read`] is the call for pictures whose encoding is known (sRGB).

use crate::buffer::check_size;
use crate::ldr::decode_with_limits;
use anyhow::{Context, Result, bail};
use image::{DynamicImage, ImageFormat};
use std::io::Read;
use std::path::Path;

/// The code values of one photograph: RGB, row-major, top row first, 3 values per pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Codes {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// The values, interleaved R, G, B.
    pub data: CodeData,
}

/// Code values at the file's own depth (8-bit files are not widened, to halve the memory of a
/// bracket of large JPEGs).
#[derive(Clone, Debug, PartialEq)]
pub enum CodeData {
    /// 8 bits per channel (0..=255).
    U8(Vec<u8>),
    /// 16 bits per channel (0..=65535).
    U16(Vec<u16>),
}

impl Codes {
    /// The largest code value of the file's depth: 255 or 65535.
    pub fn max_code(&self) -> u16 {
        match self.data {
            CodeData::U8(_) => 255,
            CodeData::U16(_) => 65535,
        }
    }

    /// Copies row `y`'s values (3 per pixel) into `out` as 16-bit numbers at the file's own
    /// scale (8-bit values stay 0..=255).
    ///
    /// # Panics
    /// If `y` is outside the image or `out` is not `3 * width` long.
    pub fn row_into(&self, y: usize, out: &mut [u16]) {
        let n = 3 * self.width;
        assert!(
            y < self.height && out.len() == n,
            "row {y} / buffer {}",
            out.len()
        );
        match &self.data {
            CodeData::U8(d) => {
                for (o, &v) in out.iter_mut().zip(&d[y * n..(y + 1) * n]) {
                    *o = v as u16;
                }
            }
            CodeData::U16(d) => out.copy_from_slice(&d[y * n..(y + 1) * n]),
        }
    }
}

/// Reads the raw RGB code values of a PNG, JPEG or TIFF file (8 or 16 bits; grey is
/// replicated to RGB, alpha dropped), chosen by the file's magic bytes. Errors name the file.
pub fn read_codes(path: &Path) -> Result<Codes> {
    read_codes_inner(path)
        .with_context(|| format!("cannot read image codes from {}", path.display()))
}

fn read_codes_inner(path: &Path) -> Result<Codes> {
    let mut head = [0u8; 8];
    let n = std::fs::File::open(path)
        .context("cannot open the file")?
        .read(&mut head)
        .context("cannot read the file")?;
    let head = &head[..n];
    let format = if head.starts_with(b"\x89PNG") {
        ImageFormat::Png
    } else if head.starts_with(&[0xff, 0xd8, 0xff]) {
        ImageFormat::Jpeg
    } else if head.starts_with(b"II*\0") || head.starts_with(b"MM\0*") {
        ImageFormat::Tiff
    } else {
        bail!("not a PNG, JPEG or TIFF file (unrecognised signature)");
    };
    if format == ImageFormat::Jpeg {
        check_jpeg_complete(&std::fs::read(path).context("cannot read the file")?)?;
    }
    let img = decode_with_limits(path, format)?;
    let (width, height) = (img.width() as usize, img.height() as usize);
    check_size(width, height)?;
    let data = match img {
        DynamicImage::ImageRgb8(b) => CodeData::U8(b.into_raw()),
        DynamicImage::ImageLuma8(_)
        | DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageRgba8(_) => CodeData::U8(img.into_rgb8().into_raw()),
        DynamicImage::ImageRgb16(b) => CodeData::U16(b.into_raw()),
        DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA16(_)
        | DynamicImage::ImageRgba16(_) => CodeData::U16(img.into_rgb16().into_raw()),
        other => bail!(
            "{:?} pixels are not 8- or 16-bit integer codes",
            other.color()
        ),
    };
    Ok(Codes {
        width,
        height,
        data,
    })
}

/// Walks a JPEG's marker structure from SOI to EOI and fails if the stream ends first. The
/// decoder does not: it fills the missing part of a truncated file with grey and succeeds,
/// and a merge would then take that grey for a measurement.
fn check_jpeg_complete(b: &[u8]) -> Result<()> {
    let truncated =
        || anyhow::anyhow!("the JPEG stream is truncated (it ends before its end-of-image marker)");
    let mut i = 2; // after SOI
    loop {
        // Skip fill bytes before a marker.
        while b.get(i) == Some(&0xff) && b.get(i + 1) == Some(&0xff) {
            i += 1;
        }
        if b.get(i) != Some(&0xff) {
            bail!("corrupt JPEG: no marker at byte {i}");
        }
        let marker = *b.get(i + 1).ok_or_else(truncated)?;
        i += 2;
        match marker {
            0xd9 => return Ok(()),
            0x01 | 0xd0..=0xd7 => continue,
            _ => {}
        }
        let len = u16::from_be_bytes([
            *b.get(i).ok_or_else(truncated)?,
            *b.get(i + 1).ok_or_else(truncated)?,
        ]) as usize;
        if len < 2 {
            bail!("corrupt JPEG: segment length {len} at byte {i}");
        }
        i += len;
        if i > b.len() {
            return Err(truncated());
        }
        if marker == 0xda {
            // Entropy-coded data: runs until a marker other than a stuffed 0xFF00 or a restart.
            loop {
                let k = b[i..]
                    .iter()
                    .position(|&v| v == 0xff)
                    .ok_or_else(truncated)?;
                i += k;
                match *b.get(i + 1).ok_or_else(truncated)? {
                    0x00 | 0xd0..=0xd7 | 0xff => i += if b[i + 1] == 0xff { 1 } else { 2 },
                    _ => break,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{ImageBuffer, Rgb};

    #[test]
    fn png_and_tiff_codes_are_returned_undecoded_at_their_depth() {
        let dir = tempfile::tempdir().unwrap();
        let img8: ImageBuffer<Rgb<u8>, Vec<u8>> =
            ImageBuffer::from_fn(5, 3, |x, y| Rgb([x as u8 * 50, y as u8 * 100, 7]));
        let p8 = dir.path().join("a.png");
        img8.save(&p8).unwrap();
        let c = read_codes(&p8).unwrap();
        assert_eq!((c.width, c.height, c.max_code()), (5, 3, 255));
        assert_eq!(c.data, CodeData::U8(img8.clone().into_raw()));
        let mut row = vec![0u16; 15];
        c.row_into(2, &mut row);
        assert_eq!(&row[..6], &[0, 200, 7, 50, 200, 7]);

        let img16: ImageBuffer<Rgb<u16>, Vec<u16>> =
            ImageBuffer::from_fn(4, 2, |x, y| Rgb([x as u16 * 20000, y as u16 * 65535, 1]));
        for name in ["b.png", "b.tif"] {
            let p = dir.path().join(name);
            img16.save(&p).unwrap();
            let c = read_codes(&p).unwrap();
            assert_eq!(c.max_code(), 65535, "{name}");
            assert_eq!(c.data, CodeData::U16(img16.clone().into_raw()), "{name}");
        }
    }

    #[test]
    fn a_truncated_jpeg_is_refused_and_a_whole_one_read() {
        let dir = tempfile::tempdir().unwrap();
        let img: ImageBuffer<Rgb<u8>, Vec<u8>> =
            ImageBuffer::from_fn(64, 48, |x, y| Rgb([(x * 4) as u8, (y * 5) as u8, 90]));
        let p = dir.path().join("a.jpg");
        img.save(&p).unwrap();
        let c = read_codes(&p).unwrap();
        assert_eq!((c.width, c.height, c.max_code()), (64, 48, 255));
        let bytes = std::fs::read(&p).unwrap();
        for cut in [bytes.len() - 2, bytes.len() / 2, 300] {
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let e = format!("{:#}", read_codes(&p).unwrap_err());
            assert!(e.contains("a.jpg") && e.contains("truncated"), "{cut}: {e}");
        }
    }

    #[test]
    fn a_file_that_is_no_photo_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.jpg");
        std::fs::write(&p, [0xff, 0xd8, 0xff, 0xe0, 0, 16, b'J']).unwrap();
        let e = format!("{:#}", read_codes(&p).unwrap_err());
        assert!(e.contains("x.jpg"), "{e}");
        std::fs::write(&p, b"hello").unwrap();
        let e = format!("{:#}", read_codes(&p).unwrap_err());
        assert!(e.contains("unrecognised signature"), "{e}");
    }
}
