//! Cube maps: six square faces, stored internally in the OpenGL face orientation.
//!
//! Face order everywhere: +X, −X, +Y, −Y, +Z, −Z. OpenGL orientation (s along columns, t along
//! rows from the top, major axis ma): +X: sc = −z, tc = −y; −X: sc = +z, tc = −y; +Y: sc = +x,
//! tc = +z; −Y: sc = +x, tc = −z; +Z: sc = +x, tc = −y; −Z: sc = −x, tc = −y; s = (sc/|ma| + 1)/2.
//! OpenEXR's one-image layout (w × 6w, faces top to bottom) mirrors the X and Z faces
//! left-right and the Y faces top-bottom relative to that; [`Cube::from_openexr`] undoes it.
//! Faces are stored with a one-texel border copied from their neighbours, so bilinear lookups
//! filter across face edges without seams.

use crate::grid::{Grid, Placement};
use glam::{Vec2, Vec3};

/// Face names in storage order, as used in file names.
pub const FACE_NAMES: [&str; 6] = ["px", "nx", "py", "ny", "pz", "nz"];

/// The face and the face coordinates (s, t) ∈ [0, 1]² of a direction (OpenGL orientation).
#[inline]
pub fn dir_to_face(d: Vec3) -> (usize, Vec2) {
    let a = d.abs();
    let (face, ma, sc, tc) = if a.x >= a.y && a.x >= a.z {
        if d.x > 0.0 {
            (0, a.x, -d.z, -d.y)
        } else {
            (1, a.x, d.z, -d.y)
        }
    } else if a.y >= a.z {
        if d.y > 0.0 {
            (2, a.y, d.x, d.z)
        } else {
            (3, a.y, d.x, -d.z)
        }
    } else if d.z > 0.0 {
        (4, a.z, d.x, -d.y)
    } else {
        (5, a.z, -d.x, -d.y)
    };
    if ma <= 0.0 {
        return (0, Vec2::splat(0.5));
    }
    let st = Vec2::new(sc / ma + 1.0, tc / ma + 1.0) * 0.5;
    (face, st.clamp(Vec2::ZERO, Vec2::ONE))
}

/// The (unnormalized) direction through face coordinates (s, t) of a face; (s, t) may lie
/// outside [0, 1] (extrapolated on the face plane).
#[inline]
pub fn face_to_dir_unnormalized(face: usize, st: Vec2) -> Vec3 {
    let (a, b) = (2.0 * st.x - 1.0, 2.0 * st.y - 1.0);
    match face {
        0 => Vec3::new(1.0, -b, -a),
        1 => Vec3::new(-1.0, -b, a),
        2 => Vec3::new(a, 1.0, b),
        3 => Vec3::new(a, -1.0, -b),
        4 => Vec3::new(a, -b, 1.0),
        _ => Vec3::new(-a, -b, -1.0),
    }
}

/// The unit direction through face coordinates (s, t).
#[inline]
pub fn face_to_dir(face: usize, st: Vec2) -> Vec3 {
    face_to_dir_unnormalized(face, st).normalize()
}

/// dω / d(s, t) = 4 / (a² + b² + 1)^{3/2} with a = 2s − 1, b = 2t − 1.
#[inline]
pub fn jacobian(st: Vec2) -> f32 {
    let (a, b) = (2.0 * st.x - 1.0, 2.0 * st.y - 1.0);
    let r2 = a * a + b * b + 1.0;
    4.0 / (r2 * r2.sqrt())
}

/// Exact solid angle of the face rectangle [s0, s1] × [t0, t1].
pub fn cell_solid_angle(s0: f32, s1: f32, t0: f32, t1: f32) -> f32 {
    let f = |s: f32, t: f32| {
        let (a, b) = ((2.0 * s - 1.0) as f64, (2.0 * t - 1.0) as f64);
        (a * b).atan2((a * a + b * b + 1.0).sqrt())
    };
    (f(s1, t1) - f(s0, t1) - f(s1, t0) + f(s0, t0)) as f32
}

/// A cube map in OpenGL face orientation.
#[derive(Clone, Debug)]
pub struct Cube {
    /// Face edge in texels.
    pub n: usize,
    /// Ours (centred) or OpenEXR's texel centres.
    pub placement: Placement,
    /// The six faces without border, +X … −Z.
    pub faces: Vec<Grid>,
    /// The six faces with a one-texel border filled from the neighbouring faces.
    padded: Vec<Grid>,
}

impl Cube {
    /// Builds a cube from six N×N faces in OpenGL orientation.
    pub fn new(faces: Vec<Grid>, placement: Placement) -> Cube {
        assert_eq!(faces.len(), 6);
        let n = faces[0].w;
        let mut cube = Cube {
            n,
            placement,
            faces,
            padded: Vec::new(),
        };
        cube.padded = (0..6).map(|f| cube.pad(f)).collect();
        cube
    }

    /// Builds a cube from OpenEXR's one-image layout (w × 6w, +X … −Z top to bottom, OpenEXR
    /// face orientation).
    pub fn from_openexr(grid: &Grid, placement: Placement) -> Cube {
        let n = grid.w;
        let faces = (0..6)
            .map(|f| {
                let mut g = Grid::new(n, n);
                g.data
                    .copy_from_slice(&grid.data[f * n * n..(f + 1) * n * n]);
                if f == 2 || f == 3 {
                    g.flipped_v()
                } else {
                    g.flipped_h()
                }
            })
            .collect();
        Cube::new(faces, placement)
    }

    /// OpenEXR's one-image layout of this cube (the inverse of [`Self::from_openexr`]).
    pub fn to_openexr(&self) -> Grid {
        let n = self.n;
        let mut out = Grid::new(n, 6 * n);
        for (f, face) in self.faces.iter().enumerate() {
            let g = if f == 2 || f == 3 {
                face.flipped_v()
            } else {
                face.flipped_h()
            };
            out.data[f * n * n..(f + 1) * n * n].copy_from_slice(&g.data);
        }
        out
    }

    /// Nearest-texel value of a face without border, clamped.
    fn raw(&self, face: usize, i: isize, j: isize) -> Vec3 {
        let m = self.n as isize - 1;
        self.faces[face].at(i.clamp(0, m) as usize, j.clamp(0, m) as usize)
    }

    /// Bilinear lookup on the unpadded faces (clamped at face edges); used to fill borders.
    fn lookup_unpadded(&self, d: Vec3) -> Vec3 {
        let (f, st) = dir_to_face(d);
        let x = self.placement.texel_coord(st.x, self.n);
        let y = self.placement.texel_coord(st.y, self.n);
        self.faces[f].bilinear(x, y, |i, j| self.raw(f, i, j))
    }

    /// Face `f` with a border: each border texel is the neighbouring face's value in the
    /// direction of that texel's (extrapolated) centre.
    fn pad(&self, f: usize) -> Grid {
        let n = self.n;
        let mut g = Grid::new(n + 2, n + 2);
        for j in 0..n + 2 {
            for i in 0..n + 2 {
                let (x, y) = (i as isize - 1, j as isize - 1);
                g.data[j * (n + 2) + i] =
                    if (0..n as isize).contains(&x) && (0..n as isize).contains(&y) {
                        self.faces[f].at(x as usize, y as usize)
                    } else {
                        let st = Vec2::new(
                            self.placement.coord_to_s(x as f32, n),
                            self.placement.coord_to_s(y as f32, n),
                        );
                        self.lookup_unpadded(face_to_dir_unnormalized(f, st).normalize())
                    }
                    .extend(1.0);
            }
        }
        g
    }

    /// Bilinearly filtered radiance from direction `d`, seamless across faces.
    #[inline]
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        let (f, st) = dir_to_face(d);
        self.lookup_face(f, st)
    }

    /// Mean filtered luminance over texel (i, j)'s cell of face `f` (centred placement), for
    /// sampling.
    pub fn cell_mean_luminance(&self, f: usize, i: usize, j: usize) -> f32 {
        let g = &self.padded[f];
        let m = g.w as isize - 1;
        // The padded face holds the neighbouring faces' texels in its border.
        crate::grid::cell_mean_luminance(i as isize + 1, j as isize + 1, |a, b| {
            g.at(a.clamp(0, m) as usize, b.clamp(0, m) as usize)
        })
    }

    /// A filtered-sampling weight for cell (i, j) of face `f` with OpenEXR's texel placement:
    /// the brightest texel (of the padded face, which holds the neighbours' border) that a
    /// lookup in the cell can blend.
    pub fn cell_support_luminance(&self, f: usize, i: usize, j: usize) -> f32 {
        // Padded-face texel coordinates are one more than the face's own.
        let span = |k: usize| {
            let (a, b) = self.placement.cell_span(k, self.n);
            (a + 1.0, b + 1.0)
        };
        crate::grid::support_max_luminance(&self.padded[f], span(i), span(j))
    }

    /// Bilinearly filtered radiance at face coordinates.
    #[inline]
    pub fn lookup_face(&self, f: usize, st: Vec2) -> Vec3 {
        let x = self.placement.texel_coord(st.x, self.n) + 1.0;
        let y = self.placement.texel_coord(st.y, self.n) + 1.0;
        let g = &self.padded[f];
        let m = g.w as isize - 1;
        g.bilinear_interior(x, y).unwrap_or_else(|| {
            g.bilinear(x, y, |i, j| {
                g.at(i.clamp(0, m) as usize, j.clamp(0, m) as usize)
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn face_mapping_round_trips_and_solid_angles_sum_to_4pi() {
        for f in 0..6 {
            for &(s, t) in &[(0.1f32, 0.2f32), (0.5, 0.5), (0.9, 0.3)] {
                let d = face_to_dir(f, Vec2::new(s, t));
                let (g, st) = dir_to_face(d);
                assert_eq!(g, f);
                assert!((st - Vec2::new(s, t)).length() < 1e-5);
            }
        }
        let n = 7;
        let mut total = 0.0f64;
        for j in 0..n {
            for i in 0..n {
                let (s0, s1) = (i as f32 / n as f32, (i + 1) as f32 / n as f32);
                let (t0, t1) = (j as f32 / n as f32, (j + 1) as f32 / n as f32);
                total += cell_solid_angle(s0, s1, t0, t1) as f64;
            }
        }
        assert!((total * 6.0 - 4.0 * std::f64::consts::PI).abs() < 1e-4);
        // The GL table of the issue: +X face, s → −Z, t → −Y.
        assert!(face_to_dir(0, Vec2::new(1.0, 0.5)).z < -0.5);
        assert!(face_to_dir(0, Vec2::new(0.5, 1.0)).y < -0.5);
        assert!(face_to_dir(2, Vec2::new(0.5, 1.0)).z > 0.5);
        assert!(face_to_dir(3, Vec2::new(0.5, 1.0)).z < -0.5);
    }
}
