//! What lights a scene, as the scene describes it: the environment (a constant sky or an image
//! file, placed and scaled) and the analytic lights. The integrator loads and samples them.

use ibl_core::Rgb;
use serde::Deserialize;
use std::path::PathBuf;

/// Where the environment's radiance comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvironmentSource {
    /// A uniform sky of this radiance.
    Constant(Rgb),
    /// An image file (path resolved against the scene file) in the given or inferred
    /// mapping (`latlong | cube | faces | cross | mirrorball | angular`).
    File {
        /// The image.
        path: PathBuf,
        /// Its parameterization, when the scene states it.
        mapping: Option<String>,
    },
}

/// The `[environment]` table: the captured light around the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentDesc {
    /// Constant or file.
    pub source: EnvironmentSource,
    /// Rotation about +Y, degrees, counter-clockwise seen from above.
    pub rotate_y: f32,
    /// Levelling rotation, degrees about world X, then Y, then Z (R = Rz·Ry·Rx, as an
    /// object's `rotate`), applied before `rotate_y`.
    pub rotate: [f32; 3],
    /// How to read a raw mirror-ball photo (all unset for any other map).
    pub ball: BallDesc,
    /// Radiance scale.
    pub scale: f32,
    /// Flip left-right.
    pub mirror: bool,
    /// Camera rays that miss show black instead of the environment.
    pub hide: bool,
}

impl Default for EnvironmentDesc {
    fn default() -> Self {
        EnvironmentDesc {
            source: EnvironmentSource::Constant(Rgb::ONE),
            rotate_y: 0.0,
            rotate: [0.0; 3],
            ball: BallDesc::default(),
            scale: 1.0,
            mirror: false,
            hide: false,
        }
    }
}

/// `[environment]` keys for a raw mirror-ball photo: where the ball is (`crop` = [cx, cy, r]
/// in pixels, or `detect`), how it was seen (`ball_fov`, degrees) and the chrome's
/// `ball_reflectance` (one number or [r, g, b], radiance divided by it). As envmap-convert's
/// `--crop`, `--detect`, `--ball-fov`, `--ball-reflectance`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BallDesc {
    /// Disc centre and radius in pixels.
    pub crop: Option<[f32; 3]>,
    /// Find the disc in the photo.
    pub detect: bool,
    /// Full angle the ball subtends from the camera.
    pub fov: Option<f32>,
    /// Per-channel reflectance in (0, 1].
    pub reflectance: Option<[f32; 3]>,
}

impl BallDesc {
    /// Whether any key was given (the file is then read as a ball photo).
    pub fn any(&self) -> bool {
        self.crop.is_some() || self.detect || self.fov.is_some() || self.reflectance.is_some()
    }
}

/// An analytic light (`[[light]]`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum LightDesc {
    /// A point light of the given radiant intensity (W/sr, RGB).
    Point {
        /// Position.
        position: [f32; 3],
        /// Radiant intensity.
        intensity: [f32; 3],
    },
    /// A directional light: `direction` points toward the light; `irradiance` on a surface
    /// facing it.
    Directional {
        /// Toward the light.
        direction: [f32; 3],
        /// Irradiance (RGB).
        irradiance: [f32; 3],
    },
    /// A disc of uniform `radiance` at infinity (the sun, a lamp extracted from a probe):
    /// `direction` toward its centre, `angular_radius` its half-angle in degrees.
    Sun {
        /// Toward the disc's centre.
        direction: [f32; 3],
        /// Half-angle of the disc, degrees, in (0, 90].
        angular_radius: f32,
        /// Radiance inside the disc (RGB).
        radiance: [f32; 3],
    },
}

impl EnvironmentDesc {
    /// A uniform sky of this radiance, otherwise the defaults.
    pub fn constant(radiance: Rgb) -> EnvironmentDesc {
        EnvironmentDesc {
            source: EnvironmentSource::Constant(radiance),
            ..EnvironmentDesc::default()
        }
    }
}
