//! The placement of a map in the world: rotation (about +Y, and about the world axes for
//! levelling a tilted capture), radiance scale and mirroring.

use glam::{Mat3, Vec3};

/// How a map is placed in the world. World direction = R_y(rotate_y) · R(rotate) · M · map
/// direction, where R(rotate) = Rz·Ry·Rx of `rotate_deg` (degrees about world X, then Y, then
/// Z, as a scene object's `rotate`) and M flips x when `mirror` is set (flip left-right, for
/// maps made for left-handed engines); radiance is multiplied by `scale`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Rotation about +Y in degrees, counter-clockwise seen from above (+Y looking down).
    pub rotate_y_deg: f32,
    /// Rotation in degrees about world X, then Y, then Z (R = Rz·Ry·Rx), applied before
    /// `rotate_y_deg`: what levels a capture taken with the camera pitched or rolled.
    pub rotate_deg: Vec3,
    /// Radiance multiplier.
    pub scale: f32,
    /// Flip the map left-right.
    pub mirror: bool,
}

impl Default for Transform {
    fn default() -> Self {
        Transform {
            rotate_y_deg: 0.0,
            rotate_deg: Vec3::ZERO,
            scale: 1.0,
            mirror: false,
        }
    }
}

/// Rz·Ry·Rx of angles in degrees about world X, Y and Z (docs/conventions.md).
pub fn rotation_xyz(deg: Vec3) -> Mat3 {
    let r = deg * (std::f32::consts::PI / 180.0);
    Mat3::from_rotation_z(r.z) * Mat3::from_rotation_y(r.y) * Mat3::from_rotation_x(r.x)
}

impl Transform {
    /// The matrix taking map directions to world directions.
    pub fn world_from_map(&self) -> Mat3 {
        let m = if self.mirror {
            Mat3::from_diagonal(Vec3::new(-1.0, 1.0, 1.0))
        } else {
            Mat3::IDENTITY
        };
        let tilt = if self.rotate_deg == Vec3::ZERO {
            Mat3::IDENTITY
        } else {
            rotation_xyz(self.rotate_deg)
        };
        Mat3::from_rotation_y(self.rotate_y_deg.to_radians()) * tilt * m
    }
}
