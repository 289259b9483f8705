//! Translation alignment of hand-held brackets: Ward 2003, "Fast, Robust Image Registration
//! for Compositing High Dynamic Range Photographs from Hand-Held Exposures".
//!
//! Each photo becomes a median threshold bitmap (grey > its median), which is the same for
//! every exposure whatever the camera response, with an exclusion bitmap that drops pixels
//! within ±4 grey levels of the median (noise flips them). Photos are compared by counting
//! the pixels where the bitmaps differ (XOR, masked by both exclusions), over an image pyramid:
//! the best of the 9 shifts around twice the coarser level's shift, from the coarsest level
//! (one pixel there is 2^levels here) down to full size.
//!
//! One change to the paper: the threshold is a *quantile* q common to the pair, not always the
//! median. Any quantile selects the same scene points in both photos (the response is
//! monotone), but a photo whose median is clipped (an over-exposed one: most of it at 255) or
//! black has a degenerate median bitmap; q is the middle of the quantiles that are neither
//! black nor clipped in either photo, 0.5 when that is possible. Measured: a 4-stop
//! over-exposed photo that the median left 2 px off aligns to ±1 px this way.

use crate::bracket::Bracket;
use ibl_image::{CodeData, Codes};
use rayon::prelude::*;

/// Where photo j's pixel for reference pixel (x, y) is: (x + dx, y + dy).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Shift {
    /// Columns, positive to the right.
    pub dx: i32,
    /// Rows, positive downward.
    pub dy: i32,
}

/// Grey levels around the median left out of the comparison.
const TOLERANCE: i32 = 4;

/// An 8-bit grey image.
struct Grey {
    w: usize,
    h: usize,
    v: Vec<u8>,
}

/// The green channel as 8-bit grey. Green alone, not a mix of the channels (Ward's
/// (54R + 183G + 19B)/256): where one channel clips before another, a mix is no longer a
/// monotone function of the scene's brightness, so its bitmaps differ between exposures
/// (measured: 2 px off on a 4-stop over-exposed photo of a tinted scene).
fn grey(codes: &Codes) -> Grey {
    let (w, h) = (codes.width, codes.height);
    let v = match &codes.data {
        CodeData::U8(d) => d.par_chunks_exact(3).map(|p| p[1]).collect(),
        CodeData::U16(d) => d.par_chunks_exact(3).map(|p| (p[1] / 257) as u8).collect(),
    };
    Grey { w, h, v }
}

fn half(g: &Grey) -> Grey {
    let (w, h) = (g.w / 2, g.h / 2);
    let mut v = vec![0u8; w * h];
    v.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            let s = |dx, dy| g.v[(2 * y + dy) * g.w + 2 * x + dx] as u32;
            *o = ((s(0, 0) + s(1, 0) + s(0, 1) + s(1, 1) + 2) / 4) as u8;
        }
    });
    Grey { w, h, v }
}

fn histogram(g: &Grey) -> [usize; 256] {
    let mut hist = [0usize; 256];
    for &v in &g.v {
        hist[v as usize] += 1;
    }
    hist
}

/// The fraction of pixels below grey level `v`.
fn below(hist: &[usize; 256], v: usize) -> f64 {
    hist[..v].iter().sum::<usize>() as f64 / hist.iter().sum::<usize>().max(1) as f64
}

/// The quantile both photos threshold at: inside the range of quantiles whose grey level is
/// neither black nor clipped in either photo, as close to the median as that allows.
fn common_quantile(a: &[usize; 256], b: &[usize; 256]) -> f64 {
    let (dark, clip) = (6, 250);
    let lo = below(a, dark).max(below(b, dark));
    let hi = below(a, clip).min(below(b, clip));
    if lo < hi {
        0.5f64.clamp(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo))
    } else {
        0.5
    }
}

/// The threshold bitmap (bit 0) and exclusion bitmap (bit 1: usable) of a grey image,
/// thresholded at quantile `q`.
fn bitmaps(g: &Grey, q: f64) -> Vec<u8> {
    let hist = histogram(g);
    let target = (q * g.v.len() as f64) as usize;
    let mut acc = 0;
    let level = (0..256).find(|&i| {
        acc += hist[i];
        acc > target
    });
    let m = level.unwrap_or(128) as i32;
    g.v.par_iter()
        .map(|&v| (v as i32 > m) as u8 | ((((v as i32) - m).abs() > TOLERANCE) as u8) << 1)
        .collect()
}

/// The fraction of the overlap where the two bitmaps disagree, photo shifted by `s`.
fn mismatch(a: &[u8], b: &[u8], w: usize, h: usize, s: Shift) -> f64 {
    let (dx, dy) = (s.dx as i64, s.dy as i64);
    let x0 = (-dx).max(0) as usize;
    let x1 = (w as i64 - dx).min(w as i64).max(0) as usize;
    let y0 = (-dy).max(0) as usize;
    let y1 = (h as i64 - dy).min(h as i64).max(0) as usize;
    if x1 <= x0 || y1 <= y0 {
        return f64::INFINITY;
    }
    let bad: usize = (y0..y1)
        .into_par_iter()
        .map(|y| {
            let ra = &a[y * w + x0..y * w + x1];
            let yb = (y as i64 + dy) as usize;
            let xb = (x0 as i64 + dx) as usize;
            let rb = &b[yb * w + xb..yb * w + xb + (x1 - x0)];
            ra.iter()
                .zip(rb)
                .filter(|&(&p, &q)| (p ^ q) & 1 == 1 && p & q & 2 == 2)
                .count()
        })
        .sum();
    bad as f64 / ((x1 - x0) * (y1 - y0)) as f64
}

/// A grey pyramid, finest first: enough halvings to reach `max_shift` (the search reaches
/// 2^levels − 1 px), stopping before a level is under 8 px.
fn pyramid(codes: &Codes, max_shift: u32) -> Vec<Grey> {
    let mut levels = vec![grey(codes)];
    while (1u32 << levels.len()) <= max_shift.max(1) {
        let last = levels.last().expect("the pyramid starts with one level");
        if last.w < 16 || last.h < 16 {
            break;
        }
        levels.push(half(last));
    }
    levels
}

/// The shift of photo `b` relative to photo `a` (b's pixel for a's (x, y) is at
/// (x + dx, y + dy)).
fn pair_shift(a: &[Grey], b: &[Grey]) -> Shift {
    let q = common_quantile(&histogram(&a[0]), &histogram(&b[0]));
    let mut cur = Shift::default();
    for (ga, gb) in a.iter().zip(b).rev() {
        let (ba, bb) = (bitmaps(ga, q), bitmaps(gb, q));
        let centre = Shift {
            dx: 2 * cur.dx,
            dy: 2 * cur.dy,
        };
        let mut best = (f64::INFINITY, centre);
        for ddy in -1..=1 {
            for ddx in -1..=1 {
                let s = Shift {
                    dx: centre.dx + ddx,
                    dy: centre.dy + ddy,
                };
                let e = mismatch(&ba, &bb, ga.w, ga.h, s);
                if e < best.0 {
                    best = (e, s);
                }
            }
        }
        cur = best.1;
    }
    cur
}

/// The shift of each photo relative to the middle one (`photos.len() / 2`, whose shift is
/// zero), searched up to about `max_shift` pixels in each direction per step.
///
/// Each photo is aligned to its neighbour toward the middle and the shifts are chained, not
/// aligned to the middle photo directly: two stops apart, photos share most of their
/// unclipped pixels, while a photo four stops over the middle one is mostly clipped where the
/// middle one has its detail (measured: 3 px off directly, exact through its neighbour).
pub fn align(bracket: &Bracket, max_shift: u32) -> Vec<Shift> {
    let reference = bracket.photos.len() / 2;
    let pyramids: Vec<Vec<Grey>> = bracket
        .photos
        .par_iter()
        .map(|p| pyramid(&p.codes, max_shift))
        .collect();
    let steps: Vec<Shift> = (0..pyramids.len())
        .into_par_iter()
        .map(|j| match j.cmp(&reference) {
            std::cmp::Ordering::Equal => Shift::default(),
            std::cmp::Ordering::Greater => pair_shift(&pyramids[j - 1], &pyramids[j]),
            std::cmp::Ordering::Less => pair_shift(&pyramids[j + 1], &pyramids[j]),
        })
        .collect();
    let mut shifts = vec![Shift::default(); steps.len()];
    for j in reference + 1..steps.len() {
        shifts[j] = Shift {
            dx: shifts[j - 1].dx + steps[j].dx,
            dy: shifts[j - 1].dy + steps[j].dy,
        };
    }
    for j in (0..reference).rev() {
        shifts[j] = Shift {
            dx: shifts[j + 1].dx + steps[j].dx,
            dy: shifts[j + 1].dy + steps[j].dy,
        };
    }
    shifts
}
