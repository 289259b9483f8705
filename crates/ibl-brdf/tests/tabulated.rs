//! Tabulated BRDFs: χ² tests of the table samplers (in/out isotropic and anisotropic,
//! half/difference), sample/pdf/eval agreement, and packed Phong against the analytic model.

use ibl_brdf::pack::{Precision, Source, read_pack, write_pack};
use ibl_brdf::phong::{Phong, mirror};
use ibl_brdf::{Brdf, HalfDiffTable, InOutTable, Table, Tabulated};
use ibl_core::chi2::{Chi2Config, chi2_test};
use ibl_core::{Rgb, SampleStream, Vec3};
use std::sync::Arc;

fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

const SUITE: u32 = 10;

fn chi2(b: &Brdf, wo: Vec3, cfg: Chi2Config) {
    let r = chi2_test(
        &Chi2Config {
            tests_in_suite: SUITE,
            samples: 300_000,
            subdivisions: 32,
            ..cfg
        },
        |i| {
            b.sample(wo, SampleStream::from_seed(31, i).next_2d())
                .map(|s| s.wi)
        },
        |d| b.pdf(d, wo) as f64,
    );
    if let Err(e) = r {
        panic!("at ωo = {wo}: {e}");
    }
}

fn agree(b: &Brdf, wo: Vec3) {
    let mut accepted = 0;
    for i in 0..4000 {
        let Some(s) = b.sample(wo, SampleStream::from_seed(5, i).next_2d()) else {
            continue;
        };
        accepted += 1;
        assert!(s.wi.z > 0.0 && s.pdf > 0.0);
        let p = b.pdf(s.wi, wo);
        assert!((p - s.pdf).abs() <= 1e-5 * p);
        let w = b.eval(s.wi, wo) * s.wi.z / p;
        assert!((w - s.weight).abs().max_element() <= 1e-4 * w.max_element().max(1e-3));
        // The cosine mixture bounds the weight: fr·cos/pdf ≤ π·fr/c.
        assert!(
            s.weight.max_element()
                <= b.eval(s.wi, wo).max_element() * std::f32::consts::PI / 0.1 + 1e-4
        );
    }
    assert!(accepted > 3000, "{accepted}");
}

fn phong_table_in_out(res: [usize; 4], n: f32) -> Brdf {
    let p = Phong::new(Rgb::splat(0.2), Rgb::new(0.7, 0.6, 0.5), n);
    let t = InOutTable::from_fn(res, |wi, wo| p.eval_formula(wi, wo)).unwrap();
    Brdf::measured(Arc::new(Tabulated::new(Table::InOut(t))))
}

#[test]
fn chi2_in_out_isotropic() {
    let b = phong_table_in_out([32, 64, 16, 1], 30.0);
    for wo in [dir(23.0, 50.0), dir(0.0, 0.0), dir(80.0, 200.0)] {
        agree(&b, wo);
        chi2(&b, wo, Chi2Config::default());
    }
}

#[test]
fn chi2_in_out_anisotropic() {
    // A lobe that depends on the tangent direction and on φo.
    let f = |wi: Vec3, wo: Vec3| {
        let a = Vec3::new(-wo.x + 0.3, -wo.y, wo.z).normalize();
        let lobe = wi.dot(a).max(0.0).powi(12);
        Rgb::new(0.05 + 2.0 * lobe * (1.0 + wi.x * wi.x), 0.05 + lobe, 0.1)
    };
    let t = InOutTable::from_fn([16, 32, 8, 8], f).unwrap();
    let b = Brdf::measured(Arc::new(Tabulated::new(Table::InOut(t))));
    for wo in [dir(37.0, 100.0), dir(60.0, 359.0)] {
        agree(&b, wo);
        chi2(&b, wo, Chi2Config::default());
    }
}

fn blinn_half_diff(m: f32) -> Brdf {
    // A sharp half-angle lobe, the shape of shiny MERL materials.
    let f = move |wi: Vec3, wo: Vec3| {
        let h = (wi + wo).normalize();
        Rgb::new(0.03, 0.02, 0.02)
            + Rgb::new(1.0, 0.8, 0.6)
                * ((m + 2.0) / 8.0 / std::f32::consts::PI * h.z.max(0.0).powf(m))
    };
    let t = HalfDiffTable::from_fn([90, 90, 180], f).unwrap();
    Brdf::measured(Arc::new(Tabulated::new(Table::HalfDiff(t))))
}

fn chi2_half_diff_at(wo: Vec3) {
    let b = blinn_half_diff(400.0);
    agree(&b, wo);
    // The whole hemisphere, and a cap around the mirror direction resolving the peak.
    chi2(&b, wo, Chi2Config::default());
    chi2(
        &b,
        wo,
        Chi2Config {
            axis: mirror(wo),
            gamma: 0.5,
            s_max: 0.05,
            ..Default::default()
        },
    );
}

#[test]
fn chi2_half_diff_normal() {
    chi2_half_diff_at(dir(0.0, 0.0));
}

#[test]
fn chi2_half_diff_oblique() {
    chi2_half_diff_at(dir(30.0, 10.0));
}

#[test]
fn chi2_half_diff_grazing() {
    chi2_half_diff_at(dir(75.0, 250.0));
}

#[test]
fn table_sampling_beats_cosine_on_a_sharp_lobe() {
    // Variance of the albedo estimator: table sampling must remove most of the variance.
    let b = blinn_half_diff(400.0);
    let wo = dir(30.0, 10.0);
    let n = 20_000u32;
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    let (mut c1, mut c2) = (0.0f64, 0.0f64);
    for i in 0..n {
        let mut st = SampleStream::from_seed(8, i);
        let u = st.next_2d();
        if let Some(s) = b.sample(wo, u) {
            let y = s.weight.y as f64;
            s1 += y;
            s2 += y * y;
        }
        let wi = ibl_core::warp::square_to_cosine_hemisphere(st.next_2d());
        let y = (b.eval(wi, wo).y * std::f32::consts::PI) as f64;
        c1 += y;
        c2 += y * y;
    }
    let var = |a: f64, b: f64| b / n as f64 - (a / n as f64).powi(2);
    let (vt, vc) = (var(s1, s2), var(c1, c2));
    assert!(
        (s1 / c1 - 1.0).abs() < 0.05,
        "means differ: {} vs {}",
        s1 / n as f64,
        c1 / n as f64
    );
    assert!(vt * 20.0 < vc, "table variance {vt} vs cosine {vc}");
}

#[test]
fn packed_phong_matches_the_analytic_model() {
    // Stated tolerance: 1 % of fr plus 10⁻³ (interpolation error of an n = 20 lobe on a 1.4°
    // grid is ~0.5 %; f16 adds 0.05 %), for θ ≤ 85°.
    let p = Phong::new(Rgb::new(0.3, 0.25, 0.2), Rgb::new(0.6, 0.6, 0.7), 20.0);
    let dir_tmp = tempfile::tempdir().unwrap();
    let tables = [
        Table::InOut(InOutTable::from_fn([64, 256, 64, 1], |a, b| p.eval_formula(a, b)).unwrap()),
        Table::HalfDiff(
            HalfDiffTable::from_fn([90, 90, 180], |a, b| p.eval_formula(a, b)).unwrap(),
        ),
    ];
    for (k, table) in tables.iter().enumerate() {
        for precision in [Precision::F16, Precision::F32] {
            let path = dir_tmp.path().join(format!("phong{k}.ibrdf"));
            write_pack(&path, table, precision, Source::Phong, 0).unwrap();
            let (info, t) = read_pack(&path).unwrap();
            assert_eq!(info.precision, precision);
            let mut worst = 0.0f32;
            for i in 0..20_000 {
                let mut s = SampleStream::from_seed(4, i);
                let u = s.next_2d();
                let v = s.next_2d();
                let wi = dir(u.x * 85.0, u.y * 360.0);
                let wo = dir(v.x * 85.0, v.y * 360.0);
                let (a, b) = (p.eval(wi, wo), t.eval(wi, wo));
                let err = ((a - b).abs() / (a * 0.01 + Rgb::splat(1e-3))).max_element();
                if err > worst && err > 1.0 {
                    eprintln!("{k} {precision:?} wi {wi} wo {wo}: {a} vs {b}");
                }
                worst = worst.max(err);
            }
            assert!(
                worst <= 1.0,
                "table {k} {precision:?}: error {worst} × tolerance"
            );
        }
    }
}

#[test]
fn equivalent_phong_exponent_of_tables() {
    for n in [5.0f32, 50.0, 1000.0] {
        let p = Phong::new(Rgb::splat(0.2), Rgb::splat(0.7), n);
        let t = Tabulated::new(Table::HalfDiff(
            HalfDiffTable::from_fn([90, 90, 180], |a, b| p.eval_formula(a, b)).unwrap(),
        ));
        let e = t.equivalent_phong_exponent().unwrap();
        assert!((e / n - 1.0).abs() < 0.1, "n = {n}: {e}");
    }
    // A half-angle lobe cosᵐθh is a Phong lobe of about m/4 at normal incidence.
    let e = match blinn_half_diff(400.0) {
        Brdf::Measured(t) => t.equivalent_phong_exponent().unwrap(),
        _ => unreachable!(),
    };
    assert!((e / 100.0 - 1.0).abs() < 0.1, "{e}");
    // A diffuse table has no lobe.
    let d = Tabulated::new(Table::InOut(
        InOutTable::from_fn([8, 16, 8, 1], |_, _| Rgb::splat(0.2)).unwrap(),
    ));
    assert_eq!(Brdf::measured(Arc::new(d)).phong_exponent(), None);
}
