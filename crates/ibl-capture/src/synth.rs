//! Synthetic brackets: a known HDR image photographed through a known, non-linear camera
//! (8-bit codes), encoded as JPEG with the exposure written into an EXIF APP1 segment. Tests,
//! the `capture` benchmark and the docs' pictures use it to check merges against the truth.
//!
//! The EXIF writer is ours (a minimal TIFF structure: IFD0 with the Exif IFD pointer, then
//! ExposureTime, FNumber and PhotographicSensitivity), about forty lines; its output is read
//! back by `kamadak-exif` in the tests.

use anyhow::{Result, bail};
use ibl_image::Image;
use rayon::prelude::*;

/// A camera response of the Naka–Rushton ("filmic") form: y = (1 + k) s / (s + k) with
/// s = x^γ, clipped to [0, 1], code = 255 y. x = 1 is the clip point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The exponent γ (toe and shoulder shape).
    pub gamma: f64,
    /// The knee k.
    pub knee: f64,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            gamma: 0.6,
            knee: 0.5,
        }
    }
}

impl Camera {
    /// The continuous code (0..=255) of exposure `x`.
    pub fn code(&self, x: f64) -> f64 {
        let s = x.max(0.0).powf(self.gamma);
        (255.0 * (1.0 + self.knee) * s / (s + self.knee)).min(255.0)
    }

    /// The exposure whose continuous code is `z` (the inverse of [`Camera::code`] on
    /// 0 ≤ z < 255).
    pub fn exposure_at(&self, z: f64) -> f64 {
        let y = z / 255.0;
        (self.knee * y / (1.0 + self.knee - y)).powf(1.0 / self.gamma)
    }

    /// The 8-bit RGB codes of `radiance` photographed at relative exposure `x`.
    pub fn photograph(&self, radiance: &Image, x: f64) -> Vec<u8> {
        let mut out = vec![0u8; radiance.pixels.len() * 3];
        out.par_chunks_mut(3 * radiance.width)
            .zip(radiance.pixels.par_chunks(radiance.width))
            .for_each(|(o, row)| {
                for (o, p) in o.chunks_exact_mut(3).zip(row) {
                    for (c, v) in o.iter_mut().zip([p.x, p.y, p.z]) {
                        *c = self.code(v as f64 * x).round() as u8;
                    }
                }
            });
        out
    }
}

/// A stand-in for a real HDR map when none is at hand: a texture of smooth value noise over
/// five octaves (about ±6 stops, tinted), a row of bright windows (×40) with sharp edges, and
/// a sun (×4000) — flat regions, edges at every scale and about 17 stops in all, which is
/// what response recovery and alignment need from a scene. Scales follow the width.
pub fn scene(width: usize, height: usize) -> Image {
    let mut img = Image::new(width, height).expect("synthetic scene size");
    let w = width as f32;
    let noise = |x: f32, y: f32, cell: f32, seed: u32| -> f32 {
        let (gx, gy) = (x / cell, y / cell);
        let (ix, iy) = (gx.floor(), gy.floor());
        let (fx, fy) = (gx - ix, gy - iy);
        let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
        let h = |i: f32, j: f32| {
            let k = ibl_core::hash::hash_words(&[i as i32 as u32, j as i32 as u32, seed]);
            k as f32 / u32::MAX as f32 * 2.0 - 1.0
        };
        let top = h(ix, iy) * (1.0 - sx) + h(ix + 1.0, iy) * sx;
        let bottom = h(ix, iy + 1.0) * (1.0 - sx) + h(ix + 1.0, iy + 1.0) * sx;
        top * (1.0 - sy) + bottom * sy
    };
    let sun = (0.3 * w, 0.2 * height as f32, 0.015 * w);
    img.pixels
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, p) in row.iter_mut().enumerate() {
                let (fx, fy) = (x as f32, y as f32);
                let mut n = 0.0;
                let mut amp = 1.0;
                for o in 0..5 {
                    n += amp * noise(fx, fy, w / (8.0 * (1 << o) as f32), o);
                    amp *= 0.5;
                }
                let tint = noise(fx, fy, w / 6.0, 9);
                let mut l = (4.0 * n).exp2();
                let (wx, wy) = (fx / w * 12.0, fy / w * 12.0);
                if wx.fract() < 0.45 && (1.2..1.9).contains(&wy) {
                    l *= 40.0;
                }
                let d2 = (fx - sun.0).powi(2) + (fy - sun.1).powi(2);
                if d2 < sun.2 * sun.2 {
                    l = 4000.0;
                }
                *p = glam::Vec4::new(l * (1.0 + 0.3 * tint), l, l * (1.0 - 0.3 * tint), 1.0);
            }
        });
    img
}

/// A rational EXIF value n/d from a positive number (d a power of ten up to 10⁶, or n = 1 for
/// times shorter than a second, as cameras write them).
fn rational(v: f64) -> (u32, u32) {
    if v < 1.0 {
        let d = (1.0 / v).round();
        if (1.0 / d - v).abs() <= 1e-9 * v {
            return (1, d as u32);
        }
    }
    (((v * 1e6).round() as u32).max(1), 1_000_000)
}

/// The TIFF structure of an EXIF block holding ExposureTime, FNumber and ISO (little-endian).
pub fn exif_tiff(time_s: f64, f_number: f64, iso: u16) -> Vec<u8> {
    let mut t = Vec::with_capacity(84);
    let u16le = |t: &mut Vec<u8>, v: u16| t.extend_from_slice(&v.to_le_bytes());
    let u32le = |t: &mut Vec<u8>, v: u32| t.extend_from_slice(&v.to_le_bytes());
    t.extend_from_slice(b"II");
    u16le(&mut t, 42);
    u32le(&mut t, 8); // IFD0 offset
    // IFD0 (offset 8): one entry, the Exif IFD pointer; then "no next IFD".
    u16le(&mut t, 1);
    let exif_ifd = 8 + 2 + 12 + 4;
    for v in [0x8769u16, 4] {
        u16le(&mut t, v);
    }
    u32le(&mut t, 1);
    u32le(&mut t, exif_ifd);
    u32le(&mut t, 0);
    // Exif IFD (offset 26): three entries sorted by tag; the two rationals follow it.
    let data = exif_ifd + 2 + 3 * 12 + 4;
    u16le(&mut t, 3);
    for (tag, offset) in [(0x829Au16, data), (0x829D, data + 8)] {
        u16le(&mut t, tag);
        u16le(&mut t, 5); // RATIONAL
        u32le(&mut t, 1);
        u32le(&mut t, offset);
    }
    u16le(&mut t, 0x8827); // PhotographicSensitivity (ISO)
    u16le(&mut t, 3); // SHORT, stored in the entry itself
    u32le(&mut t, 1);
    u16le(&mut t, iso);
    u16le(&mut t, 0);
    u32le(&mut t, 0);
    for v in [time_s, f_number] {
        let (n, d) = rational(v);
        u32le(&mut t, n);
        u32le(&mut t, d);
    }
    debug_assert_eq!(t.len(), data as usize + 16);
    t
}

/// Inserts an EXIF APP1 segment holding `tiff` right after a JPEG's SOI marker.
pub fn insert_exif(jpeg: &[u8], tiff: &[u8]) -> Result<Vec<u8>> {
    if !jpeg.starts_with(&[0xff, 0xd8]) {
        bail!("not a JPEG stream (no SOI marker)");
    }
    let len = 2 + 6 + tiff.len();
    if len > u16::MAX as usize {
        bail!("EXIF block of {len} bytes does not fit in one APP1 segment");
    }
    let mut out = Vec::with_capacity(jpeg.len() + len + 2);
    out.extend_from_slice(&jpeg[..2]);
    out.extend_from_slice(&[0xff, 0xe1]);
    out.extend_from_slice(&(len as u16).to_be_bytes());
    out.extend_from_slice(b"Exif\0\0");
    out.extend_from_slice(tiff);
    out.extend_from_slice(&jpeg[2..]);
    Ok(out)
}

/// A JPEG of 8-bit RGB `codes` (`width × height`) at `quality` (1..=100), with the exposure
/// in EXIF when `exif` is `Some((time_s, f_number, iso))`.
pub fn jpeg(
    codes: &[u8],
    width: usize,
    height: usize,
    quality: u8,
    exif: Option<(f64, f64, u16)>,
) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, quality);
    image::ImageEncoder::write_image(
        enc,
        codes,
        width as u32,
        height as u32,
        image::ExtendedColorType::Rgb8,
    )?;
    match exif {
        Some((t, n, iso)) => insert_exif(&buf, &exif_tiff(t, n, iso)),
        None => Ok(buf),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_inverse_inverts_it() {
        let cam = Camera::default();
        for z in [1.0, 17.5, 128.0, 200.0, 254.0] {
            let x = cam.exposure_at(z);
            assert!((cam.code(x) - z).abs() < 1e-9, "{z}");
        }
        assert_eq!(cam.code(1.0), 255.0);
        assert_eq!(cam.code(4.0), 255.0);
    }

    #[test]
    fn exif_written_here_reads_back_through_kamadak_exif() {
        for (t, n, iso) in [
            (1.0 / 250.0, 8.0, 200u16),
            (2.5, 5.6, 100),
            (1.0 / 3.0, 2.8, 1600),
        ] {
            let raw = exif_tiff(t, n, iso);
            let exif = exif::Reader::new().read_raw(raw).unwrap();
            let get = |tag| {
                let f = exif.get_field(tag, exif::In::PRIMARY).unwrap();
                match &f.value {
                    exif::Value::Rational(r) => r[0].to_f64(),
                    exif::Value::Short(s) => s[0] as f64,
                    v => panic!("{v:?}"),
                }
            };
            assert!((get(exif::Tag::ExposureTime) / t - 1.0).abs() < 1e-6);
            assert!((get(exif::Tag::FNumber) / n - 1.0).abs() < 1e-6);
            assert_eq!(get(exif::Tag::PhotographicSensitivity), iso as f64);
        }
        assert_eq!(rational(1.0 / 250.0), (1, 250));
    }
}
