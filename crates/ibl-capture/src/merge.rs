//! The merge: per pixel and channel, E = Σ_j w(z_j) f(z_j) / Σ_j w(z_j) X_j over the photos j
//! that see the pixel — the exposure-weighted mean of the photos' estimates f(z_j)/X_j, with
//! weights w·X_j (a photo's estimate is worth the light it collected; Robertson 2003).
//!
//! w is zero at both clip ends ([`crate::response::weight`]), so a clipped code never pulls a
//! value down (OpenCV's `MergeDebevec` weights a code of 255 by 1, and clipped light leaks
//! in). A channel that no photo measured takes the shortest photo's f(z)/X when that one is
//! clipped — a lower bound on the radiance, and such pixels are counted — else the longest
//! photo's (the pixel is dark in all of them; also counted).

use crate::align::Shift;
use crate::bracket::Bracket;
use crate::response::{Response, is_clipped, weight};
use anyhow::{Result, bail};
use glam::Vec4;
use ibl_image::Image;
use rayon::prelude::*;

/// A merged image and what no photo could measure.
#[derive(Clone, Debug)]
pub struct Merged {
    /// Relative exposure at 1 s, f/1, ISO 100 per channel (see [`crate::exposure`]); A = 1.
    pub image: Image,
    /// Pixels with a channel clipped in every photo that sees them (values are lower bounds).
    pub clipped: usize,
    /// Pixels with a channel below the trusted range in every photo (taken from the longest).
    pub dark: usize,
}

struct Tables {
    /// w(z) f_c(z) per channel, and w(z): one load each in the inner loop.
    wf: [Vec<f32>; 3],
    weight: Vec<f32>,
    f: [Vec<f32>; 3],
    clipped: Vec<bool>,
}

/// Per-row scratch: every photo's codes for the row, whether it has the row, and the sums.
struct Scratch {
    codes: Vec<u16>,
    has_row: Vec<bool>,
    num: Vec<f32>,
    den: Vec<f32>,
}

/// Merges the bracket with `response`; `shifts[j]` says where photo j's pixel for the
/// reference pixel (x, y) is: (x + dx, y + dy) (zero shifts: `&[]`).
pub fn merge(bracket: &Bracket, response: &Response, shifts: &[Shift]) -> Result<Merged> {
    let np = bracket.photos.len();
    if !shifts.is_empty() && shifts.len() != np {
        bail!("{} shifts given for {np} photos", shifts.len());
    }
    let zero = vec![Shift::default(); np];
    let shifts = if shifts.is_empty() { &zero[..] } else { shifts };
    let (w, h) = bracket.size();
    let max = bracket.max_code();
    let weight: Vec<f32> = (0..=max).map(|z| weight(z, max) as f32).collect();
    let f = [0, 1, 2].map(|c| response.table(c, max));
    let t = Tables {
        wf: [0, 1, 2].map(|c| weight.iter().zip(&f[c]).map(|(w, f)| w * f).collect()),
        weight,
        f,
        clipped: (0..=max).map(|z| is_clipped(z, max)).collect(),
    };
    let x: Vec<f32> = bracket.exposures().iter().map(|&x| x as f32).collect();
    let mut image = Image::new(w, h)?;
    let (clipped, dark) = image
        .pixels
        .par_chunks_mut(w)
        .enumerate()
        .map_init(
            || Scratch {
                codes: vec![0; np * 3 * w],
                has_row: vec![false; np],
                num: vec![0.0; 3 * w],
                den: vec![0.0; 3 * w],
            },
            |scratch, (y, out)| merge_row(bracket, shifts, &t, &x, y, scratch, out),
        )
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    Ok(Merged {
        image,
        clipped,
        dark,
    })
}

/// The output columns photo j covers when shifted by `dx`: x with 0 ≤ x + dx < w.
fn columns(w: usize, dx: i32) -> std::ops::Range<usize> {
    let dx = dx as i64;
    let lo = (-dx).clamp(0, w as i64) as usize;
    let hi = (w as i64 - dx).clamp(0, w as i64) as usize;
    lo..hi.max(lo)
}

/// One output row; returns its (clipped, dark) pixel counts. The sums run photo by photo
/// over the whole row (sequential reads, one table load per code), in photo order, so the
/// result does not depend on threads.
fn merge_row(
    bracket: &Bracket,
    shifts: &[Shift],
    t: &Tables,
    x: &[f32],
    y: usize,
    s: &mut Scratch,
    out: &mut [Vec4],
) -> (usize, usize) {
    let w = out.len();
    s.num.fill(0.0);
    s.den.fill(0.0);
    for (j, p) in bracket.photos.iter().enumerate() {
        let sy = y as i64 + shifts[j].dy as i64;
        s.has_row[j] = (0..p.codes.height as i64).contains(&sy);
        if !s.has_row[j] {
            continue;
        }
        let row = &mut s.codes[j * 3 * w..(j + 1) * 3 * w];
        p.codes.row_into(sy as usize, row);
        let cols = columns(w, shifts[j].dx);
        let off = 3 * (cols.start as i64 + shifts[j].dx as i64) as usize;
        let n = 3 * cols.len();
        let src = &row[off..off + n];
        let num = &mut s.num[3 * cols.start..3 * cols.start + n];
        let den = &mut s.den[3 * cols.start..3 * cols.start + n];
        for ((z, nu), de) in src
            .chunks_exact(3)
            .zip(num.chunks_exact_mut(3))
            .zip(den.chunks_exact_mut(3))
        {
            for c in 0..3 {
                let z = z[c] as usize;
                nu[c] += t.wf[c][z];
                de[c] += t.weight[z] * x[j];
            }
        }
    }
    let (mut n_clip, mut n_dark) = (0, 0);
    for (px, o) in out.iter_mut().enumerate() {
        let mut v = [0.0f32; 3];
        let (mut clip, mut dim) = (false, false);
        for (c, vc) in v.iter_mut().enumerate() {
            let k = 3 * px + c;
            if s.den[k] > 0.0 {
                *vc = s.num[k] / s.den[k];
                continue;
            }
            // No photo measured it: the shortest photo that covers the pixel if it is
            // clipped there (a lower bound), else the longest.
            let covering = (0..x.len())
                .filter(|&j| s.has_row[j] && columns(w, shifts[j].dx).contains(&px))
                .map(|j| {
                    (
                        j,
                        s.codes[j * 3 * w + 3 * (px as i64 + shifts[j].dx as i64) as usize + c],
                    )
                });
            let mut first = None;
            let mut last = (0, 0u16);
            for jz in covering {
                first.get_or_insert(jz);
                last = jz;
            }
            *vc = match first {
                Some((j, z)) if t.clipped[z as usize] => {
                    clip = true;
                    t.f[c][z as usize] / x[j]
                }
                _ => {
                    dim = true;
                    t.f[c][last.1 as usize] / x[last.0]
                }
            };
        }
        *o = Vec4::new(v[0], v[1], v[2], 1.0);
        n_clip += clip as usize;
        n_dark += dim as usize;
    }
    (n_clip, n_dark)
}
