//! `--aov LIST`: the passes (AOVs) a compositor expects, written as layers of the EXR output
//! (channel names in docs/passes.md). Parsed and checked here, before the scene is loaded;
//! rendering them belongs to the integrator.

use anyhow::{Result, bail};
use ibl_image::Pass;
use ibl_integrator::Accumulators;
use std::path::Path;

/// One pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Aov {
    /// Material albedo at the camera ray's first hit.
    Albedo,
    /// World-space shading normal at the first hit.
    Normal,
    /// Distance along the camera's forward axis (OpenEXR's `Z`).
    Depth,
    /// World-space position of the first hit.
    Position,
    /// A shadow catcher's shadow ratio.
    Shadow,
    /// The diffuse lobe's share of the direct light.
    Diffuse,
    /// The specular lobe's share of the direct light.
    Specular,
}

/// Every pass, in the order of `--aov`'s help.
pub const ALL: [Aov; 7] = [
    Aov::Albedo,
    Aov::Normal,
    Aov::Depth,
    Aov::Position,
    Aov::Shadow,
    Aov::Diffuse,
    Aov::Specular,
];

impl Aov {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Aov::Albedo => "albedo",
            Aov::Normal => "normal",
            Aov::Depth => "depth",
            Aov::Position => "position",
            Aov::Shadow => "shadow",
            Aov::Diffuse => "diffuse",
            Aov::Specular => "specular",
        }
    }

    /// The EXR layer and channels it is written as (an empty layer: no prefix).
    pub fn channels(self) -> (&'static str, &'static [&'static str]) {
        match self {
            Aov::Albedo => ("albedo", &["R", "G", "B"]),
            Aov::Normal => ("normal", &["X", "Y", "Z"]),
            Aov::Depth => ("", &["Z"]),
            Aov::Position => ("position", &["X", "Y", "Z"]),
            Aov::Shadow => ("shadow", &["Y"]),
            Aov::Diffuse => ("diffuse", &["R", "G", "B"]),
            Aov::Specular => ("specular", &["R", "G", "B"]),
        }
    }

    /// The full EXR channel names (`albedo.R`, …; depth is the bare `Z`).
    pub fn channel_names(self) -> Vec<String> {
        let (layer, channels) = self.channels();
        channels
            .iter()
            .map(|c| match layer {
                "" => c.to_string(),
                l => format!("{l}.{c}"),
            })
            .collect()
    }
}

/// Parses a comma-separated list of pass names; unknown or repeated names are errors.
pub fn parse(list: &str) -> Result<Vec<Aov>> {
    let mut aovs = Vec::new();
    for name in list.split(',').map(str::trim) {
        let Some(aov) = ALL.iter().copied().find(|a| a.name() == name) else {
            let known: Vec<&str> = ALL.iter().map(|a| a.name()).collect();
            bail!(
                "--aov {list}: unknown pass `{name}` (expected a comma-separated list of {})",
                known.join(", ")
            );
        };
        if aovs.contains(&aov) {
            bail!("--aov {list}: `{name}` is given twice");
        }
        aovs.push(aov);
    }
    Ok(aovs)
}

/// Passes are EXR layers: any other output format is refused.
pub fn check_output(aovs: &[Aov], output: &Path) -> Result<()> {
    let is_exr = output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if !aovs.is_empty() && !is_exr {
        bail!(
            "--aov: passes are written as layers of an OpenEXR file; {} is not .exr",
            output.display()
        );
    }
    Ok(())
}

/// The passes the renderer can produce: `shadow` (the integrator's other passes are being
/// built, issue #15, and an EXR silently without the passes asked for would be worse than
/// this error).
pub fn check_supported(aovs: &[Aov]) -> Result<()> {
    if let Some(a) = aovs.iter().find(|a| **a != Aov::Shadow) {
        bail!(
            "--aov {} (channels {}): this build renders only the shadow pass (issue #15); leave {} out",
            a.name(),
            a.channel_names().join(", "),
            a.name()
        );
    }
    Ok(())
}

/// The passes to write beside the beauty, from the finished sums.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Passes {
    /// `shadow.Y`: the catchers' shadow ([`Accumulators::shadow_pass`]).
    pub shadow: bool,
}

impl Passes {
    /// The passes of a checked `--aov` list.
    pub fn of(aovs: &[Aov]) -> Passes {
        Passes {
            shadow: aovs.contains(&Aov::Shadow),
        }
    }

    /// The passes' planes, of the sums' window, as EXR layers.
    pub fn planes(&self, acc: &Accumulators) -> Vec<Pass> {
        let mut out = Vec::new();
        if self.shadow {
            let (layer, channels) = Aov::Shadow.channels();
            out.push(Pass::new(layer, channels, vec![acc.shadow_pass()]));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_and_bad_ones_are_named() {
        assert_eq!(parse("albedo").unwrap(), vec![Aov::Albedo]);
        assert_eq!(
            parse("normal, depth,shadow").unwrap(),
            vec![Aov::Normal, Aov::Depth, Aov::Shadow]
        );
        let all: Vec<&str> = ALL.iter().map(|a| a.name()).collect();
        assert_eq!(parse(&all.join(",")).unwrap(), ALL.to_vec());
        let e = parse("albedo,motion").unwrap_err().to_string();
        assert!(
            e.contains("unknown pass `motion`") && e.contains("specular"),
            "{e}"
        );
        assert!(
            parse("albedo,albedo")
                .unwrap_err()
                .to_string()
                .contains("twice")
        );
        assert!(parse("").is_err());
        let e = check_output(&[Aov::Depth], Path::new("x.png")).unwrap_err();
        assert!(e.to_string().contains("x.png"));
        assert!(check_output(&[Aov::Depth], Path::new("x.EXR")).is_ok());
        assert!(check_output(&[], Path::new("x.png")).is_ok());
    }

    #[test]
    fn channel_names_are_the_documented_ones() {
        let names: Vec<String> = ALL.iter().flat_map(|a| a.channel_names()).collect();
        assert_eq!(
            names.join(" "),
            "albedo.R albedo.G albedo.B normal.X normal.Y normal.Z Z position.X position.Y \
             position.Z shadow.Y diffuse.R diffuse.G diffuse.B specular.R specular.G specular.B"
        );
    }
}
