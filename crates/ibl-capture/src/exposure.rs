//! A photo's exposure from its EXIF tags.
//!
//! The relative exposure of a photo is X = t · (S / 100) / N² for exposure time t (seconds),
//! ISO speed S and f-number N: the light a pixel collects scales with t and with the aperture's
//! area ∝ 1/N², and the recorded value with the gain S. X = 1 is a 1 s exposure at f/1, ISO 100,
//! so a merged value E = f(z) / X is "the relative exposure such a photo would have recorded".

use anyhow::Result;
use std::path::Path;

/// What a photo's EXIF says about its exposure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exposure {
    /// Exposure time, seconds.
    pub time_s: f64,
    /// Aperture f-number, if recorded.
    pub f_number: Option<f64>,
    /// ISO speed, if recorded.
    pub iso: Option<f64>,
}

impl Exposure {
    /// t · (ISO / 100) / N², with a missing f-number taken as 1 and a missing ISO as 100 (a
    /// camera that leaves them out leaves them out of every photo of a bracket, so the ratios
    /// between its photos are still right).
    pub fn relative(&self) -> f64 {
        let n = self.f_number.unwrap_or(1.0);
        self.time_s * self.iso.unwrap_or(100.0) / 100.0 / (n * n)
    }
}

/// Reads the exposure tags of a JPEG, PNG or TIFF file (through [`ibl_image::read_exif`]):
/// `Ok(None)` when the file has no EXIF or no usable ExposureTime; an error only when the file
/// cannot be read.
pub fn read_exposure(path: &Path) -> Result<Option<Exposure>> {
    let Some(exif) = ibl_image::read_exif(path)? else {
        // No EXIF, or EXIF we cannot parse: the caller asks for --times.
        return Ok(None);
    };
    let Some(time_s) = exif.exposure_time else {
        return Ok(None);
    };
    Ok(Some(Exposure {
        time_s,
        f_number: exif.f_number,
        iso: exif.iso,
    }))
}
