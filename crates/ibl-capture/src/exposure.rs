//! A photo's exposure from its EXIF tags.
//!
//! The relative exposure of a photo is X = t · (S / 100) / N² for exposure time t (seconds),
//! ISO speed S and f-number N: the light a pixel collects scales with t and with the aperture's
//! area ∝ 1/N², and the recorded value with the gain S. X = 1 is a 1 s exposure at f/1, ISO 100,
//! so a merged value E = f(z) / X is "the relative exposure such a photo would have recorded".

use anyhow::{Context, Result};
use exif::{In, Tag, Value};
use std::io::BufReader;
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

/// Reads the exposure tags of a JPEG, PNG or TIFF file: `Ok(None)` when the file has no EXIF
/// or no usable ExposureTime; an error only when the file cannot be read.
pub fn read_exposure(path: &Path) -> Result<Option<Exposure>> {
    let file =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let exif = match exif::Reader::new().read_from_container(&mut BufReader::new(file)) {
        Ok(e) => e,
        Err(exif::Error::Io(e)) => {
            return Err(e).with_context(|| format!("cannot read {}", path.display()));
        }
        // No EXIF, or EXIF we cannot parse: the caller asks for --times.
        Err(_) => return Ok(None),
    };
    let get = |tag| {
        exif.get_field(tag, In::PRIMARY)
            .and_then(|f| number(&f.value))
    };
    let Some(time_s) = get(Tag::ExposureTime) else {
        return Ok(None);
    };
    Ok(Some(Exposure {
        time_s,
        f_number: get(Tag::FNumber),
        iso: get(Tag::PhotographicSensitivity),
    }))
}
