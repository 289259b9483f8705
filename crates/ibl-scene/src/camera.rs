//! The camera: pinhole (perspective) or orthographic, and the lens maths that matches it to
//! a photograph (focal length and sensor width, from a scene file or a plate's EXIF).
//!
//! Conventions: image right = forward × up; pixel (0, 0) is the top-left; a pixel covers the
//! unit square `[x, x+1) × [y, y+1)` of raster space, and samples are jittered inside it (a box
//! filter over the footprint).

use anyhow::{Result, bail};
use ibl_core::{Ray, Vec2, Vec3};
use ibl_image::PhotoExif;
use std::fmt;

/// Largest accepted image side and pixel count: beyond these a render is a typo, not a wish,
/// and the film allocation itself would be the failure.
pub const MAX_SIDE: u32 = 65_536;
/// See [`MAX_SIDE`].
pub const MAX_PIXELS: u64 = 1 << 28;

/// How the camera maps the film to rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// A pinhole at `from` with the vertical field of view [`Camera::fov_y_deg`].
    Perspective,
    /// Parallel rays along `forward`, starting on the plane through `from` (nothing behind it
    /// is seen); the film spans `2·ymag` scene units vertically (glTF's `ymag`, a half
    /// height) and as much horizontally as square pixels give.
    Orthographic {
        /// Half the film's height, scene units.
        ymag: f32,
    },
}

/// A lens: focal length and sensor (film-back) width, millimetres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lens {
    /// Focal length, mm.
    pub focal_mm: f64,
    /// Width of the sensor area the image covers, mm.
    pub sensor_width_mm: f64,
}

impl Lens {
    /// The vertical field of view in degrees for a `width × height` film: the sensor's height
    /// is `sensor_width · height / width` (square pixels), fov_y = 2·atan(height / 2f),
    /// computed in f64 and rounded to f32 once (a scene giving this `fov_y` renders the same
    /// image bit for bit).
    pub fn fov_y_deg(&self, width: u32, height: u32) -> f32 {
        let sensor_h = self.sensor_width_mm * f64::from(height) / f64::from(width);
        (2.0 * (sensor_h / (2.0 * self.focal_mm)).atan()).to_degrees() as f32
    }

    /// The lens a photo's EXIF records, for an image of `width × height` pixels, and the tags
    /// it came from: FocalLength with the focal-plane resolution (sensor width = the camera's
    /// PixelXDimension, else `width`, over FocalPlaneXResolution, times the unit), else
    /// FocalLengthIn35mmFilm (the same *diagonal* field as on a 36 × 24 mm frame, CIPA
    /// DC-008's definition: sensor width = 43.27 mm · a / √(1 + a²) for the image's aspect
    /// a). `None` when neither is recorded, or the sensor width they give is absurd (outside
    /// 0.5–200 mm).
    pub fn from_exif(
        exif: &PhotoExif,
        width: usize,
        height: usize,
    ) -> Option<(Lens, &'static str)> {
        let plausible = |l: Lens| {
            (0.5..=200.0).contains(&l.sensor_width_mm) && l.focal_mm.is_finite() && l.focal_mm > 0.0
        };
        if let (Some(f), Some(xres), Some(unit)) = (
            exif.focal_length,
            exif.focal_plane_x_resolution,
            exif.focal_plane_unit_mm,
        ) {
            let pixels = exif.pixel_x_dimension.unwrap_or(width as f64);
            let lens = Lens {
                focal_mm: f,
                sensor_width_mm: pixels / xres * unit,
            };
            if plausible(lens) {
                return Some((lens, "FocalLength, FocalPlaneXResolution"));
            }
        }
        let f35 = exif.focal_length_35mm?;
        let aspect = width as f64 / height as f64;
        let diagonal_35mm = (36.0f64 * 36.0 + 24.0 * 24.0).sqrt();
        let lens = Lens {
            focal_mm: f35,
            sensor_width_mm: diagonal_35mm * aspect / (1.0 + aspect * aspect).sqrt(),
        };
        plausible(lens).then_some((lens, "FocalLengthIn35mmFilm"))
    }
}

/// Where a camera's field of view came from: the render's summary line says which was used.
#[derive(Clone, Debug, PartialEq)]
pub enum FieldOfView {
    /// The default (40°), nothing said otherwise.
    Default,
    /// `[camera] fov_y`.
    FovY,
    /// `[camera] focal_length` and `sensor_width`.
    Lens(Lens),
    /// The background plate's EXIF (the tags named).
    PlateExif(Lens, &'static str),
    /// The model file's (glTF) camera.
    Model,
}

/// A camera: pose, projection and film.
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
    /// Full vertical field of view, degrees (perspective only).
    pub fov_y_deg: f32,
    /// Perspective or orthographic.
    pub projection: Projection,
    /// Where the field of view came from (for reports; rays do not depend on it).
    pub field: FieldOfView,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Screen-plane extent per pixel, (2·tan(fov/2)·aspect/width, 2·tan(fov/2)/height) (for
    /// an orthographic camera, 2·ymag in place of 2·tan(fov/2)): the per-ray mapping is then
    /// multiplications only.
    pixel_step: Vec2,
    /// Half the screen plane's extent at distance 1, (tan(fov/2)·aspect, tan(fov/2)) (for an
    /// orthographic camera, (ymag·aspect, ymag) on the camera's plane).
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
        if !(0.0..180.0).contains(&fov_y_deg) || fov_y_deg == 0.0 {
            bail!("camera: fov_y = {fov_y_deg} is not in (0, 180) degrees");
        }
        let tan_half = (fov_y_deg.to_radians() * 0.5).tan();
        let mut camera = Self::framed(from, forward, up, tan_half, width, height)?;
        camera.fov_y_deg = fov_y_deg;
        Ok(camera)
    }

    /// An orthographic camera on the plane through `from`, looking along `forward`, its film
    /// `2·ymag` high (scene units).
    pub fn orthographic(
        from: Vec3,
        forward: Vec3,
        up: Vec3,
        ymag: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        if !(ymag.is_finite() && ymag > 0.0) {
            bail!("camera: orthographic ymag = {ymag} must be positive and finite");
        }
        let mut camera = Self::framed(from, forward, up, ymag, width, height)?;
        camera.projection = Projection::Orthographic { ymag };
        Ok(camera)
    }

    /// A perspective camera whose film reaches `half_height` up at distance 1 (the tangent of
    /// half the field), with `fov_y_deg` still to set; shared by both projections.
    fn framed(
        from: Vec3,
        forward: Vec3,
        up: Vec3,
        half_height: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera> {
        if !(from.is_finite() && forward.is_finite() && up.is_finite()) {
            bail!("camera: position, direction and up must be finite");
        }
        let forward = forward.normalize_or_zero();
        let right = forward.cross(up).normalize_or_zero();
        if forward == Vec3::ZERO || right == Vec3::ZERO {
            bail!("camera: the up vector {up} is zero or parallel to the viewing direction");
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
        let half_extent = Vec2::new(half_height * (width as f32 / height as f32), half_height);
        Ok(Camera {
            from,
            forward,
            right,
            up,
            fov_y_deg: 0.0,
            projection: Projection::Perspective,
            field: FieldOfView::Default,
            width,
            height,
            pixel_step: 2.0 * half_extent / Vec2::new(width as f32, height as f32),
            half_extent,
        })
    }

    /// The same camera at another resolution (keeping the vertical field of view, the lens,
    /// or the orthographic film height).
    pub fn with_resolution(&self, width: u32, height: u32) -> Result<Camera> {
        let (from, forward, up) = (self.from, self.forward, self.up);
        let mut camera = match (self.projection, &self.field) {
            // A lens keeps its focal length and sensor width: the sensor height, hence
            // fov_y, follows the new aspect.
            (Projection::Perspective, FieldOfView::Lens(l) | FieldOfView::PlateExif(l, _)) => {
                Self::with_direction(from, forward, up, l.fov_y_deg(width, height), width, height)
            }
            (Projection::Perspective, _) => {
                Self::with_direction(from, forward, up, self.fov_y_deg, width, height)
            }
            (Projection::Orthographic { ymag }, _) => {
                Self::orthographic(from, forward, up, ymag, width, height)
            }
        }?;
        camera.field = self.field.clone();
        Ok(camera)
    }

    /// One line for the render summary: the projection and where its field came from.
    pub fn describe(&self) -> String {
        match self.projection {
            Projection::Orthographic { ymag } => format!(
                "orthographic {} x {} (glTF camera)",
                2.0 * self.half_extent.x,
                2.0 * ymag
            ),
            Projection::Perspective => format!("fov_y {:.2}° ({})", self.fov_y_deg, self.field),
        }
    }

    /// The ray through raster position `(x + j.x, y + j.y)`, `j` in [0, 1)².
    #[inline]
    pub fn ray(&self, x: u32, y: u32, j: Vec2) -> Ray {
        let sx = (x as f32 + j.x) * self.pixel_step.x - self.half_extent.x;
        let sy = self.half_extent.y - (y as f32 + j.y) * self.pixel_step.y;
        match self.projection {
            Projection::Perspective => {
                let d = (self.forward + self.right * sx + self.up * sy).normalize();
                Ray::new(self.from, d, f32::INFINITY)
            }
            Projection::Orthographic { .. } => {
                let o = self.from + self.right * sx + self.up * sy;
                Ray::new(o, self.forward, f32::INFINITY)
            }
        }
    }

    /// [`Camera::ray`] for each of `j` at pixel `(x, y)`, bit for bit, computed a step for all
    /// lanes at a time (a renderer's group of camera samples: the arithmetic becomes vector
    /// instructions over the lanes, the square root and division included).
    #[inline]
    pub fn rays<const N: usize>(&self, x: u32, y: u32, j: &[Vec2; N]) -> [Ray; N] {
        let (mut sx, mut sy) = ([0.0f32; N], [0.0f32; N]);
        for k in 0..N {
            sx[k] = (x as f32 + j[k].x) * self.pixel_step.x - self.half_extent.x;
            sy[k] = self.half_extent.y - (y as f32 + j[k].y) * self.pixel_step.y;
        }
        // `a + b * sx + c * sy` per axis, as Vec3's operators compute it.
        let plane = |a: f32, b: f32, c: f32| -> [f32; N] {
            std::array::from_fn(|k| a + b * sx[k] + c * sy[k])
        };
        let (f, r, u) = (self.forward, self.right, self.up);
        match self.projection {
            Projection::Perspective => {
                let (dx, dy, dz) = (
                    plane(f.x, r.x, u.x),
                    plane(f.y, r.y, u.y),
                    plane(f.z, r.z, u.z),
                );
                let mut inv = [0.0f32; N];
                for k in 0..N {
                    // Vec3::normalize: times the reciprocal of the length.
                    inv[k] = 1.0 / (dx[k] * dx[k] + dy[k] * dy[k] + dz[k] * dz[k]).sqrt();
                }
                std::array::from_fn(|k| {
                    let d = Vec3::new(dx[k] * inv[k], dy[k] * inv[k], dz[k] * inv[k]);
                    Ray::new(self.from, d, f32::INFINITY)
                })
            }
            Projection::Orthographic { .. } => {
                let o = self.from;
                let (ox, oy, oz) = (
                    plane(o.x, r.x, u.x),
                    plane(o.y, r.y, u.y),
                    plane(o.z, r.z, u.z),
                );
                std::array::from_fn(|k| {
                    Ray::new(Vec3::new(ox[k], oy[k], oz[k]), self.forward, f32::INFINITY)
                })
            }
        }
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

impl fmt::Display for FieldOfView {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FieldOfView::Default => write!(f, "default"),
            FieldOfView::FovY => write!(f, "[camera] fov_y"),
            FieldOfView::Lens(l) => write!(
                f,
                "[camera] focal_length {} mm, sensor_width {} mm",
                l.focal_mm, l.sensor_width_mm
            ),
            FieldOfView::PlateExif(l, tags) => write!(
                f,
                "plate EXIF {tags}: {:.1} mm on a {:.2} mm-wide sensor",
                l.focal_mm, l.sensor_width_mm
            ),
            FieldOfView::Model => write!(f, "model camera"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_rays_are_the_rays() {
        let from = Vec3::new(0.3, 1.2, 3.2);
        let look = Camera::look_at(from, Vec3::new(0.0, 0.45, 0.1), Vec3::Y, 40.0, 256, 192);
        let ortho = Camera::orthographic(from, Vec3::new(-0.2, -0.3, -1.0), Vec3::Y, 1.7, 64, 96);
        for c in [look.unwrap(), ortho.unwrap()] {
            let mut h = 0x1234_5678u32;
            for (x, y) in [(0, 0), (255, 191), (63, 95), (17, 40)] {
                let j: [Vec2; 8] = std::array::from_fn(|k| {
                    h = ibl_core::hash::hash_u32(h ^ k as u32);
                    let edge = [0.0, 0.999_999_94][k % 2];
                    let v = (h >> 8) as f32 / 16_777_216.0;
                    if k < 2 {
                        Vec2::splat(edge)
                    } else {
                        Vec2::new(v, 1.0 - v)
                    }
                });
                let rays = c.rays(x, y, &j);
                for k in 0..8 {
                    let r = c.ray(x, y, j[k]);
                    assert_eq!(
                        (rays[k].o, rays[k].d),
                        (r.o, r.d),
                        "pixel ({x}, {y}), lane {k}"
                    );
                    assert_eq!((rays[k].tmin, rays[k].tmax), (r.tmin, r.tmax));
                }
            }
        }
    }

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
    fn lens_gives_its_field_of_view() {
        // 50 mm on a 36 × 24 mm frame (a 3:2 film): fov_y = 2·atan(12/50).
        let lens = Lens {
            focal_mm: 50.0,
            sensor_width_mm: 36.0,
        };
        let want = (2.0 * (12.0f64 / 50.0).atan()).to_degrees();
        assert!((lens.fov_y_deg(1500, 1000) as f64 - want).abs() < 1e-5);
        // The horizontal field on the film is the lens's: 2·atan(18/50).
        let c = Camera::with_direction(
            Vec3::ZERO,
            -Vec3::Z,
            Vec3::Y,
            lens.fov_y_deg(300, 200),
            300,
            200,
        )
        .unwrap();
        let edge = c.ray(0, 100, Vec2::new(0.0, 0.0)).d;
        assert!(((-edge.x / -edge.z) as f64 - 18.0 / 50.0).abs() < 1e-5);
    }

    #[test]
    fn lens_from_exif_tags() {
        // A 23.5 mm-wide APS-C sensor recording 6000 px: FocalPlaneXResolution in px/cm.
        let exif = PhotoExif {
            focal_length: Some(35.0),
            focal_plane_x_resolution: Some(6000.0 / 2.35),
            focal_plane_unit_mm: Some(10.0),
            pixel_x_dimension: Some(6000.0),
            focal_length_35mm: Some(52.0),
            ..Default::default()
        };
        // The plate was reduced to 1500 px: the camera's own width still sizes the sensor.
        let (lens, tags) = Lens::from_exif(&exif, 1500, 1000).unwrap();
        assert_eq!(tags, "FocalLength, FocalPlaneXResolution");
        assert_eq!(lens.focal_mm, 35.0);
        assert!((lens.sensor_width_mm - 23.5).abs() < 1e-9);
        // Without the focal plane: the 35 mm equivalent, diagonal-matched. On a 3:2 image that
        // is exactly the 36 mm frame.
        let only35 = PhotoExif {
            focal_length_35mm: Some(52.0),
            ..Default::default()
        };
        let (lens, tags) = Lens::from_exif(&only35, 1500, 1000).unwrap();
        assert_eq!(tags, "FocalLengthIn35mmFilm");
        assert_eq!(lens.focal_mm, 52.0);
        assert!((lens.sensor_width_mm - 36.0).abs() < 1e-9);
        // 4:3: same diagonal (43.27 mm), width 4/5 of it.
        let (lens, _) = Lens::from_exif(&only35, 4000, 3000).unwrap();
        assert!((lens.sensor_width_mm - 0.8 * 1872f64.sqrt()).abs() < 1e-9);
        assert!(Lens::from_exif(&PhotoExif::default(), 100, 100).is_none());
        // A focal-plane resolution giving a 6 m sensor is garbage: the 35 mm tag is used.
        let garbage = PhotoExif {
            focal_plane_x_resolution: Some(1.0),
            ..exif
        };
        assert_eq!(
            Lens::from_exif(&garbage, 1500, 1000).unwrap().1,
            "FocalLengthIn35mmFilm"
        );
    }

    #[test]
    fn orthographic_rays_are_parallel_on_a_grid() {
        // ymag 4 on a 64 × 32 film: 0.25 units per pixel, ±8 × ±4 units.
        let c = Camera::orthographic(Vec3::new(1.0, 2.0, 10.0), -Vec3::Z, Vec3::Y, 4.0, 64, 32)
            .unwrap();
        for (x, y) in [(0, 0), (63, 31), (10, 20)] {
            let r = c.ray(x, y, Vec2::splat(0.5));
            assert_eq!(r.d, -Vec3::Z);
            let want = Vec3::new(
                1.0 + (x as f32 + 0.5) * 0.25 - 8.0,
                2.0 + 4.0 - (y as f32 + 0.5) * 0.25,
                10.0,
            );
            assert_eq!(r.o, want, "pixel {x},{y}");
        }
        let half = c.with_resolution(32, 32).unwrap();
        assert_eq!(half.projection, Projection::Orthographic { ymag: 4.0 });
        assert_eq!(half.ray(0, 0, Vec2::ZERO).o, Vec3::new(-3.0, 6.0, 10.0));
        assert!(Camera::orthographic(Vec3::ZERO, -Vec3::Z, Vec3::Y, 0.0, 8, 8).is_err());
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
