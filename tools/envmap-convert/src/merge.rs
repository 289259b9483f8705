//! `envmap-convert merge IMG… -o OUT [--times T1,T2,…] [--response FILE] [--save-response FILE]
//! [--calibrate debevec|robertson] [--linear] [--align] [--white X,Y,W,H]`: bracketed photos to
//! one scene-linear HDR image, a thin front end over `ibl_capture` (docs/capture.md).

use anyhow::{Context, Result, bail};
use clap::{Parser, ValueEnum};
use ibl_capture::record::Record;
use ibl_capture::white::{Rect, white_balance};
use ibl_capture::{Calibration, Response, Shift};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Merge bracketed LDR photos (JPEG, 8/16-bit PNG, TIFF) into one scene-linear HDR image.
#[derive(Parser, Debug)]
#[command(name = "envmap-convert merge")]
struct MergeArgs {
    /// The photos of the bracket, in any order.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
    /// Output (.exr, .hdr, .pfm; .png is a preview).
    #[arg(short, long)]
    output: PathBuf,
    /// Exposure times in seconds, one per photo in the order given (overrides EXIF; the
    /// aperture and ISO are then taken as equal across the bracket).
    #[arg(long, value_delimiter = ',')]
    times: Option<Vec<f64>>,
    /// Camera response CSV (256 rows `z,f_r,f_g,f_b`, linear; see docs/capture.md).
    #[arg(long, conflicts_with_all = ["calibrate", "linear"])]
    response: Option<PathBuf>,
    /// Write the response used to this CSV file.
    #[arg(long)]
    save_response: Option<PathBuf>,
    /// Recover the response from the bracket with this method (default: debevec).
    #[arg(long, conflicts_with = "linear")]
    calibrate: Option<Method>,
    /// The codes are linear in exposure (linear 16-bit TIFF/PNG from a raw converter).
    #[arg(long)]
    linear: bool,
    /// Align hand-held photos (translation, Ward's median threshold bitmaps).
    #[arg(long)]
    align: bool,
    /// The largest shift --align searches, pixels.
    #[arg(long, default_value_t = 64, requires = "align")]
    max_shift: u32,
    /// White balance from a region that should be neutral: X,Y,W,H in pixels.
    #[arg(long, value_parser = parse_rect)]
    white: Option<Rect>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Method {
    Debevec,
    Robertson,
}

fn parse_rect(s: &str) -> Result<Rect, String> {
    let v: Vec<usize> = s
        .split(',')
        .map(|x| x.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("--white expects X,Y,W,H (whole pixels): {e}"))?;
    match v[..] {
        [x, y, w, h] if w > 0 && h > 0 => Ok(Rect { x, y, w, h }),
        _ => Err(format!("--white expects X,Y,W,H with W, H > 0, got {s:?}")),
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
}

/// Runs `envmap-convert merge` with the process's arguments (`args[1]` is `merge`).
pub fn main(args: &[String]) -> Result<()> {
    let mut rest = vec![format!("{} merge", args[0])];
    rest.extend(args[2..].iter().cloned());
    run(MergeArgs::parse_from(rest))
}

fn run(args: MergeArgs) -> Result<()> {
    ibl_image::Format::from_extension(&args.output)
        .with_context(|| format!("output {}", args.output.display()))?;
    for out in std::iter::once(&args.output).chain(&args.save_response) {
        if let Some(i) = args.inputs.iter().find(|i| same_file(i, out)) {
            bail!(
                "refusing to overwrite the input {} with an output",
                i.display()
            );
        }
    }
    let t0 = Instant::now();
    let (bracket, warnings) = ibl_capture::load_bracket(&args.inputs, args.times.as_deref())?;
    for w in &warnings {
        eprintln!("envmap-convert: warning: {w}");
    }
    let t_load = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (response, source) = if let Some(p) = &args.response {
        (Response::load(p)?, format!("file {}", p.display()))
    } else if args.linear {
        (Response::linear(), "linear".to_string())
    } else {
        let method = match args.calibrate.unwrap_or(Method::Debevec) {
            Method::Debevec => Calibration::Debevec { lambda: 100.0 },
            Method::Robertson => Calibration::Robertson {
                iterations: 100,
                lambda: 100.0,
            },
        };
        let r = ibl_capture::calibrate(&bracket, method)?;
        (r, method.name().to_string())
    };
    let t_cal = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let shifts: Option<Vec<Shift>> = args
        .align
        .then(|| ibl_capture::align(&bracket, args.max_shift));
    let t_align = t2.elapsed().as_secs_f64();
    let t3 = Instant::now();
    let mut merged = ibl_capture::merge(&bracket, &response, shifts.as_deref().unwrap_or(&[]))?;
    let white_gains = match args.white {
        Some(r) => Some(white_balance(&mut merged.image, r)?),
        None => None,
    };
    let t_merge = t3.elapsed().as_secs_f64();
    let exposures = bracket.exposures();
    let attributes = Record {
        exposures: &exposures,
        response: &response,
        source: source.clone(),
        clipped: merged.clipped,
        dark: merged.dark,
        shifts: shifts.as_deref(),
        white_gains,
    }
    .attributes()?;
    let t4 = Instant::now();
    ibl_image::write(
        &args.output,
        &merged.image,
        // Run-length tiles, no alpha (it is 1): deflate of 4096² float noise took most of a
        // merge's time (33 of 43 s on the shared, loaded machine, measured).
        &crate::map_write_options(&merged.image, attributes),
    )?;
    if let Some(p) = &args.save_response {
        response.save(p)?;
    }
    let t_write = t4.elapsed().as_secs_f64();
    report(
        &args,
        &bracket,
        &merged,
        &source,
        shifts.as_deref(),
        white_gains,
    );
    let rss = crate::peak_rss_mib().map_or(String::new(), |m| format!(", peak RSS {m:.0} MiB"));
    eprintln!(
        "time: load {t_load:.2} s, response {t_cal:.2} s, align {t_align:.2} s, merge {t_merge:.2} s, write {t_write:.2} s{rss}"
    );
    Ok(())
}

fn report(
    args: &MergeArgs,
    bracket: &ibl_capture::Bracket,
    merged: &ibl_capture::Merged,
    source: &str,
    shifts: Option<&[Shift]>,
    gains: Option<[f32; 3]>,
) {
    let (w, h) = bracket.size();
    eprintln!(
        "merged {} photos ({w}×{h}, response {source}) → {}",
        bracket.photos.len(),
        args.output.display()
    );
    for (j, p) in bracket.photos.iter().enumerate() {
        let shift = shifts.map_or(String::new(), |s| {
            format!("  shift {:+},{:+} px", s[j].dx, s[j].dy)
        });
        eprintln!(
            "  {}: relative exposure {:.4e}{shift}",
            p.path.display(),
            p.exposure
        );
    }
    if merged.clipped > 0 {
        eprintln!(
            "{} px clipped in every exposure — their radiance is a lower bound",
            merged.clipped
        );
    }
    if merged.dark > 0 {
        eprintln!(
            "{} px dark in every exposure — taken from the longest, noisy",
            merged.dark
        );
    }
    if let Some(g) = gains {
        eprintln!(
            "white balance gains R,G,B: {:.4}, {:.4}, {:.4}",
            g[0], g[1], g[2]
        );
    }
}
