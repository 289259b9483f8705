//! Environment-map benchmarks: sampler construction and sampling speed (alias tables vs CDF
//! inversion) on 2k and 8k lat-long maps, lookups/s, pdf evaluations/s, and conversion
//! throughput.

use super::{BenchArgs, median, time_median};
use glam::{Vec2, Vec3, Vec4};
use ibl_envmap::convert::{ConvertOptions, convert};
use ibl_envmap::{EnvMap, Lanes, Mapping, SamplerKind, Transform};
use ibl_image::Image;
use std::hint::black_box;
use std::time::Instant;

/// A lat-long map with a sun, a sky gradient and texel noise (so no row is trivial).
fn synthetic(w: usize) -> Image {
    let h = w / 2;
    let mut img = Image::new(w, h).expect("benchmark map size");
    let sun = Vec3::new(0.4, 0.7, 0.3).normalize();
    img.pixels.iter_mut().enumerate().for_each(|(k, p)| {
        let (i, j) = (k % w, k / w);
        let phi = (0.5 - (i as f32 + 0.5) / w as f32) * std::f32::consts::TAU;
        let th = (j as f32 + 0.5) / h as f32 * std::f32::consts::PI;
        let d = Vec3::new(th.sin() * phi.sin(), th.cos(), th.sin() * phi.cos());
        let noise = ibl_core::hash::hash_u32(k as u32) as f32 / u32::MAX as f32;
        let v = 0.2 + 0.8 * d.y.max(0.0) + 0.1 * noise + 5e4 * (2000.0 * (d.dot(sun) - 1.0)).exp();
        *p = Vec4::new(v, v * 0.9, v * 0.8, 1.0);
    });
    img
}

/// Uniform numbers for sampling (a cheap generator, so we time the sampler, not the RNG).
fn uniforms(n: usize) -> Vec<Vec2> {
    (0..n as u32)
        .map(|i| {
            let a = ibl_core::hash::hash_u32(2 * i) as f32 / 4_294_967_296.0;
            let b = ibl_core::hash::hash_u32(2 * i + 1) as f32 / 4_294_967_296.0;
            Vec2::new(a, b)
        })
        .collect()
}

fn rate(n: usize, reps: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..reps.max(1))
            .map(|_| {
                let t = Instant::now();
                f();
                n as f64 / t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

/// Batched draws and MIS lookups (`sample_batch`, `eval_pdf_batch`) on every SIMD path this
/// CPU runs, in batches of 4 (a render's camera-sample group), 8 and 256, against the scalar
/// calls' rate.
fn batch_rates(e: &EnvMap, us: &[Vec2], dirs: &[Vec3], reps: usize) {
    let n = us.len();
    let scalar = rate(n, reps, || {
        for &u in us {
            black_box(e.sample(black_box(u)));
        }
    });
    let scalar_ep = rate(n, reps, || {
        for &d in dirs {
            black_box(e.eval_pdf(black_box(d)));
        }
    });
    println!(
        "{:>10} scalar: sample {:.2} M/s, eval_pdf {:.2} M/s",
        "",
        scalar / 1e6,
        scalar_ep / 1e6
    );
    let none = e.sample(Vec2::ZERO);
    for lanes in [Lanes::Avx2, Lanes::Sse2, Lanes::Scalar] {
        if !lanes.supported() {
            continue;
        }
        for batch in [4usize, 8, 256] {
            let mut out = vec![none; batch];
            let sample = rate(n, reps, || {
                for u in us.chunks(batch) {
                    e.sample_batch_on(lanes, black_box(u), &mut out[..u.len()]);
                    black_box(&out);
                }
            });
            let mut out = vec![(Vec3::ZERO, 0.0f32); batch];
            let eval_pdf = rate(n, reps, || {
                for d in dirs.chunks(batch) {
                    e.eval_pdf_batch_on(lanes, black_box(d), &mut out[..d.len()]);
                    black_box(&out);
                }
            });
            println!(
                "{:>10} {lanes:?} ×{batch}: sample {:.2} M/s ({:.2}×), eval_pdf {:.2} M/s ({:.2}×)",
                "",
                sample / 1e6,
                sample / scalar,
                eval_pdf / 1e6,
                eval_pdf / scalar_ep
            );
        }
    }
}

/// Runs the envmap benchmark group.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let reps = if args.quick { 3 } else { args.reps };
    let sizes: &[usize] = if args.quick { &[2048] } else { &[2048, 8192] };
    let n = if args.quick { 200_000 } else { 2_000_000 };
    let us = uniforms(n);
    println!(
        "envmap ({} threads; medians of {reps})",
        rayon::current_num_threads()
    );
    println!(
        "{:>10} {:>7} {:>10} {:>14} {:>14} {:>14}",
        "map", "sampler", "build ms", "samples M/s", "pdf M/s", "lookups M/s"
    );
    for &w in sizes {
        let img = synthetic(w);
        // EnvMap::load's path: the decoded image is adopted (sanitized in place) and the
        // sampler built. The first construction touches fresh memory (page faults); later ones
        // reuse the heap.
        let mut loads = Vec::new();
        for _ in 0..reps.max(1) + 1 {
            let copy = img.clone();
            let t = Instant::now();
            let e = EnvMap::from_image_owned(copy, None, Mapping::LatLong, &Transform::default())?;
            e.prepare(); // the sampler is built on first use: time it here
            loads.push(t.elapsed().as_secs_f64());
            drop(e);
        }
        let load_first = loads[0];
        let load = median(loads[1..].to_vec());
        let base = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default())?;
        drop(img);
        let mut env = Some(base);
        let mut rates = Vec::new();
        for kind in [SamplerKind::Alias, SamplerKind::Cdf] {
            let mut build = Vec::new();
            for _ in 0..reps {
                let t = Instant::now();
                let e = env.take().expect("map").with_sampler(kind, false);
                e.prepare();
                env = Some(e);
                build.push(t.elapsed().as_secs_f64());
            }
            let e = env.as_ref().expect("map");
            let samples = rate(n, reps, || {
                for &u in &us {
                    black_box(e.sample(black_box(u)));
                }
            });
            let dirs: Vec<Vec3> = us.iter().map(|&u| e.sample(u).dir).collect();
            let pdfs = rate(n, reps, || {
                for &d in &dirs {
                    black_box(e.pdf(black_box(d)));
                }
            });
            let lookups = rate(n, reps, || {
                for &d in &dirs {
                    black_box(e.eval(black_box(d)));
                }
            });
            println!(
                "{:>10} {:>7} {:>10.1} {:>14.2} {:>14.2} {:>14.2}",
                format!("{w}×{}", w / 2),
                format!("{kind:?}"),
                median(build) * 1e3,
                samples / 1e6,
                pdfs / 1e6,
                lookups / 1e6
            );
            rates.push(samples);
            if kind == SamplerKind::Cdf {
                batch_rates(e, &us, &dirs, reps);
            }
        }
        let comp = time_median(reps, || {
            let e = env
                .take()
                .expect("map")
                .with_sampler(SamplerKind::Alias, true);
            e.prepare();
            env = Some(e);
        });
        println!(
            "{:>10}   EnvMap construction (sanitize + CDF sampler): first {:.1} ms, median {:.1} ms; compensated alias build {:.1} ms; alias/CDF sampling speed {:.2}×",
            "",
            load_first * 1e3,
            load * 1e3,
            comp * 1e3,
            rates[0] / rates[1]
        );
    }
    // Conversion throughput (output texels per second, 4×4 supersampling as the CLI default).
    let w = if args.quick { 1024 } else { 2048 };
    let env = EnvMap::from_image(&synthetic(w), None, Mapping::LatLong, &Transform::default())?;
    let face = w / 4;
    let opts = ConvertOptions {
        to: Mapping::Cube,
        size: Some(face),
        supersample: 4,
        openexr: true,
    };
    let t_cube = time_median(reps, || {
        black_box(convert(&env, &opts).expect("convert"));
    });
    let cube_img = convert(&env, &opts)?.remove(0);
    let cube = EnvMap::from_image(
        &cube_img.image,
        cube_img.envmap,
        Mapping::Cube,
        &Transform::default(),
    )?;
    let opts_ll = ConvertOptions {
        to: Mapping::LatLong,
        size: Some(w),
        supersample: 4,
        openexr: true,
    };
    let t_ll = time_median(reps, || {
        black_box(convert(&cube, &opts_ll).expect("convert"));
    });
    let opts_ball = ConvertOptions {
        to: Mapping::MirrorBall,
        size: Some(w / 2),
        supersample: 4,
        openexr: false,
    };
    let t_ball = time_median(reps, || {
        black_box(convert(&env, &opts_ball).expect("convert"));
    });
    let mt = |texels: usize, t: f64| texels as f64 / t / 1e6;
    println!("conversion, 4×4 supersampling (output Mtexel/s):");
    println!(
        "  lat-long {w}×{} → cube 6×{face}²: {:.2}",
        w / 2,
        mt(6 * face * face, t_cube)
    );
    println!(
        "  cube 6×{face}² → lat-long {w}×{}: {:.2}",
        w / 2,
        mt(w * w / 2, t_ll)
    );
    println!(
        "  lat-long {w}×{} → mirror ball {}²: {:.2}",
        w / 2,
        w / 2,
        mt(w * w / 4, t_ball)
    );
    Ok(())
}
