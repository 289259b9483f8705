//! Rays, floating-point error bounds and the self-intersection offset.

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

/// The unit roundoff of f32 (half an ulp of 1): one correctly rounded operation has a relative
/// error of at most this.
pub const UNIT_ROUNDOFF: f32 = f32::EPSILON * 0.5;

/// γ(n) = n·u / (1 − n·u) (Higham), u = [`UNIT_ROUNDOFF`]: the relative error bound of `n`
/// successive rounded operations, as pbrt-v4 uses it for its error bounds.
#[inline]
pub const fn gamma(n: u32) -> f32 {
    let nu = n as f32 * UNIT_ROUNDOFF;
    nu / (1.0 - nu)
}

/// Starts a ray leaving the surface point `p` toward `dir` at a point that is provably off the
/// surface: `p_error` is a per-axis bound on how far `p` may lie from the surface as the ray
/// queries see it (hit-point rounding plus the intersector's own uncertainty, see
/// `SurfacePoint::p_error`), and `ng` the unit geometric normal.
///
/// The origin moves along `ng` (toward the side `dir` leaves on) by `d = |ng|·p_error`, the
/// largest distance from the surface's plane any point of the error box around `p` can have,
/// and each moved coordinate is then rounded one float further away from the surface, so that
/// rounding the sum cannot bring it back inside the box (pbrt-v4's `OffsetRayOrigin`). The
/// offset is along the normal rather than the ray, so grazing rays leave as reliably as
/// perpendicular ones. Nothing here scales with the scene: the offset is as small as the error
/// of this one point allows, which keeps contact shadows where two surfaces touch.
#[inline(always)]
pub fn offset_origin(p: Vec3, p_error: Vec3, ng: Vec3, dir: Vec3) -> Vec3 {
    // The dot product and the products with `ng` round, and `ng` is unit only to a few ulps:
    // the factor keeps the offset at or beyond the exact bound.
    let d = ng.abs().dot(p_error) * (1.0 + gamma(8));
    let offset = if ng.dot(dir) < 0.0 { -d * ng } else { d * ng };
    let po = p + offset;
    Vec3::new(
        step_away(po.x, offset.x),
        step_away(po.y, offset.y),
        step_away(po.z, offset.z),
    )
}

/// `v` moved to the next float in the direction of `sign`'s sign (unchanged for ±0): pbrt's
/// `NextFloatUp`/`NextFloatDown` for the finite coordinates of a hit point, written with
/// selects instead of `f32::next_up`'s special-case branches (this runs once per shadow ray).
#[inline(always)]
pub(crate) fn step_away(v: f32, sign: f32) -> f32 {
    // next_down(v) = −next_up(−v): flip into the "up" case and back.
    let flip = sign < 0.0;
    let w = if flip { -v } else { v } + 0.0; // + 0.0 turns −0 into +0
    let bits = w.to_bits() as i32;
    // Up from a non-negative float is one more in its bits, from a negative one one less.
    let up = f32::from_bits(bits.wrapping_add(1 | (bits >> 31)) as u32);
    let r = if flip { -up } else { up };
    if sign == 0.0 { v } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_bounds_n_roundings() {
        assert_eq!(gamma(0), 0.0);
        assert!(gamma(1) > UNIT_ROUNDOFF && gamma(1) < 1.0001 * UNIT_ROUNDOFF);
        // (1 + u)^n − 1 ≤ γ(n): the product of n worst-case roundings stays inside.
        let worst = (1.0f64 + UNIT_ROUNDOFF as f64).powi(7) - 1.0;
        assert!(worst <= gamma(7) as f64);
    }

    #[test]
    fn offset_moves_to_the_side_the_direction_leaves_on() {
        let p = Vec3::new(1.0e4, 0.0, 0.0);
        let n = Vec3::Y;
        let err = Vec3::splat(1e-3);
        let up = offset_origin(p, err, n, Vec3::new(1.0, 0.01, 0.0).normalize());
        let down = offset_origin(p, err, n, Vec3::new(1.0, -0.01, 0.0).normalize());
        assert!(up.y >= 1e-3 && down.y <= -1e-3);
        // Along the normal only: the tangential coordinates do not move.
        assert_eq!((up.x, up.z, down.x, down.z), (p.x, 0.0, p.x, 0.0));
    }

    #[test]
    fn step_away_is_next_up_and_next_down() {
        for v in [
            0.0f32,
            -0.0,
            1.0,
            -1.0,
            1.5e-42,
            -1.5e-42,
            3.7e4,
            -2.2e-3,
            f32::MAX / 2.0,
        ] {
            assert_eq!(step_away(v, 1.0).to_bits(), v.next_up().to_bits(), "{v}");
            assert_eq!(step_away(v, -0.5).to_bits(), v.next_down().to_bits(), "{v}");
            assert_eq!(step_away(v, 0.0).to_bits(), v.to_bits());
        }
    }

    #[test]
    fn offset_point_lies_outside_every_point_of_the_error_box() {
        // Tilted normals, points of every magnitude: each corner of the error box around p,
        // seen along the normal, lies strictly behind the offset origin.
        for (k, s) in [1e-3f32, 1.0, 3.7e2, 1.2e4, 2.0e5].into_iter().enumerate() {
            let p = Vec3::new(1.3, -0.7, 0.4 + k as f32) * s;
            let n = Vec3::new(0.3, 0.9, -0.2 + 0.1 * k as f32).normalize();
            let err = p.abs() * gamma(7);
            let o = offset_origin(p, err, n, n + Vec3::X * 0.5);
            for corner in 0..8 {
                let sign = |b: u32| if corner >> b & 1 == 0 { -1.0 } else { 1.0 };
                let c = p.as_dvec3() + err.as_dvec3() * glam::DVec3::new(sign(0), sign(1), sign(2));
                assert!(n.as_dvec3().dot(o.as_dvec3() - c) > 0.0, "{s}");
            }
        }
    }
}
