//! Polynomial `sin`/`cos`/`atan2`/`acos` for the direction ↔ texture-coordinate maps and the
//! sampling warps.
//!
//! Why not libm: a direct-lighting sample maps a handful of directions to lat-long
//! coordinates and back, and glibc's `atanf`, `atan2f`, `acosf` and `sincosf` took 13 % of the
//! render (they are correctly rounded in nearly all cases, with branches and table lookups we
//! do not need). These are Cephes' single-precision sine and cosine (Moshier, *Methods and
//! Programs for Mathematical Functions*) and Abramowitz & Stegun's arctangent and arccosine
//! polynomials (4.4.49, 4.4.46), with the range reductions written as selects so that
//! random directions do not cost branch mispredictions, and without divisions beyond atan2's
//! one. Absolute error ≤ 5·10⁻⁷ (two ulps of π) over their whole domain (tests below, against
//! f64): 1/10 000 of a texel of an 8k lat-long map.
//! The crates that offer fast approximations (`micromath`, `fast-math`) are far less accurate
//! (~10⁻³), which would move samples across texels.
//!
//! No `mul_add`: without hardware FMA it is a slow libm call, and the build must stay fast and
//! bit-identical on any x86-64.

use std::f32::consts::{FRAC_PI_2, PI};

/// (sin x, cos x) for |x| ≤ π/4: the polynomial kernels alone.
#[inline]
pub fn sin_cos_small(x: f32) -> (f32, f32) {
    let z = x * x;
    let s = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * x + x;
    let c = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    (s, c)
}

/// (sin πx, cos πx) for |x| < 2²²: the argument in half turns makes the range reduction exact
/// (x − q/2 has no rounding error), so there is no large-argument accuracy loss to manage.
#[inline]
pub fn sin_cos_pi(x: f32) -> (f32, f32) {
    // q = round(2x), by truncation: `round` is a libm call on baseline x86-64.
    let q = (2.0 * x + 0.5f32.copysign(x)) as i32;
    let r = x - 0.5 * q as f32; // |r| ≤ 1/4, exact
    let (s, c) = sin_cos_small(PI * r);
    // Rotate by q quarter turns.
    let k = q & 3;
    let (s, c) = if k & 1 == 0 { (s, c) } else { (c, -s) };
    if k & 2 == 0 { (s, c) } else { (-s, -c) }
}

/// c₀ + c₁x + … + c₇x⁷ by Estrin's scheme: three dependent levels instead of Horner's seven.
#[inline]
fn estrin7(x: f32, c: [f32; 8]) -> f32 {
    let x2 = x * x;
    let x4 = x2 * x2;
    let p01 = c[0] + c[1] * x;
    let p23 = c[2] + c[3] * x;
    let p45 = c[4] + c[5] * x;
    let p67 = c[6] + c[7] * x;
    (p01 + p23 * x2) + (p45 + p67 * x2) * x4
}

/// atan t for t ∈ [0, 1]: Abramowitz & Stegun 4.4.49 (|ε| ≤ 2·10⁻⁸ before rounding), one
/// polynomial in t² over the whole interval: no second division (the Cephes reduction around
/// π/4 costs one) and a short dependency chain.
#[inline]
fn atan_unit(t: f32) -> f32 {
    let s = t * t;
    let s4 = (s * s) * (s * s);
    let c = [
        1.0,
        -0.333_331_45,
        0.199_935_51,
        -0.142_089,
        0.106_562_64,
        -0.075_289_64,
        0.042_909_614,
        -0.016_165_737,
    ];
    t * (estrin7(s, c) + 0.002_866_225_7 * (s4 * s4))
}

/// atan2(y, x) ∈ [−π, π], with the signs of zeros handled like libm's for the cases that
/// matter here (atan2(±0, +0) = ±0, atan2(±0, −0) = ±π); NaN in, NaN out.
#[inline]
pub fn atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ay > ax { (ax, ay) } else { (ay, ax) };
    let t = if hi > 0.0 { lo / hi } else { 0.0 };
    let t = if t.is_nan() { 1.0 } else { t }; // ∞/∞: the diagonal
    let mut a = atan_unit(t);
    if ay > ax {
        a = FRAC_PI_2 - a;
    }
    if x.is_sign_negative() {
        a = PI - a;
    }
    if x.is_nan() || y.is_nan() {
        return f32::NAN;
    }
    a.copysign(y)
}

/// acos x for x ∈ [−1, 1] (clamped): Abramowitz & Stegun 4.4.46, √(1 − |x|)·P(|x|) with
/// |ε| ≤ 2·10⁻⁸ before rounding, reflected for x < 0. The square root carries the
/// singularity at ±1, so it stays accurate up to the poles, and there is no division.
#[inline]
// The leading coefficient is A&S's fit, one ulp below π/2 in f32, not π/2 itself.
#[allow(clippy::approx_constant)]
pub fn acos(x: f32) -> f32 {
    let a = x.abs().min(1.0);
    let c = [
        1.570_796_3,
        -0.214_598_8,
        0.088_978_99,
        -0.050_174_303,
        0.030_891_88,
        -0.017_088_126,
        0.006_670_09,
        -0.001_262_491_1,
    ];
    let r = (1.0 - a).sqrt() * estrin7(a, c);
    let r = if x < 0.0 { PI - r } else { r };
    if x.is_nan() { f32::NAN } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every float of [a, b] at a stride that visits ~2M of them, plus both ends.
    fn grid(a: f32, b: f32) -> impl Iterator<Item = f32> {
        let n = 2_000_000;
        (0..=n).map(move |k| a + (b - a) * (k as f32 / n as f32))
    }

    #[test]
    fn sin_cos_pi_is_accurate_over_many_turns() {
        let mut worst = 0.0f64;
        for x in grid(-9.0, 9.0) {
            let (s, c) = sin_cos_pi(x);
            let xd = std::f64::consts::PI * x as f64;
            worst = worst.max((s as f64 - xd.sin()).abs().max((c as f64 - xd.cos()).abs()));
        }
        assert!(worst < 3e-7, "worst error {worst:e}");
        // Exact at the quarter turns, so directions built from them land on the axes.
        assert_eq!(sin_cos_pi(0.0), (0.0, 1.0));
        assert_eq!(sin_cos_pi(0.5), (1.0, 0.0));
        assert_eq!(sin_cos_pi(1.0), (0.0, -1.0));
        assert_eq!(sin_cos_pi(-0.5), (-1.0, 0.0));
    }

    #[test]
    fn sin_cos_small_is_accurate() {
        let mut worst = 0.0f64;
        for x in grid(-std::f32::consts::FRAC_PI_4, std::f32::consts::FRAC_PI_4) {
            let (s, c) = sin_cos_small(x);
            let xd = x as f64;
            worst = worst.max((s as f64 - xd.sin()).abs().max((c as f64 - xd.cos()).abs()));
        }
        assert!(worst < 2e-7, "worst error {worst:e}");
    }

    #[test]
    fn atan2_is_accurate_all_round() {
        let mut worst = 0.0f64;
        for a in grid(-PI, PI) {
            // Points on circles of very different radii, so that t = lo/hi covers [0, 1].
            for r in [1e-30f32, 1.0, 3e7] {
                let (y, x) = ((a.sin() * r), (a.cos() * r));
                let exact = (y as f64).atan2(x as f64);
                worst = worst.max((atan2(y, x) as f64 - exact).abs());
            }
        }
        assert!(worst < 4e-7, "worst error {worst:e}");
        for (y, x) in [
            (0.0f32, 1.0f32),
            (-0.0, 1.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 0.0),
            (-0.0, 0.0),
            (0.0, -0.0),
            (-0.0, -0.0),
            (f32::INFINITY, f32::INFINITY),
            (f32::INFINITY, 1.0),
            (-2.0, f32::NEG_INFINITY),
        ] {
            let (got, want) = (atan2(y, x), y.atan2(x));
            assert!(
                (got - want).abs() < 4e-7 && got.is_sign_negative() == want.is_sign_negative(),
                "atan2({y}, {x}) = {got}, libm {want}"
            );
        }
        assert!(atan2(f32::NAN, 1.0).is_nan() && atan2(1.0, f32::NAN).is_nan());
    }

    #[test]
    fn acos_is_accurate_up_to_the_ends() {
        let mut worst = 0.0f64;
        for x in grid(-1.0, 1.0) {
            worst = worst.max((acos(x) as f64 - (x as f64).acos()).abs());
        }
        assert!(worst < 5e-7, "worst error {worst:e}");
        assert_eq!(acos(1.0), 0.0);
        assert_eq!(acos(-1.0), PI);
        assert_eq!(acos(2.0), 0.0);
    }
}
