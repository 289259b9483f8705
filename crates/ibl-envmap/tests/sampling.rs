//! The samplers of every parameterization against their pdfs: χ² tests, the pdf integrating
//! to 1, and maps with a single lit texel.

mod common;

use common::*;
use glam::{Vec2, Vec3};
use ibl_core::SampleStream;
use ibl_core::chi2::{Chi2Config, chi2_test};
use ibl_envmap::convert::{ConvertOptions, convert};
use ibl_envmap::{BallView, EnvMap, Mapping, SamplerKind, Transform};
use ibl_image::{EnvmapAttr, Image};

const SUITE: u32 = 16;

fn base() -> EnvMap {
    EnvMap::from_image(
        &latlong_of(64, lobes),
        None,
        Mapping::LatLong,
        &Transform::default(),
    )
    .unwrap()
}

/// `base()` resampled into `to` and loaded back as that parameterization.
fn as_mapping(to: Mapping, openexr: bool) -> EnvMap {
    let size = match to {
        Mapping::LatLong => 64,
        Mapping::MirrorBall | Mapping::Angular => 48,
        _ => 12,
    };
    let out = convert(
        &base(),
        &ConvertOptions {
            to,
            size: Some(size),
            supersample: 2,
            openexr,
        },
    )
    .unwrap();
    let o = &out[0];
    EnvMap::from_image(&o.image, o.envmap, to, &Transform::default()).unwrap()
}

fn check(name: &str, env: &EnvMap, axis: Vec3) {
    let cfg = Chi2Config {
        axis,
        samples: 200_000,
        tests_in_suite: SUITE,
        ..Default::default()
    };
    let mut mismatches = 0;
    let report = chi2_test(
        &cfg,
        |i| {
            let s = env.sample(SampleStream::from_seed(7, i).next_2d());
            if s.pdf <= 0.0 {
                return None;
            }
            let p = env.pdf(s.dir);
            if (p - s.pdf).abs() > 1e-3 * s.pdf {
                mismatches += 1;
            }
            let e = env.eval(s.dir);
            assert!(
                (e - s.radiance).abs().max_element() <= 1e-3 * e.max_element().max(1e-3),
                "{name}: radiance {e} vs {}",
                s.radiance
            );
            Some(s.dir)
        },
        |d| env.pdf(d) as f64,
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(
        mismatches < 200,
        "{name}: {mismatches} samples whose pdf disagrees with pdf(dir)"
    );
    assert!(
        report.rejected < 1e-3,
        "{name}: {} rejected",
        report.rejected
    );
    assert!(
        (report.pdf_integral - 1.0).abs() < 0.02,
        "{name}: χ² bins integrate the pdf to {}",
        report.pdf_integral
    );
    // An independent quadrature of the pdf over the sphere.
    let (w, h) = (512, 256);
    let mut total = 0.0f64;
    for j in 0..h {
        let (t0, t1) = (
            j as f64 / h as f64 * std::f64::consts::PI,
            (j + 1) as f64 / h as f64 * std::f64::consts::PI,
        );
        let omega = std::f64::consts::TAU / w as f64 * (t0.cos() - t1.cos());
        for i in 0..w {
            total += env.pdf(latlong_dir(i, j, w, h)) as f64 * omega;
        }
    }
    assert!((total - 1.0).abs() < 0.01, "{name}: ∫ pdf dω = {total}");
}

#[test]
fn latlong_samplers_match_their_pdfs() {
    check("lat-long alias", &base(), Vec3::Y);
    check(
        "lat-long CDF",
        &base().with_sampler(SamplerKind::Cdf, false),
        Vec3::Z,
    );
    check(
        "lat-long compensated",
        &base().with_compensated_sampling(true),
        Vec3::Y,
    );
    let img = latlong_of(64, lobes);
    let exr = EnvMap::from_image(
        &img,
        Some(EnvmapAttr::LatLong),
        Mapping::LatLong,
        &Transform::default(),
    )
    .unwrap();
    check("lat-long, OpenEXR placement", &exr, Vec3::X);
    check(
        "lat-long, filtered weights",
        &base()
            .with_sampler(SamplerKind::Cdf, false)
            .with_filtered_sampling(true),
        Vec3::Y,
    );
    let t = Transform {
        rotate_y_deg: 37.0,
        scale: 2.0,
        mirror: true,
        ..Transform::default()
    };
    check(
        "lat-long rotated + mirrored",
        &EnvMap::from_image(&img, None, Mapping::LatLong, &t).unwrap(),
        Vec3::Y,
    );
}

#[test]
fn cube_samplers_match_their_pdfs() {
    check(
        "cube (OpenEXR layout + attribute)",
        &as_mapping(Mapping::Cube, true),
        Vec3::Y,
    );
    check(
        "cube (no attribute)",
        &as_mapping(Mapping::Cube, false),
        Vec3::new(1.0, 1.0, 1.0).normalize(),
    );
    check(
        "cross",
        &as_mapping(Mapping::Cross, false).with_sampler(SamplerKind::Cdf, true),
        Vec3::Z,
    );
    check(
        "cube, filtered weights",
        &as_mapping(Mapping::Cube, false).with_filtered_sampling(true),
        Vec3::new(-1.0, 1.0, 1.0).normalize(),
    );
    check(
        "cube compensated",
        &as_mapping(Mapping::Cube, true).with_compensated_sampling(true),
        Vec3::X,
    );
}

#[test]
fn disc_samplers_match_their_pdfs() {
    check(
        "mirror ball",
        &as_mapping(Mapping::MirrorBall, false),
        Vec3::Z,
    );
    check(
        "mirror ball, −Z axis",
        &as_mapping(Mapping::MirrorBall, false),
        -Vec3::Z,
    );
    check("angular", &as_mapping(Mapping::Angular, false), Vec3::Y);
    check(
        "mirror ball alias",
        &as_mapping(Mapping::MirrorBall, false).with_sampler(SamplerKind::Alias, false),
        Vec3::X,
    );
    check(
        "angular compensated",
        &as_mapping(Mapping::Angular, false).with_compensated_sampling(true),
        -Vec3::Z,
    );
    check(
        "mirror ball filtered",
        &as_mapping(Mapping::MirrorBall, false).with_filtered_sampling(true),
        Vec3::Z,
    );
    check(
        "angular filtered",
        &as_mapping(Mapping::Angular, false).with_filtered_sampling(true),
        Vec3::X,
    );
    let out = convert(
        &base(),
        &ConvertOptions {
            to: Mapping::MirrorBall,
            size: Some(40),
            supersample: 1,
            openexr: false,
        },
    )
    .unwrap();
    // A perspective ball, off-centre in a larger photo.
    let mut photo = Image::new(56, 50).unwrap();
    for y in 0..40 {
        for x in 0..40 {
            photo.set(x + 9, y + 4, out[0].image.get(x, y));
        }
    }
    let view = BallView {
        centre: Vec2::new(29.0, 24.0),
        radius: 20.0,
        fov_deg: Some(25.0),
    };
    let env = EnvMap::from_disc(&photo, Mapping::MirrorBall, view, &Transform::default()).unwrap();
    check("perspective mirror ball in a photo", &env, Vec3::Z);
}

#[test]
fn envmaps_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<EnvMap>();
}

#[test]
fn constant_maps_sample_the_sphere_uniformly() {
    let env = EnvMap::constant(Vec3::new(1.0, 2.0, 3.0));
    check("constant", &env, Vec3::Y);
    assert_eq!(env.eval(Vec3::X), Vec3::new(1.0, 2.0, 3.0));
    // A black map falls back to uniform sampling too.
    let black = EnvMap::from_image(
        &latlong_of(16, |_| Vec3::ZERO),
        None,
        Mapping::LatLong,
        &Transform::default(),
    )
    .unwrap();
    check("black", &black, Vec3::Z);
}

#[test]
fn a_single_lit_texel_is_the_only_one_sampled() {
    let n = 4000;
    // Lat-long: texel (5, 3) of 16 × 8.
    let mut img = Image::new(16, 8).unwrap();
    img.set(5, 3, glam::Vec4::new(1.0, 2.0, 3.0, 1.0));
    let env = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default()).unwrap();
    let mut inv_pdf = 0.0f64;
    for i in 0..n {
        let s = env.sample(SampleStream::from_seed(3, i).next_2d());
        let d = s.dir;
        let u = 0.5 - d.x.atan2(d.z) / std::f32::consts::TAU;
        let v = d.y.acos() / std::f32::consts::PI;
        assert_eq!(
            ((u.rem_euclid(1.0) * 16.0) as usize, (v * 8.0) as usize),
            (5, 3)
        );
        inv_pdf += 1.0 / s.pdf as f64;
    }
    let (t0, t1) = (
        3.0 / 8.0 * std::f64::consts::PI,
        4.0 / 8.0 * std::f64::consts::PI,
    );
    let omega = std::f64::consts::TAU / 16.0 * (t0.cos() - t1.cos());
    assert!(
        (inv_pdf / n as f64 - omega).abs() < 1e-3 * omega,
        "E[1/pdf] {} vs texel solid angle {omega}",
        inv_pdf / n as f64
    );

    // Cube faces: texel (3, 5) of the +Y face (OpenGL: s → +x, t → +z).
    let mut faces = vec![Image::new(8, 8).unwrap(); 6];
    faces[2].set(3, 5, glam::Vec4::ONE);
    let env = EnvMap::from_faces(&faces, &Transform::default()).unwrap();
    for i in 0..n {
        let d = env.sample(SampleStream::from_seed(4, i).next_2d()).dir;
        assert!(d.y > d.x.abs() && d.y > d.z.abs(), "{d} is not on +Y");
        let (s, t) = ((d.x / d.y + 1.0) / 2.0, (d.z / d.y + 1.0) / 2.0);
        assert_eq!(((s * 8.0) as usize, (t * 8.0) as usize), (3, 5));
    }

    // Mirror ball: pixel (10, 4) of 16 × 16.
    let mut img = Image::new(16, 16).unwrap();
    img.set(10, 4, glam::Vec4::ONE);
    let env = EnvMap::from_image(&img, None, Mapping::MirrorBall, &Transform::default()).unwrap();
    for i in 0..n {
        let d = env.sample(SampleStream::from_seed(5, i).next_2d()).dir;
        let rho = (0.5 * d.z.acos()).sin();
        let l = (d.x * d.x + d.y * d.y).sqrt();
        let (x, y) = (rho * d.x / l, rho * d.y / l);
        assert_eq!(
            ((8.0 + 8.0 * x) as usize, (8.0 - 8.0 * y) as usize),
            (10, 4)
        );
    }
}

#[test]
fn filtered_weights_cover_the_filter_footprint_of_a_lit_texel() {
    // Texel (5, 3) of 16 × 8 lit: the filtered map is non-zero in its 3 × 3 neighbourhood,
    // with cell means (¾)² in the texel itself, ¾·⅛ beside it and (⅛)² at the corners; the
    // sampler must draw every such cell, in those proportions (times solid angle), and no other.
    let mut img = Image::new(16, 8).unwrap();
    img.set(5, 3, glam::Vec4::ONE);
    let env = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default())
        .unwrap()
        .with_filtered_sampling(true);
    let n = 1 << 16;
    let mut counts = [[0u32; 3]; 3];
    for i in 0..n {
        let s = env.sample(SampleStream::from_seed(6, i).next_2d());
        // Part of an edge cell lies outside the filter's support, so a draw may see black;
        // what unbiasedness needs is the converse, a positive pdf wherever the map is lit.
        assert!(s.pdf > 0.0, "a draw with zero pdf");
        let d = s.dir;
        let u = 0.5 - d.x.atan2(d.z) / std::f32::consts::TAU;
        let v = d.y.acos() / std::f32::consts::PI;
        let (ci, cj) = ((u.rem_euclid(1.0) * 16.0) as i32, (v * 8.0) as i32);
        assert!(
            (ci - 5).abs() <= 1 && (cj - 3).abs() <= 1,
            "cell ({ci}, {cj})"
        );
        counts[(cj - 2) as usize][(ci - 4) as usize] += 1;
    }
    // The converse, directly: wherever a filtered lookup sees light, the pdf is positive.
    let grid = (0..256).flat_map(|j| (0..512).map(move |i| latlong_dir(i, j, 512, 256)));
    assert!(lit_directions_have_pdf(&env, grid) > 0);
    let k = [0.125f64, 0.75, 0.125];
    let omega = |j: usize| {
        let (t0, t1) = (
            j as f64 / 8.0 * std::f64::consts::PI,
            (j + 1) as f64 / 8.0 * std::f64::consts::PI,
        );
        t0.cos() - t1.cos()
    };
    let w = |a: usize, b: usize| k[a] * k[b] * omega(b + 2);
    let total: f64 = (0..3)
        .flat_map(|b| (0..3).map(move |a| (a, b)))
        .map(|(a, b)| w(a, b))
        .sum();
    for (b, row) in counts.iter().enumerate() {
        for (a, &count) in row.iter().enumerate() {
            let expected = w(a, b) / total;
            let got = count as f64 / n as f64;
            assert!(
                (got - expected).abs() < 0.01 * expected.max(0.01) + 2e-3,
                "cell ({a}, {b}): {got} vs {expected}"
            );
        }
    }
}

#[test]
fn filtered_openexr_placed_maps_cover_what_the_lookup_sees() {
    // OpenEXR's placement puts texel centres on the ends of the range, so cells and texels do
    // not line up: a lit first column is seen by lookups in the second cell too.
    let mut img = Image::new(100, 50).unwrap();
    img.set(0, 20, glam::Vec4::ONE);
    img.set(57, 0, glam::Vec4::ONE);
    let env = EnvMap::from_image(
        &img,
        Some(EnvmapAttr::LatLong),
        Mapping::LatLong,
        &Transform::default(),
    )
    .unwrap()
    .with_filtered_sampling(true);
    // A coarse grid over the sphere, and a fine one around the first column's texel, whose
    // light reaches into the second cell over a strip 1/9900 wide.
    let coarse = (0..500).flat_map(|j| {
        (0..1000).map(move |i| ((i as f32 + 0.5) / 1000.0, (j as f32 + 0.5) / 500.0))
    });
    let fine = (0..40).flat_map(|j| {
        (0..3000).map(move |i| {
            (
                i as f32 / 3000.0 * 0.03,
                20.0 / 49.0 + (j as f32 - 20.0) * 1e-3,
            )
        })
    });
    let dirs = coarse.chain(fine).map(|(u, v)| latlong_uv_dir(u, v));
    assert!(lit_directions_have_pdf(&env, dirs) > 0);
    check(
        "lat-long, OpenEXR placement, filtered",
        &as_mapping(Mapping::LatLong, true).with_filtered_sampling(true),
        Vec3::Y,
    );
    check(
        "cube, OpenEXR placement, filtered",
        &as_mapping(Mapping::Cube, true).with_filtered_sampling(true),
        Vec3::X,
    );
}

#[test]
fn filtered_disc_weights_cover_what_the_lookup_sees() {
    // One lit texel inside a mirror ball and one on its rim (where the lookup renormalizes and
    // pulls points inward): wherever a lookup sees light, the filtered sampler's pdf is positive.
    for (x, y) in [(20usize, 12usize), (20, 1), (39, 20)] {
        let mut img = Image::new(40, 40).unwrap();
        img.set(x, y, glam::Vec4::ONE);
        let env = EnvMap::from_image(&img, None, Mapping::MirrorBall, &Transform::default())
            .unwrap()
            .with_filtered_sampling(true);
        let grid = (0..200).flat_map(|j| (0..400).map(move |i| latlong_dir(i, j, 400, 200)));
        assert!(
            lit_directions_have_pdf(&env, grid) > 0,
            "texel ({x}, {y}) is never seen"
        );
    }
}

/// Asserts a positive pdf at every direction of `dirs` where `env` looks up any light (what an
/// estimator that samples the map alone needs to be unbiased); returns how many were lit.
fn lit_directions_have_pdf(env: &EnvMap, dirs: impl Iterator<Item = Vec3>) -> usize {
    let mut lit = 0;
    for d in dirs {
        if env.eval(d).x > 0.0 {
            lit += 1;
            assert!(env.pdf(d) > 0.0, "lit direction {d} has zero pdf");
        }
    }
    lit
}

#[test]
fn reconfiguring_a_used_map_rebuilds_its_sampler() {
    // The sampler is built on first use; changing the choices afterwards must replace it. One
    // lit texel: a quarter texel into its dark neighbour's cell, the bilinear lookup still sees
    // it, the texel-weighted sampler cannot draw there, and the filtered one must.
    let mut img = Image::new(64, 32).unwrap();
    img.set(20, 10, glam::Vec4::ONE);
    let env = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default()).unwrap();
    let d = latlong_uv_dir(21.25 / 64.0, 10.5 / 32.0);
    assert!(env.eval(d).x > 0.0);
    assert_eq!(
        env.pdf(d),
        0.0,
        "texel weights give the dark cell no density"
    );
    let env = env.with_filtered_sampling(true);
    assert!(env.pdf(d) > 0.0, "the filtered sampler was not rebuilt");
    let env = env.with_filtered_sampling(false);
    assert_eq!(
        env.pdf(d),
        0.0,
        "the texel-weighted sampler was not rebuilt"
    );
}

#[test]
fn the_chi2_test_sees_a_wrong_pdf() {
    // Negative control: the compensated sampler's draws judged by the plain pdf must fail.
    let plain = base();
    let comp = base().with_compensated_sampling(true);
    let cfg = Chi2Config {
        axis: Vec3::Y,
        samples: 100_000,
        ..Default::default()
    };
    let r = chi2_test(
        &cfg,
        |i| Some(comp.sample(SampleStream::from_seed(7, i).next_2d()).dir),
        |d| plain.pdf(d) as f64,
    );
    assert!(r.is_err(), "χ² accepted a wrong pdf: {r:?}");
}

/// Distance, in cells, from lat-long coordinates `uv` to the nearest edge between two cells of
/// a `w × h` sampling grid: column edges (the seam included) and row edges, not the poles
/// (the outer edges of the first and last rows have no neighbour across them).
fn cell_edge_distance(uv: Vec2, w: usize, h: usize) -> f32 {
    let (x, y) = (uv.x * w as f32, uv.y * h as f32);
    let ex = (x - x.round()).abs();
    let r = y.round();
    let ey = if r >= 1.0 && r <= (h - 1) as f32 {
        (y - r).abs()
    } else {
        f32::INFINITY
    };
    ex.min(ey)
}

#[test]
fn drawn_pdfs_are_the_pdfs_of_their_directions() {
    // A draw's pdf is pdf(dir) of its direction to 1e-6, poles included (the Jacobian of
    // a direction once came from its y, which near a pole rounds to ±1: pdf(dir) was off by
    // more than 1e-3 within ~0.05 rad of the poles and 0 within ~3e-4 rad, where draws have
    // positive pdf). The one exception is f32 rounding at cell edges: a direction within the
    // direction ↔ (u, v) round trip's error (~1e-7 in u, v) of an edge may map back into the
    // neighbouring cell and get its pdf (it lies on the edge of both): allowed only within
    // 1e-4 cells of an edge, and rare (~1e-6 of draws measured; at most 5e-5 allowed).
    // Column edges at u = k/64 exactly, where the grid below draws.
    let two_level = two_level_map();
    let load = |img: &Image| {
        EnvMap::from_image(img, None, Mapping::LatLong, &Transform::default()).unwrap()
    };
    let random = 200_000u32;
    let mut us: Vec<Vec2> = (0..random)
        .map(|i| SampleStream::from_seed(11, i).next_2d())
        .collect();
    for i in 1..=2048u32 {
        // Near both poles: the first and last rows' smallest remapped v.
        let x = SampleStream::from_seed(12, i).next_1d();
        let e = i as f32 * (1.0 / 16_777_216.0);
        us.extend([Vec2::new(x, e), Vec2::new(x, 1.0 - e)]);
    }
    for k in 0..=64 {
        // On and next to the constant rows' column edges.
        let g = k as f32 / 64.0;
        for x in [
            g,
            f32::from_bits(g.to_bits().wrapping_sub(1)),
            f32::from_bits(g.to_bits() + 1),
        ] {
            for j in 0..16 {
                us.push(Vec2::new(
                    x.clamp(0.0, 0.999_999_9),
                    (j as f32 + 0.5) / 16.0,
                ));
            }
        }
    }
    for (name, img) in [("two-level", two_level), ("lobes", latlong_of(64, lobes))] {
        for kind in [SamplerKind::Cdf, SamplerKind::Alias] {
            let env = load(&img).with_sampler(kind, false);
            // Disagreements at edges among the random draws (the grid's are at edges on
            // purpose), and draws made.
            let (mut at_edges, mut drawn) = (0usize, 0usize);
            for (i, &u) in us.iter().enumerate() {
                let s = env.sample(u);
                if s.pdf <= 0.0 {
                    continue;
                }
                drawn += 1;
                let p = env.pdf(s.dir);
                if (p - s.pdf).abs() <= 1e-6 * s.pdf {
                    continue;
                }
                let uv = ibl_envmap::latlong::dir_to_uv(s.dir);
                let edge = cell_edge_distance(uv, 64, 32);
                assert!(
                    edge < 1e-4,
                    "{name} {kind:?}: u {u:?} drew {:?} (uv {uv:?}, {edge} cells from an edge) with pdf {} but pdf(dir) = {p}",
                    s.dir,
                    s.pdf
                );
                at_edges += usize::from(i < random as usize);
            }
            assert!(drawn > us.len() / 2, "{name} {kind:?}: {drawn} draws");
            assert!(
                at_edges as f64 <= 5e-5 * f64::from(random),
                "{name} {kind:?}: {at_edges} of {random} random draws disagree at cell edges"
            );
        }
    }
}
