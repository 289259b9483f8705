//! Render settings as a scene file states them (the `[render]` table).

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

/// The `[render]` table with defaults filled in.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// What to compute.
    pub mode: Mode,
    /// Camera samples per pixel.
    pub spp: u32,
    /// Seed of the sample streams.
    pub seed: u64,
    /// Occlusion rays ignore hits beyond this distance.
    pub max_distance: f32,
    /// Phong exponent of the reflection-occlusion lobe for materials without one.
    pub ro_exponent: f32,
    /// Direct-illumination strategy.
    pub strategy: Strategy,
    /// Whether `mis` and `product` draw environment samples from the MIS-compensated density
    /// (Karlík et al. 2019), which leaves what the BRDF samples cover to them; `brdf` and
    /// `env` ignore it (alone, the compensated density would be biased). Measured on the
    /// default scene: 1.3–12× the efficiency of plain `mis` on the ground and the spheres up to
    /// n = 200, within run-to-run noise on the n = 10 000 one (docs/converge.md).
    pub compensated: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            mode: Mode::Ao,
            spp: 64,
            seed: 0,
            max_distance: f32::INFINITY,
            ro_exponent: 50.0,
            // Both chosen by measurement: the most efficient on the default scene
            // (docs/converge.md).
            strategy: Strategy::Mis,
            compensated: true,
        }
    }
}
