//! Finding a chrome ball in a photograph: the circle along which the image has the strongest,
//! most consistent radial edge.
//!
//! The photo is reduced to a small grey image (perceptual, so that dark and bright rims weigh
//! alike), its gradient is computed, and every candidate circle is scored by the mean of the
//! clipped radial gradient magnitude around it — clipping keeps a few very strong reflections
//! crossing the circle from outvoting a rim that is visible all the way round. A coarse search
//! over centre and radius is refined at two finer scales.

use anyhow::{Result, bail};
use glam::Vec2;
use ibl_image::Image;
use rayon::prelude::*;

/// A grey image with its gradient.
struct Edges {
    w: usize,
    h: usize,
    gx: Vec<f32>,
    gy: Vec<f32>,
    clip: f32,
}

/// The perceptual grey value of every pixel (computed once, shared by all scales).
fn grey(img: &Image) -> Vec<f32> {
    img.pixels
        .par_iter()
        .map(|p| ibl_core::luminance(p.truncate()).max(0.0).powf(1.0 / 2.2))
        .collect()
}

/// Box-filters the grey image so that its larger side is at most `max_side`; returns the
/// small image, its size and the reduction factor.
fn downsample(g: &[f32], iw: usize, ih: usize, max_side: usize) -> (Vec<f32>, usize, usize, f32) {
    let f = iw.max(ih).div_ceil(max_side).max(1);
    let (w, h) = (iw / f, ih / f);
    let mut out = vec![0.0f32; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, v) in row.iter_mut().enumerate() {
            let mut acc = 0.0;
            for dy in 0..f {
                let line = &g[(y * f + dy) * iw + x * f..][..f];
                acc += line.iter().sum::<f32>();
            }
            *v = acc / (f * f) as f32;
        }
    });
    (out, w, h, f as f32)
}

impl Edges {
    fn new(g: &[f32], w: usize, h: usize) -> Edges {
        let mut gx = vec![0.0f32; w * h];
        let mut gy = vec![0.0f32; w * h];
        // Sobel, rows in parallel (the 1536-pixel level has 2.4 M pixels).
        gx.par_chunks_mut(w)
            .zip(gy.par_chunks_mut(w))
            .enumerate()
            .filter(|(y, _)| (1..h - 1).contains(y))
            .for_each(|(y, (gx, gy))| {
                for x in 1..w - 1 {
                    let p = |dx: isize, dy: isize| {
                        g[(y as isize + dy) as usize * w + (x as isize + dx) as usize]
                    };
                    gx[x] = (p(1, -1) + 2.0 * p(1, 0) + p(1, 1))
                        - (p(-1, -1) + 2.0 * p(-1, 0) + p(-1, 1));
                    gy[x] = (p(-1, 1) + 2.0 * p(0, 1) + p(1, 1))
                        - (p(-1, -1) + 2.0 * p(0, -1) + p(1, -1));
                }
            });
        let mut mags: Vec<f32> = gx
            .par_iter()
            .zip(&gy)
            .map(|(a, b)| (a * a + b * b).sqrt())
            .collect();
        let k = mags.len() * 95 / 100;
        let clip = *mags.select_nth_unstable_by(k, f32::total_cmp).1;
        Edges {
            w,
            h,
            gx,
            gy,
            clip: clip.max(1e-6),
        }
    }

    /// Mean clipped radial gradient around the circle (centre `c`, radius `r`, pixels), probed
    /// along `dirs` ([`probe_dirs`] of `r`).
    fn score(&self, c: Vec2, r: f32, dirs: &[Vec2]) -> f32 {
        let n = dirs.len();
        let mut acc = 0.0;
        let mut used = 0;
        for &dir in dirs {
            let p = c + dir * r;
            let (x, y) = (p.x as isize, p.y as isize);
            if x < 1 || y < 1 || x >= self.w as isize - 1 || y >= self.h as isize - 1 {
                continue;
            }
            let i = y as usize * self.w + x as usize;
            let radial = (self.gx[i] * dir.x + self.gy[i] * dir.y).abs();
            acc += radial.min(self.clip);
            used += 1;
        }
        if used < n / 2 { 0.0 } else { acc / n as f32 }
    }

    /// The best circle with centre within `c ± dc` and radius in `r0..=r1`, on a `step` grid
    /// (the first in (x, y, radius) order among equal scores).
    fn search(&self, c: Vec2, dc: f32, r0: f32, r1: f32, step: f32) -> (Vec2, f32, f32) {
        let nc = (dc / step).ceil() as i32;
        let nr = ((r1 - r0) / step).ceil().max(0.0) as i32;
        // The probe directions depend on the radius only: once per radius, not per candidate
        // (their sines and cosines were most of a detection's time).
        let dirs: Vec<Vec<Vec2>> = (0..=nr).map(|k| probe_dirs(r0 + k as f32 * step)).collect();
        let cands: Vec<(Vec2, f32, usize)> = (-nc..=nc)
            .flat_map(|a| (-nc..=nc).map(move |b| (a, b)))
            .flat_map(|(a, b)| {
                (0..=nr).map(move |k| {
                    (
                        c + Vec2::new(a as f32, b as f32) * step,
                        r0 + k as f32 * step,
                        k as usize,
                    )
                })
            })
            .collect();
        cands
            .par_iter()
            .map(|&(c, r, k)| (c, r, self.score(c, r, &dirs[k])))
            .reduce(|| (c, r0, -1.0), |a, b| if b.2 > a.2 { b } else { a })
    }
}

/// The unit directions at which [`Edges::score`] probes a circle of radius `r`: about one
/// per two pixels of circumference.
fn probe_dirs(r: f32) -> Vec<Vec2> {
    let n = ((r * std::f32::consts::PI) as usize).clamp(32, 512);
    (0..n)
        .map(|k| {
            let a = k as f32 / n as f32 * std::f32::consts::TAU;
            Vec2::new(a.cos(), a.sin())
        })
        .collect()
}

/// A circle fitted to a photographed ball, with how well the image supports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallFit {
    /// Centre in pixels of the image (pixel i spans [i, i + 1]).
    pub centre: Vec2,
    /// Radius in pixels.
    pub radius: f32,
    /// RMS distance (pixels of the image) between the circle and the rim edge found on it,
    /// over the rays of [`Self::coverage`].
    pub residual: f32,
    /// The fraction of [`FIT_RAYS`] rays from the centre whose strongest radial edge within
    /// ±[`FIT_WINDOW`] is a clear one lying on the circle (within one pixel of the finest
    /// level): the share of the rim the image shows.
    pub coverage: f32,
}

/// Rays cast from the fitted centre to measure a fit.
pub const FIT_RAYS: usize = 360;
/// The smallest accepted coverage. Measured: the real ball photos 51 % (room.jpg) and 66 %
/// (lamp.jpg); lat-long maps 12–26 % (Debevec's grace, Blender's city, night, studio);
/// edges at random offsets would give 3/13 ≈ 23 %.
pub const MIN_COVERAGE: f32 = 0.4;
/// Half-width (pixels of the finest level) of the window each ray searches for the rim.
pub const FIT_WINDOW: i32 = 6;

impl Edges {
    /// Along [`FIT_RAYS`] rays from `c`, the offset from radius `r` of the strongest radial
    /// edge within ±[`FIT_WINDOW`]; returns (RMS offset, fraction) of the rays whose edge is
    /// clear (half the clipping level) and within one pixel of the circle.
    fn residual(&self, c: Vec2, r: f32) -> (f32, f32) {
        let mut sq = 0.0;
        let mut found = 0;
        for k in 0..FIT_RAYS {
            let a = k as f32 / FIT_RAYS as f32 * std::f32::consts::TAU;
            let dir = Vec2::new(a.cos(), a.sin());
            let mut best = (0.0f32, 0i32);
            for t in -FIT_WINDOW..=FIT_WINDOW {
                let p = c + dir * (r + t as f32);
                let (x, y) = (p.x as isize, p.y as isize);
                if x < 1 || y < 1 || x >= self.w as isize - 1 || y >= self.h as isize - 1 {
                    continue;
                }
                let i = y as usize * self.w + x as usize;
                let g = (self.gx[i] * dir.x + self.gy[i] * dir.y).abs();
                if g > best.0 {
                    best = (g, t);
                }
            }
            if best.0 >= 0.5 * self.clip && best.1.abs() <= 1 {
                sq += (best.1 * best.1) as f32;
                found += 1;
            }
        }
        let rms = if found > 0 {
            (sq / found as f32).sqrt()
        } else {
            f32::INFINITY
        };
        (rms, found as f32 / FIT_RAYS as f32)
    }
}

/// Finds the ball's circle: returns (centre, radius) in pixels of `img`, or an error (with
/// the fit's figures) when the image shows no clear circle ([`fit_ball`]).
pub fn detect_ball(img: &Image) -> Result<(Vec2, f32)> {
    let fit = fit_ball(img)?;
    Ok((fit.centre, fit.radius))
}

/// Fits the ball's circle and measures the fit; an error when the best circle is not a clear
/// one: fewer than [`MIN_COVERAGE`] of the rays find the rim on it (a lat-long map, a
/// landscape: edges everywhere, none round), or it is smaller than a quarter of the frame's
/// shorter half side.
pub fn fit_ball(img: &Image) -> Result<BallFit> {
    if img.width < 32 || img.height < 32 {
        bail!(
            "image {}×{} is too small to find a ball in",
            img.width,
            img.height
        );
    }
    let half = img.width.min(img.height) as f32 * 0.5;
    let centre = Vec2::new(img.width as f32, img.height as f32) * 0.5;
    // Coarse: the ball is at least a quarter of the frame and roughly centred.
    let full = grey(img);
    let (iw, ih) = (img.width, img.height);
    let (g, w, h, f) = downsample(&full, iw, ih, 160);
    let mut e = Edges::new(&g, w, h);
    let (c, r, _) = e.search(
        centre / f,
        0.3 * half / f,
        0.25 * half / f,
        1.05 * half / f,
        2.0,
    );
    let (c, r, _) = e.search(c, 2.0, r - 2.0, r + 2.0, 1.0);
    // Refine: each finer level searches ±2 pixels of the previous level around the estimate.
    let (mut c, mut r, mut f_prev) = (c * f, r * f, f);
    for side in [512, 1536] {
        let (g, w, h, f) = downsample(&full, iw, ih, side);
        if f >= f_prev {
            continue;
        }
        let e2 = Edges::new(&g, w, h);
        let span = 2.0 * f_prev / f;
        let (c2, r2, s) = e2.search(c / f, span, r / f - span, r / f + span, 1.0);
        if s <= 0.0 {
            break;
        }
        (c, r, f_prev, e) = (c2 * f, r2 * f, f, e2);
    }
    let (residual, coverage) = e.residual(c / f_prev, r / f_prev);
    let fit = BallFit {
        centre: c,
        radius: r,
        residual: residual * f_prev,
        coverage,
    };
    let msg = || {
        format!(
            "best circle: centre ({:.1}, {:.1}), radius {:.1} px (need ≥ {:.1}); rim found on {:.0} % of it (need ≥ {:.0} %), residual {:.2} px",
            c.x,
            c.y,
            r,
            (0.25 * half).max(8.0),
            100.0 * coverage,
            100.0 * MIN_COVERAGE,
            residual * f_prev,
        )
    };
    // The search's own prior: a ball fills at least a quarter of the frame's shorter half
    // side (a small round blob in a map — a sun, a lamp — is not a ball photo).
    if r < (0.25 * half).max(8.0) || coverage < MIN_COVERAGE {
        bail!("no clear ball in the image ({})", msg());
    }
    Ok(fit)
}
