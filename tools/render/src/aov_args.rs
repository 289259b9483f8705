//! `--aov LIST` and `[render] aov`: the passes (AOVs) a compositor expects, written as layers
//! of the EXR output (channel names and definitions in docs/passes.md). Checked against the
//! output here; computing them is the integrator's.

use anyhow::{Context, Result, bail};
use ibl_image::Pass;
use ibl_integrator::{Accumulators, AovSet};
use std::path::Path;

/// Parses `--aov LIST` (comma-separated names; unknown or repeated names are errors).
pub fn parse(list: &str) -> Result<AovSet> {
    AovSet::parse(list).with_context(|| format!("--aov {list}"))
}

/// Passes are EXR layers, or sums in a partial (`.ckpt`, merged into an EXR later): any other
/// output format is refused. `source` says where the list came from (`--aov`, the scene file).
pub fn check_output(aovs: AovSet, output: &Path, source: &str) -> Result<()> {
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if !aovs.is_empty() && ext != "exr" && ext != "ckpt" {
        bail!(
            "{source} {aovs}: passes are written as layers of an OpenEXR file; {} is not .exr",
            output.display()
        );
    }
    Ok(())
}

/// The finished passes of `acc` as EXR layers (empty without passes).
pub fn layers(acc: &Accumulators) -> Vec<Pass> {
    acc.aov_planes()
        .into_iter()
        .map(|p| {
            let (layer, channels) = p.aov.channels();
            Pass::new(layer, channels, p.planes)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_and_bad_ones_are_named() {
        assert_eq!(parse("albedo").unwrap().to_string(), "albedo");
        let e = format!("{:#}", parse("albedo,motion").unwrap_err());
        assert!(
            e.contains("--aov albedo,motion") && e.contains("`motion`"),
            "{e}"
        );
        let depth = parse("depth").unwrap();
        let e = check_output(depth, Path::new("x.png"), "--aov").unwrap_err();
        assert!(e.to_string().contains("x.png") && e.to_string().contains("--aov depth"));
        assert!(check_output(depth, Path::new("x.EXR"), "--aov").is_ok());
        assert!(check_output(depth, Path::new("part.ckpt"), "--aov").is_ok());
        assert!(check_output(AovSet::EMPTY, Path::new("x.png"), "--aov").is_ok());
    }
}
