//! World-space triangle meshes with per-vertex normals and texture coordinates.

use crate::material::MaterialId;
use anyhow::{Result, bail};
use ibl_core::{Vec2, Vec3};

/// A triangle mesh in world space; one material per mesh.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Where the mesh came from (file and part), for messages.
    pub name: String,
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<Vec3>,
    /// Texture coordinates, one per position, or empty.
    pub uvs: Vec<Vec2>,
    /// Triangles as vertex indices.
    pub indices: Vec<[u32; 3]>,
    /// The material of every triangle.
    pub material: MaterialId,
}

impl Mesh {
    /// Checks indices and numbers, drops zero-area triangles (returns how many), and fills in
    /// missing normals. `smooth` chooses angle-weighted vertex normals (OBJ's custom);
    /// otherwise each triangle gets its own flat normal, as glTF requires when a mesh has
    /// none (vertices are split for that).
    pub fn finish(&mut self, smooth: bool) -> Result<usize> {
        let n = self.positions.len();
        if let Some(i) = self.positions.iter().position(|p| !p.is_finite()) {
            bail!(
                "{}: vertex {i} has a non-finite position {}",
                self.name,
                self.positions[i]
            );
        }
        if let Some(t) = self
            .indices
            .iter()
            .position(|t| t.iter().any(|&i| i as usize >= n))
        {
            bail!(
                "{}: triangle {t} refers to vertex {:?}, but there are only {n} vertices",
                self.name,
                self.indices[t]
            );
        }
        if !self.normals.is_empty() && self.normals.len() != n
            || !self.uvs.is_empty() && self.uvs.len() != n
        {
            bail!(
                "{}: {} positions but {} normals and {} texture coordinates",
                self.name,
                n,
                self.normals.len(),
                self.uvs.len()
            );
        }
        if let Some(i) = self.uvs.iter().position(|uv| !uv.is_finite()) {
            bail!(
                "{}: vertex {i} has non-finite texture coordinates",
                self.name
            );
        }
        let before = self.indices.len();
        let pos = &self.positions;
        self.indices.retain(|t| {
            let [a, b, c] = t.map(|i| pos[i as usize]);
            let area2 = (b - a).cross(c - a).length();
            area2 > 0.0 && area2.is_finite()
        });
        let dropped = before - self.indices.len();
        if self.normals.iter().any(|v| !v.is_finite()) {
            bail!("{}: vertex normals contain NaN or infinity", self.name);
        }
        if self.normals.is_empty() {
            if smooth {
                self.normals = smooth_normals(&self.positions, &self.indices);
            } else {
                self.split_flat();
            }
        } else {
            for v in &mut self.normals {
                *v = v.normalize_or_zero();
            }
        }
        Ok(dropped)
    }

    /// Gives every triangle its own three vertices carrying its face normal.
    fn split_flat(&mut self) {
        let mut positions = Vec::with_capacity(self.indices.len() * 3);
        let mut normals = Vec::with_capacity(self.indices.len() * 3);
        let mut uvs = Vec::with_capacity(if self.uvs.is_empty() {
            0
        } else {
            self.indices.len() * 3
        });
        for t in &mut self.indices {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            let n = (b - a).cross(c - a).normalize();
            let base = positions.len() as u32;
            for &i in t.iter() {
                positions.push(self.positions[i as usize]);
                normals.push(n);
                if !self.uvs.is_empty() {
                    uvs.push(self.uvs[i as usize]);
                }
            }
            *t = [base, base + 1, base + 2];
        }
        self.positions = positions;
        self.normals = normals;
        self.uvs = uvs;
    }

    /// The triangle's corner positions.
    #[inline]
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        self.indices[t].map(|i| self.positions[i as usize])
    }

    /// Geometric normal, interpolated shading normal, texture coordinates and material at
    /// barycentrics (b1, b2) of triangle `t`, whose unnormalised normal `(p1 − p0) × (p2 − p0)`
    /// the caller passes as `cross` (it also needs its length for the hit point's error bound).
    #[inline]
    pub(crate) fn shading(
        &self,
        t: usize,
        cross: Vec3,
        b1: f32,
        b2: f32,
    ) -> (Vec3, Vec3, Vec2, MaterialId) {
        let [i0, i1, i2] = self.indices[t].map(|i| i as usize);
        let ng = cross.normalize();
        let b0 = 1.0 - b1 - b2;
        let ns = (self.normals[i0] * b0 + self.normals[i1] * b1 + self.normals[i2] * b2)
            .normalize_or_zero();
        let ns = if ns == Vec3::ZERO { ng } else { ns };
        let uv = if self.uvs.is_empty() {
            Vec2::ZERO
        } else {
            self.uvs[i0] * b0 + self.uvs[i1] * b1 + self.uvs[i2] * b2
        };
        (ng, ns, uv, self.material)
    }
}

/// Angle-weighted vertex normals (Thürmer & Wüthrich): robust to uneven tessellation,
/// unlike area weighting.
fn smooth_normals(positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<Vec3> {
    let mut acc = vec![Vec3::ZERO; positions.len()];
    for t in indices {
        let p = t.map(|i| positions[i as usize]);
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
        for k in 0..3 {
            let e1 = (p[(k + 1) % 3] - p[k]).normalize();
            let e2 = (p[(k + 2) % 3] - p[k]).normalize();
            let angle = e1.dot(e2).clamp(-1.0, 1.0).acos();
            acc[t[k] as usize] += n * angle;
        }
    }
    acc.into_iter().map(|n| n.normalize_or_zero()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad() -> Mesh {
        Mesh {
            name: "quad".into(),
            positions: vec![
                Vec3::ZERO,
                Vec3::X,
                Vec3::new(1.0, 0.0, -1.0),
                Vec3::new(0.0, 0.0, -1.0),
            ],
            indices: vec![[0, 1, 2], [0, 2, 3], [0, 0, 1]],
            ..Default::default()
        }
    }

    #[test]
    fn flat_and_smooth_normals() {
        let mut m = quad();
        assert_eq!(m.finish(false).unwrap(), 1);
        assert_eq!(m.positions.len(), 6);
        assert!(m.normals.iter().all(|n| (*n - Vec3::Y).length() < 1e-6));
        let mut m = quad();
        m.finish(true).unwrap();
        assert!(m.normals.iter().all(|n| (*n - Vec3::Y).length() < 1e-6));
    }

    #[test]
    fn rejects_bad_data() {
        let mut m = quad();
        m.indices.push([0, 1, 9]);
        assert!(
            m.finish(true)
                .unwrap_err()
                .to_string()
                .contains("only 4 vertices")
        );
        let mut m = quad();
        m.positions[1].y = f32::NAN;
        assert!(
            m.finish(true)
                .unwrap_err()
                .to_string()
                .contains("non-finite")
        );
    }
}
