//! Direct illumination: white furnace, agreement of all strategies, a diffuse sphere against
//! quadrature over the map's texels, shadows from analytic lights, determinism.

use glam::{Vec2, Vec3, Vec4};
use ibl_core::{Ray, Rgb, SampleStream};
use ibl_integrator::{Estimator, RenderOptions, World, render};
use ibl_scene::{Mode, Strategy};
use ibl_tests::ESTIMATORS;
use std::path::Path;

/// Every estimator (see [`ESTIMATORS`]).
const STRATEGIES: [(Strategy, bool); 6] = ESTIMATORS;

/// The strategies that sample the environment (all but `brdf`).
fn env_sampling() -> impl Iterator<Item = (Strategy, bool)> {
    STRATEGIES.into_iter().filter(|s| s.0 != Strategy::Brdf)
}

/// The world of scene-file text whose files (the sky) are in `dir`; the text itself is not
/// written anywhere.
fn load(dir: &Path, text: &str) -> World {
    ibl_tests::world_from_toml(text, dir)
}

fn opts(world: &World, (strategy, compensated): (Strategy, bool)) -> RenderOptions {
    let mut o = world.scene().settings.clone();
    o.mode = Mode::Direct;
    o.strategy = strategy;
    o.compensated = compensated;
    o
}

/// A smooth sky with a small bright sun, as a 2:1 lat-long EXR (OpenEXR convention).
fn write_sky(dir: &Path, w: usize, sun: bool) -> std::path::PathBuf {
    let h = w / 2;
    let mut img = ibl_image::Image::new(w, h).unwrap();
    for j in 0..h {
        for i in 0..w {
            let (u, v) = ((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
            let phi = (0.5 - u) * std::f32::consts::TAU;
            let theta = v * std::f32::consts::PI;
            let d = Vec3::new(
                theta.sin() * phi.sin(),
                theta.cos(),
                theta.sin() * phi.cos(),
            );
            let mut c = Rgb::new(0.3, 0.5, 0.9) * (0.4 + 0.6 * d.y.max(0.0))
                + Rgb::new(0.2, 0.15, 0.1) * (1.0 - d.y.abs());
            if sun && d.dot(Vec3::new(0.5, 0.7, 0.3).normalize()) > 0.9985 {
                c += Rgb::new(400.0, 380.0, 330.0);
            }
            img.set(i, j, c.extend(1.0));
        }
    }
    let p = dir.join("sky.exr");
    ibl_image::write(&p, &img, &Default::default()).unwrap();
    p
}

/// Mean and standard error of `n` single-sample estimates at the surface point a ray finds.
fn estimate(world: &World, o: &RenderOptions, ray: &Ray, n: u32) -> (Rgb, Rgb) {
    let est = Estimator::new(world, o).unwrap();
    let sp = world.scene().intersect(ray).expect("the probe ray hits");
    let (mut s1, mut s2) = (Rgb::ZERO, Rgb::ZERO);
    for i in 0..n {
        let mut s = SampleStream::new(o.seed, 7, 9, i);
        s.next_2d();
        let v = est.shade(&sp, -ray.d, &mut s).0;
        s1 += v;
        s2 += v * v;
    }
    let mean = s1 / n as f32;
    let var = (s2 / n as f32 - mean * mean).max(Rgb::ZERO);
    (mean, (var / n as f32).map(f32::sqrt))
}

/// The outward normal where `ray` first meets the unit sphere at the origin.
fn unit_sphere_normal(ray: &Ray) -> Vec3 {
    let (o, d) = (ray.o.as_dvec3(), ray.d.as_dvec3());
    let b = o.dot(d);
    let t = -b - (b * b - (o.length_squared() - 1.0)).sqrt();
    (o + d * t).normalize().as_vec3()
}

/// The directional albedo ∫ fr cos θi dωi of the modified Phong BRDF kd/π + ks(n+2)/(2π)cosⁿα
/// (α from the mirror direction R) at cos θo. The diffuse part gives kd. In coordinates (α, φ)
/// about R, which makes θr = θo with the normal, cos θi = cos α cos θr + sin α sin θr cos φ, so
/// the φ-integral of max(cos θi, 0) is 2π cos α cos θr while the lobe's cone stays above the
/// horizon (α ≤ π/2 − θr), which integrates in closed form to cos θr (1 − sin^(n+2) θr), and
/// 2(a φ₀ + b sin φ₀) with φ₀ = acos(−a/b) beyond it, integrated by Simpson's rule (a smooth
/// integrand: error far below the tests' tolerances).
fn phong_albedo(kd: f64, ks: f64, n: f64, cos_o: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (cr, sr) = (cos_o, (1.0 - cos_o * cos_o).max(0.0).sqrt());
    let inside = cr * (1.0 - sr.powf(n + 2.0));
    if sr == 0.0 {
        return kd + ks * inside;
    }
    let clipped = |alpha: f64| {
        let (a, b) = (alpha.cos() * cr, alpha.sin() * sr);
        let phi0 = (-a / b).clamp(-1.0, 1.0).acos();
        alpha.cos().powf(n) * alpha.sin() * 2.0 * (a * phi0 + b * phi0.sin())
    };
    let (lo, hi) = (FRAC_PI_2 - cr.acos(), FRAC_PI_2);
    let steps = 20_000;
    let h = (hi - lo) / steps as f64;
    let simpson: f64 = (0..=steps)
        .map(|k| {
            let w = if k == 0 || k == steps {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            w * clipped(lo + k as f64 * h)
        })
        .sum::<f64>()
        * h
        / 3.0;
    kd + ks * (inside + (n + 2.0) / (2.0 * PI) * simpson)
}

#[test]
fn phong_albedo_closed_form_is_right() {
    // Normal incidence: exactly kd + ks. Against a brute-force 2D midpoint sum over the
    // hemisphere of the normal at an oblique angle.
    assert!((phong_albedo(0.3, 0.7, 20.0, 1.0) - 1.0).abs() < 1e-12);
    let (n, cos_o) = (20.0f64, 0.35f64);
    let r = glam::DVec3::new(-(1.0 - cos_o * cos_o).sqrt(), 0.0, cos_o);
    let (nu, nphi) = (1000, 1000);
    let mut sum = 0.0;
    for i in 0..nu {
        let u = (i as f64 + 0.5) / nu as f64;
        for j in 0..nphi {
            let phi = (j as f64 + 0.5) / nphi as f64 * std::f64::consts::TAU;
            let s = (1.0 - u * u).sqrt();
            let w = glam::DVec3::new(s * phi.cos(), s * phi.sin(), u);
            sum += (n + 2.0) / std::f64::consts::TAU * w.dot(r).max(0.0).powf(n) * u;
        }
    }
    let brute = sum * std::f64::consts::TAU / (nu * nphi) as f64;
    let exact = phong_albedo(0.0, 1.0, n, cos_o);
    assert!((brute - exact).abs() < 2e-3, "{brute} vs {exact}");
}

#[test]
fn white_furnace() {
    let dir = tempfile::tempdir().unwrap();
    let s = load(
        dir.path(),
        "[camera]\nfrom = [0.0, 0.0, 4.0]\nto = [0.0, 0.0, 0.0]\nwidth = 24\nheight = 24\n[render]\nspp = 16\n[environment]\nconstant = [1.0, 1.0, 1.0]\n\
         [[object]]\nsphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\nmaterial = { type = \"diffuse\", albedo = [1.0, 1.0, 1.0] }\n",
    );
    for st in STRATEGIES {
        let (film, _) = render(&s, &opts(&s, st)).unwrap();
        // Pixels wholly on the sphere: each is a mean of 16 estimates of 1.
        let inner: Vec<Vec4> = film.pixels.iter().copied().filter(|p| p.w == 1.0).collect();
        assert!(inner.len() > 100);
        let mean: f32 = inner.iter().map(|p| p.x).sum::<f32>() / inner.len() as f32;
        assert!((mean - 1.0).abs() < 0.01, "{st:?}: furnace mean {mean}");
        if st.0 == Strategy::Brdf {
            // Cosine sampling of a white diffuse surface under a constant sky is exact.
            assert!(inner.iter().all(|p| (p.x - 1.0).abs() < 1e-5), "{st:?}");
        }
        // Background pixels see the sky.
        assert!(
            film.pixels
                .iter()
                .filter(|p| p.w == 0.0)
                .all(|p| p.x == 1.0)
        );
    }
    // Phong with kd + ks = 1 reflects at most everything.
    let s = load(
        dir.path(),
        "[environment]\nconstant = [1.0, 1.0, 1.0]\n[[object]]\nsphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\n\
         material = { type = \"phong\", kd = [0.3, 0.3, 0.3], ks = [0.7, 0.7, 0.7], exponent = 20 }\n",
    );
    for st in STRATEGIES {
        for dir in [
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(0.9, 0.0, -0.44).normalize(),
        ] {
            let ray = Ray::new(Vec3::new(0.0, 0.0, 4.0), dir.normalize(), f32::INFINITY);
            let ray = if dir.x > 0.5 {
                Ray::new(
                    Vec3::new(-2.5, 0.0, 4.0),
                    (Vec3::new(0.95, 0.0, 0.3) - Vec3::new(-2.5, 0.0, 4.0)).normalize(),
                    f32::INFINITY,
                )
            } else {
                ray
            };
            let (m, se) = estimate(&s, &opts(&s, st), &ray, 1 << 14);
            assert!(m.x <= 1.0 + 4.0 * se.x + 1e-4, "{st:?}: {m} ± {se}");
            // Under a constant sky of 1 a convex object sees all of its hemisphere, so Lo is
            // the directional albedo: kd + ks·S(θr), exactly 1 at normal incidence.
            let cos_o = -ray.d.dot(unit_sphere_normal(&ray)) as f64;
            let exact = phong_albedo(0.3, 0.7, 20.0, cos_o);
            let tol = 4.0 * se.x as f64 + 1e-4;
            assert!(
                (m.x as f64 - exact).abs() < tol,
                "{st:?}: {m} ± {se} vs the albedo {exact} (cos θo {cos_o})"
            );
        }
    }
}

#[test]
fn all_strategies_agree() {
    let dir = tempfile::tempdir().unwrap();
    write_sky(dir.path(), 128, true);
    let s = load(
        dir.path(),
        "[environment]\nfile = \"sky.exr\"\n\
         [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 50.0 }\nmaterial = { type = \"diffuse\", albedo = [0.7, 0.7, 0.7] }\n\
         [[object]]\nsphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }\nmaterial = { type = \"phong\", kd = [0.2, 0.2, 0.2], ks = [0.6, 0.6, 0.6], exponent = 30 }\n",
    );
    let eye = Vec3::new(0.0, 1.5, 4.0);
    let probes = [
        Vec3::new(-0.6, 0.0, 0.3),
        Vec3::new(0.5, 0.0, -0.6),
        Vec3::new(0.0, 0.5, 0.5),
        Vec3::new(0.35, 0.75, 0.2),
    ];
    assert_strategies_agree(&s, eye, &probes);
}

#[test]
fn all_strategies_agree_on_a_measured_material() {
    // The shipped gold pack (a GGX-like lobe in MERL's half/difference layout, made by
    // brdf-pack): every estimator, table importance sampling included, finds the same value.
    let dir = tempfile::tempdir().unwrap();
    write_sky(dir.path(), 128, true);
    let gold = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/materials/gold.ibrdf");
    let s = load(
        dir.path(),
        &format!(
            "[environment]\nfile = \"sky.exr\"\n\
             [[object]]\nplane = {{ point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 50.0 }}\nmaterial = {{ type = \"measured\", file = {:?} }}\n",
            gold.to_str().unwrap()
        ),
    );
    let eye = Vec3::new(0.0, 1.5, 4.0);
    let probes = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(-0.8, 0.0, -1.0)];
    assert_strategies_agree(&s, eye, &probes);
}

/// Every estimator's mean at the hit of each probe ray agrees with every other's within five
/// standard errors of their difference.
fn assert_strategies_agree(s: &World, eye: Vec3, probes: &[Vec3]) {
    for &target in probes {
        let ray = Ray::new(eye, (target - eye).normalize(), f32::INFINITY);
        let results: Vec<((Strategy, bool), Rgb, Rgb)> = STRATEGIES
            .iter()
            .map(|&st| {
                let (m, se) = estimate(s, &opts(s, st), &ray, 1 << 15);
                (st, m, se)
            })
            .collect();
        for r in &results {
            assert!(r.1.min_element() > 0.0, "{target}: {:?} sees no light", r.0);
        }
        for (i, a) in results.iter().enumerate() {
            for b in &results[i + 1..] {
                let diff = (a.1 - b.1).abs();
                let bound =
                    (a.2 * a.2 + b.2 * b.2).map(f32::sqrt) * 5.0 + Rgb::splat(1e-3) * a.1.max(b.1);
                assert!(
                    diff.cmple(bound).all(),
                    "{target}: {:?} {} ± {} vs {:?} {} ± {}",
                    a.0,
                    a.1,
                    a.2,
                    b.0,
                    b.1,
                    b.2
                );
            }
        }
    }
}

#[test]
fn diffuse_sphere_matches_texel_quadrature() {
    let dir = tempfile::tempdir().unwrap();
    let w = 64;
    write_sky(dir.path(), w, false);
    let s = load(
        dir.path(),
        "[environment]\nfile = \"sky.exr\"\n[[object]]\nsphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\nmaterial = { type = \"diffuse\", albedo = [0.5, 0.5, 0.5] }\n",
    );
    let sky = ibl_image::read(&dir.path().join("sky.exr")).unwrap().image;
    let h = w / 2;
    // Lo = (ρ/π) Σ_texels L · max(0, n·ω) · ΔΩ, with ω at the texel centre and ΔΩ exact.
    let quadrature = |n: Vec3| -> Rgb {
        let mut acc = Rgb::ZERO;
        for j in 0..h {
            let (t0, t1) = (
                j as f32 / h as f32 * std::f32::consts::PI,
                (j + 1) as f32 / h as f32 * std::f32::consts::PI,
            );
            let d_omega = std::f32::consts::TAU / w as f32 * (t0.cos() - t1.cos());
            for i in 0..w {
                let (u, v) = ((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32);
                let phi = (0.5 - u) * std::f32::consts::TAU;
                let theta = v * std::f32::consts::PI;
                let d = Vec3::new(
                    theta.sin() * phi.sin(),
                    theta.cos(),
                    theta.sin() * phi.cos(),
                );
                acc += sky.get(i, j).truncate() * n.dot(d).max(0.0) * d_omega;
            }
        }
        acc * 0.5 / std::f32::consts::PI
    };
    for d in [
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::new(0.0, -1.0, -0.2),
        Vec3::new(1.0, 0.3, 0.0),
        Vec3::new(-0.3, 0.8, 0.5),
    ] {
        let d = d.normalize();
        let ray = Ray::new(-d * 5.0, d, f32::INFINITY);
        let n = -d; // the hit's normal faces back along the ray
        let exact = quadrature(n);
        for st in env_sampling() {
            let (m, se) = estimate(&s, &opts(&s, st), &ray, 1 << 15);
            let tol = se * 4.0 + exact * 0.01;
            assert!(
                (m - exact).abs().cmple(tol).all(),
                "n = {n}, {st:?}: {m} ± {se} vs quadrature {exact}"
            );
        }
    }
}

#[test]
fn shadows_from_analytic_lights() {
    let dir = tempfile::tempdir().unwrap();
    let s = load(
        dir.path(),
        "[environment]\nconstant = [0.0, 0.0, 0.0]\n\
         [[light]]\ntype = \"point\"\nposition = [0.0, 3.0, 0.0]\nintensity = [100.0, 100.0, 100.0]\n\
         [[light]]\ntype = \"directional\"\ndirection = [1.0, 0.2, 0.0]\nirradiance = [2.0, 3.0, 4.0]\n\
         [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 50.0 }\nmaterial = { type = \"diffuse\", albedo = [0.5, 0.5, 0.5] }\n\
         [[object]]\nplane = { point = [0.0, 1.0, 0.0], normal = [0.0, -1.0, 0.0], size = 2.0 }\n",
    );
    let ray = Ray::new(
        Vec3::new(-0.3, 0.5, 0.0),
        Vec3::new(0.0, -1.0, 0.0),
        f32::INFINITY,
    );
    let cos = Vec3::new(1.0, 0.2, 0.0).normalize().y;
    let expected = Rgb::new(2.0, 3.0, 4.0) * 0.5 / std::f32::consts::PI * cos;
    for st in STRATEGIES {
        let (m, se) = estimate(&s, &opts(&s, st), &ray, 64);
        assert!(
            (m - expected).abs().max_element() < 1e-5 && se.max_element() < 1e-4,
            "{st:?}: {m} ± {se} vs {expected}"
        );
    }
    // Outside the blocker the point light reaches as well: I cos / d² · ρ/π.
    let ray = Ray::new(
        Vec3::new(3.0, 0.5, 0.0),
        Vec3::new(0.0, -1.0, 0.0),
        f32::INFINITY,
    );
    let d = Vec3::new(0.0, 3.0, 0.0) - Vec3::new(3.0, 0.0, 0.0);
    let point = 100.0 * (d.normalize().y) / d.length_squared() * 0.5 / std::f32::consts::PI;
    let (m, _) = estimate(&s, &opts(&s, (Strategy::Mis, true)), &ray, 16);
    assert!(
        (m - (expected + Rgb::splat(point))).abs().max_element() < 1e-4,
        "{m}"
    );
}

/// A Phong sphere of exponent `n` on a large plane under the sunny sky, seen from above.
fn glossy_sphere_on_plane(dir: &Path, width: u32, height: u32, spp: u32, n: f32) -> World {
    write_sky(dir, 64, true);
    load(
        dir,
        &format!(
            "[camera]\nfrom = [0.0, 1.2, 3.0]\nto = [0.0, 0.4, 0.0]\nwidth = {width}\nheight = {height}\n\
             [render]\nspp = {spp}\n[environment]\nfile = \"sky.exr\"\n\
             [[object]]\nplane = {{ point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 50.0 }}\n\
             [[object]]\nsphere = {{ center = [0.0, 0.5, 0.0], radius = 0.5 }}\n\
             material = {{ type = \"phong\", kd = [0.2, 0.2, 0.2], ks = [0.6, 0.6, 0.6], exponent = {n} }}\n"
        ),
    )
}

#[test]
fn tiled_render_is_the_plain_sample_loop_bit_for_bit() {
    // The tile loop traces camera samples in groups and reorders work inside a sample for
    // the CPU; a pixel must still be the plain mean of its samples, each shaded from its own
    // stream and summed in index order. Sample counts below, at and past a group, with tails.
    let dir = tempfile::tempdir().unwrap();
    let s = glossy_sphere_on_plane(dir.path(), 19, 13, 1, 20.0);
    let cases = [
        ((Strategy::Mis, true), 1),
        ((Strategy::Mis, false), 6),
        ((Strategy::Brdf, false), 9),
        ((Strategy::Env, false), 5),
        ((Strategy::Product, true), 3),
    ];
    for (st, spp) in cases {
        let mut o = opts(&s, st);
        o.spp = spp;
        o.threads = Some(2);
        let (film, _) = render(&s, &o).unwrap();
        ibl_tests::assert_is_plain_sample_loop(&film.pixels, &s, &o, &format!("{st:?}, {spp} spp"));
    }
}

#[test]
fn every_strategy_is_deterministic_across_thread_counts() {
    let dir = tempfile::tempdir().unwrap();
    let s = glossy_sphere_on_plane(dir.path(), 32, 20, 4, 200.0);
    for st in STRATEGIES {
        let mut o = opts(&s, st);
        o.threads = Some(1);
        let (a, _) = render(&s, &o).unwrap();
        o.threads = Some(3);
        let (b, _) = render(&s, &o).unwrap();
        let bits = |f: &ibl_integrator::Film| {
            f.pixels
                .iter()
                .flat_map(|p| p.to_array().map(f32::to_bits))
                .collect::<Vec<u32>>()
        };
        assert_eq!(bits(&a), bits(&b), "{st:?}");
        assert!(a.pixels.iter().any(|p| p.x > 0.0));
    }
    let _ = Vec2::ZERO;
}

#[test]
fn a_one_texel_sun_is_seen_fully_by_every_strategy() {
    // Bilinear lookup spreads a single bright texel over its neighbours' cells; the environment
    // sampler must cover that whole footprint, or `env` misses almost half of the sun.
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (64, 32);
    let mut img = ibl_image::Image::new(w, h).unwrap();
    img.set(40, 9, Vec4::new(2000.0, 2000.0, 2000.0, 1.0));
    ibl_image::write(&dir.path().join("sun.exr"), &img, &Default::default()).unwrap();
    let s = load(
        dir.path(),
        "[environment]\nfile = \"sun.exr\"\n[[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 10.0 }\n\
         material = { type = \"diffuse\", albedo = [1.0, 1.0, 1.0] }\n",
    );
    let ray = Ray::new(
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, -1.0, 0.0),
        f32::INFINITY,
    );
    let (brdf, se_b) = estimate(&s, &opts(&s, (Strategy::Brdf, false)), &ray, 1 << 18);
    for st in env_sampling() {
        let (m, se) = estimate(&s, &opts(&s, st), &ray, 1 << 14);
        let bound = 5.0 * (se.x * se.x + se_b.x * se_b.x).sqrt();
        assert!(
            (m.x - brdf.x).abs() < bound,
            "{st:?}: {} ± {} vs brdf {} ± {}",
            m.x,
            se.x,
            brdf.x,
            se_b.x
        );
    }
}
