//! The Lambertian BRDF fr = albedo/π, sampled with the cosine-weighted hemisphere (whose pdf
//! is proportional to fr·cos θi, so every sample carries the same weight: the albedo).

use ibl_core::{INV_PI, Rgb, Vec2, Vec3, warp};

use crate::BrdfSample;

/// A perfectly diffuse reflector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Diffuse {
    /// Directional-hemispherical reflectance (≤ 1 per channel for energy conservation).
    pub albedo: Rgb,
}

impl Diffuse {
    /// A diffuse BRDF of the given albedo.
    pub fn new(albedo: Rgb) -> Self {
        Diffuse { albedo }
    }

    /// fr(ωi, ωo) = albedo/π above the surface, 0 below.
    #[inline]
    pub fn eval(&self, wi: Vec3, wo: Vec3) -> Rgb {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Rgb::ZERO;
        }
        self.albedo * INV_PI
    }

    /// Cosine-weighted sample; `None` when ωo is below the surface or the draw is degenerate.
    #[inline]
    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<BrdfSample> {
        self.sample_drawn(wo, warp::square_to_cosine_hemisphere(u))
    }

    /// [`Self::sample`] with its cosine-weighted direction already drawn:
    /// `wi = warp::square_to_cosine_hemisphere(u)` (for a caller that draws a group's
    /// directions together, `ibl_core::lanes::square_to_cosine_hemisphere`).
    #[inline]
    pub fn sample_drawn(&self, wo: Vec3, wi: Vec3) -> Option<BrdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let pdf = warp::cosine_hemisphere_pdf(wi.z);
        if pdf <= 0.0 {
            return None;
        }
        Some(BrdfSample {
            wi,
            weight: self.albedo,
            pdf,
        })
    }

    /// Solid-angle density of [`Diffuse::sample`].
    #[inline]
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        warp::cosine_hemisphere_pdf(wi.z)
    }
}
