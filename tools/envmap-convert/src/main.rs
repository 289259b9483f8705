//! `envmap-convert IN OUT [--from KIND] [--to KIND] [--size N] [--supersample K]
//! [--rotate X,Y,Z] [--rotate-y DEG] [--scale S] [--mirror] [--exposure E] [--crop CX,CY,R]
//! [--detect] [--ball-fov DEG] [--ball-reflectance R[,G,B]] [--threads T]` and
//! `envmap-convert info FILE [--from KIND] [ball options]`, `extract-lights` and
//! `merge-views A B -o OUT --angle DEG [--mask FILE] …`: a thin front end over
//! `ibl_envmap::convert`, `ball`, `stats`, `lights` and `two_view`. Conventions:
//! `docs/envmap.md`; the photographer's workflow: `docs/capture.md`.

use anyhow::{Context, Result, bail};
use clap::Parser;
use glam::Vec3;
use ibl_envmap::ball::BallOptions;
use ibl_envmap::convert::{ConvertOptions, Progress, convert_with_progress};
use ibl_envmap::two_view::{TwoViewOptions, View, merge_views};
use ibl_envmap::{EnvMap, Mapping, Transform, faces, kind_attributes};
use ibl_image::WriteOptions;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod merge;

/// Convert an environment map between parameterizations.
#[derive(Parser, Debug)]
#[command(
    name = "envmap-convert",
    after_help = "Also: `envmap-convert info FILE` prints statistics; `envmap-convert extract-lights IN -o OUT --lights LIGHTS.toml` extracts suns and lamps; `envmap-convert merge-views A B -o OUT --angle DEG` merges two ball views without the photographer and the blind spot.\nKINDS: latlong | cube (OpenEXR one-image layout) | faces (six OpenGL files) | cross (horizontal cross) | mirrorball | angular"
)]
struct ConvertArgs {
    /// Input map (for `faces`, any one of the six files).
    input: PathBuf,
    /// Output (.exr, .hdr, .pfm, .png); `faces` writes NAME_px.EXT … NAME_nz.EXT.
    output: PathBuf,
    /// Input parameterization (inferred from the file's attribute, name and aspect ratio).
    #[arg(long)]
    from: Option<Mapping>,
    /// Output parameterization (default: latlong).
    #[arg(long)]
    to: Option<Mapping>,
    /// Lat-long width, cube face edge, or disc diameter (default: about the input's texel count).
    #[arg(long)]
    size: Option<usize>,
    /// Each output texel averages K×K filtered lookups.
    #[arg(long, default_value_t = 4)]
    supersample: usize,
    /// Rotate the environment about +Y, degrees counter-clockwise seen from above.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    rotate_y: f32,
    /// Multiply radiance.
    #[arg(long, default_value_t = 1.0)]
    scale: f32,
    /// Flip the input left-right.
    #[arg(long)]
    mirror: bool,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
    /// Level the map: rotate it by X,Y,Z degrees about world X, then Y, then Z
    /// (R = Rz·Ry·Rx, as a scene object's `rotate`), before --rotate-y.
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    rotate: Option<Vec3>,
    #[command(flatten)]
    ball: BallArgs,
    /// Worker threads (default: all cores); the output is the same for any number.
    #[arg(long)]
    threads: Option<usize>,
}

/// Find the compact bright regions (sun, lamps) of a map, write them as `[[light]] type =
/// "sun"` tables and the map with them filled in.
#[derive(Parser, Debug)]
#[command(name = "envmap-convert extract-lights")]
struct ExtractArgs {
    /// The map (any kind; resampled to lat-long first).
    input: PathBuf,
    /// The cleaned lat-long map (.exr, .hdr, .pfm, .png).
    #[arg(short, long)]
    output: PathBuf,
    /// The scene-file fragment with the lights (TOML).
    #[arg(long)]
    lights: PathBuf,
    /// Luminance above which a texel belongs to a light (default: 10 × the mean).
    #[arg(long)]
    threshold: Option<f32>,
    /// The most lights to extract (most powerful first).
    #[arg(long, default_value_t = 4)]
    max: usize,
    /// Multiply each light's radiance (a clipped light boosted to a known level).
    #[arg(long, default_value_t = 1.0)]
    scale: f32,
    /// Regions wider than this half-angle (degrees) stay in the map.
    #[arg(long, default_value_t = 10.0)]
    max_radius: f32,
    /// Input parameterization (recorded in the file or inferred when absent).
    #[arg(long)]
    from: Option<Mapping>,
    /// Lat-long width of the cleaned map (default: about the input's texel count).
    #[arg(long)]
    size: Option<usize>,
    #[command(flatten)]
    ball: BallArgs,
}

/// Merge two mirror-ball photos (or their HDRs) of one scene, taken from camera directions
/// --angle degrees apart about +Y, into one lat-long in A's frame without the photographer,
/// the camera or the blind spot behind the ball (docs/capture.md).
#[derive(Parser, Debug)]
#[command(name = "envmap-convert merge-views")]
struct MergeViewsArgs {
    /// View A: its frame is the output's.
    a: PathBuf,
    /// View B: its camera is A's turned by --angle about +Y.
    b: PathBuf,
    /// The merged lat-long (.exr, .hdr, .pfm, .png).
    #[arg(short, long)]
    output: PathBuf,
    /// B's camera direction is A's turned by DEG about +Y, counter-clockwise seen from above
    /// (as --rotate-y).
    #[arg(long, allow_hyphen_values = true)]
    angle: f32,
    /// A lat-long in A's frame (the output's; e.g. painted over `envmap-convert A a.exr`):
    /// white paints view A out there, filled from B.
    #[arg(long)]
    mask: Option<PathBuf>,
    /// The same for view B (also a lat-long in A's frame), filled from A.
    #[arg(long)]
    mask_b: Option<PathBuf>,
    /// Half-angle in degrees around each camera direction taken from the other view.
    #[arg(long, default_value_t = 20.0)]
    front: f32,
    /// Half-angle in degrees around the direction away from each camera taken from the other
    /// view (the blind spot and the stand).
    #[arg(long, default_value_t = 25.0)]
    back: f32,
    /// Width in degrees over which the views blend.
    #[arg(long, default_value_t = 15.0)]
    blend: f32,
    /// Lat-long width (default: about one view's texel count).
    #[arg(long)]
    size: Option<usize>,
    /// Each output texel averages K×K sub-samples.
    #[arg(long, default_value_t = 4)]
    supersample: usize,
    /// View A's disc `CX,CY,R` in pixels.
    #[arg(long, value_parser = parse_crop)]
    crop_a: Option<(f32, f32, f32)>,
    /// View B's disc `CX,CY,R` in pixels.
    #[arg(long, value_parser = parse_crop)]
    crop_b: Option<(f32, f32, f32)>,
    /// Find the ball in each photo without a crop.
    #[arg(long)]
    detect: bool,
    /// The full angle the ball subtends from the camera (both views).
    #[arg(long)]
    ball_fov: Option<f32>,
    /// The chrome's reflectance, `R` or `R,G,B` in (0, 1] (both views).
    #[arg(long, value_parser = parse_reflectance)]
    ball_reflectance: Option<Vec3>,
    /// Exposure in stops for PNG output.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
    /// Worker threads (default: all cores); the output is the same for any number.
    #[arg(long)]
    threads: Option<usize>,
}

/// How to read a mirror-ball photo (convert and info).
#[derive(clap::Args, Debug)]
struct BallArgs {
    /// Mirror ball: the disc's centre and radius in pixels, `CX,CY,R`.
    #[arg(long, value_parser = parse_crop)]
    crop: Option<(f32, f32, f32)>,
    /// Mirror ball: find the ball's circle in the photo automatically (refused, with the
    /// fit's figures, when the image shows no clear circle).
    #[arg(long, conflicts_with = "crop")]
    detect: bool,
    /// Mirror ball: the full angle the ball subtends from the camera (perspective correction).
    #[arg(long)]
    ball_fov: Option<f32>,
    /// Mirror ball: the chrome's reflectance, `R` or `R,G,B` in (0, 1] (chrome ≈ 0.6–0.7);
    /// radiance is divided by it.
    #[arg(long, value_parser = parse_reflectance)]
    ball_reflectance: Option<Vec3>,
}

impl BallArgs {
    fn options(&self) -> BallOptions {
        BallOptions {
            crop: self.crop,
            detect: self.detect,
            fov_deg: self.ball_fov,
            reflectance: self.ball_reflectance,
        }
    }
}

/// Print statistics of an environment map.
#[derive(Parser, Debug)]
#[command(name = "envmap-convert info")]
struct InfoArgs {
    /// The map.
    file: PathBuf,
    /// Its parameterization (recorded in the file or inferred when absent).
    #[arg(long)]
    from: Option<Mapping>,
    #[command(flatten)]
    ball: BallArgs,
}

fn parse_numbers(s: &str, what: &str) -> Result<Vec<f32>, String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{what}: {e}"))?;
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(format!("{what}: got {s:?}, numbers must be finite"))
    }
}

fn parse_vec3(s: &str) -> Result<Vec3, String> {
    match parse_numbers(s, "expected X,Y,Z degrees")?[..] {
        [x, y, z] => Ok(Vec3::new(x, y, z)),
        _ => Err(format!("expected X,Y,Z degrees, got {s:?}")),
    }
}

fn parse_reflectance(s: &str) -> Result<Vec3, String> {
    let what = "expected a reflectance R or R,G,B in (0, 1]";
    let v = match parse_numbers(s, what)?[..] {
        [r] => Vec3::splat(r),
        [r, g, b] => Vec3::new(r, g, b),
        _ => return Err(format!("{what}, got {s:?}")),
    };
    if v.min_element() > 0.0 && v.max_element() <= 1.0 {
        Ok(v)
    } else {
        Err(format!("{what}, got {s:?}"))
    }
}

fn parse_crop(s: &str) -> Result<(f32, f32, f32), String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--crop expects CX,CY,R (numbers): {e}"))?;
    match v[..] {
        [cx, cy, r] if r > 0.0 && cx.is_finite() && cy.is_finite() && r.is_finite() => {
            Ok((cx, cy, r))
        }
        _ => Err(format!("--crop expects CX,CY,R with R > 0, got {s:?}")),
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    let canon = |p: &Path| -> Option<PathBuf> {
        if let Ok(c) = p.canonicalize() {
            return Some(c);
        }
        let parent = match p.parent() {
            Some(x) if !x.as_os_str().is_empty() => x.canonicalize().ok()?,
            _ => std::env::current_dir().ok()?,
        };
        Some(parent.join(p.file_name()?))
    };
    matches!((canon(a), canon(b)), (Some(x), Some(y)) if x == y)
}

/// Loads the input: a ball photo through [`ibl_envmap::ball`] when the ball options or
/// `--from mirrorball` say so, any other map by its recorded or inferred kind.
fn load(input: &Path, from: Option<Mapping>, ball: &BallArgs, t: &Transform) -> Result<EnvMap> {
    let env = load_map(input, from, ball, t)?;
    if env.bad_texels() > 0 {
        eprintln!(
            "warning: {}: {} texel(s) with NaN, infinite or negative values; treated as 0",
            input.display(),
            env.bad_texels()
        );
    }
    Ok(env)
}

fn load_map(input: &Path, from: Option<Mapping>, ball: &BallArgs, t: &Transform) -> Result<EnvMap> {
    let opts = ball.options();
    let env = match from {
        None | Some(Mapping::MirrorBall | Mapping::Angular)
            if opts.any() || from == Some(Mapping::MirrorBall) =>
        {
            let m = from.unwrap_or(Mapping::MirrorBall);
            ibl_envmap::ball::load_ball(input, m, &opts, t, &mut |fit| {
                let (c, r) = (fit.centre, fit.radius);
                eprintln!(
                    "detected ball: centre ({:.1}, {:.1}), radius {:.1} px (--crop {:.1},{:.1},{:.1}); rim found on {:.0} % of the circle, residual {:.2} px",
                    c.x,
                    c.y,
                    r,
                    c.x,
                    c.y,
                    r,
                    100.0 * fit.coverage,
                    fit.residual
                );
            })
        }
        Some(m) if opts.any() => bail!(
            "--crop, --detect, --ball-fov and --ball-reflectance apply to mirror-ball or angular inputs, not {m}"
        ),
        _ => EnvMap::load(input, from, t),
    }?;
    warn_bad_texels(input, &env);
    Ok(env)
}

/// The loader's count of NaN, infinite or negative texels as a warning (the library does not
/// print).
fn warn_bad_texels(input: &Path, env: &EnvMap) {
    if env.bad_texels() > 0 {
        eprintln!(
            "warning: {}: {} texel(s) with NaN, infinite or negative values; treated as 0",
            input.display(),
            env.bad_texels()
        );
    }
}

fn run_convert(args: ConvertArgs) -> Result<()> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = args.threads {
        pool = pool.num_threads(t.max(1));
    }
    pool.build()
        .context("cannot start the worker threads")?
        .install(|| convert_files(args))
}

fn convert_files(args: ConvertArgs) -> Result<()> {
    let to = args.to.unwrap_or(Mapping::LatLong);
    let t = Transform {
        rotate_y_deg: args.rotate_y,
        rotate_deg: args.rotate.unwrap_or(Vec3::ZERO),
        scale: args.scale,
        mirror: args.mirror,
    };
    if !(args.scale.is_finite() && args.rotate_y.is_finite() && args.exposure.is_finite()) {
        bail!("--scale, --rotate-y and --exposure must be finite numbers");
    }
    let outputs: Vec<PathBuf> = if to == Mapping::Faces {
        faces::output_paths(&args.output).to_vec()
    } else {
        vec![args.output.clone()]
    };
    // Never overwrite an input (for face sets: any of the six).
    let mut inputs = vec![args.input.clone()];
    if faces::has_face_token(&args.input)
        && let Ok(p) = faces::face_paths(&args.input)
    {
        inputs.extend(p);
    }
    for o in &outputs {
        ibl_image::Format::from_extension(o).with_context(|| format!("output {}", o.display()))?;
        if inputs.iter().any(|i| same_file(i, o)) {
            bail!(
                "refusing to overwrite the input {} with the output",
                o.display()
            );
        }
    }
    let t0 = Instant::now();
    let env = load(&args.input, args.from, &args.ball, &t)?;
    let t_load = t0.elapsed().as_secs_f64();
    let openexr = matches!(to, Mapping::LatLong | Mapping::Cube)
        && args
            .output
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let t1 = Instant::now();
    let opts = ConvertOptions {
        to,
        size: args.size,
        supersample: args.supersample,
        openexr,
    };
    let images = with_progress(|p| convert_with_progress(&env, &opts, p))?;
    let t_conv = t1.elapsed().as_secs_f64();
    let texels: usize = images.iter().map(|o| o.image.width * o.image.height).sum();
    for (o, path) in images.iter().zip(&outputs) {
        ibl_image::write(
            path,
            &o.image,
            &WriteOptions {
                exposure: args.exposure,
                envmap: o.envmap,
                attributes: kind_attributes(to),
                ..Default::default()
            },
        )?;
    }
    let first = &images[0].image;
    eprintln!(
        "{} ({}) → {} ({to}, {}×{}{}): load {:.2} s, convert {:.2} s ({:.1} Mtexel/s at {}×{} supersampling)",
        args.input.display(),
        env.mapping().map_or("?".into(), |m| m.to_string()),
        outputs[0].display(),
        first.width,
        first.height,
        if images.len() > 1 { " ×6" } else { "" },
        t_load,
        t_conv,
        texels as f64 / t_conv.max(1e-9) / 1e6,
        args.supersample,
        args.supersample
    );
    Ok(())
}

/// Runs `work` with a progress callback that draws a bar on stderr when it is a terminal
/// (and nothing otherwise, so logs and pipes stay clean).
fn with_progress<T>(work: impl FnOnce(Progress) -> T) -> T {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return work(&|_, _| {});
    }
    let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% {elapsed_precise} eta {eta}")
            .expect("static template"),
    );
    // One call per finished row; rows finish out of order on several threads, so count
    // calls rather than trusting the reported `done`.
    let out = work(&|_, total| {
        bar.set_length(total as u64);
        bar.inc(1);
    });
    bar.finish_and_clear();
    out
}

fn run_extract(args: ExtractArgs) -> Result<()> {
    for o in [&args.output, &args.lights] {
        if same_file(&args.input, o) {
            bail!(
                "refusing to overwrite the input {} with an output",
                o.display()
            );
        }
    }
    ibl_image::Format::from_extension(&args.output)
        .with_context(|| format!("output {}", args.output.display()))?;
    let env = load(&args.input, args.from, &args.ball, &Transform::default())?;
    let opts = ConvertOptions {
        to: Mapping::LatLong,
        size: args.size,
        supersample: 4,
        openexr: false,
    };
    let ll = with_progress(|p| convert_with_progress(&env, &opts, p))?
        .remove(0)
        .image;
    let ex = ibl_envmap::lights::extract_lights(
        &ll,
        &ibl_envmap::lights::ExtractOptions {
            threshold: args.threshold,
            max_lights: args.max,
            max_radius_deg: args.max_radius,
            scale: args.scale,
        },
    )
    .with_context(|| format!("extracting lights from {}", args.input.display()))?;
    ibl_image::write(
        &args.output,
        &ex.cleaned,
        &WriteOptions {
            attributes: kind_attributes(Mapping::LatLong),
            ..Default::default()
        },
    )?;
    let toml = ibl_envmap::lights::lights_toml(&ex.lights);
    ibl_atomic::write_bytes_atomically(&args.lights, toml.as_bytes())
        .with_context(|| format!("cannot write {}", args.lights.display()))?;
    eprintln!(
        "{}: threshold {:.4e}, {} light(s) → {}, cleaned map → {}",
        args.input.display(),
        ex.threshold,
        ex.lights.len(),
        args.lights.display(),
        args.output.display()
    );
    for l in &ex.lights {
        let d = l.direction;
        eprintln!(
            "  sun toward ({:.3}, {:.3}, {:.3}), radius {:.2}°, radiance ({:.4e}, {:.4e}, {:.4e}), {} texels",
            d.x, d.y, d.z, l.angular_radius_deg, l.radiance.x, l.radiance.y, l.radiance.z, l.texels
        );
    }
    Ok(())
}

fn run_merge_views(args: MergeViewsArgs) -> Result<()> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = args.threads {
        pool = pool.num_threads(t.max(1));
    }
    pool.build()
        .context("cannot start the worker threads")?
        .install(|| merge_view_files(args))
}

/// Loads one view of `merge-views` as a mirror ball in its own frame.
fn load_view(path: &Path, crop: Option<(f32, f32, f32)>, args: &MergeViewsArgs) -> Result<EnvMap> {
    let ball = BallArgs {
        crop,
        detect: args.detect && crop.is_none(),
        ball_fov: args.ball_fov,
        ball_reflectance: args.ball_reflectance,
    };
    load(
        path,
        Some(Mapping::MirrorBall),
        &ball,
        &Transform::default(),
    )
}

fn merge_view_files(args: MergeViewsArgs) -> Result<()> {
    ibl_image::Format::from_extension(&args.output)
        .with_context(|| format!("output {}", args.output.display()))?;
    let inputs = [
        Some(&args.a),
        Some(&args.b),
        args.mask.as_ref(),
        args.mask_b.as_ref(),
    ];
    if inputs.iter().flatten().any(|i| same_file(i, &args.output)) {
        bail!(
            "refusing to overwrite an input with the output {}",
            args.output.display()
        );
    }
    if !args.exposure.is_finite() {
        bail!("--exposure must be a finite number");
    }
    let t0 = Instant::now();
    let a = load_view(&args.a, args.crop_a, &args)?;
    let b = load_view(&args.b, args.crop_b, &args)?;
    let load_mask = |p: &Option<PathBuf>| -> Result<Option<EnvMap>> {
        p.as_ref()
            .map(|p| {
                EnvMap::load(p, Some(Mapping::LatLong), &Transform::default())
                    .with_context(|| format!("mask {}", p.display()))
                    .inspect(|m| warn_bad_texels(p, m))
            })
            .transpose()
    };
    let (mask_a, mask_b) = (load_mask(&args.mask)?, load_mask(&args.mask_b)?);
    let t_load = t0.elapsed().as_secs_f64();
    let blind_deg = args.ball_fov.map_or(0.0, |f| 0.5 * f);
    let (va, vb) = (
        View {
            map: &a,
            blind_deg,
            mask: mask_a.as_ref(),
        },
        View {
            map: &b,
            blind_deg,
            mask: mask_b.as_ref(),
        },
    );
    let openexr = args
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let opts = TwoViewOptions {
        angle_deg: args.angle,
        front_deg: args.front,
        back_deg: args.back,
        blend_deg: args.blend,
        width: args
            .size
            .unwrap_or_else(|| ibl_envmap::convert::default_size(&a, Mapping::LatLong)),
        supersample: args.supersample,
        openexr,
    };
    let t1 = Instant::now();
    let merged = with_progress(|p| merge_views(&va, &vb, &opts, p))
        .with_context(|| format!("merging {} and {}", args.a.display(), args.b.display()))?;
    let t_merge = t1.elapsed().as_secs_f64();
    ibl_image::write(
        &args.output,
        &merged.image,
        &WriteOptions {
            exposure: args.exposure,
            envmap: openexr.then_some(ibl_image::EnvmapAttr::LatLong),
            attributes: kind_attributes(Mapping::LatLong),
            ..Default::default()
        },
    )?;
    eprintln!(
        "{} + {} ({}° apart) → {} ({}×{}): load {:.2} s, merge {:.2} s",
        args.a.display(),
        args.b.display(),
        args.angle,
        args.output.display(),
        merged.image.width,
        merged.image.height,
        t_load,
        t_merge
    );
    if merged.holes > 0 {
        eprintln!(
            "  {} texels are masked in both views: filled from their surroundings",
            merged.holes
        );
    }
    Ok(())
}

fn run_info(args: InfoArgs) -> Result<()> {
    let env = load(&args.file, args.from, &args.ball, &Transform::default())?;
    let s = ibl_envmap::stats::stats(&env);
    let d = s.brightest_dir;
    let uv = ibl_envmap::latlong::dir_to_uv(d);
    println!("file:             {}", args.file.display());
    println!(
        "parameterization: {}",
        env.mapping().map_or("?".into(), |m| m.to_string())
    );
    println!("resolution:       {}", s.resolution);
    println!(
        "luminance:        min {:.6e}  mean {:.6e}  max {:.6e}",
        s.min_luminance, s.mean_luminance, s.max_luminance
    );
    println!(
        "brightest:        direction ({:.4}, {:.4}, {:.4})  (lat-long u {:.4}, v {:.4})",
        d.x, d.y, d.z, uv.x, uv.y
    );
    println!(
        "total power:      ∫L dω = ({:.6e}, {:.6e}, {:.6e})  luminance {:.6e}",
        s.power.x,
        s.power.y,
        s.power.z,
        ibl_core::luminance(s.power)
    );
    if env.bad_texels() > 0 {
        println!(
            "bad texels:       {} (NaN/Inf/negative, treated as 0)",
            env.bad_texels()
        );
    }
    Ok(())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sub = |name: &str| {
        let mut rest = vec![format!("{} {name}", args[0])];
        rest.extend(args[2..].iter().cloned());
        rest
    };
    let result = if args.get(1).map(String::as_str) == Some("info") {
        run_info(InfoArgs::parse_from(sub("info")))
    } else if args.get(1).map(String::as_str) == Some("extract-lights") {
        run_extract(ExtractArgs::parse_from(sub("extract-lights")))
    } else if args.get(1).map(String::as_str) == Some("merge") {
        merge::main(&args)
    } else if args.get(1).map(String::as_str) == Some("merge-views") {
        run_merge_views(MergeViewsArgs::parse_from(sub("merge-views")))
    } else {
        run_convert(ConvertArgs::parse())
    };
    if let Err(e) = result {
        eprintln!("envmap-convert: error: {e:#}");
        std::process::exit(1);
    }
}
