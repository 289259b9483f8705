//! `render merge PART… -o OUT`: adds partials (`render --samples A..B [--crop …] -o
//! PART.ckpt`) into one image, bit-identical to a single render of all their samples.
//!
//! The parts must come from one render (same scene digest, seed, resolution, frame), and
//! their sample ranges and crops must tile: every pixel of the window they cover together
//! has samples `0..N`, each exactly once, with one N for all. The sums are exact integers,
//! so the order of the parts cannot change a bit. Every check runs on the headers before
//! any sums are read; each part's checksum is checked as it is added.

use crate::checkpoint::{self, PartInfo};
use crate::display::Display;
use anyhow::{Context, Result, bail};
use clap::Parser;
use ibl_integrator::{Accumulators, Crop};
use std::ffi::OsString;
use std::path::PathBuf;
use std::time::Instant;

/// Merges partial renders (checkpoints of `render --samples A..B [--crop …]`) into an image.
#[derive(Parser, Debug)]
#[command(name = "render merge", version)]
struct MergeArgs {
    /// The partials, in any order.
    #[arg(required = true, value_name = "PART")]
    parts: Vec<PathBuf>,
    /// Output image (.exr, .png, .hdr, .pfm).
    #[arg(short, long)]
    output: PathBuf,
    /// Exposure in stops, applied to PNG output.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    exposure: f32,
    /// Tone curve for PNG output, after the exposure (default clamp: values above 1 clip).
    #[arg(long, value_parser = ["clamp", "aces", "agx"])]
    tonemap: Option<String>,
    /// RGBA PNG with straight alpha (the film's coverage); needs parts whose misses add no
    /// colour (a hidden environment in direct mode, or AO/RO).
    #[arg(long)]
    alpha: bool,
    /// The background plate to lay the merged film over (the scene's `[camera] background`,
    /// which the parts do not carry); without it the film is written as the cut-out.
    #[arg(long, value_name = "PLATE")]
    background: Option<PathBuf>,
    /// No summary line.
    #[arg(short, long)]
    quiet: bool,
}

/// Runs `render merge` on the arguments after `merge`.
pub fn main(args: &[OsString]) -> Result<()> {
    let started = Instant::now();
    let argv = std::iter::once(OsString::from("render merge")).chain(args.iter().cloned());
    let args = MergeArgs::try_parse_from(argv).unwrap_or_else(|e| e.exit());
    check_output(&args)?;
    let display = crate::display::from_flags(args.tonemap.as_deref(), args.alpha, &args.output)?;
    let infos: Vec<PartInfo> = args
        .parts
        .iter()
        .map(|p| checkpoint::read_header(p))
        .collect::<Result<_>>()?;
    let plan = plan(&args.parts, &infos)?;
    let display = check_display(&args, display, &infos[0])?;
    // Over the plate when one is given (resized to the frame as `render` resizes it); read
    // before the parts are added, so that a bad plate fails before the work.
    let (w, h) = (infos[0].id.width, infos[0].id.height);
    let plate = match &args.background {
        Some(p) => {
            let plate = ibl_scene::plate::load_plate(p, w, h)?;
            if !args.quiet {
                for warning in &plate.warnings {
                    eprintln!("render merge: warning: {warning}");
                }
            }
            Some(plate.image)
        }
        None => None,
    };
    let acc = add_parts(&args.parts, &infos, &plan)?;
    let look = crate::Look {
        exposure: args.exposure,
        display,
        plate: plate.as_ref(),
    };
    crate::write_image(&args.output, &acc, &look)?;
    if !args.quiet {
        eprintln!(
            "render merge: {} parts, {} of a {}x{} frame, {} spp, {} -> {} ({:.2} s)",
            args.parts.len(),
            plan.window,
            infos[0].id.width,
            infos[0].id.height,
            plan.spp,
            checkpoint::frame_name(infos[0].id.frame),
            args.output.display(),
            started.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// The output's format and folder, and that it is not one of the parts.
fn check_output(args: &MergeArgs) -> Result<()> {
    let out = &args.output;
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if !["exr", "png", "hdr", "pfm"].contains(&ext.as_str()) {
        bail!(
            "{}: unknown output format `.{ext}` (expected one of .exr, .png, .hdr, .pfm)",
            out.display()
        );
    }
    if !args.exposure.is_finite() {
        bail!("--exposure must be finite");
    }
    crate::budget::check_folder_writable(out)?;
    if let Ok(o) = out.canonicalize() {
        for p in &args.parts {
            if p.canonicalize().is_ok_and(|p| p == o) {
                bail!("{}: refusing to overwrite one of the parts", out.display());
            }
        }
    }
    Ok(())
}

/// What the parts (of one render, checked by [`plan`]) hold must fit the output: passes
/// need an EXR, `--alpha` colour that the coverage can cut out.
fn check_display(args: &MergeArgs, display: Display, part: &PartInfo) -> Result<Display> {
    let name = args.parts[0].display();
    crate::aov_args::check_output(part.id.aovs, &args.output, &format!("{name} holds passes"))?;
    if args.alpha && !part.id.cutout {
        bail!(
            "--alpha: {name} is a direct render with the environment visible in every pixel's colour, so it cannot be cut out (render the parts with [environment] hide = true)"
        );
    }
    // As `render` does: a PNG of a scene with stand-ins gets alpha.
    Ok(display.with_stand_ins(part.id.stand_ins, &args.output))
}

/// What the parts make together: the window they cover and the samples of each pixel.
#[derive(Debug, PartialEq, Eq)]
pub struct Plan {
    /// The bounding window of the parts' crops (all of it covered).
    pub window: Crop,
    /// Samples 0..spp of every pixel.
    pub spp: u32,
}

/// Checks that the parts belong to one render and tile a window × samples 0..N exactly once;
/// the errors name the parts, pixels and samples at fault.
pub fn plan(names: &[PathBuf], infos: &[PartInfo]) -> Result<Plan> {
    let name = |i: usize| names[i].display();
    let first = &infos[0];
    for (i, p) in infos.iter().enumerate().skip(1) {
        checkpoint::check_identity(&p.id, &first.id).with_context(|| {
            format!("{}: not a part of the same render as {}", name(i), name(0))
        })?;
    }
    let spp = infos.iter().map(|p| p.samples.end).max().unwrap_or(0);
    let window = Crop {
        x0: infos.iter().map(|p| p.crop.x0).min().unwrap_or(0),
        y0: infos.iter().map(|p| p.crop.y0).min().unwrap_or(0),
        x1: infos.iter().map(|p| p.crop.x1).max().unwrap_or(0),
        y1: infos.iter().map(|p| p.crop.y1).max().unwrap_or(0),
    };
    // The crops' edges cut the window into cells that each part covers wholly or not at all:
    // checking one pixel per cell checks them all.
    let edges = |f: fn(&Crop) -> [u32; 2]| {
        let mut v: Vec<u32> = infos.iter().flat_map(|p| f(&p.crop)).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let xs = edges(|c| [c.x0, c.x1]);
    let ys = edges(|c| [c.y0, c.y1]);
    for y in ys.windows(2) {
        for x in xs.windows(2) {
            let cell = Crop {
                x0: x[0],
                y0: y[0],
                x1: x[1],
                y1: y[1],
            };
            check_cell(&cell, infos, spp).map_err(|e| {
                let parts: Vec<String> = e.parts.iter().map(|&i| name(i).to_string()).collect();
                anyhow::anyhow!(
                    "pixels {cell} (X0,Y0,X1,Y1): {}{}",
                    e.what,
                    parts.join(" and ")
                )
            })?;
        }
    }
    Ok(Plan { window, spp })
}

/// What is wrong with a cell: a message and the parts it names (appended to it).
struct CellError {
    what: String,
    parts: Vec<usize>,
}

/// The parts covering `cell` must hold samples 0..spp of it, each once.
fn check_cell(cell: &Crop, infos: &[PartInfo], spp: u32) -> Result<(), CellError> {
    let inside =
        |c: &Crop| c.x0 <= cell.x0 && cell.x1 <= c.x1 && c.y0 <= cell.y0 && cell.y1 <= c.y1;
    let mut ranges: Vec<(u32, u32, usize)> = infos
        .iter()
        .enumerate()
        .filter(|(_, p)| inside(&p.crop))
        .map(|(i, p)| (p.samples.start, p.samples.end, i))
        .collect();
    if ranges.is_empty() {
        return Err(CellError {
            what: "in no part (the parts' crops leave a hole in the window they span)".into(),
            parts: vec![],
        });
    }
    ranges.sort_unstable();
    let mut done = 0u32;
    let mut last: Option<usize> = None;
    for &(a, b, i) in &ranges {
        if a > done {
            return Err(CellError {
                what: format!("samples {done}..{a} are in no part"),
                parts: vec![],
            });
        }
        if a < done {
            return Err(CellError {
                what: format!("samples {a}..{} are in two parts: ", b.min(done)),
                parts: vec![last.expect("a part before"), i],
            });
        }
        done = b;
        last = Some(i);
    }
    if done < spp {
        return Err(CellError {
            what: format!("samples {done}..{spp} are in no part (other pixels have 0..{spp})"),
            parts: vec![],
        });
    }
    Ok(())
}

/// Reads each part (checking its checksum) and adds its sums into the window's.
fn add_parts(names: &[PathBuf], infos: &[PartInfo], plan: &Plan) -> Result<Accumulators> {
    let (w, h) = (infos[0].id.width, infos[0].id.height);
    let mut total = Accumulators::window(w, h, plan.window, 0)?.with_aovs(infos[0].id.aovs)?;
    for (path, info) in names.iter().zip(infos) {
        let part = checkpoint::read(path, &info.id)?;
        if part.crop() != info.crop || part.samples() != info.samples {
            bail!("{}: changed while it was merged", path.display());
        }
        add_into(&mut total, &part);
    }
    total.set_spp(plan.spp).context("merged parts")?;
    Ok(total)
}

/// Adds a part's sums to the pixels of `total` its crop covers.
fn add_into(total: &mut Accumulators, part: &Accumulators) {
    let (ox, oy) = (
        part.crop().x0 - total.crop().x0,
        part.crop().y0 - total.crop().y0,
    );
    for y in 0..part.height() {
        for x in 0..part.width() {
            let mut s = *total.get(ox + x, oy + y);
            s.merge(part.get(x, y));
            total.set(ox + x, oy + y, s);
            let sums = total.aov_sums_mut(ox + x, oy + y);
            for (t, p) in sums.iter_mut().zip(part.aov_sums(x, y)) {
                *t += p;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoint::Identity;

    const ID: Identity = Identity {
        width: 10,
        height: 6,
        seed: 1,
        digest: [3; 32],
        frame: Some(2),
        aovs: ibl_integrator::AovSet::EMPTY,
        cutout: false,
        stand_ins: false,
    };

    fn part(crop: [u32; 4], samples: std::ops::Range<u32>) -> PartInfo {
        let [x0, y0, x1, y1] = crop;
        PartInfo {
            id: ID,
            crop: Crop { x0, y0, x1, y1 },
            samples,
        }
    }

    fn check(parts: &[PartInfo]) -> Result<Plan> {
        let names: Vec<PathBuf> = (0..parts.len())
            .map(|i| PathBuf::from(format!("p{i}.ckpt")))
            .collect();
        plan(&names, parts)
    }

    #[test]
    fn tilings_of_crops_and_ranges_are_accepted() {
        let full = [0, 0, 10, 6];
        let p = check(&[part(full, 4..9), part(full, 0..4)]).unwrap();
        assert_eq!((p.window, p.spp), (Crop::full(10, 6), 9));
        // 2×2 crops for samples 0..3, the whole frame for 3..5.
        let quads = [[0, 0, 4, 3], [4, 0, 10, 3], [0, 3, 4, 6], [4, 3, 10, 6]];
        let mut parts: Vec<PartInfo> = quads.iter().map(|&q| part(q, 0..3)).collect();
        parts.push(part(full, 3..5));
        assert_eq!(check(&parts).unwrap().spp, 5);
        // A window smaller than the frame is fine: the image is of that window.
        let p = check(&[part([2, 1, 5, 4], 0..2)]).unwrap();
        assert_eq!(
            p.window,
            Crop {
                x0: 2,
                y0: 1,
                x1: 5,
                y1: 4
            }
        );
    }

    #[test]
    fn gaps_overlaps_holes_and_foreign_parts_are_refused() {
        let full = [0, 0, 10, 6];
        let err = |parts: &[PartInfo]| format!("{:#}", check(parts).unwrap_err());
        let e = err(&[part(full, 0..4), part(full, 3..8)]);
        assert!(
            e.contains("samples 3..4 are in two parts: p0.ckpt and p1.ckpt"),
            "{e}"
        );
        let e = err(&[part(full, 0..4), part(full, 5..8)]);
        assert!(e.contains("samples 4..5 are in no part"), "{e}");
        let e = err(&[part(full, 2..4)]);
        assert!(e.contains("samples 0..2 are in no part"), "{e}");
        // One quadrant has fewer samples than the rest.
        let e = err(&[
            part([0, 0, 5, 6], 0..4),
            part([5, 0, 10, 6], 0..4),
            part([5, 0, 10, 6], 4..6),
        ]);
        assert!(
            e.contains("pixels 0,0,5,6") && e.contains("samples 4..6 are in no part"),
            "{e}"
        );
        // Two crops in opposite corners leave a hole.
        let e = err(&[part([0, 0, 5, 3], 0..4), part([5, 3, 10, 6], 0..4)]);
        assert!(e.contains("in no part"), "{e}");
        let foreign = |id: Identity| PartInfo {
            id,
            ..part(full, 4..8)
        };
        for (id, says) in [
            (Identity { seed: 2, ..ID }, "seed"),
            (
                Identity {
                    frame: Some(3),
                    ..ID
                },
                "frame 3",
            ),
            (Identity { frame: None, ..ID }, "a still scene"),
            (Identity { width: 11, ..ID }, "11x6"),
            (
                Identity {
                    aovs: ibl_integrator::AovSet::parse("normal").unwrap(),
                    ..ID
                },
                "holds passes normal, not passes none",
            ),
            (
                Identity {
                    digest: [4; 32],
                    ..ID
                },
                "other scene files",
            ),
        ] {
            let e = err(&[part(full, 0..4), foreign(id)]);
            assert!(
                e.contains("p1.ckpt: not a part of the same render as p0.ckpt"),
                "{e}"
            );
            assert!(e.contains(says), "{says}: {e}");
        }
    }
}
