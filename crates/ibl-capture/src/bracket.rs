//! A bracket: the photos of one scene at different exposures, decoded to raw codes and sorted
//! from the shortest exposure to the longest.

use crate::exposure::{Exposure, read_exposure};
use crate::response::weight;
use anyhow::{Result, bail};
use ibl_image::{Codes, read_codes};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// One photo of a bracket.
#[derive(Clone, Debug)]
pub struct Photo {
    /// The file it came from.
    pub path: PathBuf,
    /// Its raw code values.
    pub codes: Codes,
    /// Its relative exposure X = t · (ISO/100) / N² (see [`crate::exposure`]).
    pub exposure: f64,
    /// What its EXIF said (`None` when the exposure came from `--times`).
    pub exif: Option<Exposure>,
}

/// Photos of one scene, same size and depth, distinct exposures, sorted by exposure.
#[derive(Clone, Debug)]
pub struct Bracket {
    /// The photos, shortest exposure first.
    pub photos: Vec<Photo>,
}

/// Something questionable about a bracket that does not stop the merge (the tool prints it).
#[derive(Clone, Debug, PartialEq)]
pub enum Warning {
    /// The f-number varies across the bracket: depth of field changes between photos, so
    /// out-of-focus regions differ, not just in brightness.
    ApertureVaries {
        /// Smallest f-number.
        min: f64,
        /// Largest f-number.
        max: f64,
    },
    /// A photo has no code in the trusted range (all black or all clipped): it adds nothing.
    Useless {
        /// The photo.
        path: PathBuf,
    },
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Warning::ApertureVaries { min, max } => write!(
                f,
                "the aperture varies across the bracket (f/{min} … f/{max}): depth of field changes between photos; bracket with the shutter time instead"
            ),
            Warning::Useless { path } => write!(
                f,
                "{}: every pixel is black or clipped; the photo adds nothing",
                path.display()
            ),
        }
    }
}

impl Bracket {
    /// Width and height (the same for every photo).
    pub fn size(&self) -> (usize, usize) {
        (self.photos[0].codes.width, self.photos[0].codes.height)
    }

    /// The largest code of the photos' depth (255 or 65535).
    pub fn max_code(&self) -> u16 {
        self.photos[0].codes.max_code()
    }

    /// The relative exposures, shortest first.
    pub fn exposures(&self) -> Vec<f64> {
        self.photos.iter().map(|p| p.exposure).collect()
    }
}

/// Whether any code of a photo is in the trusted range (weight > 0).
fn has_usable_code(codes: &Codes) -> bool {
    let max = codes.max_code();
    match &codes.data {
        ibl_image::CodeData::U8(d) => d.par_iter().any(|&v| weight(v as u16, max) > 0.0),
        ibl_image::CodeData::U16(d) => d.par_iter().any(|&v| weight(v, max) > 0.0),
    }
}

fn load_photo(path: &Path, time: Option<f64>) -> Result<Photo> {
    let codes = read_codes(path)?;
    let exif = read_exposure(path)?;
    let exposure = match (time, exif) {
        (Some(t), _) => t,
        (None, Some(e)) => e.relative(),
        (None, None) => bail!(
            "{}: no EXIF exposure time; give the exposure times with --times T1,T2,…",
            path.display()
        ),
    };
    Ok(Photo {
        path: path.to_path_buf(),
        codes,
        exposure,
        exif,
    })
}

/// Decodes the photos in parallel, finds their exposures (`times`, in seconds at a common
/// aperture and ISO, override EXIF) and checks that they form a bracket: at least two photos,
/// of one size and depth, with distinct exposures, and some pixel in the trusted range.
pub fn load_bracket(paths: &[PathBuf], times: Option<&[f64]>) -> Result<(Bracket, Vec<Warning>)> {
    if paths.len() < 2 {
        bail!(
            "a bracket needs at least two photos at different exposures, got {}",
            paths.len()
        );
    }
    if let Some(t) = times {
        if t.len() != paths.len() {
            bail!("--times gives {} times for {} photos", t.len(), paths.len());
        }
        if let Some(bad) = t.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
            bail!("--times: {bad} is not a positive exposure time");
        }
    }
    // Decoded in parallel, but the error reported is the first photo's in command-line order
    // (collecting into one `Result` would report whichever failing photo finished first).
    let loaded: Vec<Result<Photo>> = paths
        .par_iter()
        .enumerate()
        .map(|(i, p)| load_photo(p, times.map(|t| t[i])))
        .collect();
    let mut photos = loaded.into_iter().collect::<Result<Vec<_>>>()?;
    let first = &photos[0];
    for p in &photos[1..] {
        let (a, b) = (&first.codes, &p.codes);
        if (a.width, a.height) != (b.width, b.height) {
            bail!(
                "{} is {}×{} but {} is {}×{}: the photos of a bracket must have one size",
                p.path.display(),
                b.width,
                b.height,
                first.path.display(),
                a.width,
                a.height
            );
        }
        if a.max_code() != b.max_code() {
            bail!(
                "{} and {} have different bit depths",
                first.path.display(),
                p.path.display()
            );
        }
    }
    photos.sort_by(|a, b| a.exposure.total_cmp(&b.exposure));
    for w in photos.windows(2) {
        if w[1].exposure <= w[0].exposure * (1.0 + 1e-6) {
            bail!(
                "{} and {} have the same exposure ({:.6e}): a bracket needs different exposures",
                w[0].path.display(),
                w[1].path.display(),
                w[0].exposure
            );
        }
    }
    let mut warnings = Vec::new();
    let f: Vec<f64> = photos
        .iter()
        .filter_map(|p| p.exif.and_then(|e| e.f_number))
        .collect();
    let (lo, hi) = f
        .iter()
        .fold((f64::MAX, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
    if f.len() > 1 && hi > lo * 1.01 {
        warnings.push(Warning::ApertureVaries { min: lo, max: hi });
    }
    let usable: Vec<bool> = photos
        .par_iter()
        .map(|p| has_usable_code(&p.codes))
        .collect();
    if !usable.iter().any(|&u| u) {
        bail!(
            "every pixel of every photo is black or clipped (all-black or all-white bracket): nothing to merge"
        );
    }
    for (p, _) in photos.iter().zip(&usable).filter(|(_, u)| !**u) {
        warnings.push(Warning::Useless {
            path: p.path.clone(),
        });
    }
    Ok((Bracket { photos }, warnings))
}

/// A bracket made in memory (synthetic or already decoded photos), checked like
/// [`load_bracket`]'s: used by the tests and benchmarks.
pub fn from_codes(photos: Vec<(Codes, f64)>) -> Result<Bracket> {
    let photos = photos
        .into_iter()
        .enumerate()
        .map(|(i, (codes, exposure))| Photo {
            path: PathBuf::from(format!("<photo {i}>")),
            codes,
            exposure,
            exif: None,
        })
        .collect::<Vec<_>>();
    let mut b = Bracket { photos };
    b.photos.sort_by(|a, b| a.exposure.total_cmp(&b.exposure));
    if b.photos.len() < 2 {
        bail!("a bracket needs at least two photos");
    }
    let (w, h) = b.size();
    if b.photos
        .iter()
        .any(|p| (p.codes.width, p.codes.height) != (w, h))
        || b.photos.iter().any(|p| p.codes.max_code() != b.max_code())
    {
        bail!("the photos of a bracket must have one size and depth");
    }
    Ok(b)
}
