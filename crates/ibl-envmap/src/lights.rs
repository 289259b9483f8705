//! Light extraction: the compact bright regions of a lat-long map (a sun, lamps) as disc
//! lights at infinity, and the map with those regions filled in from their surroundings, so
//! that map + lights carry the same light as the map alone.
//!
//! A region is a connected set (8-neighbours, wrapping in φ) of texels brighter than the
//! threshold, grown by one texel for the halo a lens and the bilinear lookup spread around
//! it. Its light points at the region's luminance-weighted centroid, has the angular radius
//! of a disc of the thresholded region's solid angle, and carries exactly the power the region
//! has above its filled-in surroundings: Σ (L − L_fill) Ω over the grown region. The fill is
//! push-pull (a pyramid of weighted means, pulled back down) smoothed by diffusion.

use crate::latlong;
use anyhow::{Result, bail};
use glam::{Vec2, Vec3, Vec4};
use ibl_core::luminance;
use ibl_image::Image;

/// What to look for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtractOptions {
    /// Luminance above which a texel belongs to a light; `None`: 10 × the map's mean
    /// (solid-angle weighted) luminance.
    pub threshold: Option<f32>,
    /// The most lights to extract (the most powerful first).
    pub max_lights: usize,
    /// Regions wider than this (degrees, as a disc's half-angle) are left in the map: they are
    /// bright sky or walls, not a light.
    pub max_radius_deg: f32,
    /// Multiplies each light's radiance (a clipped LDR light boosted to a known level).
    pub scale: f32,
}

impl Default for ExtractOptions {
    fn default() -> Self {
        ExtractOptions {
            threshold: None,
            max_lights: 4,
            max_radius_deg: 10.0,
            scale: 1.0,
        }
    }
}

/// One extracted disc light (world directions, as the map's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscLight {
    /// Toward the disc's centre (unit).
    pub direction: Vec3,
    /// Half-angle of the disc, degrees.
    pub angular_radius_deg: f32,
    /// Uniform radiance inside the disc (RGB).
    pub radiance: Vec3,
    /// Texels of the grown region.
    pub texels: usize,
}

impl DiscLight {
    /// The light's power ∫L dω = radiance × the disc's solid angle.
    pub fn power(&self) -> Vec3 {
        let c = self.angular_radius_deg.to_radians().cos();
        self.radiance * (std::f32::consts::TAU * (1.0 - c))
    }
}

/// The lights found and the map without them.
#[derive(Clone, Debug)]
pub struct Extraction {
    /// The lights, most powerful first.
    pub lights: Vec<DiscLight>,
    /// The map with the lights' regions filled in.
    pub cleaned: Image,
    /// The threshold used.
    pub threshold: f32,
}

/// Solid angle of one texel in row `j` of a `w × h` lat-long map (our centred placement).
fn texel_solid_angle(j: usize, w: usize, h: usize) -> f32 {
    latlong::cell_solid_angle(
        0.0,
        1.0 / w as f32,
        j as f32 / h as f32,
        (j + 1) as f32 / h as f32,
    )
}

/// The 8-neighbours of texel `k` (wrapping in φ, not across the poles).
fn neighbours(k: usize, w: usize, h: usize) -> impl Iterator<Item = usize> {
    let (i, j) = ((k % w) as isize, (k / w) as isize);
    (-1isize..=1)
        .flat_map(move |dj| (-1isize..=1).map(move |di| (di, dj)))
        .filter(|&d| d != (0, 0))
        .filter_map(move |(di, dj)| {
            let jj = j + dj;
            (jj >= 0 && jj < h as isize)
                .then(|| jj as usize * w + (i + di).rem_euclid(w as isize) as usize)
        })
}

/// Connected regions of `mask`, as texel lists.
fn regions(mask: &[bool], w: usize, h: usize) -> Vec<Vec<usize>> {
    let mut seen = vec![false; mask.len()];
    let mut out = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        let mut stack = vec![start];
        let mut region = Vec::new();
        while let Some(k) = stack.pop() {
            region.push(k);
            for n in neighbours(k, w, h) {
                if mask[n] && !seen[n] {
                    seen[n] = true;
                    stack.push(n);
                }
            }
        }
        out.push(region);
    }
    out
}

/// Fills the texels where `known` is false from the others: push-pull (weighted 2×2 means up
/// a pyramid, then each level's holes take the bilinearly interpolated coarser level),
/// followed by diffusion over the holes.
pub fn fill_holes(px: &mut [Vec3], known: &[bool], w: usize, h: usize) {
    // Pyramid of (Σ w·v, Σ w) per level.
    let mut levels: Vec<(Vec<Vec4>, usize, usize)> = vec![(
        px.iter()
            .zip(known)
            .map(|(v, &k)| if k { v.extend(1.0) } else { Vec4::ZERO })
            .collect(),
        w,
        h,
    )];
    while levels.last().is_some_and(|l| l.1 > 1 && l.2 > 1) {
        let (ref d, lw, lh) = *levels.last().expect("non-empty");
        let (nw, nh) = (lw.div_ceil(2), lh.div_ceil(2));
        let mut next = vec![Vec4::ZERO; nw * nh];
        for j in 0..lh {
            for i in 0..lw {
                next[(j / 2) * nw + i / 2] += d[j * lw + i];
            }
        }
        levels.push((next, nw, nh));
    }
    // Pull: from the coarsest level down, each texel without full weight blends in the
    // interpolated coarser value.
    let mean = |v: Vec4| {
        if v.w > 0.0 {
            v.truncate() / v.w
        } else {
            Vec3::ZERO
        }
    };
    let top = levels.last().expect("non-empty");
    let total = top.0.iter().copied().fold(Vec4::ZERO, |a, b| a + b);
    let mut coarse: Vec<Vec3> = top
        .0
        .iter()
        .map(|&v| if v.w > 0.0 { mean(v) } else { mean(total) })
        .collect();
    let (mut cw, mut ch) = (top.1, top.2);
    for (d, lw, lh) in levels.iter().rev().skip(1) {
        let (lw, lh) = (*lw, *lh);
        let mut fine = vec![Vec3::ZERO; lw * lh];
        for j in 0..lh {
            for i in 0..lw {
                // Bilinear in the coarser level (its texel centres at fine 2i + 0.5).
                let x = ((i as f32 + 0.5) / 2.0 - 0.5).clamp(0.0, (cw - 1) as f32);
                let y = ((j as f32 + 0.5) / 2.0 - 0.5).clamp(0.0, (ch - 1) as f32);
                let (x0, y0) = (x as usize, y as usize);
                let (x1, y1) = ((x0 + 1).min(cw - 1), (y0 + 1).min(ch - 1));
                let (fx, fy) = (x - x0 as f32, y - y0 as f32);
                let c = |a: usize, b: usize| coarse[b * cw + a];
                let up = (c(x0, y0) * (1.0 - fx) + c(x1, y0) * fx) * (1.0 - fy)
                    + (c(x0, y1) * (1.0 - fx) + c(x1, y1) * fx) * fy;
                let v = d[j * lw + i];
                let a = v.w.min(1.0);
                fine[j * lw + i] = mean(v) * a + up * (1.0 - a);
            }
        }
        coarse = fine;
        (cw, ch) = (lw, lh);
    }
    for (k, p) in px.iter_mut().enumerate() {
        if !known[k] {
            *p = coarse[k];
        }
    }
    // Diffusion smooths the pyramid's blocks away inside the holes.
    let holes: Vec<usize> = (0..px.len()).filter(|&k| !known[k]).collect();
    for _ in 0..64 {
        for &k in &holes {
            let (mut acc, mut n) = (Vec3::ZERO, 0.0);
            for nb in neighbours(k, w, h) {
                acc += px[nb];
                n += 1.0;
            }
            px[k] = acc / n;
        }
    }
}

/// Finds the lights of a lat-long image (our centred texel placement) and fills them in.
pub fn extract_lights(img: &Image, opts: &ExtractOptions) -> Result<Extraction> {
    let (w, h) = (img.width, img.height);
    if w != 2 * h || h < 2 {
        bail!("light extraction needs a lat-long image (width = 2 × height), got {w}×{h}");
    }
    if !(opts.scale.is_finite() && opts.scale > 0.0) {
        bail!("light scale {} must be positive", opts.scale);
    }
    let omega: Vec<f32> = (0..h).map(|j| texel_solid_angle(j, w, h)).collect();
    let rgb: Vec<Vec3> = img.pixels.iter().map(|p| p.truncate()).collect();
    let lum: Vec<f32> = rgb.iter().map(|&c| luminance(c)).collect();
    let mean = lum
        .iter()
        .enumerate()
        .map(|(k, &l)| l * omega[k / w])
        .sum::<f32>()
        / (4.0 * std::f32::consts::PI);
    let threshold = opts.threshold.unwrap_or(10.0 * mean);
    if !(threshold.is_finite() && threshold > 0.0) {
        bail!("light threshold {threshold} must be positive (the map is black?)");
    }
    let dir = |k: usize| {
        latlong::uv_to_dir(Vec2::new(
            ((k % w) as f32 + 0.5) / w as f32,
            ((k / w) as f32 + 0.5) / h as f32,
        ))
    };
    let mask: Vec<bool> = lum.iter().map(|&l| l > threshold).collect();
    let mut found: Vec<(f32, Vec<usize>, f32)> = Vec::new(); // (power, region, solid angle)
    for region in regions(&mask, w, h) {
        let om: f32 = region.iter().map(|&k| omega[k / w]).sum();
        let alpha = (1.0 - om / std::f32::consts::TAU).clamp(-1.0, 1.0).acos();
        if alpha.to_degrees() > opts.max_radius_deg {
            continue;
        }
        let power: f32 = region.iter().map(|&k| lum[k] * omega[k / w]).sum();
        found.push((power, region, om));
    }
    found.sort_by(|a, b| b.0.total_cmp(&a.0));
    found.truncate(opts.max_lights);
    // Grow each region by one texel (the halo) and fill the union in.
    let mut known = vec![true; rgb.len()];
    let grown: Vec<Vec<usize>> = found
        .iter()
        .map(|(_, region, _)| {
            let mut g: Vec<usize> = region
                .iter()
                .flat_map(|&k| std::iter::once(k).chain(neighbours(k, w, h)))
                .collect();
            g.sort_unstable();
            g.dedup();
            g
        })
        .collect();
    for &k in grown.iter().flatten() {
        known[k] = false;
    }
    let mut filled = rgb.clone();
    fill_holes(&mut filled, &known, w, h);
    let lights = found
        .iter()
        .zip(&grown)
        .map(|((_, region, om), g)| {
            let centre: Vec3 = region.iter().map(|&k| dir(k) * lum[k] * omega[k / w]).sum();
            let excess: Vec3 = g.iter().map(|&k| (rgb[k] - filled[k]) * omega[k / w]).sum();
            let cone = *om;
            DiscLight {
                direction: centre.normalize_or(Vec3::Y),
                angular_radius_deg: (1.0 - cone / std::f32::consts::TAU).acos().to_degrees(),
                radiance: excess.max(Vec3::ZERO) / cone * opts.scale,
                texels: g.len(),
            }
        })
        .collect();
    let cleaned = Image::from_pixels(w, h, filled.iter().map(|c| c.extend(1.0)).collect())?;
    Ok(Extraction {
        lights,
        cleaned,
        threshold,
    })
}

/// The lights as `[[light]] type = "sun"` tables of a scene file (docs/scene-file.md).
pub fn lights_toml(lights: &[DiscLight]) -> String {
    let mut s = String::from(
        "# Lights extracted by envmap-convert extract-lights (disc lights at infinity).\n",
    );
    for l in lights {
        let (d, r) = (l.direction, l.radiance);
        s.push_str(&format!(
            "\n[[light]]\ntype = \"sun\"\ndirection = [{:?}, {:?}, {:?}]\nangular_radius = {:?}\nradiance = [{:?}, {:?}, {:?}]\n",
            d.x, d.y, d.z, l.angular_radius_deg, r.x, r.y, r.z
        ));
    }
    s
}
