//! BRDF benchmarks: evaluations and samples per second per model, pack load time and size
//! against the MERL source, and the variance that table importance sampling removes against
//! cosine sampling on a shiny measured-like material.

use super::{BenchArgs, time_median};
use ibl_brdf::pack::{Precision, Source, write_pack};
use ibl_brdf::phong::Phong;
use ibl_brdf::{Brdf, InOutTable, Table, Tabulated, load_pack, merl};
use ibl_core::{Rgb, SampleStream, Vec2, Vec3, luminance, warp};
use std::hint::black_box;
use std::sync::Arc;

/// A shiny measured-like material: a sharp half-angle lobe (exponent m) over a dim diffuse
/// base, the shape of MERL's metals and glossy paints.
fn shiny(m: f32) -> impl Fn(Vec3, Vec3) -> Rgb {
    move |wi: Vec3, wo: Vec3| {
        let h = (wi + wo).normalize_or(Vec3::Z);
        Rgb::new(0.02, 0.015, 0.01)
            + Rgb::new(0.9, 0.7, 0.5)
                * ((m + 2.0) / (8.0 * std::f32::consts::PI) * h.z.max(0.0).powf(m))
    }
}

fn rate(n: usize, reps: usize, mut f: impl FnMut()) -> f64 {
    n as f64 / time_median(reps, &mut f)
}

/// Runs the BRDF benchmark group.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let n = if args.quick { 200_000 } else { 2_000_000 };
    let reps = args.reps;
    let dir = tempfile::tempdir()?;

    // A MERL-format file of the shiny material, through the real importer.
    let merl_path = dir.path().join("shiny.binary");
    merl::write_fn(&merl_path, shiny(2000.0))?;
    let merl_bytes = std::fs::metadata(&merl_path)?.len();
    let t_import = time_median(reps.min(3), || {
        black_box(merl::read(&merl_path).unwrap());
    });
    let m = merl::read(&merl_path)?;
    let half_diff = Table::HalfDiff(m.table.clone());
    let t_build_hd = time_median(reps, || {
        black_box(Tabulated::new(half_diff.clone()));
    });
    let measured = Arc::new(Tabulated::new(half_diff.clone()));
    let p20 = Phong::new(Rgb::splat(0.3), Rgb::splat(0.6), 20.0);
    let in_out = Table::InOut(InOutTable::from_fn([32, 64, 32, 1], |a, b| {
        p20.eval_formula(a, b)
    })?);
    let tab_phong = Arc::new(Tabulated::new(in_out.clone()));

    let models: Vec<(&str, Brdf)> = vec![
        ("diffuse", Brdf::diffuse(Rgb::splat(0.8))),
        (
            "phong n=20",
            Brdf::phong(Rgb::splat(0.3), Rgb::splat(0.6), 20.0),
        ),
        (
            "phong n=10000",
            Brdf::phong(Rgb::splat(0.3), Rgb::splat(0.6), 10_000.0),
        ),
        ("in-out table 32x64x32x1", Brdf::Measured(tab_phong)),
        ("half-diff MERL 90x90x180", Brdf::Measured(measured.clone())),
    ];
    let dirs: Vec<(Vec3, Vec3, Vec2)> = (0..4096u32)
        .map(|i| {
            let mut s = SampleStream::from_seed(1, i);
            (
                warp::square_to_cosine_hemisphere(s.next_2d()),
                warp::square_to_cosine_hemisphere(s.next_2d()),
                s.next_2d(),
            )
        })
        .collect();
    println!("## brdf: throughput (single thread, medians of {reps})");
    println!(
        "{:<28} {:>14} {:>14} {:>14}",
        "model", "eval/s", "sample/s", "pdf/s"
    );
    for (name, b) in &models {
        let ev = rate(n, reps, || {
            let mut acc = Rgb::ZERO;
            for k in 0..n {
                let (wi, wo, _) = dirs[k & 4095];
                acc += b.eval(black_box(wi), wo);
            }
            black_box(acc);
        });
        let sa = rate(n, reps, || {
            let mut acc = 0.0f32;
            for k in 0..n {
                let (_, wo, u) = dirs[k & 4095];
                if let Some(s) = b.sample(black_box(wo), u) {
                    acc += s.pdf;
                }
            }
            black_box(acc);
        });
        let pd = rate(n, reps, || {
            let mut acc = 0.0f32;
            for k in 0..n {
                let (wi, wo, _) = dirs[k & 4095];
                acc += b.pdf(black_box(wi), wo);
            }
            black_box(acc);
        });
        println!(
            "{name:<28} {:>12.2}M {:>12.2}M {:>12.2}M",
            ev / 1e6,
            sa / 1e6,
            pd / 1e6
        );
    }

    println!();
    println!(
        "## brdf: packs (MERL source {merl_bytes} bytes; import {:.1} ms; half-diff sampler build {:.1} ms)",
        t_import * 1e3,
        t_build_hd * 1e3
    );
    println!(
        "{:<34} {:>12} {:>10} {:>12}",
        "pack", "bytes", "vs MERL", "load ms"
    );
    for (name, table, prec) in [
        ("half-diff 90x90x180 f16", &half_diff, Precision::F16),
        ("half-diff 90x90x180 f32", &half_diff, Precision::F32),
        ("in-out 32x64x32x1 f16", &in_out, Precision::F16),
    ] {
        let path = dir.path().join("bench.ibrdf");
        let bytes = write_pack(&path, table, prec, Source::Merl, 0)?;
        let t = time_median(reps, || {
            black_box(load_pack(&path).unwrap());
        });
        println!(
            "{name:<34} {bytes:>12} {:>9.3}x {:>12.2}",
            bytes as f64 / merl_bytes as f64,
            t * 1e3
        );
    }

    // Variance of one-sample estimates of Lo = ∫ L(ωi) fr cos θi dωi under a smooth sky, per
    // sample: table importance sampling against cosine sampling.
    println!();
    println!(
        "## brdf: variance of table sampling vs cosine sampling (shiny MERL-format lobe, m = 2000)"
    );
    println!(
        "{:<10} {:>14} {:>14} {:>10} {:>16}",
        "θo", "var(table)", "var(cosine)", "ratio", "time-adj. ratio"
    );
    let sky = |w: Vec3| 1.0 + 0.5 * w.x + 0.8 * w.z * w.z;
    let b = Brdf::Measured(measured);
    let ns = if args.quick { 50_000u32 } else { 400_000 };
    for theta in [0.0f32, 30.0, 60.0, 80.0] {
        let t = theta.to_radians();
        let wo = Vec3::new(t.sin(), 0.0, t.cos());
        let (mut s1, mut s2, mut c1, mut c2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let tt = time_median(1, || {
            for i in 0..ns {
                let u = SampleStream::from_seed(3, i).next_2d();
                if let Some(s) = b.sample(wo, u) {
                    let y = luminance(s.weight) as f64 * sky(s.wi) as f64;
                    s1 += y;
                    s2 += y * y;
                }
            }
        });
        let tc = time_median(1, || {
            for i in 0..ns {
                let wi = warp::square_to_cosine_hemisphere(SampleStream::from_seed(4, i).next_2d());
                let y = (luminance(b.eval(wi, wo)) * std::f32::consts::PI * sky(wi)) as f64;
                c1 += y;
                c2 += y * y;
            }
        });
        let var = |a: f64, b: f64| b / ns as f64 - (a / ns as f64).powi(2);
        let (vt, vc) = (var(s1, s2), var(c1, c2));
        println!(
            "{:<10} {vt:>14.4e} {vc:>14.4e} {:>9.1}x {:>15.1}x",
            format!("{theta}°"),
            vc / vt,
            (vc * tc) / (vt * tt)
        );
    }

    cosine_fraction(args)?;
    Ok(())
}

/// Per-sample variance of the BRDF-sampling estimate of Lo = ∫ L fr cos dωi.
fn variance(b: &Tabulated, wo: Vec3, env: &dyn Fn(Vec3) -> f32, ns: u32) -> f64 {
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for i in 0..ns {
        if let Some(s) = b.sample(wo, SampleStream::from_seed(3, i).next_2d()) {
            let y = luminance(s.weight) as f64 * env(s.wi) as f64;
            s1 += y;
            s2 += y * y;
        }
    }
    s2 / ns as f64 - (s1 / ns as f64).powi(2)
}

/// Chooses the cosine fraction of the table sampler by measurement: per material and sky, the
/// geometric mean over θo of the variance relative to the default fraction.
fn cosine_fraction(args: &BenchArgs) -> anyhow::Result<()> {
    use ibl_brdf::HalfDiffTable;
    let ns = if args.quick { 30_000u32 } else { 200_000 };
    let p20 = Phong::new(Rgb::splat(0.3), Rgb::splat(0.6), 20.0);
    let materials: Vec<(&str, Table)> = vec![
        (
            "half-diff lobe m=2000",
            Table::HalfDiff(HalfDiffTable::from_fn([90, 90, 180], shiny(2000.0))?),
        ),
        (
            "half-diff lobe m=100",
            Table::HalfDiff(HalfDiffTable::from_fn([90, 90, 180], shiny(100.0))?),
        ),
        (
            "half-diff lobe m=5",
            Table::HalfDiff(HalfDiffTable::from_fn([90, 90, 180], shiny(5.0))?),
        ),
        (
            "in-out Phong n=20 32x64x32x1",
            Table::InOut(InOutTable::from_fn([32, 64, 32, 1], |a, b| {
                p20.eval_formula(a, b)
            })?),
        ),
    ];
    let sun = Vec3::new(0.3, 0.2, 0.93).normalize();
    let smooth = |w: Vec3| 1.0 + 0.5 * w.x + 0.8 * w.z * w.z;
    let sunny = move |w: Vec3| smooth(w) + if w.dot(sun) > 0.9994 { 2000.0 } else { 0.0 };
    let envs: [(&str, &dyn Fn(Vec3) -> f32); 2] =
        [("smooth sky", &smooth), ("sky + 2° sun", &sunny)];
    let fractions = [0.02f32, 0.05, 0.1, 0.2, 0.4];
    println!();
    println!(
        "## brdf: cosine fraction c of the table sampler (variance relative to c = {}, geometric mean over θo = 0/30/60/80°)",
        ibl_brdf::table_sampling::COSINE_FRACTION
    );
    print!("{:<30} {:<14}", "material", "sky");
    for c in fractions {
        print!(" {:>8}", format!("c={c}"));
    }
    println!();
    for (name, table) in &materials {
        let base = Tabulated::new(table.clone());
        for (ename, env) in envs {
            let vars: Vec<Vec<f64>> = fractions
                .iter()
                .map(|&c| {
                    let t = base.clone().with_cosine_fraction(c);
                    [0.0f32, 30.0, 60.0, 80.0]
                        .iter()
                        .map(|th| {
                            let r = th.to_radians();
                            variance(&t, Vec3::new(r.sin(), 0.0, r.cos()), env, ns)
                        })
                        .collect()
                })
                .collect();
            let k = fractions
                .iter()
                .position(|&c| c == ibl_brdf::table_sampling::COSINE_FRACTION)
                .unwrap_or(0);
            print!("{name:<30} {ename:<14}");
            for v in &vars {
                let g = v
                    .iter()
                    .zip(&vars[k])
                    .map(|(a, b)| (a / b).ln())
                    .sum::<f64>()
                    / v.len() as f64;
                print!(" {:>8.3}", g.exp());
            }
            println!();
        }
    }
    Ok(())
}
