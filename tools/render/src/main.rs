//! `render`: the command-line front end of the ibl renderer — check the budgets, load the
//! scene, render in passes (stopping cleanly on a signal or a time limit, resuming from a
//! checkpoint), write the image atomically, print one summary line.

mod aov_args;
mod budget;
mod checkpoint;
mod crop;
mod default_scene;
mod display;
mod info;
mod interrupt;
mod merge;
mod progress;
mod shard;

use anyhow::{Context, Result, bail};
use clap::Parser;
use ibl_integrator::{
    Accumulators, Control, Estimator, LoadReport, RenderOptions, RenderStats, World, render_passes,
};
use ibl_scene::{Mode, Scene, Strategy};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Renders a scene (a .toml scene file, or a .gltf/.glb/.obj model with default settings).
///
/// `render merge PART… -o OUT` adds partials (`--samples A..B -o PART.ckpt`) into one image
/// (`render merge --help`).
#[derive(Parser, Debug, Clone)]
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
    /// Worker threads (default: all cores, at most 16 per core); the image does not depend on
    /// it.
    #[arg(long)]
    threads: Option<usize>,
    /// Stop after about this many seconds (finishing the pass in flight), write the image of
    /// the samples done and a checkpoint beside it (OUT.ckpt), and exit 0.
    #[arg(long, value_name = "SECONDS")]
    time_limit: Option<f64>,
    /// Continue the render saved in this checkpoint (same scene and options) to --spp.
    #[arg(long, value_name = "CKPT")]
    resume: Option<PathBuf>,
    /// The memory the render may use (e.g. 8G, 512M), instead of the lower of the machine's
    /// available memory and the address-space limit.
    #[arg(long, value_name = "SIZE", value_parser = budget::parse_size)]
    max_memory: Option<u64>,
    /// Occlusion rays ignore hits beyond this distance.
    #[arg(long)]
    max_distance: Option<f32>,
    /// Exposure in stops, applied to PNG output.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    exposure: f32,
    /// Tone curve for PNG output, after the exposure (default clamp: values above 1 clip).
    #[arg(long, value_parser = ["clamp", "aces", "agx"])]
    tonemap: Option<String>,
    /// RGBA PNG with straight alpha (the film's coverage); needs a hidden environment in
    /// direct mode, unless the scene has a plate, catchers or holdouts (automatic with
    /// catchers or holdouts).
    #[arg(long)]
    alpha: bool,
    /// Passes to add as EXR layers: albedo, normal, depth, position, shadow, diffuse, specular
    /// (comma-separated; see docs/passes.md).
    #[arg(long, value_name = "LIST")]
    aov: Option<String>,
    /// No progress bar and no summary line.
    #[arg(short, long)]
    quiet: bool,
    /// Crops, sample shards and frames.
    #[command(flatten)]
    shard: shard::ShardArgs,
}

/// Image formats, and `.ckpt` for a partial (the exact sums, for `render merge`).
const OUTPUT_EXTENSIONS: [&str; 5] = ["exr", "png", "hdr", "pfm", "ckpt"];

/// How a render ended.
enum Outcome {
    /// All the samples asked for.
    Complete,
    /// Stopped by a signal: exit with this status.
    Interrupted(u8),
}

/// The output asked for, else the scene's name with .png in the current directory.
fn output_of(args: &Args, scene_path: &Path) -> PathBuf {
    args.output.clone().unwrap_or_else(|| {
        let stem = scene_path
            .file_stem()
            .map_or("render".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from(format!("{stem}.png"))
    })
}

/// `--frames A..B`: each frame rendered as `--frame K` to its numbered output, in order; a
/// stop ends the sequence with the frame in flight.
fn run_frames(args: Args, started: Instant) -> Result<Outcome> {
    let Some(frames) = args.shard.frames.clone() else {
        return run(args, started);
    };
    let Some(scene_path) = args.scene.clone() else {
        bail!("--frames needs a scene file with [animation] (the default scene is a still)");
    };
    let pattern = output_of(&args, &scene_path);
    args.shard.check_frames(&scene_path)?;
    for k in frames {
        let mut one = args.clone();
        one.shard.frames = None;
        one.shard.frame = Some(k);
        one.output = Some(shard::frame_output(&pattern, k));
        if let Outcome::Interrupted(status) = run(one, started)? {
            return Ok(Outcome::Interrupted(status));
        }
    }
    Ok(Outcome::Complete)
}

fn run(args: Args, started: Instant) -> Result<Outcome> {
    // Without a scene, the built-in default, unpacked for as long as the render runs.
    let builtin;
    let scene_path = match &args.scene {
        Some(p) => p.clone(),
        None => {
            builtin = default_scene::Unpacked::new()?;
            builtin.scene_path()
        }
    };
    let mut output = output_of(&args, &scene_path);
    if let Some(k) = args.shard.frame {
        output = shard::frame_output_if_pattern(&output, k);
    }
    // Fail before the (possibly long) loading and render, never after them.
    check_flags(&args, &output)?;
    let display = display::from_flags(args.tonemap.as_deref(), args.alpha, &output)?;
    if let Some(list) = &args.aov {
        aov_args::check_output(aov_args::parse(list)?, &output, "--aov")?;
    }

    let (scene, frame) = args.shard.load(&scene_path)?;
    let mut scene = scene;
    let ckpt_path = checkpoint::path_for(&output);
    refuse_overwriting_inputs(&scene, &[&output, &ckpt_path])?;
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
    let mut opts = options(&args, &scene)?;
    if args.aov.is_none() {
        let source = format!("{}: render.aov =", scene_path.display());
        aov_args::check_output(opts.aovs, &output, &source)?;
    }
    opts.spp = args.shard.end_sample(opts.spp);
    let display = display::for_scene(display, &scene, opts.mode, &output)?;
    // The built-in default is unpacked into a temporary folder: name it as the user knows it.
    let what = match &args.scene {
        Some(p) => p.display().to_string(),
        None => "the built-in default scene (scenes/default.toml)".to_string(),
    };
    // The memory check twice: at once for what the resolution alone asks, then with the
    // environment map and BRDF tables loaded and the sampler built.
    check_memory(&what, &scene, &opts, args.max_memory)?;
    let (world, report) = World::from_scene(scene)?;
    print_warnings(&report, args.quiet);
    let est = Estimator::new(&world, &opts)
        .with_context(|| format!("{}: render failed", scene_path.display()))?;
    let scene = world.scene();
    check_memory(&what, scene, &opts, args.max_memory)?;
    let id = checkpoint::Identity::of(scene, &opts, frame)?;
    let acc = match &args.resume {
        Some(p) => args.shard.resumed(p, &id, opts.spp)?,
        None => args.shard.accumulators(scene)?.with_aovs(opts.aovs)?,
    };
    // Progress counts the samples of this render (B - A for a shard A..B).
    let target = opts.spp - acc.first_sample();

    let interrupt = interrupt::Interrupt::install(!args.quiet)?;
    let limit = args.time_limit.map(Duration::from_secs_f64);
    let out_of_time = || limit.is_some_and(|l| started.elapsed() >= l);
    let stop = || interrupt.requested() || out_of_time();
    let pixels = u64::from(acc.width()) * u64::from(acc.height());
    let reporter = progress::Reporter::new(args.quiet, pixels, acc.spp(), target);
    let report = |p| reporter.report(p);
    let control = Control {
        stop: &stop,
        progress: &report,
    };
    let (acc, stats) = render_passes(&est, &opts, acc, &control)
        .with_context(|| format!("{}: render failed", scene_path.display()))?;
    reporter.finish();

    let stopped = acc.samples().end < opts.spp;
    let is_partial = output.extension().is_some_and(|e| e == "ckpt");
    if is_partial {
        // A partial is its own checkpoint: a stopped shard resumes from it.
        checkpoint::write(&output, &id, &acc)?;
    } else {
        let look = Look {
            exposure: args.exposure,
            display,
            plate: world.plate(),
        };
        write_image(&output, &acc, &look)?;
    }
    let ckpt_path = if is_partial {
        output.clone()
    } else {
        ckpt_path
    };
    if stopped && !is_partial {
        checkpoint::write(&ckpt_path, &id, &acc)?;
    }
    if !stopped && !is_partial {
        // A resumed (or repeated) render leaves no stale OUT.ckpt once the image, written
        // atomically above, holds everything it held.
        let cleanup = checkpoint::remove_if_covered(&ckpt_path, &id, &acc)?;
        if let (checkpoint::Cleanup::Kept(why), false) = (&cleanup, args.quiet) {
            eprintln!(
                "render: note: kept {}, it holds work this image does not: {why}",
                ckpt_path.display()
            );
        }
    }
    if stopped && interrupt.requested() {
        eprintln!(
            "render: interrupted after {} spp; wrote {} and {} (continue with --resume {} {})",
            acc.spp(),
            output.display(),
            ckpt_path.display(),
            ckpt_path.display(),
            args.shard.continue_flags(opts.spp)
        );
        return Ok(Outcome::Interrupted(interrupt.exit_status()));
    }
    if !args.quiet {
        let note = if stopped {
            format!(
                " (time limit: {} of {} spp; checkpoint {})",
                acc.spp(),
                opts.spp,
                ckpt_path.display()
            )
        } else {
            String::new()
        };
        print_summary(&what, scene, &output, &acc, &stats, &note);
    }
    Ok(Outcome::Complete)
}

/// Everything about the command line that can be refused before loading anything: the output
/// format and folder, the thread count, the time limit, the checkpoint to resume.
fn check_flags(args: &Args, output: &Path) -> Result<()> {
    let ext = output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if !OUTPUT_EXTENSIONS.contains(&ext.as_str()) {
        bail!(
            "{}: unknown output format `.{ext}` (expected one of .exr, .png, .hdr, .pfm, or .ckpt for a partial)",
            output.display()
        );
    }
    if !args.exposure.is_finite() {
        bail!("--exposure must be finite");
    }
    if let Some(t) = args.threads {
        budget::check_threads(t)?;
    }
    if args.spp == Some(0) {
        bail!("--spp must be at least 1");
    }
    args.shard.check(output)?;
    if args.time_limit.is_some_and(|t| !(t > 0.0 && t < 1e9)) {
        bail!("--time-limit must be a positive number of seconds");
    }
    // The flags' values, by the options' own validation (the scene's are checked at load);
    // over direct mode, which every pass exists in, so that only `--mode ao/ro` with a lobe
    // pass fails here (the scene's own mode is checked once it is loaded).
    let mut direct = RenderOptions {
        mode: Mode::Direct,
        ..Default::default()
    };
    apply_flags(args, &mut direct)?;
    // The output's folder also holds the checkpoint, so one check covers both.
    budget::check_folder_writable(output)?;
    if let Some(r) = &args.resume {
        std::fs::File::open(r)
            .with_context(|| format!("--resume {}: cannot open the checkpoint", r.display()))?;
    }
    Ok(())
}

/// Refuses outputs (the image, its checkpoint) that are files the scene reads.
fn refuse_overwriting_inputs(scene: &Scene, outputs: &[&Path]) -> Result<()> {
    for output in outputs {
        let Ok(out) = output.canonicalize() else {
            continue;
        };
        for input in &scene.inputs {
            if input.canonicalize().is_ok_and(|i| i == out) {
                bail!(
                    "{}: refusing to overwrite an input of the scene",
                    output.display()
                );
            }
        }
    }
    Ok(())
}

/// The render options: the scene file's, overridden by the flags, checked by the options' own
/// validation (whose key is named as the flag that set it).
fn options(args: &Args, scene: &Scene) -> Result<RenderOptions> {
    let mut opts = scene.settings.clone();
    apply_flags(args, &mut opts)?;
    Ok(opts)
}

/// Sets the options the flags give, then validates them: a bad value is reported as its flag
/// (`--max-distance`), since the scene file's own values were checked when it was loaded.
/// On [`RenderOptions::default`] this checks the flags before anything is loaded.
fn apply_flags(args: &Args, opts: &mut RenderOptions) -> Result<()> {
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
    opts.spp = args.spp.unwrap_or(opts.spp);
    opts.seed = args.seed.unwrap_or(opts.seed);
    opts.max_distance = args.max_distance.unwrap_or(opts.max_distance);
    opts.threads = args.threads;
    if let Some(list) = &args.aov {
        opts.aovs = aov_args::parse(list)?;
    }
    opts.validate()
        .map_err(|e| anyhow::anyhow!("--{} {}", e.key.replace('_', "-"), e.message))
}

/// Refuses a render that would not fit in the memory the process can have.
fn check_memory(
    what: &str,
    scene: &Scene,
    opts: &RenderOptions,
    max_memory: Option<u64>,
) -> Result<()> {
    let threads = opts
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let estimate = budget::Estimate::new(
        scene.camera.width,
        scene.camera.height,
        threads,
        budget::resident_bytes(),
    )
    .with_passes(
        scene.camera.width,
        scene.camera.height,
        opts.aovs.channel_count(),
    );
    budget::check_memory(what, &estimate, budget::limit(max_memory).as_ref())
}

/// How the sums become the output image: the PNG's exposure and display, and the plate the film
/// is laid over (the passes, EXR layers, are the sums' own).
pub struct Look<'a> {
    /// Exposure in stops (PNG).
    pub exposure: f32,
    /// Tone curve and alpha (PNG).
    pub display: display::Display,
    /// The background plate of the whole frame.
    pub plate: Option<&'a ibl_image::Image>,
}

/// Writes the image of `acc` as `look` says, recording its spp (`ibl:spp`) where the format
/// can hold it.
fn write_image(output: &Path, acc: &Accumulators, look: &Look) -> Result<()> {
    let image = acc
        .to_film_over(look.plate)
        .with_context(|| format!("{}: background plate", output.display()))?
        .into_image()?;
    let mut write_opts = ibl_image::WriteOptions {
        exposure: look.exposure,
        tonemap: look.display.tonemap,
        png_alpha: look.display.alpha,
        ..Default::default()
    };
    let spp = i32::try_from(acc.spp()).unwrap_or(i32::MAX);
    write_opts
        .attributes
        .set("ibl:spp", ibl_image::AttrValue::Int(spp))?;
    if acc.aovs().is_empty() {
        ibl_image::write(output, &image, &write_opts)
    } else {
        ibl_image::write_layers(output, &image, &aov_args::layers(acc), &write_opts)
    }
}

fn print_summary(
    what: &str,
    scene: &Scene,
    output: &Path,
    acc: &Accumulators,
    stats: &RenderStats,
    note: &str,
) {
    let rss = peak_rss_mib().map_or(String::new(), |m| format!(", peak RSS {m:.0} MiB"));
    eprintln!(
        "{what}: {}x{} {} spp, {}, {:.2} s, {} rays, {:.2} Mrays/s, {} threads{rss} -> {}{note}",
        acc.width(),
        acc.height(),
        acc.spp(),
        scene.camera.describe(),
        stats.seconds,
        stats.rays(),
        stats.mrays_per_second(),
        stats.threads,
        output.display()
    );
}

/// The loaders' warnings (unsupported material features, dropped triangles, bad texels), on
/// stderr unless `--quiet`: the libraries collect them and never print.
fn print_warnings(report: &LoadReport, quiet: bool) {
    if !quiet {
        for w in &report.warnings {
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

fn main() -> ExitCode {
    let started = Instant::now();
    budget::return_freed_memory();
    let argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    // `render merge …` and `render info …` are subcommands; any other first argument is a
    // scene (a scene file named `merge` is `./merge`).
    type Subcommand = fn(&[std::ffi::OsString]) -> anyhow::Result<()>;
    let subcommands: [(&str, Subcommand); 2] = [("merge", merge::main), ("info", info::main)];
    if let Some((name, run)) = subcommands
        .into_iter()
        .find(|(name, _)| argv.get(1).is_some_and(|a| a == *name))
    {
        return match run(&argv[2..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("render {name}: error: {e:#}");
                ExitCode::FAILURE
            }
        };
    }
    match run_frames(Args::parse_from(argv), started) {
        Ok(Outcome::Complete) => ExitCode::SUCCESS,
        Ok(Outcome::Interrupted(status)) => ExitCode::from(status),
        Err(e) => {
            eprintln!("render: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
