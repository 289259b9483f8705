//! The placement of a map in the world: rotation about +Y, radiance scale and mirroring.

use glam::{Mat3, Vec3};

/// How a map is placed in the world. World direction = R_y(rotate_y) · M · map direction,
/// where M flips x when `mirror` is set (flip left-right, for maps made for left-handed
/// engines); radiance is multiplied by `scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Rotation about +Y in degrees, counter-clockwise seen from above (+Y looking down).
    pub rotate_y_deg: f32,
    /// Radiance multiplier.
    pub scale: f32,
    /// Flip the map left-right.
    pub mirror: bool,
}

impl Default for Transform {
    fn default() -> Self {
        Transform {
            rotate_y_deg: 0.0,
            scale: 1.0,
            mirror: false,
        }
    }
}

impl Transform {
    /// The matrix taking map directions to world directions.
    pub fn world_from_map(&self) -> Mat3 {
        let m = if self.mirror {
            Mat3::from_diagonal(Vec3::new(-1.0, 1.0, 1.0))
        } else {
            Mat3::IDENTITY
        };
        Mat3::from_rotation_y(self.rotate_y_deg.to_radians()) * m
    }
}
