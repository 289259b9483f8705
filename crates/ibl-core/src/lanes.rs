//! Vectors and frames in structure-of-arrays form: `N` samples' values side by side, one array
//! per coordinate, for code that steps a group of samples through a stage together.
//!
//! A stage written as plain loops over these arrays compiles to vector instructions over the
//! lanes (8 with AVX2). Every operation here is its scalar counterpart's, in the same order
//! (Rust never contracts `a*b + c` into an FMA), so lane `k` of a result is bit for bit what the
//! scalar code gives lane `k`'s inputs (tested against [`Frame`], [`offset_origin`] and
//! [`warp::square_to_cosine_hemisphere`]).
//!
//! [`offset_origin`]: crate::ray::offset_origin
//! [`warp::square_to_cosine_hemisphere`]: crate::warp::square_to_cosine_hemisphere

// Lane loops index several lane arrays in step: clearer as indices than as zips.
#![allow(clippy::needless_range_loop)]

use crate::Frame;
use glam::{Vec2, Vec3};

/// `N` vectors, one array per coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vec3s<const N: usize> {
    /// The lanes' x coordinates.
    pub x: [f32; N],
    /// The lanes' y coordinates.
    pub y: [f32; N],
    /// The lanes' z coordinates.
    pub z: [f32; N],
}

/// `[f(0), …, f(N − 1)]` as a plain loop that is always inlined (`std::array::from_fn`
/// may stay a call per lane in a long kernel).
#[inline(always)]
pub fn each<const N: usize, T: Copy + Default>(f: impl Fn(usize) -> T) -> [T; N] {
    let mut out = [T::default(); N];
    for (k, o) in out.iter_mut().enumerate() {
        *o = f(k);
    }
    out
}

impl<const N: usize> Vec3s<N> {
    /// Every lane zero.
    pub const ZERO: Self = Vec3s {
        x: [0.0; N],
        y: [0.0; N],
        z: [0.0; N],
    };

    /// Lane `k` is `f(k)`.
    #[inline(always)]
    pub fn gather(f: impl Fn(usize) -> Vec3) -> Self {
        let mut v = Self::ZERO;
        for k in 0..N {
            let a = f(k);
            (v.x[k], v.y[k], v.z[k]) = (a.x, a.y, a.z);
        }
        v
    }

    /// Lane `k` as a vector.
    #[inline(always)]
    pub fn lane(&self, k: usize) -> Vec3 {
        Vec3::new(self.x[k], self.y[k], self.z[k])
    }

    /// Each lane's [`Vec3::dot`] with `o`'s.
    #[inline(always)]
    pub fn dot(&self, o: &Self) -> [f32; N] {
        each(|k| (self.x[k] * o.x[k]) + (self.y[k] * o.y[k]) + (self.z[k] * o.z[k]))
    }
}

/// `N` orthonormal frames ([`Frame`]), one [`Vec3s`] per axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frames<const N: usize> {
    /// The lanes' first tangents.
    pub s: Vec3s<N>,
    /// The lanes' second tangents.
    pub t: Vec3s<N>,
    /// The lanes' normals.
    pub n: Vec3s<N>,
}

impl<const N: usize> Frames<N> {
    /// [`Frame::from_normal`] of each lane of `n`.
    #[inline(always)]
    pub fn from_normals(n: &Vec3s<N>) -> Self {
        let (mut s, mut t) = (Vec3s::ZERO, Vec3s::ZERO);
        for k in 0..N {
            let (nx, ny, nz) = (n.x[k], n.y[k], n.z[k]);
            let sign = 1.0f32.copysign(nz);
            let a = -1.0 / (sign + nz);
            let b = nx * ny * a;
            (s.x[k], s.y[k], s.z[k]) = (1.0 + sign * nx * nx * a, sign * b, -sign * nx);
            (t.x[k], t.y[k], t.z[k]) = (b, sign + ny * ny * a, -ny);
        }
        Frames { s, t, n: *n }
    }

    /// Lane `k` as a frame.
    #[inline(always)]
    pub fn lane(&self, k: usize) -> Frame {
        Frame {
            s: self.s.lane(k),
            t: self.t.lane(k),
            n: self.n.lane(k),
        }
    }

    /// [`Frame::to_local`] of each lane.
    #[inline(always)]
    pub fn to_local(&self, v: &Vec3s<N>) -> Vec3s<N> {
        Vec3s {
            x: v.dot(&self.s),
            y: v.dot(&self.t),
            z: v.dot(&self.n),
        }
    }

    /// [`Frame::to_world`] of each lane.
    #[inline(always)]
    pub fn to_world(&self, v: &Vec3s<N>) -> Vec3s<N> {
        let axis = |s: &[f32; N], t: &[f32; N], n: &[f32; N]| -> [f32; N] {
            each(|k| s[k] * v.x[k] + t[k] * v.y[k] + n[k] * v.z[k])
        };
        let (s, t, n) = (&self.s, &self.t, &self.n);
        Vec3s {
            x: axis(&s.x, &t.x, &n.x),
            y: axis(&s.y, &t.y, &n.y),
            z: axis(&s.z, &t.z, &n.z),
        }
    }
}

/// [`crate::ray::offset_origin`] of each lane.
#[inline(always)]
pub fn offset_origins<const N: usize>(
    p: &Vec3s<N>,
    p_error: &Vec3s<N>,
    ng: &Vec3s<N>,
    dir: &Vec3s<N>,
) -> Vec3s<N> {
    let grow = 1.0 + crate::ray::gamma(8);
    let mut out = Vec3s::ZERO;
    let side = ng.dot(dir);
    for k in 0..N {
        let (nx, ny, nz) = (ng.x[k], ng.y[k], ng.z[k]);
        let d = ((nx.abs() * p_error.x[k]) + (ny.abs() * p_error.y[k]) + (nz.abs() * p_error.z[k]))
            * grow;
        let d = if side[k] < 0.0 { -d } else { d };
        let (ox, oy, oz) = (d * nx, d * ny, d * nz);
        out.x[k] = crate::ray::step_away(p.x[k] + ox, ox);
        out.y[k] = crate::ray::step_away(p.y[k] + oy, oy);
        out.z[k] = crate::ray::step_away(p.z[k] + oz, oz);
    }
    out
}

/// [`crate::warp::square_to_cosine_hemisphere`] of each lane of `u`.
#[inline(always)]
pub fn square_to_cosine_hemisphere<const N: usize>(u: &[Vec2; N]) -> Vec3s<N> {
    let mut out = Vec3s::ZERO;
    for k in 0..N {
        let d = crate::warp::square_to_concentric_disk(u[k]);
        out.x[k] = d.x;
        out.y[k] = d.y;
        out.z[k] = (1.0 - ((d.x * d.x) + (d.y * d.y))).max(0.0).sqrt();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hash::hash_u32;
    use crate::ray::offset_origin;
    use crate::warp;

    /// Unit vectors in every octant, the axes, and near-poles of the frame's branch.
    fn normals() -> Vec<Vec3> {
        let mut v = vec![Vec3::Z, -Vec3::Z, Vec3::X, -Vec3::Y];
        v.push(Vec3::new(0.0, -1.0, 1e-7).normalize());
        v.push(Vec3::new(1e-8, 0.0, -1.0).normalize());
        let mut h = 7u32;
        while v.len() < 64 {
            let mut c = [0.0f32; 3];
            for x in &mut c {
                h = hash_u32(h);
                *x = (h >> 8) as f32 / 8_388_608.0 - 1.0;
            }
            let n = Vec3::from(c);
            if n.length() > 1e-3 {
                v.push(n.normalize());
            }
        }
        v
    }

    fn chunks(v: &[Vec3]) -> impl Iterator<Item = Vec3s<8>> + '_ {
        v.chunks_exact(8).map(|c| Vec3s::gather(|k| c[k]))
    }

    #[test]
    fn frames_are_the_scalar_frames() {
        let n = normals();
        let v: Vec<Vec3> = n.iter().rev().map(|&a| a * 1.7 - Vec3::X * 0.3).collect();
        for (ns, vs) in chunks(&n).zip(chunks(&v)) {
            let f = Frames::from_normals(&ns);
            let (local, world) = (f.to_local(&vs), f.to_world(&vs));
            for k in 0..8 {
                let scalar = Frame::from_normal(ns.lane(k));
                assert_eq!(f.lane(k), scalar, "lane {k}");
                assert_eq!(local.lane(k), scalar.to_local(vs.lane(k)));
                assert_eq!(world.lane(k), scalar.to_world(vs.lane(k)));
            }
        }
    }

    #[test]
    fn origins_are_offset_origin() {
        let n = normals();
        let p: Vec<Vec3> = n
            .iter()
            .map(|&a| a * 3.0 + Vec3::new(-0.0, 1e-30, 5.0))
            .collect();
        let err: Vec<Vec3> = n.iter().map(|&a| a.abs() * 1e-6).collect();
        let dirs: Vec<Vec3> = n.iter().rev().copied().collect();
        for c in 0..n.len() / 8 {
            let at = |v: &[Vec3]| Vec3s::<8>::gather(|k| v[8 * c + k]);
            let (ps, es, ns, ds) = (at(&p), at(&err), at(&n), at(&dirs));
            for dir in [ns, ds] {
                let o = offset_origins(&ps, &es, &ns, &dir);
                for k in 0..8 {
                    let scalar = offset_origin(ps.lane(k), es.lane(k), ns.lane(k), dir.lane(k));
                    assert_eq!(o.lane(k), scalar, "chunk {c}, lane {k}");
                }
            }
        }
    }

    #[test]
    fn cosine_draws_are_the_scalar_draws() {
        // Random points, the centre, the edges and the diagonals (the disk map's cases).
        let mut u = vec![
            Vec2::ZERO,
            Vec2::splat(0.5),
            Vec2::new(0.5, 0.0),
            Vec2::new(0.0, 0.5),
            Vec2::splat(0.25),
            Vec2::new(0.75, 0.25),
            Vec2::new(0.999_999_94, 0.5),
            Vec2::new(0.5, 0.999_999_94),
        ];
        let mut h = 3u32;
        while u.len() < 4096 {
            h = hash_u32(h);
            let x = (h >> 8) as f32 / 16_777_216.0;
            h = hash_u32(h);
            u.push(Vec2::new(x, (h >> 8) as f32 / 16_777_216.0));
        }
        for c in u.chunks_exact(8) {
            let lanes: [Vec2; 8] = std::array::from_fn(|k| c[k]);
            let d = square_to_cosine_hemisphere(&lanes);
            for k in 0..8 {
                assert_eq!(
                    d.lane(k),
                    warp::square_to_cosine_hemisphere(c[k]),
                    "{:?}",
                    c[k]
                );
            }
        }
    }
}
