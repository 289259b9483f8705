//! Orthonormal shading frames.

use glam::Vec3;

/// An orthonormal basis with `n` as its z axis; converts directions between world space and the
/// local shading space (x = tangent `s`, y = bitangent `t`, z = normal `n`) that BRDFs use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Tangent (local x).
    pub s: Vec3,
    /// Bitangent (local y).
    pub t: Vec3,
    /// Normal (local z).
    pub n: Vec3,
}

impl Frame {
    /// A frame around a unit normal, with a tangent chosen without branches or singularities
    /// (Duff et al. 2017, "Building an Orthonormal Basis, Revisited").
    #[inline]
    pub fn from_normal(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }

    /// A frame around a unit normal whose tangent is the given direction projected onto the
    /// tangent plane (used for anisotropic tables); falls back to [`Frame::from_normal`] when
    /// the tangent is parallel to the normal.
    pub fn from_normal_tangent(n: Vec3, tangent: Vec3) -> Self {
        let s = tangent - n * n.dot(tangent);
        let len = s.length();
        if len.is_nan() || len <= 1e-6 {
            return Self::from_normal(n);
        }
        let s = s / len;
        Frame {
            s,
            t: n.cross(s),
            n,
        }
    }

    /// World direction to local coordinates.
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }

    /// Local direction to world coordinates.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_orthonormal_and_round_trip() {
        let normals = [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(0.0, -1.0, 1e-7).normalize(),
            Vec3::new(0.3, -0.4, -0.866).normalize(),
        ];
        for n in normals {
            let f = Frame::from_normal(n);
            assert!((f.s.length() - 1.0).abs() < 1e-5);
            assert!((f.t.length() - 1.0).abs() < 1e-5);
            assert!(f.s.dot(f.t).abs() < 1e-5 && f.s.dot(n).abs() < 1e-5);
            // Right-handed: s × t = n.
            assert!((f.s.cross(f.t) - n).length() < 1e-5);
            let v = Vec3::new(0.2, 0.5, -0.3);
            assert!((f.to_world(f.to_local(v)) - v).length() < 1e-5);
        }
    }
}
