//! `render`: the command-line front end of the ibl renderer — parse flags, load the scene,
//! render, write the image atomically, print one summary line.

use anyhow::{Context, Result, bail};
use clap::Parser;
use ibl_integrator::{RenderOptions, render};
use ibl_scene::{Mode, Scene, Strategy};
use std::path::{Path, PathBuf};

/// Renders a scene (a .toml scene file, or a .gltf/.glb/.obj model with default settings).
#[derive(Parser, Debug)]
#[command(name = "render", version, about)]
struct Args {
    /// Scene to render; without one, the shipped default scene.
    scene: Option<PathBuf>,
    /// Output image (.exr linear float RGBA, .png 8-bit sRGB, .hdr Radiance, .pfm); default:
    /// the scene's name with .png, in the current directory.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// What to compute (overrides the scene file).
    #[arg(long, value_parser = ["ao", "ro", "direct"])]
    mode: Option<String>,
    /// Direct-illumination strategy (overrides the scene file).
    #[arg(long, value_parser = ["brdf", "env", "mis", "product"])]
    strategy: Option<String>,
    /// Candidates per product sample, from the environment and from the BRDF: ENV,BRDF.
    #[arg(long, value_name = "ENV,BRDF")]
    ris: Option<String>,
    /// MIS-compensated environment sampling in mis and product (overrides the scene file,
    /// whose default is true); `--compensated` alone means true.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, require_equals = true, default_missing_value = "true")]
    compensated: Option<bool>,
    /// Camera samples per pixel.
    #[arg(long)]
    spp: Option<u32>,
    /// Image width in pixels.
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels.
    #[arg(long)]
    height: Option<u32>,
    /// Seed of the sample streams.
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (default: all cores); the image does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Occlusion rays ignore hits beyond this distance.
    #[arg(long)]
    max_distance: Option<f32>,
    /// Exposure in stops, applied to PNG output.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    exposure: f32,
    /// No progress bar and no summary line.
    #[arg(short, long)]
    quiet: bool,
}

/// The shipped default scene: `scenes/default.toml` under the current directory (a checkout)
/// or under the workspace this binary was built from.
fn default_scene() -> PathBuf {
    let local = PathBuf::from("scenes/default.toml");
    if local.is_file() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/default.toml")
}

const OUTPUT_EXTENSIONS: [&str; 4] = ["exr", "png", "hdr", "pfm"];

fn run(args: Args) -> Result<()> {
    let scene_path = args.scene.clone().unwrap_or_else(default_scene);
    let output = args.output.clone().unwrap_or_else(|| {
        let stem = scene_path
            .file_stem()
            .map_or("render".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from(format!("{stem}.png"))
    });
    // Fail before the (possibly long) render, never after it.
    let ext = output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if !OUTPUT_EXTENSIONS.contains(&ext.as_str()) {
        bail!(
            "{}: unknown output format `.{ext}` (expected one of .exr, .png, .hdr, .pfm)",
            output.display()
        );
    }
    if !args.exposure.is_finite() {
        bail!("--exposure must be finite");
    }

    let mut scene = Scene::load(&scene_path)?;
    print_warnings(&scene, args.quiet);
    if let Ok(out) = output.canonicalize() {
        for input in &scene.inputs {
            if input.canonicalize().is_ok_and(|i| i == out) {
                bail!(
                    "{}: refusing to overwrite an input of the scene",
                    output.display()
                );
            }
        }
    }
    if args.width.is_some() || args.height.is_some() {
        let (w, h) = (
            args.width.unwrap_or(scene.camera.width),
            args.height.unwrap_or(scene.camera.height),
        );
        scene.camera = scene
            .camera
            .with_resolution(w, h)
            .with_context(|| format!("{}: --width/--height", scene_path.display()))?;
    }
    let mut opts = RenderOptions::from_scene(&scene);
    if let Some(m) = &args.mode {
        opts.mode = m.parse::<Mode>()?;
    }
    if let Some(s) = &args.strategy {
        opts.strategy = s.parse::<Strategy>()?;
    }
    if let Some(r) = &args.ris {
        opts.ris = r.parse().with_context(|| format!("--ris {r}"))?;
    }
    if let Some(c) = args.compensated {
        if c && !opts.strategy.can_compensate() {
            bail!(
                "--compensated: the compensated environment sampler is biased on its own; use it with strategy mis or product"
            );
        }
        opts.compensated = c;
    }
    if let Some(spp) = args.spp {
        if spp == 0 {
            bail!("--spp must be at least 1");
        }
        opts.spp = spp;
    }
    if let Some(seed) = args.seed {
        opts.seed = seed;
    }
    if let Some(d) = args.max_distance {
        if d.is_nan() || d <= 0.0 {
            bail!("--max-distance must be positive");
        }
        opts.max_distance = d;
    }
    if args.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    opts.threads = args.threads;
    opts.progress = !args.quiet;

    let (film, stats) = render(&scene, &opts)
        .with_context(|| format!("{}: render failed", scene_path.display()))?;
    let image = film.to_image()?;
    let write_opts = ibl_image::WriteOptions {
        exposure: args.exposure,
        ..Default::default()
    };
    ibl_image::write(&output, &image, &write_opts)?;
    if !args.quiet {
        let rss = peak_rss_mib().map_or(String::new(), |m| format!(", peak RSS {m:.0} MiB"));
        eprintln!(
            "{}: {}x{} {} spp, {:.2} s, {} rays, {:.2} Mrays/s, {} threads{rss} -> {}",
            scene_path.display(),
            film.width,
            film.height,
            opts.spp,
            stats.seconds,
            stats.rays(),
            stats.mrays_per_second(),
            stats.threads,
            output.display()
        );
    }
    Ok(())
}

/// The loaders' warnings (unsupported material features, dropped triangles), on stderr
/// unless `--quiet`: the scene library collects them and never prints.
fn print_warnings(scene: &Scene, quiet: bool) {
    if !quiet {
        for w in &scene.warnings {
            eprintln!("render: warning: {w}");
        }
    }
}

/// The process's peak resident set size (Linux `VmHWM`), for the summary line.
fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn main() -> std::process::ExitCode {
    match run(Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("render: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
