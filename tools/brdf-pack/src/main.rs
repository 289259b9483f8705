//! `brdf-pack`: turns measured (MERL `.binary`) or analytic (Phong, diffuse) BRDFs into
//! `.ibrdf` packs the renderer loads fast, and inspects and evaluates packs.
//!
//! ```text
//! brdf-pack pack [IN] OUT [--from merl|phong|diffuse] [--layout in-out|half-diff]
//!                [--res θi,φi,θo,φo | θh,θd,φd] [--precision f16|f32]
//!                [--kd R,G,B --ks R,G,B --exponent N]
//! brdf-pack info FILE
//! brdf-pack eval FILE --wi THETA,PHI --wo THETA,PHI      (degrees; φ from x toward y)
//! ```

use anyhow::{Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use ibl_brdf::energy::{directional_albedo, reciprocity_error};
use ibl_brdf::pack::{self, LayoutKind, Precision, Source};
use ibl_brdf::{Brdf, Diffuse, HalfDiffTable, InOutTable, Phong, Table, merl};
use ibl_core::{Rgb, Vec3};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "brdf-pack",
    version,
    about = "Pack, inspect and evaluate .ibrdf BRDF tables"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Tabulate a MERL file or an analytic model into a pack.
    Pack(PackArgs),
    /// Print a pack's layout, resolution, precision, size, albedo range, reciprocity error and
    /// no-data count.
    Info {
        /// The pack.
        file: PathBuf,
    },
    /// Print fr(ωi, ωo) as "R G B".
    Eval {
        /// The pack.
        file: PathBuf,
        /// ωi as THETA,PHI in degrees.
        #[arg(long, value_parser = parse_angles, allow_hyphen_values = true)]
        wi: (f64, f64),
        /// ωo as THETA,PHI in degrees.
        #[arg(long, value_parser = parse_angles, allow_hyphen_values = true)]
        wo: (f64, f64),
    },
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum From {
    Merl,
    /// Cornell PCG scattered spectral measurements (pbrt-v2's `.brdf` files).
    Cornell,
    Phong,
    Diffuse,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum Layout {
    InOut,
    HalfDiff,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq, Debug)]
enum Prec {
    F16,
    F32,
}

#[derive(clap::Args)]
struct PackArgs {
    /// [IN] OUT: IN is the MERL or Cornell file (only with --from merl or cornell).
    #[arg(num_args = 1..=2, required = true, value_name = "PATH")]
    paths: Vec<PathBuf>,
    /// Source model.
    #[arg(long, value_enum, default_value = "merl")]
    from: From,
    /// Table layout (default: half-diff for MERL, in-out for analytic models).
    #[arg(long, value_enum)]
    layout: Option<Layout>,
    /// Resolution: θi,φi,θo,φo for in-out (φo = 1: isotropic), θh,θd,φd for half-diff
    /// (defaults 32,64,32,1 and 90,90,180).
    #[arg(long)]
    res: Option<String>,
    /// Value precision.
    #[arg(long, value_enum, default_value = "f16")]
    precision: Prec,
    /// Diffuse reflectance R,G,B (phong, diffuse).
    #[arg(long, value_parser = parse_rgb)]
    kd: Option<Rgb>,
    /// Specular reflectance R,G,B (phong).
    #[arg(long, value_parser = parse_rgb)]
    ks: Option<Rgb>,
    /// Phong exponent.
    #[arg(long)]
    exponent: Option<f32>,
}

fn parse_numbers(s: &str, n: usize) -> Result<Vec<f64>, String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == n && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(format!("expected {n} comma-separated numbers, got {s:?}")),
    }
}

fn parse_angles(s: &str) -> Result<(f64, f64), String> {
    let v = parse_numbers(s, 2)?;
    Ok((v[0], v[1]))
}

fn parse_rgb(s: &str) -> Result<Rgb, String> {
    let v = parse_numbers(s, 3)?;
    if v.iter().any(|&x| x < 0.0) {
        return Err(format!("colour {s:?} has a negative channel"));
    }
    Ok(Rgb::new(v[0] as f32, v[1] as f32, v[2] as f32))
}

fn parse_res(s: &str, n: usize) -> Result<Vec<usize>> {
    let v: Result<Vec<usize>, _> = s.split(',').map(|x| x.trim().parse::<usize>()).collect();
    match v {
        Ok(v)
            if v.len() == n
                && v.iter()
                    .all(|&x| (1..=pack::MAX_AXIS as usize).contains(&x)) =>
        {
            Ok(v)
        }
        _ => bail!(
            "--res {s:?}: expected {n} comma-separated bin counts, each 1..={}",
            pack::MAX_AXIS
        ),
    }
}

/// The direction at (θ, φ) in degrees.
fn direction_deg(theta: f64, phi: f64) -> Vec3 {
    let (t, p) = (theta.to_radians(), phi.to_radians());
    Vec3::new(
        (t.sin() * p.cos()) as f32,
        (t.sin() * p.sin()) as f32,
        t.cos() as f32,
    )
}

/// The BRDF being packed, as a function of (ωi, ωo).
type SourceFn = Box<dyn Fn(Vec3, Vec3) -> Rgb>;

fn run_pack(a: PackArgs) -> Result<()> {
    let (input, out) = match (a.from, a.paths.as_slice()) {
        (From::Merl | From::Cornell, [i, o]) => (Some(i.clone()), o.clone()),
        (From::Merl | From::Cornell, [_]) => {
            bail!("--from merl and --from cornell need an input file: brdf-pack pack IN OUT")
        }
        (_, [o]) => (None, o.clone()),
        (f, _) => bail!("--from {f:?} takes no input file (only OUT)"),
    };
    if let Some(i) = &input
        && (i == &out || std::fs::canonicalize(i).ok() == std::fs::canonicalize(&out).ok())
    {
        bail!(
            "refusing to overwrite the input {} with the pack",
            i.display()
        );
    }
    let layout = a.layout.unwrap_or(if a.from == From::Merl {
        Layout::HalfDiff
    } else {
        Layout::InOut
    });
    let precision = match a.precision {
        Prec::F16 => Precision::F16,
        Prec::F32 => Precision::F32,
    };
    // The source as a function of (ωi, ωo), extended below the horizon where it can be.
    let (source, no_data, merl_table, f): (Source, u64, Option<HalfDiffTable>, SourceFn) =
        match a.from {
            From::Merl => {
                let path = input.as_ref().unwrap();
                let m = merl::read(path)?;
                let t = m.table.clone();
                (
                    Source::Merl,
                    m.no_data_entries,
                    Some(m.table),
                    Box::new(move |wi, wo| t.eval(wi, wo, ibl_brdf::Lookup::Interpolated)),
                )
            }
            From::Cornell => {
                let c = ibl_brdf::cornell::CornellBrdf::read(input.as_ref().unwrap())?;
                (
                    Source::Cornell,
                    0,
                    None,
                    Box::new(move |wi, wo| c.eval(wi, wo)),
                )
            }
            From::Phong => {
                let (Some(kd), Some(ks), Some(n)) = (a.kd, a.ks, a.exponent) else {
                    bail!("--from phong needs --kd R,G,B --ks R,G,B --exponent N");
                };
                if !n.is_finite() || n < 0.0 {
                    bail!("--exponent {n} must be a non-negative number");
                }
                let p = Phong::new(kd, ks, n);
                (
                    Source::Phong,
                    0,
                    None,
                    Box::new(move |wi, wo| p.eval_formula(wi, wo)),
                )
            }
            From::Diffuse => {
                let Some(kd) = a.kd else {
                    bail!("--from diffuse needs --kd R,G,B");
                };
                let d = Diffuse::new(kd);
                (
                    Source::Diffuse,
                    0,
                    None,
                    Box::new(move |_, _| d.albedo * ibl_core::INV_PI),
                )
            }
        };
    let table = match layout {
        Layout::InOut => {
            let r = parse_res(a.res.as_deref().unwrap_or("32,64,32,1"), 4)?;
            check_entries(r.iter().product())?;
            Table::InOut(InOutTable::from_fn([r[0], r[1], r[2], r[3]], &f)?)
        }
        Layout::HalfDiff => {
            let r = parse_res(a.res.as_deref().unwrap_or("90,90,180"), 3)?;
            check_entries(r.iter().product())?;
            match merl_table {
                Some(t) if t.res() == [r[0], r[1], r[2]] => Table::HalfDiff(t),
                _ => Table::HalfDiff(HalfDiffTable::from_fn([r[0], r[1], r[2]], &f)?),
            }
        }
    };
    let bytes = pack::write_pack(&out, &table, precision, source, no_data)?;
    let src = input
        .as_ref()
        .and_then(|i| std::fs::metadata(i).ok())
        .map(|m| format!(" (source {} bytes)", m.len()))
        .unwrap_or_default();
    eprintln!("wrote {} ({bytes} bytes){src}", out.display());
    Ok(())
}

fn check_entries(n: usize) -> Result<()> {
    if n as u64 > pack::MAX_ENTRIES {
        bail!("{n} entries exceed the pack limit of {}", pack::MAX_ENTRIES);
    }
    Ok(())
}

fn run_info(file: &Path) -> Result<()> {
    let (info, t) = pack::read_pack(file)?;
    let t = Arc::new(t);
    let (layout, axes) = match info.layout {
        LayoutKind::InOut => ("in-out", "θi × φi × θo × φo"),
        LayoutKind::HalfDiff => ("half-diff", "θh × θd × φd"),
    };
    let res: Vec<String> = match info.layout {
        LayoutKind::InOut => info.res.iter().map(|r| r.to_string()).collect(),
        LayoutKind::HalfDiff => info.res[..3].iter().map(|r| r.to_string()).collect(),
    };
    println!("file: {}", file.display());
    println!("format: ibrdf version {}", info.version);
    println!("source: {:?}", info.source);
    println!(
        "layout: {layout}{}",
        if matches!(info.layout, LayoutKind::InOut) && info.res[3] == 1 {
            " (isotropic)"
        } else {
            ""
        }
    );
    println!("resolution: {} ({axes})", res.join(" × "));
    println!("precision: {:?}", info.precision);
    println!("entries: {}", info.entries());
    println!(
        "size: {} bytes on disk; {} bytes in memory (table) + {} bytes (sampling tables)",
        info.file_bytes(),
        info.entries() * 12,
        t.sampler_bytes()
    );
    println!("no-data entries: {}", info.no_data_entries);
    let brdf = Brdf::Measured(t.clone());
    let (mut lo, mut hi) = (Rgb::splat(f32::INFINITY), Rgb::splat(f32::NEG_INFINITY));
    let phis: &[f64] = if info.layout == LayoutKind::InOut && info.res[3] > 1 {
        &[0.0, 45.0, 90.0, 135.0, 180.0, 270.0]
    } else {
        &[0.0]
    };
    for theta in [0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 85.0] {
        for &phi in phis {
            let a = directional_albedo(&brdf, direction_deg(theta, phi), 4096);
            lo = lo.min(a);
            hi = hi.max(a);
        }
    }
    println!(
        "albedo (θo 0°–85°): R {:.4}–{:.4}, G {:.4}–{:.4}, B {:.4}–{:.4}",
        lo.x, hi.x, lo.y, hi.y, lo.z, hi.z
    );
    let (mean, worst) = reciprocity_error(&brdf, 20_000);
    println!("reciprocity error: mean {mean:.3e}, max {worst:.3e} (relative, luminance)");
    Ok(())
}

fn run_eval(file: &Path, wi: (f64, f64), wo: (f64, f64)) -> Result<()> {
    let t = pack::load_pack(file)?;
    let f = t.eval(direction_deg(wi.0, wi.1), direction_deg(wo.0, wo.1));
    println!("{} {} {}", f.x, f.y, f.z);
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Pack(a) => run_pack(a),
        Cmd::Info { file } => run_info(&file),
        Cmd::Eval { file, wi, wo } => run_eval(&file, wi, wo),
    };
    if let Err(e) = r {
        // One line with the whole cause chain, no backtrace: these are input errors.
        eprintln!("brdf-pack: error: {e:#}");
        std::process::exit(1);
    }
}
