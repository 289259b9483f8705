//! Energy and reciprocity checks of any BRDF: the directional albedo ∫ fr cos θi dωi (≤ 1 for
//! a physically plausible BRDF) and the reciprocity error |fr(a, b) − fr(b, a)|.

use ibl_core::{Rgb, SampleStream, Vec3, luminance};

use crate::Brdf;

/// Directional albedo at ωo estimated with `samples` importance samples of the BRDF's own
/// sampler (unbiased; the Owen-scrambled Sobol stream makes it converge fast).
pub fn directional_albedo(brdf: &Brdf, wo: Vec3, samples: u32) -> Rgb {
    let mut acc = [0.0f64; 3];
    for i in 0..samples {
        if let Some(s) = brdf.sample(wo, SampleStream::from_seed(0x0a1b, i).next_2d()) {
            acc[0] += s.weight.x as f64;
            acc[1] += s.weight.y as f64;
            acc[2] += s.weight.z as f64;
        }
    }
    let n = samples.max(1) as f64;
    Rgb::new(
        (acc[0] / n) as f32,
        (acc[1] / n) as f32,
        (acc[2] / n) as f32,
    )
}

/// Reciprocity error over `pairs` quasi-random pairs of upper-hemisphere directions:
/// returns (Σ|Y(a,b) − Y(b,a)| / Σ (Y(a,b) + Y(b,a))/2, the largest single relative error),
/// with Y the luminance of fr. Both are 0 for a reciprocal BRDF.
pub fn reciprocity_error(brdf: &Brdf, pairs: u32) -> (f64, f64) {
    let (mut diff, mut sum, mut worst) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..pairs {
        let mut s = SampleStream::from_seed(0x7ec1, i);
        let a = ibl_core::warp::square_to_uniform_hemisphere(s.next_2d());
        let b = ibl_core::warp::square_to_uniform_hemisphere(s.next_2d());
        if a.z <= 1e-3 || b.z <= 1e-3 {
            continue;
        }
        let fab = luminance(brdf.eval(a, b)) as f64;
        let fba = luminance(brdf.eval(b, a)) as f64;
        let mean = 0.5 * (fab + fba);
        diff += (fab - fba).abs();
        sum += mean;
        if mean > 1e-6 {
            worst = worst.max((fab - fba).abs() / mean);
        }
    }
    (if sum > 0.0 { diff / sum } else { 0.0 }, worst)
}
