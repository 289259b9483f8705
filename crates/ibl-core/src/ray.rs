//! Rays and the self-intersection offset.

use glam::Vec3;

/// A ray `o + t·d` for `t` in `[tmin, tmax]`; `d` is a unit vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub o: Vec3,
    /// Unit direction.
    pub d: Vec3,
    /// Smallest accepted hit distance.
    pub tmin: f32,
    /// Largest accepted hit distance (may be infinite).
    pub tmax: f32,
}

impl Ray {
    /// A ray over `[0, tmax]`.
    #[inline]
    pub fn new(o: Vec3, d: Vec3, tmax: f32) -> Self {
        Ray {
            o,
            d,
            tmin: 0.0,
            tmax,
        }
    }

    /// The point at distance `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Moves a surface point off its surface along the geometric normal `ng`, toward the side
/// `dir` leaves on, so that a ray started there cannot hit the surface it starts on.
///
/// The offset scales with the magnitude of the point's coordinates (floating-point error of a
/// hit point grows with them) and with `scene_eps`, a floor derived from the scene's size; it
/// is applied along the geometric normal rather than the ray, so it stays robust at grazing
/// angles where an offset along the ray would barely leave the surface.
#[inline]
pub fn offset_origin(p: Vec3, ng: Vec3, dir: Vec3, scene_eps: f32) -> Vec3 {
    let n = if ng.dot(dir) < 0.0 { -ng } else { ng };
    let mag = p.abs().max_element();
    let eps = scene_eps.max(mag * 32.0 * f32::EPSILON);
    p + n * eps
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offset_moves_to_the_side_the_direction_leaves_on() {
        let p = Vec3::new(1.0e4, 0.0, 0.0);
        let n = Vec3::Y;
        let up = offset_origin(p, n, Vec3::new(1.0, 0.01, 0.0).normalize(), 1e-4);
        let down = offset_origin(p, n, Vec3::new(1.0, -0.01, 0.0).normalize(), 1e-4);
        assert!(up.y > 0.0 && down.y < 0.0);
        // Large coordinates get a larger offset than the floor.
        assert!(up.y > 1e-4);
    }
}
