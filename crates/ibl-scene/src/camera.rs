//! The pinhole camera.
//!
//! Conventions: image right = forward × up; pixel (0, 0) is the top-left; a pixel covers the
//! unit square `[x, x+1) × [y, y+1)` of raster space, and samples are jittered inside it (a box
//! filter over the footprint).

use anyhow::{Result, bail};
use ibl_core::{Ray, Vec2, Vec3};

/// Largest accepted image side and pixel count: beyond these a render is a typo, not a wish,
/// and the film allocation itself would be the failure.
pub const MAX_SIDE: u32 = 65_536;
/// See [`MAX_SIDE`].
pub const MAX_PIXELS: u64 = 1 << 28;

/// A pinhole camera with a vertical field of view.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub from: Vec3,
    /// Unit viewing direction.
    pub forward: Vec3,
    /// Unit image-right direction (forward × up).
    pub right: Vec3,
    /// Unit image-up direction, orthogonal to forward and right.
    pub up: Vec3,
    /// Full vertical field of view, degrees.
    pub fov_y_deg: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Screen-plane extent per pixel, (2·tan(fov/2)·aspect/width, 2·tan(fov/2)/height): the
    /// per-ray mapping is then multiplications only.
    pixel_step: Vec2,
    /// Half the screen plane's extent at distance 1, (tan(fov/2)·aspect, tan(fov/2)).
    half_extent: Vec2,
}

impl Camera {
    /// A camera at `from` looking at `to`, with `up` giving the image's vertical.
    pub fn look_at(
        from: Vec3,
        to: Vec3,
        up: Vec3,
        fov_y_deg: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        if !(from.is_finite() && to.is_finite() && up.is_finite()) {
            bail!("camera: from, to and up must be finite");
        }
        let forward = (to - from).normalize_or_zero();
        if forward == Vec3::ZERO {
            bail!("camera: `from` and `to` are the same point");
        }
        Self::with_direction(from, forward, up, fov_y_deg, width, height)
    }

    /// A camera at `from` looking along `forward`.
    pub fn with_direction(
        from: Vec3,
        forward: Vec3,
        up: Vec3,
        fov_y_deg: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        let forward = forward.normalize_or_zero();
        let right = forward.cross(up).normalize_or_zero();
        if forward == Vec3::ZERO || right == Vec3::ZERO {
            bail!("camera: the up vector {up} is zero or parallel to the viewing direction");
        }
        if !(0.0..180.0).contains(&fov_y_deg) || fov_y_deg == 0.0 {
            bail!("camera: fov_y = {fov_y_deg} is not in (0, 180) degrees");
        }
        if width == 0
            || height == 0
            || width > MAX_SIDE
            || height > MAX_SIDE
            || width as u64 * height as u64 > MAX_PIXELS
        {
            bail!(
                "camera: image size {width}x{height} is zero or absurd (at most {MAX_SIDE} per side and {MAX_PIXELS} pixels)"
            );
        }
        let up = right.cross(forward);
        let tan_half = (fov_y_deg.to_radians() * 0.5).tan();
        let half_extent = Vec2::new(tan_half * (width as f32 / height as f32), tan_half);
        Ok(Camera {
            from,
            forward,
            right,
            up,
            fov_y_deg,
            width,
            height,
            pixel_step: 2.0 * half_extent / Vec2::new(width as f32, height as f32),
            half_extent,
        })
    }

    /// The same camera at another resolution (keeping the vertical field of view).
    pub fn with_resolution(&self, width: u32, height: u32) -> Result<Camera> {
        Self::with_direction(
            self.from,
            self.forward,
            self.up,
            self.fov_y_deg,
            width,
            height,
        )
    }

    /// The ray through raster position `(x + j.x, y + j.y)`, `j` in [0, 1)².
    #[inline]
    pub fn ray(&self, x: u32, y: u32, j: Vec2) -> Ray {
        let sx = (x as f32 + j.x) * self.pixel_step.x - self.half_extent.x;
        let sy = self.half_extent.y - (y as f32 + j.y) * self.pixel_step.y;
        let d = (self.forward + self.right * sx + self.up * sy).normalize();
        Ray::new(self.from, d, f32::INFINITY)
    }

    /// The automatic camera: looking along −Z at a bounding sphere, fitted in the field of
    /// view (vertical, or horizontal when the image is taller than wide).
    pub fn auto(
        center: Vec3,
        radius: f32,
        fov_y_deg: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        let half_v = (fov_y_deg.to_radians() * 0.5).min(1.5);
        let aspect = width.max(1) as f32 / height.max(1) as f32;
        let half_h = (half_v.tan() * aspect).atan();
        let half = half_v.min(half_h);
        let radius = if radius > 0.0 { radius } else { 1.0 };
        let dist = radius / half.sin();
        Self::with_direction(
            center + Vec3::Z * dist,
            -Vec3::Z,
            Vec3::Y,
            fov_y_deg,
            width,
            height,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_and_centre() {
        let c = Camera::look_at(Vec3::ZERO, -Vec3::Z, Vec3::Y, 90.0, 200, 100).unwrap();
        // Image centre looks straight ahead.
        let r = c.ray(100, 50, Vec2::ZERO);
        assert!((r.d - -Vec3::Z).length() < 1e-6);
        // Top-left pixel corner: up and to the left (right = forward × up = +X).
        let tl = c.ray(0, 0, Vec2::ZERO).d;
        assert!(tl.x < 0.0 && tl.y > 0.0);
        // Vertical fov: the top edge is 45° above the axis.
        let top = c.ray(100, 0, Vec2::ZERO).d;
        assert!((top.y.atan2(-top.z).to_degrees() - 45.0).abs() < 1e-4);
        // Square pixels: the left edge is atan(2) away horizontally.
        assert!((tl.x / -tl.z + 2.0).abs() < 1e-5);
    }

    #[test]
    fn auto_camera_fits_the_sphere() {
        let c = Camera::auto(Vec3::new(1.0, 2.0, 3.0), 2.0, 40.0, 64, 64).unwrap();
        assert_eq!(c.forward, -Vec3::Z);
        let dist = (c.from - Vec3::new(1.0, 2.0, 3.0)).length();
        // The sphere's silhouette touches the top of the frame.
        assert!(((2.0f32 / dist).asin().to_degrees() - 20.0).abs() < 1e-3);
    }

    #[test]
    fn rejects_bad_cameras() {
        assert!(Camera::look_at(Vec3::ZERO, Vec3::ZERO, Vec3::Y, 40.0, 8, 8).is_err());
        assert!(Camera::look_at(Vec3::ZERO, Vec3::Y, Vec3::Y, 40.0, 8, 8).is_err());
        assert!(Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 0.0, 8, 8).is_err());
        assert!(Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 0, 8).is_err());
        assert!(Camera::look_at(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 100_000, 100_000).is_err());
    }
}
