//! Hit points with floating-point error bounds, for starting secondary rays
//! ([`ibl_core::ray::offset_origin`]).
//!
//! A hit point is *not* computed as `o + t·d`: the error of that grows with the ray's length
//! (a far camera's hit lies ~10⁻⁵·t off the surface), which no offset scaled to the point can
//! cover. It is recomputed from the primitive instead (pbrt-v4's approach), so its error
//! depends only on the primitive and the point's magnitude, and it comes with a per-axis bound
//! `p_error` of how far it may lie from the surface *as the intersectors of this crate see it*.

use glam::Vec3;
use ibl_core::ray::{UNIT_ROUNDOFF, gamma};

/// How many unit roundoffs of the triangle's extent (times its shape factor, see
/// [`triangle_hit_point`]) the watertight test may misplace the triangle's plane relative to
/// an origin near it. Worst-case analysis (pbrt-v4's conservative `t` bound for the same
/// test) gives ~1000; the largest need observed over the random tilted, sliver, grazing and far
/// configurations of `tests/offsets.rs` is below 0.05. 4 covers the observations many times
/// over while keeping the offset next to a large triangle (a 1000-unit ground quad: ~6·10⁻⁴)
/// small enough for contact shadows; the test fails if the need ever comes within 10× of it.
pub const TRIANGLE_MARGIN_ROUNDOFFS: f32 = 4.0;

/// The point at barycentrics (`b1`, `b2`) of triangle `v` (weights of `v[1]`, `v[2]`; `v[0]`
/// gets 1 − b1 − b2), as [`crate::Hit`] reports them, and its per-axis error bound.
///
/// The error has two parts:
/// - rounding of `b0·p0 + b1·p1 + b2·p2`: γ(7)·(|b0·p0| + |b1·p1| + |b2·p2|) (pbrt-v4,
///   `Triangle::InteractionFromIntersection`). Barycentrics that are themselves slightly off
///   (the watertight test's rounding) only move the point *within* the triangle's plane,
///   which an offset along the normal does not care about;
/// - the intersector's uncertainty: the watertight test computes `t` from vertex coordinates
///   relative to the ray origin, so it can misplace the plane by a few roundoffs of the
///   vertices' distance R from the origin, times R²/(2·area) (slivers and grazing rays:
///   errors of the edge functions move the sampled point across the thin direction of the
///   projected triangle). Unlike pbrt, our test does not reject `t` within its own error of
///   0, so this margin is added to the bound instead.
#[inline]
pub fn triangle_hit_point(v: &[Vec3; 3], b1: f32, b2: f32) -> (Vec3, Vec3) {
    let two_area = (v[1] - v[0]).cross(v[2] - v[0]).length();
    triangle_hit_point_with_area(v, b1, b2, two_area)
}

/// [`triangle_hit_point`] for a caller that already has twice the triangle's area,
/// `|(v1 − v0) × (v2 − v0)|` (computed exactly so: the bound depends on its bits), e.g. from
/// the unnormalised geometric normal it needs anyway: saves a cross product and a square root
/// per hit.
#[inline]
pub fn triangle_hit_point_with_area(
    v: &[Vec3; 3],
    b1: f32,
    b2: f32,
    two_area: f32,
) -> (Vec3, Vec3) {
    let b0 = 1.0 - b1 - b2;
    let (q0, q1, q2) = (v[0] * b0, v[1] * b1, v[2] * b2);
    let p = q0 + q1 + q2;
    let rounding = gamma(7) * (q0.abs() + q1.abs() + q2.abs());
    let r2 = (v[0] - p)
        .length_squared()
        .max((v[1] - p).length_squared())
        .max((v[2] - p).length_squared());
    let shape = 1.0 + r2 / two_area;
    let margin = TRIANGLE_MARGIN_ROUNDOFFS * UNIT_ROUNDOFF * r2.sqrt() * shape;
    (p, rounding + Vec3::splat(margin))
}

/// The hit `p` of a sphere (centre `c`, radius `r`) re-projected onto the sphere,
/// `c + r·(p − c)/|p − c|`, its error bound, and the unit outward normal.
///
/// pbrt bounds the re-projected point of a sphere at the origin by γ(5)·|p|. Ours are not at
/// the origin, and `c + r·n` has two error sources of different size: the normalisation and
/// the scaling by r (≈ 4 roundings relative to r·|n|, plus one for the product), then the
/// addition of c (one rounding relative to |p|). So the bound is γ(5)·(r·|n| + |p|): for
/// c = 0 it is pbrt's, for a small sphere far out it is dominated by |p| as it must be, and
/// for a large sphere near the origin by r·|n|. Its normal component (γ(5)·r at least) also
/// covers the quadratic's uncertainty about which side of the sphere a nearby origin is on
/// (|o − c|² − r² is computed to about 3.5 roundoffs of r², i.e. 3.5·u·r radially), which the
/// sphere test, unlike pbrt's, does not reject by an interval on `t`.
#[inline]
pub fn sphere_hit_point(c: Vec3, r: f32, p: Vec3) -> (Vec3, Vec3, Vec3) {
    let n = (p - c).normalize();
    let p = c + r * n;
    let error = gamma(5) * (r * n.abs() + p.abs());
    (p, error, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_bounds_contain_the_exact_points() {
        // A far, tilted triangle: the f64 point at the same barycentrics lies within the
        // rounding part of the bound (the margin is extra).
        let v = [
            Vec3::new(1.0e4, 2.0e4 + 0.3, -7.0e3),
            Vec3::new(1.0e4 + 1.7, 2.0e4, -7.0e3 + 0.2),
            Vec3::new(1.0e4 - 0.4, 2.0e4 + 1.1, -7.0e3 + 1.3),
        ];
        for (b1, b2) in [
            (0.1f32, 0.2f32),
            (0.7, 0.29),
            (0.0, 0.0),
            (1.0 / 3.0, 1.0 / 3.0),
        ] {
            let (p, e) = triangle_hit_point(&v, b1, b2);
            let b0 = 1.0 - b1 as f64 - b2 as f64;
            let exact =
                v[0].as_dvec3() * b0 + v[1].as_dvec3() * b1 as f64 + v[2].as_dvec3() * b2 as f64;
            let dev = (p.as_dvec3() - exact).abs();
            assert!(dev.cmple(e.as_dvec3()).all(), "{dev} vs {e}");
        }
        // A sphere off the origin: the re-projected point is on the sphere to within the bound
        // along the normal.
        let (c, r) = (Vec3::new(1.0e4, -3.0e3, 2.5e4), 0.75f32);
        for dir in [
            Vec3::X,
            Vec3::new(0.3, -0.8, 0.52),
            Vec3::new(-1.0, 1.0, 1.0),
        ] {
            let (p, e, n) = sphere_hit_point(c, r, c + dir.normalize() * (r * 1.0001));
            let radial = (p.as_dvec3() - c.as_dvec3()).length() - r as f64;
            assert!(radial.abs() <= n.abs().dot(e) as f64, "{radial} vs {e}");
            assert!((n.length() - 1.0).abs() < 1e-6);
        }
    }
}
