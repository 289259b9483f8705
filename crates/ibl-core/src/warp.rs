//! Sampling warps from the unit square, each with its pdf beside it.
//!
//! All directions are in a local frame whose z axis is the hemisphere's (or lobe's) axis. Pdfs
//! are per unit solid angle.

use crate::{INV_2PI, INV_4PI, INV_PI, PI, trig};
use glam::{Vec2, Vec3};

/// Shirley–Chiu concentric map from the square to the unit disk (area-preserving, low
/// distortion, so it keeps the sampler's stratification).
#[inline]
pub fn square_to_concentric_disk(u: Vec2) -> Vec2 {
    let a = 2.0 * u - Vec2::ONE;
    // θ = (π/4)·t in the first case and π/2 − (π/4)·t in the second, |t| ≤ 1: the sine and
    // cosine of (π/4)·t, swapped for the second. Written as selects, without branches, so
    // that random points cost no mispredictions and lanes of them vectorize
    // (`lanes::square_to_cosine_hemisphere`); the centre's 0/0 is discarded by the last one.
    let first = a.x.abs() > a.y.abs();
    let (t, r) = if first { (a.y, a.x) } else { (a.x, a.y) };
    let (s, c) = trig::sin_cos_small((PI / 4.0) * (t / r));
    let d = if first {
        Vec2::new(r * c, r * s)
    } else {
        Vec2::new(r * s, r * c)
    };
    if a.x == 0.0 && a.y == 0.0 {
        Vec2::ZERO
    } else {
        d
    }
}

/// Cosine-weighted hemisphere around +z (Malley's method on the concentric disk).
#[inline]
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = square_to_concentric_disk(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// Pdf of [`square_to_cosine_hemisphere`] for a direction with the given cos θ.
#[inline]
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * INV_PI
}

/// Uniform directions on the unit sphere.
#[inline]
pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
    on_circle_of_height(1.0 - 2.0 * u.x, u.y)
}

/// The unit vector at height `z` and azimuth φ = 2π·`t` (Archimedes: a uniform `z` gives
/// uniform directions on the zone it spans).
#[inline]
fn on_circle_of_height(z: f32, t: f32) -> Vec3 {
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = trig::sin_cos_pi(2.0 * t);
    Vec3::new(r * c, r * s, z)
}

/// Pdf of [`square_to_uniform_sphere`].
#[inline]
pub fn uniform_sphere_pdf() -> f32 {
    INV_4PI
}

/// Uniform directions on the hemisphere around +z.
#[inline]
pub fn square_to_uniform_hemisphere(u: Vec2) -> Vec3 {
    on_circle_of_height(u.x, u.y)
}

/// Pdf of [`square_to_uniform_hemisphere`].
#[inline]
pub fn uniform_hemisphere_pdf() -> f32 {
    INV_2PI
}

/// The normalized Phong lobe around +z: pdf (n+1)/(2π)·cosⁿα over the whole sphere of
/// directions (cos α ≥ 0 only, since cosⁿ is clamped at zero).
///
/// Accurate for huge exponents: cos α = u^(1/(n+1)) is formed through `ln`/`exp_m1`, so that
/// 1 − cos α (which sets sin α) keeps its precision when it is tiny — a naive
/// `sqrt(1 - c*c)` collapses the lobe to a delta in f32 beyond n ≈ 10⁷.
#[inline]
pub fn square_to_phong_lobe(u: Vec2, exponent: f32) -> Vec3 {
    // 1 - u is in (0, 1]: ln never sees 0.
    let l = ((1.0 - u.x as f64).ln()) / (exponent as f64 + 1.0);
    let one_minus_cos = -l.exp_m1(); // 1 - cos α, exact-ish for tiny values
    let cos = 1.0 - one_minus_cos;
    let sin = (one_minus_cos * (1.0 + cos)).max(0.0).sqrt();
    // φ = 2π·u.y needs no more than f32: only sin α needed f64.
    let (sp, cp) = trig::sin_cos_pi(2.0 * u.y);
    Vec3::new(
        (sin * cp as f64) as f32,
        (sin * sp as f64) as f32,
        cos as f32,
    )
}

/// Pdf of [`square_to_phong_lobe`] for a direction at cos α from the lobe axis.
#[inline]
pub fn phong_lobe_pdf(cos_alpha: f32, exponent: f32) -> f32 {
    if cos_alpha <= 0.0 {
        return 0.0;
    }
    ((exponent as f64 + 1.0) * (0.5 / std::f64::consts::PI) * pow_cos(cos_alpha, exponent)) as f32
}

/// cosⁿα in f64, without underflow surprises or `powf` slowness at integer-valued exponents.
#[inline]
pub fn pow_cos(cos_alpha: f32, exponent: f32) -> f64 {
    if cos_alpha <= 0.0 {
        return 0.0;
    }
    (exponent as f64 * (cos_alpha as f64).ln()).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SampleStream;

    fn mean_of<F: Fn(Vec3) -> f64>(n: u32, warp: impl Fn(Vec2) -> Vec3, f: F) -> f64 {
        let mut s = 0.0;
        for i in 0..n {
            s += f(warp(SampleStream::from_seed(3, i).next_2d()));
        }
        s / n as f64
    }

    #[test]
    fn cosine_hemisphere_moments() {
        // E[cos θ] under cos θ/π is 2/3.
        let m = mean_of(1 << 14, square_to_cosine_hemisphere, |d| d.z as f64);
        assert!((m - 2.0 / 3.0).abs() < 1e-3, "{m}");
        for i in 0..100 {
            let d = square_to_cosine_hemisphere(SampleStream::from_seed(1, i).next_2d());
            assert!((d.length() - 1.0).abs() < 1e-5 && d.z >= 0.0);
        }
    }

    #[test]
    fn phong_lobe_mean_cosine() {
        // E[cos α] = (n+1)/(n+2) under the (n+1)/(2π) cosⁿ lobe.
        for n in [1.0f32, 20.0, 200.0, 1e4, 1e7] {
            let m = mean_of(1 << 12, |u| square_to_phong_lobe(u, n), |d| d.z as f64);
            let exact = (n as f64 + 1.0) / (n as f64 + 2.0);
            assert!(
                ((1.0 - m) / (1.0 - exact) - 1.0).abs() < 0.02,
                "n={n}: {m} vs {exact}"
            );
        }
    }

    #[test]
    fn phong_pdf_integrates_to_one() {
        for n in [1.0f32, 50.0, 1e4] {
            // ∫ pdf dω = 2π ∫₀¹ pdf(c) dc, integrated in the variable c^(n+1) to resolve the peak.
            let steps = 20_000;
            let mut sum = 0.0f64;
            for k in 0..steps {
                let w = (k as f64 + 0.5) / steps as f64; // w = c^(n+1)
                let c = w.powf(1.0 / (n as f64 + 1.0));
                let dc_dw = c / ((n as f64 + 1.0) * w);
                sum += phong_lobe_pdf(c as f32, n) as f64 * dc_dw / steps as f64;
            }
            let total = 2.0 * std::f64::consts::PI * sum;
            assert!((total - 1.0).abs() < 2e-3, "n={n}: {total}");
        }
    }

    #[test]
    fn uniform_sphere_is_centred() {
        let m = mean_of(1 << 12, square_to_uniform_sphere, |d| {
            (d.x + d.y + d.z) as f64
        });
        assert!(m.abs() < 2e-3);
        let h = mean_of(1 << 12, square_to_uniform_hemisphere, |d| d.z as f64);
        assert!((h - 0.5).abs() < 2e-3);
    }
}
