//! The default scenes' HDR sky: gradient, haze, soft clouds, a dark ground, and a small sun
//! about 100 000× brighter than the sky (the "small bright source" the strategies are compared
//! on).

use anyhow::Result;
use ibl_core::{Rgb, Vec2, Vec3};
use ibl_image::Image;
use std::path::Path;

/// The sun's direction in the default sky (toward the sun): high in the back-left, so the
/// spheres cast contact shadows toward the camera-right.
pub const SUN_DIR: Vec3 = Vec3::new(-0.45, 0.62, -0.64);
/// The sun's angular radius (degrees).
const SUN_RADIUS_DEG: f32 = 1.6;

/// Direction (OpenEXR lat-long convention) of texel centre (i, j) of a w × h map.
fn latlong_dir(i: usize, j: usize, w: usize, h: usize) -> Vec3 {
    let (u, v) = ((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
    let phi = (0.5 - u) * std::f32::consts::TAU;
    let theta = v * std::f32::consts::PI;
    Vec3::new(
        theta.sin() * phi.sin(),
        theta.cos(),
        theta.sin() * phi.cos(),
    )
}

fn hash2(x: i32, y: i32) -> f32 {
    let h = ibl_core::hash::hash_words(&[x as u32, y as u32, 17]);
    h as f32 / u32::MAX as f32
}

/// Smooth value noise, tiling in x with period `px`.
fn value_noise(p: Vec2, px: i32) -> f32 {
    let (x0, y0) = (p.x.floor(), p.y.floor());
    let (fx, fy) = (p.x - x0, p.y - y0);
    let s = |t: f32| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(fx), s(fy));
    let at = |x: i32, y: i32| hash2(x.rem_euclid(px), y);
    let (x0, y0) = (x0 as i32, y0 as i32);
    let a = at(x0, y0) + (at(x0 + 1, y0) - at(x0, y0)) * sx;
    let b = at(x0, y0 + 1) + (at(x0 + 1, y0 + 1) - at(x0, y0 + 1)) * sx;
    a + (b - a) * sy
}

/// The sky's radiance in direction `d` (texel (i, j) of a w × h map, for the noise).
fn radiance(d: Vec3, i: usize, j: usize, w: usize, h: usize) -> Rgb {
    if d.y < 0.0 {
        // Ground: dark, warm, slightly varying.
        let uv = Vec2::new(i as f32 / w as f32 * 64.0, j as f32 / h as f32 * 32.0);
        return Rgb::new(0.22, 0.18, 0.13)
            * (0.7 + 0.6 * value_noise(uv, 64))
            * (0.4 + 0.6 * (-d.y).powf(0.3));
    }
    let sun = SUN_DIR.normalize();
    if d.dot(sun) >= SUN_RADIUS_DEG.to_radians().cos() {
        return Rgb::new(2_400.0, 2_150.0, 1_800.0);
    }
    let zenith = Rgb::new(0.18, 0.32, 0.75);
    let horizon = Rgb::new(0.75, 0.8, 0.9);
    let t = d.y.powf(0.45);
    let mut c = horizon * (1.0 - t) + zenith * t;
    // Clouds: fBm over the sky's azimuth/elevation, thicker toward the horizon.
    let uv = Vec2::new(i as f32 / w as f32 * 24.0, j as f32 / h as f32 * 12.0);
    let n = value_noise(uv, 24) * 0.5
        + value_noise(uv * 2.0, 48) * 0.3
        + value_noise(uv * 4.0, 96) * 0.2;
    let cloud = ((n - 0.55) * 4.0).clamp(0.0, 1.0) * (1.0 - d.y).powf(0.5);
    c = c * (1.0 - cloud) + Rgb::splat(1.1) * cloud;
    // Forward-scattering glow around the sun.
    let g = d.dot(sun).max(0.0);
    c + Rgb::new(1.0, 0.85, 0.6) * (2.5 * g.powi(64) + 0.4 * g.powi(8))
}

/// The sky as a `w` × `w`/2 lat-long image (linear RGB, alpha 1).
pub fn sky(w: usize) -> Result<Image> {
    let h = w / 2;
    let mut img = Image::new(w, h)?;
    for j in 0..h {
        for i in 0..w {
            let c = radiance(latlong_dir(i, j, w, h), i, j, w, h);
            img.set(i, j, c.extend(1.0));
        }
    }
    Ok(img)
}

/// Writes [`sky`]`(w)` to `path` (any format [`ibl_image::write`] knows; the scenes use `.hdr`).
pub fn write_sky(path: &Path, w: usize) -> Result<()> {
    ibl_image::write(path, &sky(w)?, &Default::default())
}
