//! Batched draws and lookups against the scalar calls, bit for bit, on every SIMD path this
//! CPU runs (each forced in turn), over maps of every sampler configuration.

mod common;

use common::*;
use glam::{Vec2, Vec3};
use ibl_core::{ONE_MINUS_EPSILON, Rgb, SampleStream};
use ibl_envmap::convert::{ConvertOptions, convert};
use ibl_envmap::{EnvMap, EnvSample, Lanes, Mapping, SamplerKind, Transform};
use ibl_image::EnvmapAttr;

/// The paths to force: every one this CPU runs (a path it lacks falls back to the scalar
/// calls, which proves nothing about that path, so it is reported and skipped).
fn paths() -> Vec<Lanes> {
    let all = [Lanes::Avx2, Lanes::Sse2, Lanes::Scalar];
    for l in all.iter().filter(|l| !l.supported()) {
        eprintln!("NOTICE: this CPU lacks the {l:?} path; not tested here");
    }
    all.into_iter().filter(|l| l.supported()).collect()
}

/// Maps of every sampler configuration the batch code distinguishes: the lat-long CDF
/// sampler it steps lane by lane (plain, compensated, filtered, OpenEXR placement, rotated,
/// a two-level map whose rows include all-black ones), and those it hands to the scalar
/// calls (alias tables, cube, constant).
fn maps() -> Vec<(&'static str, EnvMap)> {
    let img = latlong_of(64, lobes);
    let ll = |attr, t: &Transform| EnvMap::from_image(&img, attr, Mapping::LatLong, t).unwrap();
    let plain = || ll(None, &Transform::default()).with_sampler(SamplerKind::Cdf, false);
    let rotated = Transform {
        rotate_y_deg: 37.0,
        rotate_deg: Vec3::new(10.0, 0.0, -5.0),
        scale: 2.0,
        mirror: true,
    };
    let two_level = two_level_map();
    let cube = convert(
        &plain(),
        &ConvertOptions {
            to: Mapping::Cube,
            size: Some(12),
            supersample: 2,
            openexr: true,
        },
    )
    .unwrap()
    .remove(0);
    vec![
        ("lat-long CDF", plain()),
        ("compensated", plain().with_compensated_sampling(true)),
        ("filtered", plain().with_filtered_sampling(true)),
        (
            "OpenEXR placement",
            ll(Some(EnvmapAttr::LatLong), &Transform::default())
                .with_sampler(SamplerKind::Cdf, false),
        ),
        (
            "rotated, scaled, mirrored",
            ll(None, &rotated).with_sampler(SamplerKind::Cdf, false),
        ),
        (
            "two-level with black rows",
            EnvMap::from_image(&two_level, None, Mapping::LatLong, &Transform::default())
                .unwrap()
                .with_sampler(SamplerKind::Cdf, false),
        ),
        ("alias", plain().with_sampler(SamplerKind::Alias, false)),
        (
            "cube",
            EnvMap::from_image(
                &cube.image,
                cube.envmap,
                Mapping::Cube,
                &Transform::default(),
            )
            .unwrap(),
        ),
        ("constant", EnvMap::constant(Rgb::new(0.5, 1.0, 2.0))),
    ]
}

/// Uniform pairs: low-discrepancy ones, the corners and edges of the square, and values on
/// and next to the texel grid of a 64 × 32 map (where searches and clamps decide).
fn uniforms() -> Vec<Vec2> {
    let mut u: Vec<Vec2> = (0..20_000)
        .map(|i| SampleStream::from_seed(3, i).next_2d())
        .collect();
    let edges = [0.0, 0.5, ONE_MINUS_EPSILON, f32::from_bits(1)];
    for &a in &edges {
        for &b in &edges {
            u.push(Vec2::new(a, b));
        }
    }
    for k in 0..=64 {
        let g = k as f32 / 64.0;
        for x in [
            g,
            f32::from_bits(g.to_bits().wrapping_sub(1)),
            f32::from_bits(g.to_bits() + 1),
        ] {
            let x = x.clamp(0.0, ONE_MINUS_EPSILON);
            u.push(Vec2::new(x, 0.37));
            u.push(Vec2::new(0.61, x));
            u.push(Vec2::new(x, x));
        }
    }
    u
}

/// Directions: unit and not, the poles, the seam (±Z side of φ = π), the axes.
fn directions() -> Vec<Vec3> {
    let mut d: Vec<Vec3> = (0..20_000)
        .map(|i| {
            let u = SampleStream::from_seed(5, i).next_2d();
            let v = ibl_core::warp::square_to_uniform_sphere(u);
            if i % 3 == 0 { v * (0.5 + u.x * 3.0) } else { v }
        })
        .collect();
    d.extend([
        Vec3::Y,
        Vec3::NEG_Y,
        Vec3::X,
        Vec3::NEG_X,
        Vec3::Z,
        Vec3::NEG_Z,
        Vec3::new(1e-7, 1.0, 0.0),
        Vec3::new(0.0, -1.0, -1e-7),
        Vec3::new(-1e-8, 0.3, -1.0),
        Vec3::new(1e-8, -0.3, -1.0),
        Vec3::ZERO,
    ]);
    d
}

fn sample_bits(s: &EnvSample) -> ([u32; 3], [u32; 3], u32) {
    (
        s.dir.to_array().map(f32::to_bits),
        s.radiance.to_array().map(f32::to_bits),
        s.pdf.to_bits(),
    )
}

fn rgb_bits(c: Rgb) -> [u32; 3] {
    c.to_array().map(f32::to_bits)
}

/// Runs `batch` over `input` in batches of every length from 1 to 19 (full and padded
/// chunks of every path) and returns the outputs in order.
fn in_batches<I: Copy, O: Copy + Default>(
    input: &[I],
    mut batch: impl FnMut(&[I], &mut [O]),
) -> Vec<O> {
    let mut out = vec![O::default(); input.len()];
    let (mut at, mut len) = (0, 1);
    while at < input.len() {
        let end = (at + len).min(input.len());
        batch(&input[at..end], &mut out[at..end]);
        at = end;
        len = len % 19 + 1;
    }
    out
}

#[test]
fn batched_draws_are_the_scalar_draws_bit_for_bit() {
    let u = uniforms();
    for (name, env) in maps() {
        let want: Vec<_> = u.iter().map(|&u| sample_bits(&env.sample(u))).collect();
        for lanes in paths() {
            let zero = EnvSample {
                dir: Vec3::ZERO,
                radiance: Rgb::ZERO,
                pdf: -1.0,
            };
            let mut out = vec![zero; u.len()];
            let (mut at, mut len) = (0, 1);
            while at < u.len() {
                let end = (at + len).min(u.len());
                env.sample_batch_on(lanes, &u[at..end], &mut out[at..end]);
                at = end;
                len = len % 19 + 1;
            }
            for (i, (o, w)) in out.iter().zip(&want).enumerate() {
                assert_eq!(sample_bits(o), *w, "{name}, {lanes:?}: u = {:?}", u[i]);
            }
        }
    }
}

#[test]
fn batched_lookups_are_the_scalar_lookups_bit_for_bit() {
    let d = directions();
    for (name, env) in maps() {
        let eval: Vec<_> = d.iter().map(|&d| rgb_bits(env.eval(d))).collect();
        let eval_pdf: Vec<_> = d
            .iter()
            .map(|&d| {
                let (c, p) = env.eval_pdf(d);
                (rgb_bits(c), p.to_bits())
            })
            .collect();
        // The prefetch hint takes any direction (poles, seam, zero, NaN) and changes no
        // lookup after it.
        let mut odd = d.clone();
        odd.extend([Vec3::NAN, Vec3::INFINITY, Vec3::new(f32::NAN, 1.0, 0.0)]);
        for pdf in [false, true] {
            odd.chunks(7).for_each(|c| env.prefetch_lookups(c, pdf));
        }
        for lanes in paths() {
            let got = in_batches(&d, |i, o| env.eval_batch_on(lanes, i, o));
            for (i, (g, w)) in got.iter().zip(&eval).enumerate() {
                assert_eq!(rgb_bits(*g), *w, "{name}, {lanes:?}: eval of {:?}", d[i]);
            }
            let got = in_batches(&d, |i, o| env.eval_pdf_batch_on(lanes, i, o));
            for (i, (g, w)) in got.iter().zip(&eval_pdf).enumerate() {
                assert_eq!(
                    (rgb_bits(g.0), g.1.to_bits()),
                    *w,
                    "{name}, {lanes:?}: eval_pdf of {:?}",
                    d[i]
                );
            }
        }
    }
}

#[test]
fn the_prefetch_takes_any_direction_on_a_map_large_enough_to_prefetch() {
    // 1024×512 texels (8 MiB): above the size under which the hint does nothing, so its
    // direction-to-texel arithmetic runs, on poles, seams, zero and NaN directions alike,
    // and no lookup changes after it.
    let img = latlong_of(1024, lobes);
    let env = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default())
        .unwrap()
        .with_sampler(SamplerKind::Cdf, false);
    let d: Vec<Vec3> = directions().into_iter().step_by(50).collect();
    let before: Vec<_> = d.iter().map(|&d| env.eval_pdf(d)).collect();
    let mut odd = d.clone();
    odd.extend([
        Vec3::NAN,
        Vec3::INFINITY,
        Vec3::ZERO,
        Vec3::Y,
        -Vec3::Y,
        -Vec3::Z,
    ]);
    for pdf in [false, true] {
        odd.chunks(7).for_each(|c| env.prefetch_lookups(c, pdf));
    }
    for (&d, (c, p)) in d.iter().zip(before) {
        let (c2, p2) = env.eval_pdf(d);
        assert_eq!(
            (rgb_bits(c2), p2.to_bits()),
            (rgb_bits(c), p.to_bits()),
            "{d:?}"
        );
    }
}

#[test]
fn the_default_batch_path_is_the_widest_the_batch_fills() {
    let l = Lanes::detect();
    assert!(l.supported());
    for wider in [Lanes::Avx2, Lanes::Sse2] {
        if wider.width() > l.width() {
            assert!(
                !wider.supported(),
                "{wider:?} is supported but {l:?} was chosen"
            );
        }
    }
    for len in 0..20 {
        let f = Lanes::for_len(len);
        assert!(f.supported() && f.width() <= len.max(1), "{len}: {f:?}");
        for wider in [Lanes::Avx2, Lanes::Sse2] {
            if wider.width() > f.width() && wider.width() <= len {
                assert!(
                    !wider.supported(),
                    "{len}: {wider:?} fits but {f:?} was chosen"
                );
            }
        }
    }
    // The default entry points agree with every forced path, at every batch length.
    let env = &maps()[0].1;
    let u = uniforms();
    for lanes in paths() {
        for len in [1, 4, 7, 8, 300] {
            let mut a = vec![env.sample(Vec2::ZERO); len];
            let mut b = a.clone();
            env.sample_batch(&u[..len], &mut a);
            env.sample_batch_on(lanes, &u[..len], &mut b);
            assert_eq!(a, b, "{lanes:?}, {len}");
        }
    }
}
