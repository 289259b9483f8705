//! Passes (AOVs): the per-pixel quantities a compositor or a denoiser reads beside the
//! beauty, written as layers of the EXR output. Their definitions and channel names are
//! docs/passes.md's; this module names them and holds a render's choice of them ([`AovSet`]).

use serde::Deserialize;
use std::str::FromStr;

/// One pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Aov {
    /// The material's albedo at the camera ray's first hit.
    Albedo,
    /// The world-space shading normal at the first hit.
    Normal,
    /// Distance of the first hit along the camera's forward axis (OpenEXR's `Z`).
    Depth,
    /// World-space position of the first hit.
    Position,
    /// A shadow catcher's shadow ratio: 1 where no catcher is seen or nothing shadows it.
    Shadow,
    /// The beauty's direct light through the diffuse lobe.
    Diffuse,
    /// The beauty's direct light through the specular lobe.
    Specular,
}

impl Aov {
    /// Every pass, in the canonical order: the order of their sums and of their layers,
    /// whatever order a list names them in.
    pub const ALL: [Aov; 7] = [
        Aov::Albedo,
        Aov::Normal,
        Aov::Depth,
        Aov::Position,
        Aov::Shadow,
        Aov::Diffuse,
        Aov::Specular,
    ];

    /// The name in `--aov` lists and the scene file's `[render] aov`.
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

    /// The EXR layer and its channels (an empty layer: no prefix, as depth's bare `Z`).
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

    /// Whether the pass splits the direct light (so exists in direct mode only); the others
    /// are properties of the camera ray's first hit, which every mode has.
    pub fn is_lighting(self) -> bool {
        matches!(self, Aov::Diffuse | Aov::Specular | Aov::Shadow)
    }

    /// Whether the pass has its own per-pixel sums (all but `shadow`, the ratio of a
    /// pixel's catcher sums).
    pub fn is_summed(self) -> bool {
        self != Aov::Shadow
    }

    fn bit(self) -> u8 {
        1 << (self as u8)
    }
}

impl FromStr for Aov {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> anyhow::Result<Aov> {
        match Aov::ALL.iter().find(|a| a.name() == s) {
            Some(&a) => Ok(a),
            None => {
                let known: Vec<&str> = Aov::ALL.iter().map(|a| a.name()).collect();
                anyhow::bail!("unknown pass `{s}` (expected {})", known.join(", "))
            }
        }
    }
}

/// A set of passes; iterated in the canonical order of [`Aov::ALL`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct AovSet(u8);

impl AovSet {
    /// No passes: the beauty alone.
    pub const EMPTY: AovSet = AovSet(0);

    /// The set of a list's passes; a pass named twice is an error (a typo, most likely).
    pub fn from_list(list: &[Aov]) -> anyhow::Result<AovSet> {
        let mut set = AovSet::EMPTY;
        for &a in list {
            if set.contains(a) {
                anyhow::bail!("`{}` is given twice", a.name());
            }
            set.0 |= a.bit();
        }
        Ok(set)
    }

    /// A comma-separated list of names (`render --aov`); unknown, empty or repeated names
    /// are errors.
    pub fn parse(list: &str) -> anyhow::Result<AovSet> {
        let aovs = list
            .split(',')
            .map(|n| n.trim().parse())
            .collect::<anyhow::Result<Vec<Aov>>>()?;
        AovSet::from_list(&aovs)
    }

    /// Whether the set holds `aov`.
    pub fn contains(self, aov: Aov) -> bool {
        self.0 & aov.bit() != 0
    }

    /// Whether the set holds no pass.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The passes, in canonical order.
    pub fn iter(self) -> impl Iterator<Item = Aov> {
        Aov::ALL.into_iter().filter(move |&a| self.contains(a))
    }

    /// Scalar channels of all the passes, as written.
    pub fn channel_count(self) -> usize {
        self.iter().map(|a| a.channels().1.len()).sum()
    }

    /// Scalar channels summed per pixel beside the beauty: those of every pass but `shadow`,
    /// which is derived from the catcher sums every pixel keeps anyway.
    pub fn summed_channel_count(self) -> usize {
        self.iter()
            .filter(|a| a.is_summed())
            .map(|a| a.channels().1.len())
            .sum()
    }

    /// The set as a bit mask (bit k: `Aov::ALL[k]`), for files that record it.
    pub fn bits(self) -> u8 {
        self.0
    }

    /// The set of a bit mask written by [`AovSet::bits`]; `None` for bits of no pass.
    pub fn from_bits(bits: u8) -> Option<AovSet> {
        (u32::from(bits) < 1 << Aov::ALL.len()).then_some(AovSet(bits))
    }
}

impl std::fmt::Display for AovSet {
    /// The names, comma-separated (`none` for the empty set).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        let names: Vec<&str> = self.iter().map(Aov::name).collect();
        f.write_str(&names.join(","))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_into_canonical_sets_and_bad_ones_are_named() {
        let set = AovSet::parse("depth, albedo").unwrap();
        assert_eq!(set.iter().collect::<Vec<_>>(), [Aov::Albedo, Aov::Depth]);
        assert_eq!(set.to_string(), "albedo,depth");
        assert_eq!(set.channel_count(), 4);
        let all: Vec<&str> = Aov::ALL.iter().map(|a| a.name()).collect();
        let every = AovSet::parse(&all.join(",")).unwrap();
        assert_eq!(every.iter().collect::<Vec<_>>(), Aov::ALL);
        assert_eq!(every.channel_count(), 17);
        assert_eq!(every.summed_channel_count(), 16);
        assert_eq!(AovSet::from_bits(every.bits()), Some(every));
        assert_eq!(AovSet::from_bits(0x80), None);
        let e = AovSet::parse("albedo,motion").unwrap_err().to_string();
        assert!(
            e.contains("unknown pass `motion`") && e.contains("specular"),
            "{e}"
        );
        let e = AovSet::parse("albedo,albedo").unwrap_err().to_string();
        assert!(e.contains("twice"), "{e}");
        assert!(AovSet::parse("").is_err());
        assert!(AovSet::parse("albedo,").is_err());
        assert_eq!(AovSet::EMPTY.to_string(), "none");
    }

    #[test]
    fn channel_names_are_the_documented_ones() {
        let names: Vec<String> = Aov::ALL.iter().flat_map(|a| a.channel_names()).collect();
        assert_eq!(
            names.join(" "),
            "albedo.R albedo.G albedo.B normal.X normal.Y normal.Z Z position.X position.Y \
             position.Z shadow.Y diffuse.R diffuse.G diffuse.B specular.R specular.G specular.B"
        );
    }
}
