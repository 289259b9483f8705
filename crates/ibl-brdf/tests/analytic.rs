//! Diffuse and Phong: energy (directional albedo against closed forms, ≤ 1 everywhere),
//! reciprocity, agreement of sample/eval/pdf, and χ² tests of the samplers.

use ibl_brdf::energy::{directional_albedo, reciprocity_error};
use ibl_brdf::phong::mirror;
use ibl_brdf::{Brdf, BrdfSample};
use ibl_core::chi2::{Chi2Config, chi2_test};
use ibl_core::{Frame, Rgb, SampleStream, Vec3};

fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

/// ∫ fr cos θi dωi by deterministic quadrature around the mirror direction: a geometric grid
/// in s = 1 − cos α (resolving lobes of any sharpness) times a uniform grid in azimuth.
fn quadrature_albedo(b: &Brdf, wo: Vec3) -> [f64; 3] {
    let frame = Frame::from_normal(mirror(wo));
    let (ns, np) = (3000usize, 128usize);
    let s_min = 1e-12f64;
    let ratio = (2.0 / s_min).powf(1.0 / ns as f64);
    let mut acc = [0.0f64; 3];
    let dphi = std::f64::consts::TAU / np as f64;
    for k in 0..=ns {
        let (s0, s1) = if k == 0 {
            (0.0, s_min)
        } else {
            (
                s_min * ratio.powi(k as i32 - 1),
                s_min * ratio.powi(k as i32),
            )
        };
        let s = 0.5 * (s0 + s1);
        let cos = 1.0 - s;
        let sin = (s * (2.0 - s)).max(0.0).sqrt();
        for j in 0..np {
            let phi = (j as f64 + 0.5) * dphi;
            let wi = frame.to_world(Vec3::new(
                (sin * phi.cos()) as f32,
                (sin * phi.sin()) as f32,
                cos as f32,
            ));
            if wi.z <= 0.0 {
                continue;
            }
            let f = b.eval(wi, wo) * wi.z;
            for c in 0..3 {
                acc[c] += f[c] as f64 * (s1 - s0) * dphi;
            }
        }
    }
    acc
}

#[test]
fn white_diffuse_albedo_is_one() {
    let b = Brdf::diffuse(Rgb::ONE);
    for theta in [0.0, 45.0, 89.0] {
        let a = quadrature_albedo(&b, dir(theta, 30.0));
        assert!(a.iter().all(|x| (x - 1.0).abs() < 1e-3), "{a:?}");
        let m = directional_albedo(&b, dir(theta, 30.0), 1024);
        assert!((m - Rgb::ONE).abs().max_element() < 1e-5);
    }
}

#[test]
fn phong_albedo_is_kd_plus_ks_at_normal_incidence_and_at_most_one() {
    let (kd, ks) = (Rgb::new(0.3, 0.2, 0.1), Rgb::new(0.7, 0.5, 0.9));
    for n in [1.0f32, 20.0, 200.0, 10_000.0, 1e6] {
        let b = Brdf::phong(kd, ks, n);
        // Normal incidence: R = n, so the lobe integrates cosⁿα·cos α to 2π/(n+2) exactly.
        let a = quadrature_albedo(&b, Vec3::Z);
        for c in 0..3 {
            let want = (kd[c] + ks[c]) as f64;
            assert!((a[c] - want).abs() < 2e-3, "n={n}: {a:?} vs {want}");
        }
        for theta in [30.0, 60.0, 80.0, 89.0] {
            let wo = dir(theta, 120.0);
            let a = quadrature_albedo(&b, wo);
            assert!(
                a.iter().all(|&x| x <= 1.0 + 1e-3),
                "n={n} θo={theta}: {a:?}"
            );
            // The sampler's mean weight is the same integral.
            let m = directional_albedo(&b, wo, 1 << 14);
            for c in 0..3 {
                assert!(
                    (m[c] as f64 - a[c]).abs() < 0.01 * a[c].max(0.05),
                    "n={n} θo={theta}: MC {m} vs quadrature {a:?}"
                );
            }
        }
    }
}

#[test]
fn analytic_models_are_reciprocal() {
    for b in [
        Brdf::diffuse(Rgb::splat(0.8)),
        Brdf::phong(Rgb::splat(0.2), Rgb::splat(0.7), 50.0),
    ] {
        let (mean, worst) = reciprocity_error(&b, 2000);
        assert!(mean < 1e-5 && worst < 1e-3, "{b:?}: {mean} {worst}");
    }
}

#[test]
fn sample_weight_and_pdf_agree_with_eval() {
    let models = [
        Brdf::diffuse(Rgb::new(0.5, 0.6, 0.7)),
        Brdf::phong(Rgb::splat(0.3), Rgb::splat(0.6), 1.0),
        Brdf::phong(Rgb::splat(0.3), Rgb::splat(0.6), 10_000.0),
        Brdf::phong(Rgb::ZERO, Rgb::splat(0.9), 1e7),
    ];
    for b in &models {
        for theta in [0.0, 40.0, 85.0] {
            let wo = dir(theta, 10.0);
            for i in 0..2000 {
                let Some(BrdfSample { wi, weight, pdf }) =
                    b.sample(wo, SampleStream::from_seed(9, i).next_2d())
                else {
                    continue;
                };
                assert!(wi.z > 0.0 && (wi.length() - 1.0).abs() < 1e-5);
                let p = b.pdf(wi, wo);
                assert!((p - pdf).abs() <= 1e-4 * p, "{b:?}: {p} vs {pdf}");
                assert_eq!(b.eval_pdf(wi, wo), (b.eval(wi, wo), p));
                let w = b.eval(wi, wo) * wi.z / p;
                assert!((w - weight).abs().max_element() <= 1e-4 * w.max_element().max(1e-3));
            }
        }
        // Below the surface: nothing.
        assert!(
            b.sample(dir(95.0, 0.0), ibl_core::Vec2::splat(0.3))
                .is_none()
        );
        assert_eq!(b.eval(dir(95.0, 0.0), Vec3::Z), Rgb::ZERO);
        assert_eq!(b.pdf(Vec3::Z, dir(95.0, 0.0)), 0.0);
    }
}

#[test]
fn huge_exponents_keep_their_lobe() {
    // At n = 10⁸ the lobe is ~10⁻⁴ rad wide: fr at 1/√n from R must still be exp(−1/2) of the
    // peak, which needs 1 − cos α to be computed without cancellation.
    let n = 1e8f32;
    let b = Brdf::phong(Rgb::ZERO, Rgb::ONE, n);
    let wo = dir(30.0, 0.0);
    let r = mirror(wo);
    let peak = b.eval(r, wo).x as f64;
    let want_peak = (n as f64 + 2.0) / std::f64::consts::TAU;
    assert!((peak / want_peak - 1.0).abs() < 1e-4, "{peak} {want_peak}");
    let off = Frame::from_normal(r).to_world(Vec3::new(
        (1.0 / n.sqrt()).sin(),
        0.0,
        (1.0 / n.sqrt()).cos(),
    ));
    let ratio = b.eval(off, wo).x as f64 / peak;
    assert!((ratio - (-0.5f64).exp()).abs() < 0.01, "{ratio}");
}

const SUITE: u32 = 18;

fn chi2(b: &Brdf, wo: Vec3, cfg: Chi2Config) {
    let r = chi2_test(
        &Chi2Config {
            tests_in_suite: SUITE,
            ..cfg
        },
        |i| {
            b.sample(wo, SampleStream::from_seed(77, i).next_2d())
                .map(|s| s.wi)
        },
        |d| b.pdf(d, wo) as f64,
    );
    match r {
        Ok(rep) => assert!(rep.pdf_integral <= 1.0 + 2e-3, "{rep:?}"),
        Err(e) => panic!("{b:?} at ωo = {wo}: {e}"),
    }
}

#[test]
fn chi2_diffuse() {
    let b = Brdf::diffuse(Rgb::splat(0.7));
    for theta in [0.0, 85.0] {
        chi2(
            &b,
            dir(theta, 20.0),
            Chi2Config {
                samples: 300_000,
                ..Default::default()
            },
        );
    }
}

#[test]
fn chi2_phong() {
    for n in [1.0f32, 20.0, 200.0, 10_000.0] {
        let b = Brdf::phong(Rgb::splat(0.2), Rgb::splat(0.7), n);
        for theta in [0.0, 85.0] {
            let wo = dir(theta, 20.0);
            if n <= 20.0 {
                // The whole sphere around R: the diffuse part and the rejection below the surface
                // (fine subdivisions: the pdf jumps to zero at the horizon).
                chi2(
                    &b,
                    wo,
                    Chi2Config {
                        axis: mirror(wo),
                        samples: 300_000,
                        subdivisions: 48,
                        ..Default::default()
                    },
                );
            } else {
                // A cap around R that the lobe spans: the lobe's shape; the diffuse part and
                // the rejected draws are checked in aggregate by the outside bin.
                chi2(
                    &b,
                    wo,
                    Chi2Config {
                        axis: mirror(wo),
                        gamma: 0.5,
                        s_max: 20.0 / n as f64,
                        samples: 300_000,
                        ..Default::default()
                    },
                );
            }
        }
    }
}

#[test]
fn chi2_rejects_a_wrong_phong_pdf() {
    // The test kit is sharp enough to see a pdf that ignores the lobe's normalization change.
    let b = Brdf::phong(Rgb::splat(0.2), Rgb::splat(0.7), 200.0);
    let wrong = Brdf::phong(Rgb::splat(0.2), Rgb::splat(0.7), 180.0);
    let wo = dir(40.0, 0.0);
    let r = chi2_test(
        &Chi2Config {
            axis: mirror(wo),
            gamma: 0.5,
            s_max: 0.1,
            samples: 300_000,
            ..Default::default()
        },
        |i| {
            b.sample(wo, SampleStream::from_seed(77, i).next_2d())
                .map(|s| s.wi)
        },
        |d| wrong.pdf(d, wo) as f64,
    );
    assert!(r.is_err());
}
