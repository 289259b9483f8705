//! Pixel samples for response recovery, stratified over intensities.
//!
//! Random pixels of a typical photo crowd into a few mid-tones and leave the ends of the curve
//! unconstrained. Instead every photo's trusted code range is cut into [`BINS`] bins, and
//! candidate pixels (a grid of about 2^16, visited in a hashed, deterministic order) are taken
//! while they fill a bin that still has room in some photo — so each photo sees every part of
//! its range, which is what pins the curve down at both ends (Debevec & Malik pick pixels by
//! hand to the same end).
//!
//! Only pixels in flat neighbourhoods are taken (every 3×3 neighbour within [`FLAT`] knots
//! in every photo), as Debevec & Malik advise: at an edge, lens blur, JPEG's chroma
//! subsampling and sub-pixel misalignment mix neighbours in code space, differently in each
//! exposure of a non-linear camera, which biases the recovered curve.

use crate::bracket::Bracket;
use crate::response::{KNOTS, weight};

/// Bins over the trusted code range of each photo.
pub const BINS: usize = 32;
/// The largest spread of a sample's 3×3 neighbourhood, in knots (8-bit codes).
pub const FLAT: u8 = 4;

/// The chosen pixels' codes in one channel, as response knots (0..=255), and the photos'
/// exposures.
#[derive(Clone, Debug)]
pub struct Samples {
    /// `codes[i][j]`: sample pixel i in photo j.
    pub codes: Vec<Vec<u8>>,
    /// The photos' relative exposures, shortest first.
    pub exposures: Vec<f64>,
}

fn knot(code: u16, max_code: u16) -> u8 {
    ((code as u32 * (KNOTS as u32 - 1) + max_code as u32 / 2) / max_code as u32) as u8
}

/// Up to `per_bin` pixels for each (photo, bin) of channel `c`, each pixel usable (weight > 0)
/// in at least two photos so that it ties two exposures together.
pub fn stratified(bracket: &Bracket, c: usize, per_bin: usize) -> Samples {
    let (w, h) = bracket.size();
    let max = bracket.max_code();
    let np = bracket.photos.len();
    let stride = ((w * h) as f64 / 65536.0).sqrt().max(1.0) as usize;
    let mut candidates: Vec<(u32, usize)> = (0..h)
        .step_by(stride)
        .filter(|&y| y > 0 && y + 1 < h)
        .flat_map(|y| {
            (0..w)
                .step_by(stride)
                .filter(move |&x| x > 0 && x + 1 < w)
                .map(move |x| y * w + x)
        })
        .map(|i| (ibl_core::hash::hash_u32(i as u32), i))
        .collect();
    candidates.sort_unstable();
    let mut fill = vec![0usize; np * BINS];
    let mut codes = Vec::new();
    let bin_of = |k: u8| -> Option<usize> {
        let p = k as f64 / 255.0;
        (weight(k as u16, 255) > 0.0).then(|| {
            let lo = crate::response::DARK;
            (((p - lo) / (crate::response::CLIP - lo) * BINS as f64) as usize).min(BINS - 1)
        })
    };
    let mut full = 0;
    for &(_, i) in &candidates {
        if full == np * BINS {
            break;
        }
        let at = |p: &crate::bracket::Photo, i: usize| {
            knot(
                match &p.codes.data {
                    ibl_image::CodeData::U8(d) => d[3 * i + c] as u16,
                    ibl_image::CodeData::U16(d) => d[3 * i + c],
                },
                max,
            )
        };
        let flat = bracket.photos.iter().all(|p| {
            let (lo, hi) = [
                i - w - 1,
                i - w,
                i - w + 1,
                i - 1,
                i,
                i + 1,
                i + w - 1,
                i + w,
                i + w + 1,
            ]
            .iter()
            .map(|&k| at(p, k))
            .fold((u8::MAX, 0), |(l, h), v| (l.min(v), h.max(v)));
            hi - lo <= FLAT
        });
        if !flat {
            continue;
        }
        let ks: Vec<u8> = bracket.photos.iter().map(|p| at(p, i)).collect();
        let bins: Vec<Option<usize>> = ks.iter().map(|&k| bin_of(k)).collect();
        let usable = bins.iter().filter(|b| b.is_some()).count();
        let wanted = bins
            .iter()
            .enumerate()
            .any(|(j, b)| b.is_some_and(|b| fill[j * BINS + b] < per_bin));
        if usable < 2 || !wanted {
            continue;
        }
        for (j, b) in bins.iter().enumerate() {
            if let Some(b) = *b {
                fill[j * BINS + b] += 1;
                if fill[j * BINS + b] == per_bin {
                    full += 1;
                }
            }
        }
        codes.push(ks);
    }
    Samples {
        codes,
        exposures: bracket.exposures(),
    }
}
