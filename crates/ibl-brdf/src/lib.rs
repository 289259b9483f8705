//! BRDFs of the ibl renderer: what fr is at a shading point, how to importance-sample it, and
//! how measured data gets from the MERL database into a compact pack the renderer loads fast.
//!
//! Every model works in the local shading frame (z = normal, x = tangent) with ωi toward the
//! light and ωo toward the viewer, both unit and pointing away from the surface. Every model
//! answers `eval` (fr, not fr·cos), `sample` and `pdf`, and the three agree: `sample` returns
//! fr·cos θi/pdf as its weight, and `pdf` is the exact solid-angle density of the directions
//! `sample` returns (draws that land below the surface are rejected with `None`, and `pdf`
//! is the density of the accepted ones, which is what one-sample MIS needs).
//!
//! - [`Diffuse`]: albedo/π, cosine-sampled.
//! - [`Phong`]: modified energy-conserving Phong, exact up to huge exponents.
//! - [`Tabulated`]: an in/out ([`InOutTable`]) or half/difference ([`HalfDiffTable`]) table
//!   with a table-driven importance sampler (`table_sampling`).
//! - [`merl`] reads and writes the MERL `.binary` format; [`pack`] reads and writes our
//!   `.ibrdf` pack (`docs/brdf-pack-format.md`).
//!
//! ```
//! use ibl_brdf::Brdf;
//! use ibl_core::{Rgb, SampleStream, Vec3};
//! // Modified Phong, kd + ks = 1: at normal incidence it reflects exactly everything.
//! let b = Brdf::phong(Rgb::splat(0.3), Rgb::splat(0.7), 20.0);
//! let wo = Vec3::Z;
//! let (n, mut sum) = (4096, Rgb::ZERO);
//! for i in 0..n {
//!     if let Some(s) = b.sample(wo, SampleStream::new(3, 0, 0, i).next_2d()) {
//!         // sample, eval and pdf agree: the weight is fr·cos θi / pdf.
//!         assert!((b.pdf(s.wi, wo) / s.pdf - 1.0).abs() < 1e-4);
//!         let w = b.eval(s.wi, wo) * s.wi.z / s.pdf;
//!         assert!((w - s.weight).abs().max_element() < 1e-4 * w.max_element());
//!         sum += s.weight;
//!     }
//! }
//! let albedo = sum / n as f32;
//! assert!((albedo.x - 1.0).abs() < 1e-2, "{albedo}");
//! ```

pub mod cornell;
pub mod diffuse;
pub mod energy;
pub mod half_diff;
mod interpolation;
pub mod merl;
pub mod pack;
pub mod phong;
pub mod table_sampling;
pub mod tabulated;

pub use diffuse::Diffuse;
pub use half_diff::HalfDiffTable;
pub use pack::load_pack;
pub use phong::Phong;
pub use tabulated::{InOutTable, Table, Tabulated};

use ibl_core::{Rgb, Vec2, Vec3};
use std::sync::Arc;

/// One importance sample of a BRDF.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrdfSample {
    /// The sampled incident direction (unit, above the surface).
    pub wi: Vec3,
    /// fr(ωi, ωo)·cos θi / pdf.
    pub weight: Rgb,
    /// Solid-angle density of ωi (equal to [`Brdf::pdf`] of the same pair).
    pub pdf: f32,
}

/// How tables are looked up between their nodes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Lookup {
    /// Multilinear interpolation between bin centres (φ wrapping).
    #[default]
    Interpolated,
    /// The value of the bin containing the direction (the MERL reference reader's lookup).
    Nearest,
}

/// A material's BRDF. Cheap to clone (measured tables are shared), `Send + Sync`.
#[derive(Clone, Debug)]
pub enum Brdf {
    /// Lambertian.
    Diffuse(Diffuse),
    /// Modified Phong.
    Phong(Phong),
    /// A measured (tabulated) BRDF.
    Measured(Arc<Tabulated>),
}

impl Brdf {
    /// A Lambertian BRDF of the given albedo.
    #[inline]
    pub fn diffuse(albedo: Rgb) -> Brdf {
        Brdf::Diffuse(Diffuse::new(albedo))
    }

    /// A modified Phong BRDF (no allocation: build one per hit if kd is textured).
    #[inline]
    pub fn phong(kd: Rgb, ks: Rgb, exponent: f32) -> Brdf {
        Brdf::Phong(Phong::new(kd, ks, exponent))
    }

    /// A measured BRDF.
    pub fn measured(table: Arc<Tabulated>) -> Brdf {
        Brdf::Measured(table)
    }

    /// fr(ωi, ωo) (not times cos θi); 0 if either direction is below the surface.
    #[inline]
    pub fn eval(&self, wi: Vec3, wo: Vec3) -> Rgb {
        match self {
            Brdf::Diffuse(b) => b.eval(wi, wo),
            Brdf::Phong(b) => b.eval(wi, wo),
            Brdf::Measured(b) => b.eval(wi, wo),
        }
    }

    /// Importance-samples ωi given ωo; `None` when ωo is below the surface or the draw is
    /// rejected (below the surface).
    #[inline]
    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<BrdfSample> {
        match self {
            Brdf::Diffuse(b) => b.sample(wo, u),
            Brdf::Phong(b) => b.sample(wo, u),
            Brdf::Measured(b) => b.sample(wo, u),
        }
    }

    /// The exact solid-angle density with which [`Brdf::sample`] returns ωi.
    #[inline]
    pub fn pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        match self {
            Brdf::Diffuse(b) => b.pdf(wi, wo),
            Brdf::Phong(b) => b.pdf(wi, wo),
            Brdf::Measured(b) => b.pdf(wi, wo),
        }
    }

    /// `(eval(ωi, ωo), pdf(ωi, ωo))` in one call: for light-sampled directions under MIS,
    /// where Phong shares cosⁿα between the two.
    #[inline]
    pub fn eval_pdf(&self, wi: Vec3, wo: Vec3) -> (Rgb, f32) {
        match self {
            Brdf::Phong(b) => b.eval_pdf(wi, wo),
            _ => (self.eval(wi, wo), self.pdf(wi, wo)),
        }
    }

    /// The Phong exponent for reflection occlusion: `Some(n)` for Phong; for a measured BRDF
    /// the equivalent exponent of its glossy lobe ([`Tabulated::equivalent_phong_exponent`],
    /// `None` if it has none); `None` for diffuse.
    #[inline]
    pub fn phong_exponent(&self) -> Option<f32> {
        match self {
            Brdf::Phong(b) => Some(b.exponent()),
            Brdf::Measured(t) => t.equivalent_phong_exponent(),
            Brdf::Diffuse(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brdf_is_send_sync_and_cheap() {
        fn assert_send_sync<T: Send + Sync + Clone>() {}
        assert_send_sync::<Brdf>();
        assert!(std::mem::size_of::<Brdf>() <= 48);
    }
}
