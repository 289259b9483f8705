//! `cargo xtask converge SCENE`: the convergence report of the direct-illumination strategies.
//!
//! Renders a high-spp reference (two independent halves, so the reference's own noise can be
//! measured and reported), then each strategy at a ladder of 1, 2, 4, … spp, and writes into
//! the output directory:
//! - `table.md`: MSE against the reference, time and efficiency 1/(MSE·time) per strategy and
//!   spp, per-region (primary-hit material) MSE and efficiency, and efficiency ratios;
//! - `mse_vs_time.png`: log-log MSE against time, one line per strategy;
//! - `equal_time.png`: the strategies' images at (about) equal whole-process time, labelled,
//!   beside the reference.
//!
//! Ladder times are of the whole [`ibl_integrator::render`] call, which builds the estimator
//! (environment map loading and its sampling tables, measured BRDFs) before the render loop.
//! The equal-time renders run the `render` binary and time the whole process.

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use ibl_core::{Vec2, Vec4, color::linear_to_srgb8};
use ibl_integrator::{RenderOptions, RisCandidates, World, render};
use ibl_scene::{Material, Mode, Scene, Strategy};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Options of `cargo xtask converge`.
#[derive(Args, Clone, Debug)]
pub struct ConvergeArgs {
    /// Scene file to measure.
    pub scene: PathBuf,
    /// Output directory (default: target/converge/<scene stem>/).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Image width (default: half the scene's).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height (default: half the scene's).
    #[arg(long)]
    pub height: Option<u32>,
    /// Reference samples per pixel (rendered as two halves with different seeds).
    #[arg(long, default_value_t = 2048)]
    pub ref_spp: u32,
    /// Strategy of the reference (default: mis, robust on every lobe and cheap per sample).
    #[arg(long)]
    pub ref_strategy: Option<String>,
    /// Largest spp of the ladder 1, 2, 4, …
    #[arg(long, default_value_t = 64)]
    pub max_spp: u32,
    /// Strategies to compare, comma-separated: brdf, env, mis, product, and mis+comp /
    /// product+comp for the MIS-compensated environment sampler.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "brdf,env,mis,mis+comp,product,product+comp"
    )]
    pub strategies: Vec<String>,
    /// Product (RIS) candidates from the environment and from the BRDF sampler, as
    /// `render --ris` (default: the renderer's).
    #[arg(long, value_name = "ENV,BRDF")]
    pub ris: Option<String>,
    /// Seed of the ladder and equal-time renders (the reference uses others).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Equal-time budget in seconds (default: the time of the fastest strategy at --max-spp).
    #[arg(long)]
    pub budget: Option<f64>,
    /// Time the equal-time renders in-process instead of running the `render` binary.
    #[arg(long)]
    pub no_process: bool,
    /// Exposure in stops of the equal-time image (as `render --exposure`).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
}

/// One compared estimator: a strategy, optionally with the compensated environment sampler.
#[derive(Clone, Debug, PartialEq)]
struct Variant {
    name: String,
    strategy: Strategy,
    compensated: bool,
}

impl Variant {
    fn parse(s: &str) -> Result<Variant> {
        let s = s.trim();
        let (base, compensated) = match s.strip_suffix("+comp") {
            Some(b) => (b, true),
            None => (s, false),
        };
        let strategy: Strategy = base
            .parse()
            .with_context(|| format!("--strategies: `{s}`"))?;
        if compensated && !strategy.can_compensate() {
            bail!("--strategies: `{s}`: the compensated sampler needs mis or product");
        }
        Ok(Variant {
            name: s.to_string(),
            strategy,
            compensated,
        })
    }
}

/// The ladder 1, 2, 4, … up to `max` (with `max` itself last when it is not a power of two).
fn spp_ladder(max: u32) -> Vec<u32> {
    let mut v = Vec::new();
    let mut s = 1u32;
    while s <= max {
        v.push(s);
        match s.checked_mul(2) {
            Some(n) => s = n,
            None => break,
        }
    }
    if v.last() != Some(&max) && max > 0 {
        v.push(max);
    }
    v
}

/// Least-squares fit time = a + b·spp over a strategy's ladder, then the spp (≥ 1) whose
/// predicted time is closest to `budget`.
fn spp_for_budget(points: &[(u32, f64)], budget: f64) -> u32 {
    let n = points.len() as f64;
    if points.is_empty() {
        return 1;
    }
    let mx = points.iter().map(|p| p.0 as f64).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 as f64 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 as f64 - mx) * (p.1 - my)).sum();
    let (a, b) = if sxx > 0.0 && sxy > 0.0 {
        let b = sxy / sxx;
        (my - b * mx, b)
    } else {
        // One point (or no measurable growth): treat the time as proportional to spp.
        (0.0, my / mx.max(1.0))
    };
    let spp = ((budget - a) / b.max(1e-12)).round();
    spp.clamp(1.0, u32::MAX as f64) as u32
}

/// Per-pixel region labels: the material of the primary hit at the pixel centre, or
/// `background` (= number of materials) when the centre ray misses.
struct Labels {
    per_pixel: Vec<u32>,
    count: usize,
}

/// A set of labels whose pixels are pooled into one MSE.
#[derive(Clone, Debug)]
struct Region {
    name: String,
    members: Vec<bool>,
}

/// Squared error summed over RGB, pooled per label: (sum, pixels).
fn label_errors(img: &[Vec4], reference: &[Vec4], labels: &[u32], count: usize) -> Vec<(f64, u64)> {
    let mut acc = vec![(0.0f64, 0u64); count];
    for ((a, b), &l) in img.iter().zip(reference).zip(labels) {
        let d = (*a - *b).truncate();
        let e = d.x as f64 * d.x as f64 + d.y as f64 * d.y as f64 + d.z as f64 * d.z as f64;
        let slot = &mut acc[l as usize];
        slot.0 += e;
        slot.1 += 1;
    }
    acc
}

/// The MSE over RGB of each region's pixels (`None` for a region with no pixel).
fn region_mse(errors: &[(f64, u64)], regions: &[Region]) -> Vec<Option<f64>> {
    regions
        .iter()
        .map(|r| {
            let (mut s, mut n) = (0.0, 0u64);
            for (e, &m) in errors.iter().zip(&r.members) {
                if m {
                    s += e.0;
                    n += e.1;
                }
            }
            (n > 0).then(|| s / (3 * n) as f64)
        })
        .collect()
}

/// The report's regions: all pixels, the issue's target set (diffuse and Phong n ≤ 20), each
/// material that covers a pixel, and the background.
fn regions_for(scene: &Scene, labels: &Labels) -> Vec<Region> {
    let n = labels.count;
    let mut covered = vec![0u64; n];
    for &l in &labels.per_pixel {
        covered[l as usize] += 1;
    }
    let mut out = vec![Region {
        name: "all pixels".into(),
        members: vec![true; n],
    }];
    let target: Vec<bool> = (0..n)
        .map(|i| match scene.materials().get(i) {
            Some(Material::Diffuse { .. }) => true,
            Some(m) => m.phong_exponent().is_some_and(|e| e <= 20.0),
            None => false,
        })
        .collect();
    if target.iter().zip(&covered).any(|(&t, &c)| t && c > 0) {
        out.push(Region {
            name: "diffuse + phong n≤20".into(),
            members: target,
        });
    }
    for (i, &c) in covered.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let mut members = vec![false; n];
        members[i] = true;
        let name = match scene.materials().get(i) {
            Some(m) => material_name(i, m),
            None => "background".into(),
        };
        out.push(Region { name, members });
    }
    out
}

fn material_name(i: usize, m: &Material) -> String {
    match m {
        Material::Diffuse { .. } => format!("m{i} diffuse"),
        Material::Phong { exponent, .. } => format!("m{i} phong n={exponent}"),
        Material::Measured { file } => {
            format!(
                "m{i} measured {}",
                file.file_name().map_or("?".into(), |f| f.to_string_lossy())
            )
        }
    }
}

fn primary_labels(scene: &Scene) -> Labels {
    let cam = &scene.camera;
    let background = scene.materials().len() as u32;
    let mut per_pixel = Vec::with_capacity(cam.width as usize * cam.height as usize);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let ray = cam.ray(x, y, Vec2::splat(0.5));
            per_pixel.push(
                scene
                    .intersect(&ray)
                    .map_or(background, |sp| sp.material.min(background)),
            );
        }
    }
    Labels {
        per_pixel,
        count: scene.materials().len() + 1,
    }
}

/// One measured render.
struct Point {
    spp: u32,
    seconds: f64,
    mse: Vec<Option<f64>>,
}

/// An equal-time render.
struct EqualTime {
    spp: u32,
    seconds: f64,
    timed: &'static str,
    mse: Vec<Option<f64>>,
    pixels: Vec<Vec4>,
}

fn efficiency(mse: Option<f64>, seconds: f64) -> Option<f64> {
    mse.filter(|m| *m > 0.0).map(|m| 1.0 / (m * seconds))
}

/// Runs the report.
pub fn run(args: &ConvergeArgs) -> Result<()> {
    let variants: Vec<Variant> = args
        .strategies
        .iter()
        .map(|s| Variant::parse(s))
        .collect::<Result<_>>()?;
    if variants.is_empty() {
        bail!("--strategies: nothing to compare");
    }
    if args.max_spp == 0 || args.ref_spp < 2 {
        bail!("--max-spp must be at least 1 and --ref-spp at least 2");
    }
    if args.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let ris = match &args.ris {
        Some(r) => r.parse().with_context(|| format!("--ris {r}"))?,
        None => RisCandidates::default(),
    };

    let mut scene = Scene::load(&args.scene)?;
    let (w, h) = (
        args.width.unwrap_or((scene.camera.width / 2).max(1)),
        args.height.unwrap_or((scene.camera.height / 2).max(1)),
    );
    scene.camera = scene
        .camera
        .with_resolution(w, h)
        .with_context(|| format!("{}: --width/--height", args.scene.display()))?;
    // Resolved once: every render below reads the same loaded map and BRDF tables.
    let (world, report) = World::from_scene(scene)?;
    for w in &report.warnings {
        eprintln!("converge: warning: {w}");
    }
    let scene = world.scene();
    let stem = args
        .scene
        .file_stem()
        .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
    let out_dir = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from("target/converge").join(&stem));
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create {}", out_dir.display()))?;
    plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| anyhow!("the embedded DejaVu Sans font does not parse"))?;

    let mut base = scene.settings.clone();
    base.mode = Mode::Direct;
    base.ris = ris;
    base.threads = args.threads;
    base.compensated = false;
    let ref_strategy = match &args.ref_strategy {
        Some(s) => s.parse::<Strategy>()?,
        None => Strategy::Mis,
    };

    // Reference: two halves with seeds no ladder render uses.
    let half = args.ref_spp / 2;
    let mut halves = Vec::new();
    let t_ref = Instant::now();
    for k in 0..2u64 {
        let opts = RenderOptions {
            spp: half,
            seed: 0x5EED_0000_0000 + 2 * args.seed + k,
            strategy: ref_strategy,
            ..base.clone()
        };
        eprintln!(
            "converge: reference half {}/2: {ref_strategy:?} {half} spp at {w}x{h}",
            k + 1
        );
        let (film, _) = render(&world, &opts).context("reference render failed")?;
        halves.push(film.pixels);
    }
    let ref_seconds = t_ref.elapsed().as_secs_f64();
    let reference: Vec<Vec4> = halves[0]
        .iter()
        .zip(&halves[1])
        .map(|(a, b)| 0.5 * (*a + *b))
        .collect();

    let labels = primary_labels(scene);
    let regions = regions_for(scene, &labels);
    let errors_of = |img: &[Vec4]| {
        region_mse(
            &label_errors(img, &reference, &labels.per_pixel, labels.count),
            &regions,
        )
    };
    // Var(mean of halves) = Var(A − B)/4: the reference's own contribution to every MSE.
    let ref_noise: Vec<Option<f64>> = region_mse(
        &label_errors(&halves[0], &halves[1], &labels.per_pixel, labels.count),
        &regions,
    )
    .into_iter()
    .map(|d| d.map(|d| d / 4.0))
    .collect();

    // Ladder.
    let ladder = spp_ladder(args.max_spp);
    let mut points: Vec<Vec<Point>> = Vec::new();
    for v in &variants {
        let mut row = Vec::new();
        for &spp in &ladder {
            let opts = RenderOptions {
                spp,
                seed: args.seed,
                strategy: v.strategy,
                compensated: v.compensated,
                ..base.clone()
            };
            let t = Instant::now();
            let (film, _) =
                render(&world, &opts).with_context(|| format!("{} at {spp} spp failed", v.name))?;
            let seconds = t.elapsed().as_secs_f64();
            let mse = errors_of(&film.pixels);
            eprintln!(
                "converge: {:>12} {spp:>5} spp {seconds:8.3} s  MSE {:.4e}",
                v.name,
                mse[0].unwrap_or(f64::NAN)
            );
            row.push(Point { spp, seconds, mse });
        }
        points.push(row);
    }

    // Equal time.
    let budget = args.budget.unwrap_or_else(|| {
        points
            .iter()
            .filter_map(|r| r.last().map(|p| p.seconds))
            .fold(f64::INFINITY, f64::min)
    });
    let render_bin = if args.no_process {
        None
    } else {
        Some(crate::render_bin::render_binary()?)
    };
    let mut equal = Vec::new();
    for (v, row) in variants.iter().zip(&points) {
        let fit: Vec<(u32, f64)> = row.iter().map(|p| (p.spp, p.seconds)).collect();
        let spp = spp_for_budget(&fit, budget);
        let by_process = render_bin.as_ref();
        let (seconds, pixels, timed) = match by_process {
            Some(bin) => {
                let (s, p) = render_process(
                    bin,
                    &args.scene,
                    &out_dir,
                    w,
                    h,
                    spp,
                    args.seed,
                    v,
                    base.ris,
                    args.threads,
                )?;
                (s, p, "process")
            }
            None => {
                let opts = RenderOptions {
                    spp,
                    seed: args.seed,
                    strategy: v.strategy,
                    compensated: v.compensated,
                    ..base.clone()
                };
                let t = Instant::now();
                let (film, _) = render(&world, &opts)?;
                (t.elapsed().as_secs_f64(), film.pixels, "render()")
            }
        };
        let mse = errors_of(&pixels);
        eprintln!(
            "converge: equal time {:>12} {spp:>5} spp {seconds:8.3} s ({timed})",
            v.name
        );
        equal.push(EqualTime {
            spp,
            seconds,
            timed,
            mse,
            pixels,
        });
    }

    let ctx = ReportContext {
        scene: &args.scene,
        width: w,
        height: h,
        ref_strategy,
        ref_spp: 2 * half,
        ref_seconds,
        ris,
        threads: rayon::current_num_threads(),
        budget,
    };
    let table = report_markdown(
        &ctx, &variants, &regions, &labels, &ref_noise, &points, &equal,
    );
    ibl_atomic::write_bytes_atomically(&out_dir.join("table.md"), table.as_bytes())?;
    println!("{table}");

    let mut panels = vec![("all pixels".to_string(), series(&variants, &points, 0))];
    if regions.len() > 1 && regions[1].name.starts_with("diffuse") {
        panels.push((
            format!("{} (region MSE)", regions[1].name),
            series(&variants, &points, 1),
        ));
    }
    plot_mse_vs_time(&out_dir.join("mse_vs_time.png"), &stem, &panels)?;

    let mut tiles: Vec<(String, &[Vec4])> = variants
        .iter()
        .zip(&equal)
        .map(|(v, e)| {
            let label = format!(
                "{}: {} spp, {:.2} s ({})\nMSE {:.2e} (all pixels)",
                v.name,
                e.spp,
                e.seconds,
                e.timed,
                e.mse[0].unwrap_or(f64::NAN)
            );
            (label, &e.pixels[..])
        })
        .collect();
    tiles.push((
        format!("reference: {:?}, {} spp", ref_strategy, 2 * half).to_lowercase(),
        &reference[..],
    ));
    strip_png(&out_dir.join("equal_time.png"), w, h, args.exposure, &tiles)?;
    eprintln!(
        "converge: wrote table.md, mse_vs_time.png, equal_time.png in {}",
        out_dir.display()
    );
    Ok(())
}

fn series(
    variants: &[Variant],
    points: &[Vec<Point>],
    region: usize,
) -> Vec<(String, Vec<(f64, f64)>)> {
    variants
        .iter()
        .zip(points)
        .map(|(v, row)| {
            let pts = row
                .iter()
                .filter_map(|p| p.mse[region].filter(|m| *m > 0.0).map(|m| (p.seconds, m)))
                .collect();
            (v.name.clone(), pts)
        })
        .collect()
}

/// Runs the `render` binary to a temporary EXR and returns (whole-process seconds, pixels).
#[allow(clippy::too_many_arguments)]
fn render_process(
    bin: &Path,
    scene: &Path,
    out_dir: &Path,
    w: u32,
    h: u32,
    spp: u32,
    seed: u64,
    v: &Variant,
    ris: RisCandidates,
    threads: Option<usize>,
) -> Result<(f64, Vec<Vec4>)> {
    let tmp = tempfile::Builder::new()
        .prefix(".equal-time.")
        .tempdir_in(out_dir)
        .with_context(|| {
            format!(
                "cannot create a temporary directory in {}",
                out_dir.display()
            )
        })?;
    let exr = tmp.path().join("image.exr");
    let mut cmd = Command::new(bin);
    cmd.arg(scene)
        .arg("-o")
        .arg(&exr)
        .arg("-q")
        .args(["--mode", "direct", "--strategy"])
        .arg(format!("{:?}", v.strategy).to_lowercase());
    cmd.args([
        "--spp",
        &spp.to_string(),
        "--width",
        &w.to_string(),
        "--height",
        &h.to_string(),
        "--seed",
        &seed.to_string(),
    ]);
    if let Some(t) = threads {
        cmd.args(["--threads", &t.to_string()]);
    }
    // Explicit either way: the scene file's default is compensated.
    cmd.arg(format!("--compensated={}", v.compensated));
    if v.strategy == Strategy::Product {
        cmd.args(["--ris", &format!("{},{}", ris.env, ris.brdf)]);
    }
    let t = Instant::now();
    let status = cmd
        .status()
        .with_context(|| format!("cannot run {}", bin.display()))?;
    let seconds = t.elapsed().as_secs_f64();
    if !status.success() {
        bail!(
            "{} failed on {} ({})",
            bin.display(),
            scene.display(),
            v.name
        );
    }
    let img = ibl_image::read(&exr)?.image;
    if img.width != w as usize || img.height != h as usize {
        bail!(
            "{}: expected {w}x{h}, got {}x{}",
            exr.display(),
            img.width,
            img.height
        );
    }
    Ok((seconds, img.pixels))
}

struct ReportContext<'a> {
    scene: &'a Path,
    width: u32,
    height: u32,
    ref_strategy: Strategy,
    ref_spp: u32,
    ref_seconds: f64,
    ris: RisCandidates,
    threads: usize,
    budget: f64,
}

fn fmt_opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or("–".into(), f)
}

fn sci(v: f64) -> String {
    format!("{v:.3e}")
}

/// Efficiency ratio columns: every strategy against brdf, product against mis, and every
/// combined strategy against the best single technique (brdf or env) of that region.
fn ratio_columns(variants: &[Variant]) -> Vec<(String, usize, Option<usize>)> {
    let find = |n: &str| variants.iter().position(|v| v.name == n);
    let mut cols = Vec::new();
    if let Some(b) = find("brdf") {
        for (i, v) in variants.iter().enumerate() {
            if i != b {
                cols.push((format!("{}/brdf", v.name), i, Some(b)));
            }
        }
    }
    if let (Some(p), Some(m)) = (find("product"), find("mis")) {
        cols.push(("product/mis".into(), p, Some(m)));
    }
    if find("brdf").is_some() && find("env").is_some() {
        for (i, v) in variants.iter().enumerate() {
            if v.name != "brdf" && v.name != "env" {
                cols.push((format!("{}/best(brdf,env)", v.name), i, None));
            }
        }
    }
    cols
}

/// A markdown table of efficiency ratios per region; `eff[v][r]` is variant v's efficiency in
/// region r.
fn ratio_table(
    out: &mut String,
    variants: &[Variant],
    regions: &[Region],
    eff: &[Vec<Option<f64>>],
) {
    let cols = ratio_columns(variants);
    if cols.is_empty() {
        return;
    }
    let find = |n: &str| variants.iter().position(|v| v.name == n);
    let _ = writeln!(
        out,
        "| region | {} |",
        cols.iter()
            .map(|c| c.0.as_str())
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(out, "|---|{}", "---:|".repeat(cols.len()));
    for (r, region) in regions.iter().enumerate() {
        let cells: Vec<String> = cols
            .iter()
            .map(|&(_, a, b)| {
                let denom = match b {
                    Some(b) => eff[b][r],
                    None => match (
                        find("brdf").and_then(|i| eff[i][r]),
                        find("env").and_then(|i| eff[i][r]),
                    ) {
                        (Some(x), Some(y)) => Some(x.max(y)),
                        (x, y) => x.or(y),
                    },
                };
                match (eff[a][r], denom) {
                    (Some(x), Some(y)) if y > 0.0 => format!("{:.2}×", x / y),
                    _ => "–".into(),
                }
            })
            .collect();
        let _ = writeln!(out, "| {} | {} |", region.name, cells.join(" | "));
    }
}

fn report_markdown(
    ctx: &ReportContext,
    variants: &[Variant],
    regions: &[Region],
    labels: &Labels,
    ref_noise: &[Option<f64>],
    points: &[Vec<Point>],
    equal: &[EqualTime],
) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "# Convergence report: `{}`\n", ctx.scene.display());
    let _ = writeln!(
        o,
        "{}×{} pixels, {} threads. Reference: `{}` at {} spp (two halves with their own seeds, {:.1} s). \
         RIS candidates: {} env + {} brdf. Ladder times are whole `render()` calls on a world resolved \
         once before them (environment map and BRDF tables loaded untimed; the environment's sampler, \
         built once per density and kept by the world, is in the first call that uses it), one run \
         each on a shared machine. \
         Efficiency = 1/(MSE·time); MSE is over RGB against the reference.\n",
        ctx.width,
        ctx.height,
        ctx.threads,
        format!("{:?}", ctx.ref_strategy).to_lowercase(),
        ctx.ref_spp,
        ctx.ref_seconds,
        ctx.ris.env,
        ctx.ris.brdf
    );
    let _ = writeln!(
        o,
        "## Regions (material of the primary hit at the pixel centre)\n"
    );
    let _ = writeln!(o, "| region | pixels | reference noise (its own MSE) |");
    let _ = writeln!(o, "|---|---:|---:|");
    for (r, region) in regions.iter().enumerate() {
        let px = labels
            .per_pixel
            .iter()
            .filter(|&&l| region.members[l as usize])
            .count();
        let _ = writeln!(
            o,
            "| {} | {px} | {} |",
            region.name,
            fmt_opt(ref_noise[r], sci)
        );
    }

    let _ = writeln!(o, "\n## Ladder (all pixels)\n");
    let _ = writeln!(o, "| strategy | spp | time (s) | MSE | efficiency |");
    let _ = writeln!(o, "|---|---:|---:|---:|---:|");
    for (v, row) in variants.iter().zip(points) {
        for p in row {
            let _ = writeln!(
                o,
                "| {} | {} | {:.3} | {} | {} |",
                v.name,
                p.spp,
                p.seconds,
                fmt_opt(p.mse[0], sci),
                fmt_opt(efficiency(p.mse[0], p.seconds), |e| format!("{e:.4}"))
            );
        }
    }

    let max_spp = points.first().and_then(|r| r.last()).map_or(0, |p| p.spp);
    let _ = writeln!(o, "\n## Per region at {max_spp} spp: MSE (efficiency)\n");
    let _ = writeln!(
        o,
        "| region | {} |",
        variants
            .iter()
            .map(|v| v.name.as_str())
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(o, "|---|{}", "---:|".repeat(variants.len()));
    let mut eff_ladder = Vec::new();
    for row in points {
        let last = row.last().expect("the ladder is never empty");
        eff_ladder.push(
            last.mse
                .iter()
                .map(|&m| efficiency(m, last.seconds))
                .collect::<Vec<_>>(),
        );
    }
    for (r, region) in regions.iter().enumerate() {
        let cells: Vec<String> = points
            .iter()
            .zip(&eff_ladder)
            .map(|(row, eff)| {
                let last = row.last().expect("the ladder is never empty");
                format!(
                    "{} ({})",
                    fmt_opt(last.mse[r], sci),
                    fmt_opt(eff[r], |e| format!("{e:.3}"))
                )
            })
            .collect();
        let _ = writeln!(o, "| {} | {} |", region.name, cells.join(" | "));
    }
    let _ = writeln!(
        o,
        "\n## Efficiency ratios at {max_spp} spp (in-process `render()` times)\n"
    );
    ratio_table(&mut o, variants, regions, &eff_ladder);

    let _ = writeln!(o, "\n## Equal time (budget {:.2} s)\n", ctx.budget);
    let _ = writeln!(
        o,
        "Each strategy at the spp whose predicted time (a linear fit of its ladder) is closest to \
         the budget; `process` = the whole `render` process (scene and map loading, render, EXR \
         write), timed once.\n"
    );
    let _ = writeln!(
        o,
        "| region | {} |",
        variants
            .iter()
            .map(|v| v.name.as_str())
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(o, "|---|{}", "---:|".repeat(variants.len()));
    let cells: Vec<String> = equal
        .iter()
        .map(|e| format!("{} spp, {:.2} s ({})", e.spp, e.seconds, e.timed))
        .collect();
    let _ = writeln!(o, "| run | {} |", cells.join(" | "));
    for (r, region) in regions.iter().enumerate() {
        let cells: Vec<String> = equal.iter().map(|e| fmt_opt(e.mse[r], sci)).collect();
        let _ = writeln!(o, "| MSE {} | {} |", region.name, cells.join(" | "));
    }
    let eff_equal: Vec<Vec<Option<f64>>> = equal
        .iter()
        .map(|e| e.mse.iter().map(|&m| efficiency(m, e.seconds)).collect())
        .collect();
    let _ = writeln!(
        o,
        "\n### Efficiency ratios at equal time (whole-process times)\n"
    );
    ratio_table(&mut o, variants, regions, &eff_equal);
    o
}

fn write_png_rgb8(path: &Path, w: u32, h: u32, rgb: &[u8]) -> Result<()> {
    let mut bytes = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut bytes),
        rgb,
        w,
        h,
        image::ExtendedColorType::Rgb8,
    )
    .with_context(|| format!("cannot encode {}", path.display()))?;
    ibl_atomic::write_bytes_atomically(path, &bytes)
}

const COLORS: [RGBColor; 6] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Log-log MSE against time, one panel per entry of `panels`, one line per strategy.
type Panel = (String, Vec<(String, Vec<(f64, f64)>)>);

fn plot_mse_vs_time(path: &Path, title: &str, panels: &[Panel]) -> Result<()> {
    let (pw, ph) = (640u32, 480u32);
    let (w, h) = (pw * panels.len().max(1) as u32, ph + 40);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let root = root
            .titled(
                &format!("{title}: MSE against render time"),
                ("sans-serif", 22),
            )
            .map_err(plot_err)?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        for (area, (name, lines)) in areas.iter().zip(panels) {
            let all: Vec<(f64, f64)> = lines.iter().flat_map(|l| l.1.iter().copied()).collect();
            if all.is_empty() {
                continue;
            }
            let (x0, x1) = all
                .iter()
                .fold((f64::INFINITY, 0.0f64), |a, p| (a.0.min(p.0), a.1.max(p.0)));
            let (y0, y1) = all
                .iter()
                .fold((f64::INFINITY, 0.0f64), |a, p| (a.0.min(p.1), a.1.max(p.1)));
            let mut chart = ChartBuilder::on(area)
                .caption(name, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(48)
                .y_label_area_size(72)
                .build_cartesian_2d(
                    (x0 / 1.3..x1 * 1.3).log_scale(),
                    (y0 / 1.5..y1 * 1.5).log_scale(),
                )
                .map_err(plot_err)?;
            chart
                .configure_mesh()
                .x_desc("time (s)")
                .y_desc("MSE")
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 15))
                .light_line_style(RGBColor(235, 235, 235))
                .x_label_formatter(&|v| nice_log_label(*v, false))
                .y_label_formatter(&|v| nice_log_label(*v, true))
                .draw()
                .map_err(plot_err)?;
            for (i, (label, pts)) in lines.iter().enumerate() {
                let c = COLORS[i % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                    .map_err(plot_err)?
                    .label(label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
                    .map_err(plot_err)?;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    write_png_rgb8(path, w, h, &buf)
}

/// Log-axis tick text: only ticks at 1, 2 and 5 × 10^k (powers of ten alone when `decades`),
/// so labels never overlap; the other ticks keep their grid line.
fn nice_log_label(v: f64, decades: bool) -> String {
    if v <= 0.0 || !v.is_finite() {
        return String::new();
    }
    let k = v.log10().floor();
    let m = v / 10f64.powf(k);
    let near = |t: f64| (m - t).abs() < 0.02 * t;
    let (show, exact) = if near(1.0) {
        (true, 10f64.powf(k))
    } else if near(10.0) {
        (true, 10f64.powf(k + 1.0))
    } else if !decades && (near(2.0) || near(5.0)) {
        (true, if near(2.0) { 2.0 } else { 5.0 } * 10f64.powf(k))
    } else {
        (false, v)
    };
    if !show {
        String::new()
    } else if decades {
        format!("{exact:.0e}")
    } else if exact >= 1.0 {
        format!("{exact:.0}")
    } else {
        let digits = (-exact.log10().floor()) as usize;
        format!("{exact:.digits$}")
    }
}

fn plot_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plot failed: {e:?}")
}

/// A grid of labelled tiles (sRGB after `exposure` stops, as `render`'s PNG output).
fn strip_png(
    path: &Path,
    w: u32,
    h: u32,
    exposure: f32,
    tiles: &[(String, &[Vec4])],
) -> Result<()> {
    let cols = (tiles.len() as u32).clamp(1, 3);
    let rows = (tiles.len() as u32).div_ceil(cols);
    let (band, gap) = (38u32, 4u32);
    let (cw, ch) = (w + gap, h + band + gap);
    let (tw, th) = (cols * cw + gap, rows * ch + gap);
    let mut buf = vec![255u8; (tw * th * 3) as usize];
    let gain = exposure.exp2();
    for (k, (_, px)) in tiles.iter().enumerate() {
        let (ox, oy) = (
            gap + (k as u32 % cols) * cw,
            gap + (k as u32 / cols) * ch + band,
        );
        for y in 0..h {
            for x in 0..w {
                let p = px[(y * w + x) as usize];
                let o = (((oy + y) * tw + ox + x) * 3) as usize;
                buf[o] = linear_to_srgb8(p.x * gain);
                buf[o + 1] = linear_to_srgb8(p.y * gain);
                buf[o + 2] = linear_to_srgb8(p.z * gain);
            }
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut buf, (tw, th)).into_drawing_area();
        let size = if w < 300 { 11 } else { 15 };
        for (k, (label, _)) in tiles.iter().enumerate() {
            let (ox, oy) = (gap + (k as u32 % cols) * cw, gap + (k as u32 / cols) * ch);
            for (line, text) in label.lines().enumerate() {
                let at = (ox as i32 + 2, oy as i32 + 2 + line as i32 * (size + 3));
                root.draw(&Text::new(
                    text.to_string(),
                    at,
                    ("sans-serif", size).into_font().color(&BLACK),
                ))
                .map_err(plot_err)?;
            }
        }
        root.present().map_err(plot_err)?;
    }
    write_png_rgb8(path, tw, th, &buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ladder_doubles_up_to_the_maximum() {
        assert_eq!(spp_ladder(1), vec![1]);
        assert_eq!(spp_ladder(16), vec![1, 2, 4, 8, 16]);
        assert_eq!(spp_ladder(24), vec![1, 2, 4, 8, 16, 24]);
        assert!(spp_ladder(0).is_empty());
    }

    #[test]
    fn budget_spp_inverts_a_linear_time_model() {
        // time = 0.2 s setup + 0.01 s per spp.
        let pts: Vec<(u32, f64)> = spp_ladder(64)
            .iter()
            .map(|&s| (s, 0.2 + 0.01 * s as f64))
            .collect();
        assert_eq!(spp_for_budget(&pts, 0.2 + 0.01 * 37.0), 37);
        assert_eq!(
            spp_for_budget(&pts, 0.01),
            1,
            "a budget below the setup cost still renders 1 spp"
        );
        // A single point: time taken as proportional to spp.
        assert_eq!(spp_for_budget(&[(8, 0.8)], 0.4), 4);
    }

    #[test]
    fn region_mse_pools_squared_errors_over_rgb() {
        let reference = vec![Vec4::ZERO; 4];
        let img = vec![
            Vec4::new(1.0, 0.0, 0.0, 1.0), // label 0: error 1
            Vec4::new(1.0, 1.0, 1.0, 0.0), // label 0: error 3 (alpha ignored)
            Vec4::new(0.0, 2.0, 0.0, 1.0), // label 1: error 4
            Vec4::ZERO,                    // label 1: error 0
        ];
        let labels = [0, 0, 1, 1];
        let errs = label_errors(&img, &reference, &labels, 3);
        assert_eq!(errs, vec![(4.0, 2), (4.0, 2), (0.0, 0)]);
        let regions = vec![
            Region {
                name: "all".into(),
                members: vec![true; 3],
            },
            Region {
                name: "0".into(),
                members: vec![true, false, false],
            },
            Region {
                name: "2".into(),
                members: vec![false, false, true],
            },
        ];
        let mse = region_mse(&errs, &regions);
        assert_eq!(mse, vec![Some(8.0 / 12.0), Some(4.0 / 6.0), None]);
    }

    #[test]
    fn log_labels_only_at_one_two_five() {
        assert_eq!(nice_log_label(0.02, false), "0.02");
        assert_eq!(nice_log_label(5.0, false), "5");
        assert_eq!(nice_log_label(30.0, false), "");
        assert_eq!(nice_log_label(1e-3, true), "1e-3");
        assert_eq!(nice_log_label(2e-3, true), "");
    }

    #[test]
    fn variants_parse_and_reject_biased_combinations() {
        let v = Variant::parse("mis+comp").unwrap();
        assert_eq!((v.strategy, v.compensated), (Strategy::Mis, true));
        assert!(Variant::parse("brdf+comp").is_err());
        assert!(Variant::parse("pathtrace").is_err());
    }

    #[test]
    fn ratio_columns_compare_against_brdf_and_the_best_single_technique() {
        let vs: Vec<Variant> = ["brdf", "env", "mis", "product"]
            .iter()
            .map(|s| Variant::parse(s).unwrap())
            .collect();
        let names: Vec<String> = ratio_columns(&vs).into_iter().map(|c| c.0).collect();
        assert_eq!(
            names,
            [
                "env/brdf",
                "mis/brdf",
                "product/brdf",
                "product/mis",
                "mis/best(brdf,env)",
                "product/best(brdf,env)"
            ]
        );
        let regions = vec![Region {
            name: "r".into(),
            members: vec![true],
        }];
        let eff = vec![
            vec![Some(1.0)],
            vec![Some(4.0)],
            vec![Some(2.0)],
            vec![Some(8.0)],
        ];
        let mut out = String::new();
        ratio_table(&mut out, &vs, &regions, &eff);
        assert!(
            out.contains("| r | 4.00× | 2.00× | 8.00× | 4.00× | 0.50× | 2.00× |"),
            "{out}"
        );
    }
}
