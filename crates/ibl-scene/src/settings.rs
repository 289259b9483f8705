//! The render options: what decides a render's result, one type for every source of them
//! (the scene file's `[render]` table, a tool's command line, code), with one validation.

use crate::aov::{Aov, AovSet};
use serde::Deserialize;
use std::str::FromStr;

/// What a render computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Ambient occlusion: (1/π)∫ V cos θ dω.
    Ao,
    /// Reflection occlusion: the unoccluded fraction of the Phong lobe around the mirror
    /// direction.
    Ro,
    /// Direct illumination from the environment and analytic lights.
    Direct,
}

impl FromStr for Mode {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> anyhow::Result<Mode> {
        match s {
            "ao" => Ok(Mode::Ao),
            "ro" => Ok(Mode::Ro),
            "direct" => Ok(Mode::Direct),
            _ => anyhow::bail!("unknown mode `{s}` (expected ao, ro or direct)"),
        }
    }
}

/// How direct illumination picks light directions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Strategy {
    /// Sample the BRDF only (the classic estimator).
    Brdf,
    /// Sample the environment map only.
    Env,
    /// One sample of each, combined by the power heuristic.
    Mis,
    /// Resampled importance sampling of the product Lin·fr·cos, combined with BRDF sampling.
    Product,
}

impl Strategy {
    /// Whether BRDF samples, weighted by MIS, back up the environment samples (`mis` and
    /// `product`): only then may the environment be sampled with the compensated density,
    /// which alone would be biased.
    pub fn can_compensate(self) -> bool {
        matches!(self, Strategy::Mis | Strategy::Product)
    }
}

impl FromStr for Strategy {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> anyhow::Result<Strategy> {
        match s {
            "brdf" => Ok(Strategy::Brdf),
            "env" => Ok(Strategy::Env),
            "mis" => Ok(Strategy::Mis),
            "product" => Ok(Strategy::Product),
            _ => anyhow::bail!("unknown strategy `{s}` (expected brdf, env, mis or product)"),
        }
    }
}

/// Candidates per product (RIS) sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RisCandidates {
    /// Drawn from the environment sampler.
    pub env: u32,
    /// Drawn from the BRDF sampler (at least one, so the mixture covers the BRDF's support).
    pub brdf: u32,
}

impl Default for RisCandidates {
    fn default() -> Self {
        // Measured on the default scene (docs/converge.md): 3 + 1 candidates are more
        // efficient than 8 + 2 over the whole image and on all materials but one (n = 20,
        // −13 %); more candidates sharpen the choice less than they cost.
        RisCandidates { env: 3, brdf: 1 }
    }
}

/// The most candidates one product sample may use.
pub const MAX_RIS_CANDIDATES: u32 = 64;

impl RisCandidates {
    /// Why these counts are unusable, if they are: at least one BRDF candidate (so that the
    /// mixture covers the BRDF's support) and at most [`MAX_RIS_CANDIDATES`] in all.
    fn problem(&self) -> Option<String> {
        (self.brdf == 0 || self.env.saturating_add(self.brdf) > MAX_RIS_CANDIDATES).then(|| {
            format!("need at least one BRDF candidate and at most {MAX_RIS_CANDIDATES} in all")
        })
    }
}

impl FromStr for RisCandidates {
    type Err = anyhow::Error;

    /// `ENV,BRDF` candidate counts (as `render --ris` takes them), checked as
    /// [`RenderOptions::validate`] checks them.
    fn from_str(s: &str) -> anyhow::Result<RisCandidates> {
        let parts: Vec<&str> = s.split(',').collect();
        let [e, b] = parts.as_slice() else {
            anyhow::bail!("expected ENV,BRDF candidate counts, got `{s}`")
        };
        let ris = RisCandidates {
            env: e.trim().parse()?,
            brdf: b.trim().parse()?,
        };
        if let Some(p) = ris.problem() {
            anyhow::bail!("`{s}`: {p}");
        }
        Ok(ris)
    }
}

/// Everything that decides a render's result: a scene file's `[render]` table with defaults
/// filled in, which a tool's flags or a program may then override. Check it with
/// [`RenderOptions::validate`] after changing it.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// What to compute.
    pub mode: Mode,
    /// Camera samples per pixel.
    pub spp: u32,
    /// Seed of the sample streams.
    pub seed: u64,
    /// Occlusion rays ignore hits beyond this distance.
    pub max_distance: f32,
    /// Phong exponent of the reflection-occlusion lobe for materials without one (diffuse
    /// materials, measured tables without a lobe).
    pub ro_exponent: f32,
    /// Direct-illumination strategy.
    pub strategy: Strategy,
    /// Candidates per product (RIS) sample.
    pub ris: RisCandidates,
    /// Whether `mis` and `product` draw environment samples from the MIS-compensated density
    /// (Karlík et al. 2019), which leaves what the BRDF samples cover to them; `brdf` and
    /// `env` ignore it (alone, the compensated density would be biased). Measured on the
    /// default scene: 1.3–12× the efficiency of plain `mis` on the ground and the spheres up to
    /// n = 200, within run-to-run noise on the n = 10 000 one (docs/converge.md).
    pub compensated: bool,
    /// Worker threads (`None` = all cores). Does not change the result.
    pub threads: Option<usize>,
    /// Passes (AOVs) summed beside the beauty and written as layers of the EXR output
    /// (docs/passes.md); empty by default, which costs nothing.
    pub aovs: AovSet,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            mode: Mode::Ao,
            spp: 64,
            seed: 0,
            max_distance: f32::INFINITY,
            ro_exponent: 50.0,
            // Both chosen by measurement: the most efficient on the default scene
            // (docs/converge.md).
            strategy: Strategy::Mis,
            ris: RisCandidates::default(),
            compensated: true,
            threads: None,
            aovs: AovSet::EMPTY,
        }
    }
}

/// An option [`RenderOptions::validate`] refused: which one (its scene-file key, e.g.
/// `max_distance`) and why. Each caller names it in its own terms (a scene file as
/// `render.max_distance`, a tool as its flag).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InvalidOption {
    /// The option's key, as the scene file's `[render]` table spells it.
    pub key: &'static str,
    /// What is wrong, with the value.
    pub message: String,
}

impl std::fmt::Display for InvalidOption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", self.key, self.message)
    }
}

impl std::error::Error for InvalidOption {}

impl RenderOptions {
    /// Checks every option: spp ≥ 1, `max_distance` > 0, `ro_exponent` finite and ≥ 0, the
    /// RIS candidate counts usable, `threads` ≥ 1 when given. The one validation, whichever way
    /// the options were set.
    pub fn validate(&self) -> Result<(), InvalidOption> {
        let bad = |key, message: String| Err(InvalidOption { key, message });
        if self.spp == 0 {
            return bad("spp", "= 0 must be at least 1".into());
        }
        if self.max_distance.is_nan() || self.max_distance <= 0.0 {
            return bad(
                "max_distance",
                format!("= {} must be positive", self.max_distance),
            );
        }
        if !(self.ro_exponent.is_finite() && self.ro_exponent >= 0.0) {
            return bad(
                "ro_exponent",
                format!("= {} must be finite and ≥ 0", self.ro_exponent),
            );
        }
        if let Some(p) = self.ris.problem() {
            let r = self.ris;
            return bad("ris", format!("= {},{}: {p}", r.env, r.brdf));
        }
        if self.threads == Some(0) {
            return bad("threads", "= 0 must be at least 1".into());
        }
        self.check_aovs()
    }

    /// The passes this build renders in this mode: the first-hit ones everywhere, the
    /// lobe split and the catchers' shadow in direct mode only (AO and RO have no lobes, and
    /// a catcher's shadow is a ratio of direct light).
    fn check_aovs(&self) -> Result<(), InvalidOption> {
        let bad = |message: String| {
            Err(InvalidOption {
                key: "aov",
                message,
            })
        };
        let direct = self.mode == Mode::Direct;
        if let Some(a) = self.aovs.iter().find(|a| a.is_lighting() && !direct) {
            let what = match a {
                Aov::Shadow => "is a ratio of a catcher's direct light",
                _ => "splits the direct light by BRDF lobe",
            };
            return bad(format!(
                "= {}: {what}, so exists in direct mode only (mode is {:?}; albedo, normal, depth and position exist in every mode)",
                a.name(),
                self.mode
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each rule refuses its bad value and names its key; the defaults pass.
    #[test]
    fn validate_names_the_bad_key() {
        assert_eq!(RenderOptions::default().validate(), Ok(()));
        type Spoil = fn(&mut RenderOptions);
        let cases: [(&str, Spoil); 9] = [
            ("spp", |o| o.spp = 0),
            ("max_distance", |o| o.max_distance = 0.0),
            ("max_distance", |o| o.max_distance = f32::NAN),
            ("ro_exponent", |o| o.ro_exponent = -1.0),
            ("ro_exponent", |o| o.ro_exponent = f32::INFINITY),
            ("ris", |o| o.ris.brdf = 0),
            ("threads", |o| o.threads = Some(0)),
            ("aov", |o| o.aovs = AovSet::parse("shadow").unwrap()),
            ("aov", |o| o.aovs = AovSet::parse("albedo,diffuse").unwrap()),
        ];
        for (key, spoil) in cases {
            let mut o = RenderOptions::default();
            spoil(&mut o);
            assert_eq!(o.validate().map_err(|e| e.key), Err(key), "{o:?}");
        }
        let many = RenderOptions {
            ris: RisCandidates {
                env: MAX_RIS_CANDIDATES,
                brdf: 1,
            },
            ..Default::default()
        };
        assert_eq!(many.validate().map_err(|e| e.key), Err("ris"));
        // First-hit passes exist in every mode; the lobe split in direct mode.
        for mode in [Mode::Ao, Mode::Ro, Mode::Direct] {
            let o = RenderOptions {
                mode,
                aovs: AovSet::parse("albedo,normal,depth,position").unwrap(),
                ..Default::default()
            };
            assert_eq!(o.validate(), Ok(()));
        }
        let o = RenderOptions {
            mode: Mode::Direct,
            aovs: AovSet::parse("diffuse,specular").unwrap(),
            ..Default::default()
        };
        assert_eq!(o.validate(), Ok(()));
    }

    #[test]
    fn ris_candidates_parse_and_are_bounded() {
        let ok = |s: &str| s.parse::<RisCandidates>().unwrap();
        assert_eq!(ok("3,1"), RisCandidates { env: 3, brdf: 1 });
        assert_eq!(ok(" 0 , 64 "), RisCandidates { env: 0, brdf: 64 });
        for bad in ["4,0", "60,5", "3", "3,1,2", "a,b", "-1,2", "4294967295,2"] {
            assert!(bad.parse::<RisCandidates>().is_err(), "`{bad}` accepted");
        }
    }
}
