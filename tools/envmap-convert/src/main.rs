//! `envmap-convert IN OUT [--from KIND] [--to KIND] [--size N] [--supersample K]
//! [--rotate-y DEG] [--scale S] [--mirror] [--exposure E] [--crop CX,CY,R] [--detect]
//! [--ball-fov DEG]` and `envmap-convert info FILE`: a thin front end over
//! `ibl_envmap::convert` and `ibl_envmap::stats`. Conventions: `docs/envmap.md`.

use anyhow::{Context, Result, bail};
use clap::Parser;
use glam::Vec2;
use ibl_envmap::convert::{ConvertOptions, convert};
use ibl_envmap::{BallView, EnvMap, Mapping, Transform, faces};
use ibl_image::WriteOptions;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod merge;

/// Convert an environment map between parameterizations.
#[derive(Parser, Debug)]
#[command(
    name = "envmap-convert",
    after_help = "Also: `envmap-convert info FILE` prints statistics.\nKINDS: latlong | cube (OpenEXR one-image layout) | faces (six OpenGL files) | cross (horizontal cross) | mirrorball | angular"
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
    /// Mirror ball: the disc's centre and radius in pixels, `CX,CY,R`.
    #[arg(long, value_parser = parse_crop)]
    crop: Option<(f32, f32, f32)>,
    /// Mirror ball: find the ball's circle in the photo automatically.
    #[arg(long, conflicts_with = "crop")]
    detect: bool,
    /// Mirror ball: the full angle the ball subtends from the camera (perspective correction).
    #[arg(long)]
    ball_fov: Option<f32>,
}

/// Print statistics of an environment map.
#[derive(Parser, Debug)]
#[command(name = "envmap-convert info")]
struct InfoArgs {
    /// The map.
    file: PathBuf,
    /// Its parameterization (inferred when absent).
    #[arg(long)]
    from: Option<Mapping>,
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

fn load(args: &ConvertArgs, t: &Transform) -> Result<EnvMap> {
    let ball_flags = args.crop.is_some() || args.detect || args.ball_fov.is_some();
    let from = match (args.from, ball_flags) {
        (Some(m), _) => Some(m),
        (None, true) => Some(Mapping::MirrorBall),
        (None, false) => None,
    };
    match from {
        Some(m @ (Mapping::MirrorBall | Mapping::Angular))
            if ball_flags || m == Mapping::MirrorBall =>
        {
            let img = ibl_image::read(&args.input)?.image;
            let mut view = BallView::inscribed(img.width, img.height);
            if let Some((cx, cy, r)) = args.crop {
                view.centre = Vec2::new(cx, cy);
                view.radius = r;
            } else if args.detect {
                let (c, r) = ibl_envmap::detect::detect_ball(&img)
                    .with_context(|| format!("cannot find the ball in {}", args.input.display()))?;
                eprintln!(
                    "detected ball: centre ({:.1}, {:.1}), radius {:.1} px (--crop {:.1},{:.1},{:.1})",
                    c.x, c.y, r, c.x, c.y, r
                );
                view.centre = c;
                view.radius = r;
            } else if img.width != img.height {
                bail!(
                    "{}: a {}×{} mirror-ball photo is not square: give --crop CX,CY,R or --detect",
                    args.input.display(),
                    img.width,
                    img.height
                );
            }
            view.fov_deg = args.ball_fov;
            EnvMap::from_disc(&img, m, view, t)
                .with_context(|| format!("mirror ball {}", args.input.display()))
        }
        _ => EnvMap::load(&args.input, from, t),
    }
}

fn run_convert(args: ConvertArgs) -> Result<()> {
    let to = args.to.unwrap_or(Mapping::LatLong);
    let t = Transform {
        rotate_y_deg: args.rotate_y,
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
    let env = load(&args, &t)?;
    let t_load = t0.elapsed().as_secs_f64();
    let openexr = matches!(to, Mapping::LatLong | Mapping::Cube)
        && args
            .output
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let t1 = Instant::now();
    let images = convert(
        &env,
        &ConvertOptions {
            to,
            size: args.size,
            supersample: args.supersample,
            openexr,
        },
    )?;
    let t_conv = t1.elapsed().as_secs_f64();
    let texels: usize = images.iter().map(|o| o.image.width * o.image.height).sum();
    for (o, path) in images.iter().zip(&outputs) {
        ibl_image::write(
            path,
            &o.image,
            &WriteOptions {
                exposure: args.exposure,
                envmap: o.envmap,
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

fn run_info(args: InfoArgs) -> Result<()> {
    let env = EnvMap::load(&args.file, args.from, &Transform::default())?;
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
    let result = if args.get(1).map(String::as_str) == Some("info") {
        let mut rest = vec![format!("{} info", args[0])];
        rest.extend(args[2..].iter().cloned());
        run_info(InfoArgs::parse_from(rest))
    } else if args.get(1).map(String::as_str) == Some("merge") {
        merge::main(&args)
    } else {
        run_convert(ConvertArgs::parse())
    };
    if let Err(e) = result {
        eprintln!("envmap-convert: error: {e:#}");
        std::process::exit(1);
    }
}
