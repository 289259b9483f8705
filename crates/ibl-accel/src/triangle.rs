//! Watertight ray/triangle intersection (Woop, Benthin, Wald, JCGT 2013).
//!
//! The ray is sheared so that it runs along +z through the origin; the three 2D edge functions
//! are then computed from the sheared vertices. An edge shared by two triangles yields exactly
//! negated edge-function values in both (the products are the same, only the subtraction is
//! reversed), and a zero counts as inside, so a ray through a shared edge or vertex always hits
//! at least one of the triangles: no cracks. (The paper's double-precision re-evaluation of
//! exact zeros only makes such boundary cases pick one side precisely; without it both sides
//! may report the hit, which is harmless for closest-hit and occlusion queries.)

use crate::query_ray::QueryRay;
use glam::Vec3A;

/// A hit on one triangle: distance and the barycentric weights of v1 and v2.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TriHit {
    pub t: f32,
    pub b1: f32,
    pub b2: f32,
}

/// Whether a triangle can ever be hit: finite vertices and a non-zero area.
pub(crate) fn is_valid_triangle(v: &[glam::Vec3; 3]) -> bool {
    let finite = v.iter().all(|p| p.is_finite());
    let n = (v[1] - v[0]).cross(v[2] - v[0]);
    finite && n.is_finite() && n.length_squared() > 0.0
}

/// The watertight test of one triangle against `r`, accepting `t` in `[r.tmin, tmax]`.
///
/// `KZ` is the ray's dominant axis (`r.kz`), a constant so that the axis permutation compiles
/// to plain field accesses; callers dispatch on it once per ray. The test is two-sided, so the
/// paper's kx/ky swap (which only preserves the winding sign) is not needed: `(kx, ky)` is
/// always `(KZ+1, KZ+2) mod 3`, and a flipped winding just flips the signs of U, V, W, det.
#[inline(always)]
pub(crate) fn intersect_triangle<const KZ: usize>(
    r: &QueryRay,
    v0: Vec3A,
    v1: Vec3A,
    v2: Vec3A,
    tmax: f32,
) -> Option<TriHit> {
    let a = v0 - r.o;
    let b = v1 - r.o;
    let c = v2 - r.o;
    let (kx, ky, kz) = ((KZ + 1) % 3, (KZ + 2) % 3, KZ);
    let ax = a[kx] - r.sx * a[kz];
    let ay = a[ky] - r.sy * a[kz];
    let bx = b[kx] - r.sx * b[kz];
    let by = b[ky] - r.sy * b[kz];
    let cx = c[kx] - r.sx * c[kz];
    let cy = c[ky] - r.sy * c[kz];
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 || det.is_nan() {
        return None;
    }
    let az = r.sz * a[kz];
    let bz = r.sz * b[kz];
    let cz = r.sz * c[kz];
    let t_scaled = u * az + v * bz + w * cz;
    // Compare t = t_scaled / det against the range without dividing: flip signs so det > 0.
    let sign = det.to_bits() & 0x8000_0000;
    let ts = f32::from_bits(t_scaled.to_bits() ^ sign);
    let adet = det.abs();
    if !(ts >= r.tmin * adet && ts <= tmax * adet) {
        return None;
    }
    let inv = 1.0 / det;
    Some(TriHit {
        // Rounding of the division may step one ulp outside the accepted range: clamp.
        t: (t_scaled * inv).clamp(r.tmin, tmax),
        b1: v * inv,
        b2: w * inv,
    })
}
