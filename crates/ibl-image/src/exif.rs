//! The EXIF tags of a photograph (JPEG, PNG, TIFF, HEIF, WebP) that the renderer uses: the
//! exposure (bracket merging in `ibl-capture`) and the lens (matching the camera to a
//! background plate in `ibl-scene`). Read with `kamadak-exif`; here so that both crates can
//! use it without one depending on the other.

use anyhow::{Context, Result};
use exif::{In, Tag, Value};
use std::io::BufReader;
use std::path::Path;

/// A photo's EXIF numbers (primary image), each `None` when absent, unreadable, zero,
/// negative or not finite.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhotoExif {
    /// ExposureTime, seconds.
    pub exposure_time: Option<f64>,
    /// FNumber.
    pub f_number: Option<f64>,
    /// PhotographicSensitivity (ISO speed).
    pub iso: Option<f64>,
    /// FocalLength, millimetres.
    pub focal_length: Option<f64>,
    /// FocalLengthIn35mmFilm, millimetres (the focal length giving the same angle of view
    /// on a 36 × 24 mm frame).
    pub focal_length_35mm: Option<f64>,
    /// FocalPlaneXResolution: sensor pixels per [`Self::focal_plane_unit_mm`] across the
    /// width, at the camera's full resolution ([`Self::pixel_x_dimension`]).
    pub focal_plane_x_resolution: Option<f64>,
    /// FocalPlaneResolutionUnit in millimetres: 25.4 (inch, also the EXIF default when the
    /// tag is absent), 10 (cm), 1 (mm), 0.001 (µm); `None` for an unknown code.
    pub focal_plane_unit_mm: Option<f64>,
    /// PixelXDimension: the width of the image the camera recorded, pixels.
    pub pixel_x_dimension: Option<f64>,
}

fn number(v: &Value) -> Option<f64> {
    let x = match v {
        Value::Rational(r) => r.first().map(|r| r.to_f64()),
        Value::SRational(r) => r.first().map(|r| r.to_f64()),
        Value::Short(s) => s.first().map(|&s| s as f64),
        Value::Long(l) => l.first().map(|&l| l as f64),
        _ => None,
    }?;
    (x.is_finite() && x > 0.0).then_some(x)
}

/// Reads a photo's EXIF: `Ok(None)` when the file has no EXIF (or EXIF we cannot parse); an
/// error naming the file only when it cannot be read.
pub fn read_exif(path: &Path) -> Result<Option<PhotoExif>> {
    let file =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let exif = match exif::Reader::new().read_from_container(&mut BufReader::new(file)) {
        Ok(e) => e,
        Err(exif::Error::Io(e)) => {
            return Err(e).with_context(|| format!("cannot read {}", path.display()));
        }
        Err(_) => return Ok(None),
    };
    let get = |tag| {
        exif.get_field(tag, In::PRIMARY)
            .and_then(|f| number(&f.value))
    };
    let unit = match get(Tag::FocalPlaneResolutionUnit) {
        None | Some(2.0) => Some(25.4),
        Some(3.0) => Some(10.0),
        // Not in EXIF 2.3's table but written by cameras following TIFF/EP.
        Some(4.0) => Some(1.0),
        Some(5.0) => Some(0.001),
        Some(_) => None,
    };
    Ok(Some(PhotoExif {
        exposure_time: get(Tag::ExposureTime),
        f_number: get(Tag::FNumber),
        iso: get(Tag::PhotographicSensitivity),
        focal_length: get(Tag::FocalLength),
        focal_length_35mm: get(Tag::FocalLengthIn35mmFilm),
        focal_plane_x_resolution: get(Tag::FocalPlaneXResolution),
        focal_plane_unit_mm: unit,
        pixel_x_dimension: get(Tag::PixelXDimension),
    }))
}
