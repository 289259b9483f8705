//! `render info PART…`: what a checkpoint's header says — whose render it is (scene digest,
//! seed, resolution, frame, passes), which pixels and which samples it holds — read without
//! its sums, its length checked against the header. `--json` prints one JSON object per file
//! for scripts, so that they need not know the binary layout (the farm checks every part it
//! receives with it).

use crate::checkpoint::{self, PartInfo};
use anyhow::Result;
use clap::Parser;
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// Prints what checkpoints hold.
#[derive(Parser, Debug)]
#[command(name = "render info", version)]
struct InfoArgs {
    /// Checkpoints (`render … -o PART.ckpt`).
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    /// One JSON object per file (one per line) instead of text.
    #[arg(long)]
    json: bool,
}

/// Runs `render info` with the arguments after `info`; the first unreadable file is the
/// error (the files before it are printed).
pub fn main(argv: &[OsString]) -> Result<()> {
    let args = InfoArgs::parse_from(
        std::iter::once(OsString::from("render info")).chain(argv.iter().cloned()),
    );
    for path in &args.parts {
        let part = checkpoint::read_header(path)?;
        if args.json {
            println!("{}", json(path, &part));
        } else {
            println!("{}", text(path, &part));
        }
    }
    Ok(())
}

/// The header as one JSON object.
fn json(path: &Path, p: &PartInfo) -> serde_json::Value {
    let c = p.crop;
    serde_json::json!({
        "path": path.display().to_string(),
        "format": checkpoint::VERSION,
        "width": p.id.width,
        "height": p.id.height,
        "seed": p.id.seed,
        "digest": hex(&p.id.digest),
        "frame": p.id.frame,
        "passes": p.id.aovs.bits(),
        "pass_names": p.id.aovs.iter().map(|a| a.name()).collect::<Vec<_>>(),
        "cutout": p.id.cutout,
        "stand_ins": p.id.stand_ins,
        "crop": [c.x0, c.y0, c.x1, c.y1],
        "samples": [p.samples.start, p.samples.end],
    })
}

/// The header in a line of text.
fn text(path: &Path, p: &PartInfo) -> String {
    let c = p.crop;
    let frame =
        p.id.frame
            .map_or("a still scene".to_string(), |f| format!("frame {f}"));
    format!(
        "{}: {}x{} ({frame}), seed {}, samples {}..{}, columns {}..{}, rows {}..{}, passes {}, scene digest {}",
        path.display(),
        p.id.width,
        p.id.height,
        p.id.seed,
        p.samples.start,
        p.samples.end,
        c.x0,
        c.x1,
        c.y0,
        c.y1,
        p.id.aovs,
        hex(&p.id.digest)
    )
}

/// Lower-case hexadecimal.
fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
