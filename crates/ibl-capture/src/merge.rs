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
    weight: Vec<f32>,
    f: [Vec<f32>; 3],
    clipped: Vec<bool>,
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
    let t = Tables {
        weight: (0..=max).map(|z| weight(z, max) as f32).collect(),
        f: [0, 1, 2].map(|c| response.table(c, max)),
        clipped: (0..=max).map(|z| is_clipped(z, max)).collect(),
    };
    let x: Vec<f32> = bracket.exposures().iter().map(|&x| x as f32).collect();
    let mut image = Image::new(w, h)?;
    let (clipped, dark) = image
        .pixels
        .par_chunks_mut(w)
        .enumerate()
        .map_init(
            || (vec![0u16; np * 3 * w], vec![false; np]),
            |(buf, has_row), (y, out)| merge_row(bracket, shifts, &t, &x, y, (buf, has_row), out),
        )
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    Ok(Merged {
        image,
        clipped,
        dark,
    })
}

/// One output row; returns its (clipped, dark) pixel counts.
fn merge_row(
    bracket: &Bracket,
    shifts: &[Shift],
    t: &Tables,
    x: &[f32],
    y: usize,
    (buf, has_row): (&mut [u16], &mut [bool]),
    out: &mut [Vec4],
) -> (usize, usize) {
    let w = out.len();
    let np = x.len();
    // Which photos have a row for this output row, and their codes.
    for (j, p) in bracket.photos.iter().enumerate() {
        let sy = y as i64 + shifts[j].dy as i64;
        has_row[j] = (0..p.codes.height as i64).contains(&sy);
        if has_row[j] {
            p.codes
                .row_into(sy as usize, &mut buf[j * 3 * w..(j + 1) * 3 * w]);
        }
    }
    let (mut n_clip, mut n_dark) = (0, 0);
    for (px, o) in out.iter_mut().enumerate() {
        let mut v = [0.0f32; 3];
        let (mut clip, mut dim) = (false, false);
        for (c, vc) in v.iter_mut().enumerate() {
            let (mut num, mut den) = (0.0f32, 0.0f32);
            let mut shortest: Option<(usize, u16)> = None;
            let mut longest = (0usize, 0u16);
            for j in 0..np {
                let sx = px as i64 + shifts[j].dx as i64;
                if !has_row[j] || !(0..w as i64).contains(&sx) {
                    continue;
                }
                let z = buf[j * 3 * w + 3 * sx as usize + c];
                let wz = t.weight[z as usize];
                num += wz * t.f[c][z as usize];
                den += wz * x[j];
                shortest.get_or_insert((j, z));
                longest = (j, z);
            }
            *vc = if den > 0.0 {
                num / den
            } else {
                match shortest {
                    Some((j, z)) if t.clipped[z as usize] => {
                        clip = true;
                        t.f[c][z as usize] / x[j]
                    }
                    _ => {
                        dim = true;
                        t.f[c][longest.1 as usize] / x[longest.0]
                    }
                }
            };
        }
        *o = Vec4::new(v[0], v[1], v[2], 1.0);
        n_clip += clip as usize;
        n_dark += dim as usize;
    }
    (n_clip, n_dark)
}
