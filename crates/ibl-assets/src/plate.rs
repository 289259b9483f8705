//! The background plate of `scenes/insert.toml`: the shipped sky seen through the scene's own
//! camera, standing in for the photograph a probe would be captured beside (the map's lower
//! half, its dark ground, is the "real floor" the scene's catcher stands in for).

use crate::sky;
use anyhow::Result;
use ibl_core::{Rgb, Vec3};
use ibl_image::Image;
use std::path::Path;

/// A pinhole camera as a scene file's `[camera]` gives it (`up` = +Y).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateCamera {
    /// Eye position.
    pub from: [f32; 3],
    /// Point looked at.
    pub to: [f32; 3],
    /// Vertical field of view, degrees.
    pub fov_y: f32,
    /// Film width in pixels.
    pub width: usize,
    /// Film height in pixels.
    pub height: usize,
}

/// The camera of `scenes/insert.toml` (the scene file says the same; a test holds them equal).
pub const INSERT_CAMERA: PlateCamera = PlateCamera {
    from: [0.0, 1.1, 4.6],
    to: [0.0, 0.45, 0.0],
    fov_y: 32.0,
    width: 480,
    height: 270,
};

/// Sub-samples per pixel edge: the plate is the mean over a 4 × 4 grid in each pixel, as a
/// photograph integrates its pixel.
const GRID: usize = 4;

/// The direction of film point (`sx`, `sy`) (pixels, from the top-left) of `cam`: the
/// renderer's pinhole mapping (docs/conventions.md).
fn direction(cam: &PlateCamera, sx: f32, sy: f32) -> Vec3 {
    let from = Vec3::from(cam.from);
    let forward = (Vec3::from(cam.to) - from).normalize();
    let right = forward.cross(Vec3::Y).normalize();
    let up = right.cross(forward);
    let half = (cam.fov_y.to_radians() * 0.5).tan();
    let step = 2.0 * half / cam.height as f32;
    let x = sx * step - step * cam.width as f32 * 0.5;
    let y = half - sy * step;
    (forward + right * x + up * y).normalize()
}

/// The texel of a lat-long map (OpenEXR convention, docs/envmap.md) seen along `d`.
fn texel(map: &Image, d: Vec3) -> Rgb {
    let u = 0.5 - d.x.atan2(d.z) / std::f32::consts::TAU;
    let v = d.y.clamp(-1.0, 1.0).acos() / std::f32::consts::PI;
    let i = ((u * map.width as f32) as usize).min(map.width - 1);
    let j = ((v * map.height as f32) as usize).min(map.height - 1);
    map.get(i, j).truncate()
}

/// `map` seen through `cam`: each pixel the mean of its sub-samples' texels (linear RGB,
/// alpha 1).
pub fn plate(map: &Image, cam: &PlateCamera) -> Result<Image> {
    let mut img = Image::new(cam.width, cam.height)?;
    for y in 0..cam.height {
        for x in 0..cam.width {
            let mut c = Rgb::ZERO;
            for k in 0..GRID * GRID {
                let sx = x as f32 + ((k % GRID) as f32 + 0.5) / GRID as f32;
                let sy = y as f32 + ((k / GRID) as f32 + 0.5) / GRID as f32;
                c += texel(map, direction(cam, sx, sy));
            }
            img.set(x, y, (c / (GRID * GRID) as f32).extend(1.0));
        }
    }
    Ok(img)
}

/// Writes the plate of `scenes/insert.toml` (the shipped sky through [`INSERT_CAMERA`]) as an
/// 8-bit sRGB PNG, as a photograph would be.
pub fn write_insert_plate(path: &Path) -> Result<()> {
    let map = sky::sky(crate::SKY_WIDTH)?;
    ibl_image::write(path, &plate(&map, &INSERT_CAMERA)?, &Default::default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plate_shows_the_map_where_the_camera_looks() {
        // A map of two halves (sky 1, ground 0.25): a level camera's plate is sky above the
        // middle row and ground below it.
        let mut map = Image::new(64, 32).unwrap();
        for j in 0..32 {
            for i in 0..64 {
                let c = if j < 16 { 1.0 } else { 0.25 };
                map.set(i, j, Rgb::splat(c).extend(1.0));
            }
        }
        let cam = PlateCamera {
            from: [0.0, 1.0, 0.0],
            to: [0.0, 1.0, -1.0],
            fov_y: 40.0,
            width: 8,
            height: 6,
        };
        let p = plate(&map, &cam).unwrap();
        assert_eq!(p.get(3, 0).x, 1.0);
        assert_eq!(p.get(3, 5).x, 0.25);
        // The camera's axis is the forward direction; the film's top is up.
        let d = direction(&cam, 4.0, 3.0);
        assert!((d - Vec3::NEG_Z).length() < 1e-6, "{d}");
        assert!(direction(&cam, 4.0, 0.0).y > 0.0);
    }
}
