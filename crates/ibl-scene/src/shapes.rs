//! Built-in shapes: analytic spheres and square planes, both with exact normals.

use crate::material::MaterialId;
use crate::mesh::Mesh;
use anyhow::{Result, ensure};
use ibl_core::{INV_PI, Vec2, Vec3, trig};

/// An analytic sphere in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereShape {
    /// Centre.
    pub center: Vec3,
    /// Radius (> 0).
    pub radius: f32,
    /// Material.
    pub material: MaterialId,
}

impl SphereShape {
    /// Lat-long texture coordinates of the point with outward normal `n` (u around +Y from +Z
    /// like the lat-long environment convention, v from the north pole down).
    pub fn uv(&self, n: Vec3) -> Vec2 {
        let u = 0.5 - trig::atan2(n.x, n.z) * 0.5 * INV_PI;
        let v = trig::acos(n.y) * INV_PI;
        Vec2::new(u, v)
    }
}

/// A square plane: centred on `point`, side `size`, facing `normal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Centre of the square.
    pub point: Vec3,
    /// Unit normal.
    pub normal: Vec3,
    /// Side length.
    pub size: f32,
}

impl Plane {
    /// The edge directions: for normal ±Y they run along X and Z; otherwise the first edge is
    /// horizontal (Y × normal) and the second completes a right-handed frame.
    pub fn edges(&self) -> (Vec3, Vec3) {
        let n = self.normal;
        let e1 = if n.y.abs() > 0.999_999 {
            Vec3::X
        } else {
            Vec3::Y.cross(n).normalize()
        };
        let e2 = n.cross(e1).normalize();
        (e1, e2)
    }

    /// The plane as two triangles whose geometric normal is `normal`, with the exact normal at
    /// every vertex and texture coordinates spanning [0, 1]².
    pub fn to_mesh(&self, name: &str, material: MaterialId) -> Result<Mesh> {
        ensure!(
            self.point.is_finite() && self.normal.is_finite(),
            "{name}: plane point and normal must be finite"
        );
        ensure!(
            self.size.is_finite() && self.size > 0.0,
            "{name}: plane size {} must be positive",
            self.size
        );
        let n = self.normal.normalize_or_zero();
        ensure!(n != Vec3::ZERO, "{name}: plane normal is zero");
        let plane = Plane { normal: n, ..*self };
        let (e1, e2) = plane.edges();
        let h = 0.5 * self.size;
        let c = self.point;
        // Counter-clockwise seen from the normal side: (e1, e2, n) is right-handed.
        let positions = vec![
            c - e1 * h - e2 * h,
            c + e1 * h - e2 * h,
            c + e1 * h + e2 * h,
            c - e1 * h + e2 * h,
        ];
        let uvs = vec![
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 0.0),
        ];
        Ok(Mesh {
            name: name.to_string(),
            positions,
            normals: vec![n; 4],
            uvs,
            indices: vec![[0, 1, 2], [0, 2, 3]],
            material,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_winding_matches_normal() {
        for n in [
            Vec3::Y,
            -Vec3::Y,
            Vec3::Z,
            Vec3::new(1.0, 1.0, 0.0).normalize(),
        ] {
            let m = Plane {
                point: Vec3::ONE,
                normal: n,
                size: 2.0,
            }
            .to_mesh("p", 0)
            .unwrap();
            for t in 0..2 {
                let [a, b, c] = m.triangle(t);
                assert!(
                    ((b - a).cross(c - a).normalize() - n).length() < 1e-5,
                    "normal {n}"
                );
            }
        }
        let (e1, e2) = Plane {
            point: Vec3::ZERO,
            normal: Vec3::Y,
            size: 1.0,
        }
        .edges();
        assert_eq!((e1, e2.abs()), (Vec3::X, Vec3::Z));
    }
}
