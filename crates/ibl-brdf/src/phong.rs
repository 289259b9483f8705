//! The modified, energy-conserving Phong BRDF (Lafortune & Willems 1994):
//! fr = kd/π + ks·(n+2)/(2π)·cosⁿα, with α the angle between ωi and the mirror direction R of ωo.
//!
//! Sampling picks the diffuse part (cosine hemisphere) or the specular lobe (pdf
//! (n+1)/(2π)·cosⁿα about R) with probabilities proportional to the luminances of kd and ks.
//! Lobe directions that fall below the surface are *rejected* (`sample` returns `None`), not
//! redrawn or renormalized: the density of the directions that are returned is then exactly
//! the unnormalized mixture `(1−p)·cos θi/π + p·(n+1)/(2π)·cosⁿα` restricted to the upper
//! hemisphere, which is what [`Phong::pdf`] returns. Its integral over the hemisphere is the
//! probability that a draw succeeds (< 1 at grazing ωo); a one-sample MIS estimator that counts
//! a rejected draw as zero is unbiased with exactly this density.
//!
//! Precision at huge exponents: 1 − cos α is computed as |ωi − R|²/2, which keeps its relative
//! precision when ωi is within a hair of R (the naive `1 − dot` cancels catastrophically), and
//! cosⁿα = exp(n·ln(1 − (1 − cos α))) via `ln_1p`. The lobe sampler is ibl-core's
//! `square_to_phong_lobe`, which is built the same way. Together they stay exact from n = 1 to
//! n = 10⁷ and beyond, with no overflow ((n+2)/(2π) stays far below f32's range).

use ibl_core::{Frame, INV_2PI, INV_PI, ONE_MINUS_EPSILON, Rgb, Vec2, Vec3, luminance, warp};

use crate::BrdfSample;

/// A modified Phong BRDF. Energy-conserving when kd + ks ≤ 1 per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phong {
    kd: Rgb,
    ks: Rgb,
    exponent: f32,
    /// Probability of sampling the specular lobe: lum(ks) / (lum(kd) + lum(ks)).
    spec_prob: f32,
}

/// The mirror direction of ωo about the normal z.
#[inline]
pub fn mirror(wo: Vec3) -> Vec3 {
    Vec3::new(-wo.x, -wo.y, wo.z)
}

/// 1 − cos α between two unit vectors, accurate when they are nearly equal.
#[inline]
pub fn one_minus_cos(a: Vec3, b: Vec3) -> f32 {
    0.5 * (a - b).length_squared()
}

/// cosⁿα given x = 1 − cos α (0 when cos α ≤ 0).
#[inline]
fn pow_cos(x: f32, n: f32) -> f32 {
    if x >= 1.0 {
        return 0.0;
    }
    (n * (-x).ln_1p()).exp()
}

impl Phong {
    /// A Phong BRDF. Negative or non-finite inputs are clamped to 0 (exponent to ≥ 0), so a
    /// bad texture value cannot produce a negative BRDF. Cheap: no allocation.
    #[inline]
    pub fn new(kd: Rgb, ks: Rgb, exponent: f32) -> Self {
        let clean = |c: Rgb| {
            Rgb::new(
                if c.x.is_finite() { c.x.max(0.0) } else { 0.0 },
                if c.y.is_finite() { c.y.max(0.0) } else { 0.0 },
                if c.z.is_finite() { c.z.max(0.0) } else { 0.0 },
            )
        };
        let (kd, ks) = (clean(kd), clean(ks));
        let exponent = if exponent.is_finite() {
            exponent.max(0.0)
        } else {
            0.0
        };
        let (ld, ls) = (luminance(kd), luminance(ks));
        let spec_prob = if ld + ls > 0.0 { ls / (ld + ls) } else { 0.0 };
        Phong {
            kd,
            ks,
            exponent,
            spec_prob,
        }
    }

    /// Diffuse reflectance kd.
    pub fn kd(&self) -> Rgb {
        self.kd
    }

    /// Specular reflectance ks (the lobe's albedo at normal incidence).
    pub fn ks(&self) -> Rgb {
        self.ks
    }

    /// The Phong exponent n.
    pub fn exponent(&self) -> f32 {
        self.exponent
    }

    /// Probability that [`Phong::sample`] draws from the specular lobe.
    pub fn specular_probability(&self) -> f32 {
        self.spec_prob
    }

    /// The Phong formula without the hemisphere test, for tabulating the BRDF on grids whose
    /// nodes may lie below the horizon (so interpolation there is not pulled towards zero).
    #[inline]
    pub fn eval_formula(&self, wi: Vec3, wo: Vec3) -> Rgb {
        let x = one_minus_cos(wi, mirror(wo));
        let lobe = (self.exponent + 2.0) * INV_2PI * pow_cos(x, self.exponent);
        self.kd * INV_PI + self.ks * lobe
    }

    /// fr(ωi, ωo); 0 if either direction is below the surface.
    #[inline]
    pub fn eval(&self, wi: Vec3, wo: Vec3) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Rgb::ZERO;
        }
        self.eval_formula(wi, wo)
    }

    /// fr and pdf together (they share cosⁿα).
    #[inline]
    pub fn eval_pdf(&self, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return (Rgb::ZERO, 0.0);
        }
        let n = self.exponent;
        let c = pow_cos(one_minus_cos(wi, mirror(wo)), n);
        let f = self.kd * INV_PI + self.ks * ((n + 2.0) * INV_2PI * c);
        let pdf = (1.0 - self.spec_prob) * wi.z * INV_PI + self.spec_prob * (n + 1.0) * INV_2PI * c;
        (f, pdf)
    }

    /// Solid-angle density of [`Phong::sample`] (exact, including rejection below the surface).
    #[inline]
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        self.eval_pdf(wi, wo).1
    }

    /// Draws ωi: the specular lobe with probability [`Phong::specular_probability`], else the
    /// cosine hemisphere. `None` when ωo is below the surface or the draw lands below it.
    #[inline]
    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<BrdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let p = self.spec_prob;
        let wi = if u.x < p {
            let ux = (u.x / p).min(ONE_MINUS_EPSILON);
            let local = warp::square_to_phong_lobe(Vec2::new(ux, u.y), self.exponent);
            Frame::from_normal(mirror(wo)).to_world(local).normalize()
        } else {
            let ux = ((u.x - p) / (1.0 - p)).min(ONE_MINUS_EPSILON);
            warp::square_to_cosine_hemisphere(Vec2::new(ux, u.y))
        };
        if wi.z <= 0.0 || !wi.is_finite() {
            return None;
        }
        let (f, pdf) = self.eval_pdf(wi, wo);
        if pdf <= 0.0 || !pdf.is_finite() {
            return None;
        }
        Some(BrdfSample {
            wi,
            weight: f * (wi.z / pdf),
            pdf,
        })
    }
}
