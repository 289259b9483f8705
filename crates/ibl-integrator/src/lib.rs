//! The integrator: per-pixel Monte Carlo estimators over a [`Scene`], the exact sums they
//! add to, and the parallel tiling that runs them in passes.
//!
//! Determinism is structural: every pixel's value is a pure function of (scene, seed, spp,
//! pixel), because each camera sample draws from its own [`ibl_core::SampleStream`] and adds
//! to exact integer sums ([`PixelSum`]), whose result does not depend on the order of the
//! additions. Threads and passes only decide *when* a sample is computed, never *what* it
//! contributes, so images are bit-identical for any thread count and pass schedule, and a
//! render stopped after K spp equals a render of K spp.
//!
//! The library prints nothing and handles no signals: [`render_passes`] takes a [`Control`]
//! (a stop request checked between passes, a progress callback) and returns the sums.

// `!(x > 0.0)` is deliberate throughout: it is true for NaN, which must count as "no sample".
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod accumulator;
mod direct;
mod estimators;
mod film;
mod lighting;
mod materials;
mod tiles;

pub use accumulator::{PixelSum, QUANTUM, QUANTUM_BITS, SAMPLE_LIMIT, mean, quantize};
pub use direct::{MAX_RIS_CANDIDATES, RisCandidates};
pub use estimators::Estimator;
pub use film::{Accumulators, Crop, Film};
pub use lighting::{AnalyticLight, Lighting, Sun};
pub use tiles::{Control, Progress, RenderStats, render, render_passes};

use ibl_scene::{Mode, Scene, Strategy};

/// Everything that decides a render's result, after command-line overrides.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    /// What to compute.
    pub mode: Mode,
    /// Camera samples per pixel.
    pub spp: u32,
    /// Seed of the sample streams.
    pub seed: u64,
    /// Occlusion rays ignore hits beyond this distance.
    pub max_distance: f32,
    /// Reflection-occlusion exponent for materials without a Phong exponent.
    pub ro_exponent: f32,
    /// Direct-illumination strategy for the environment.
    pub strategy: Strategy,
    /// Candidates per product (RIS) sample.
    pub ris: RisCandidates,
    /// Sample the environment with the MIS-compensated density (Karlík et al. 2019) in `mis`
    /// and `product`, whose BRDF samples cover what it leaves out; `brdf` and `env` ignore it.
    pub compensated: bool,
    /// Worker threads (`None` = all cores). Does not change the result.
    pub threads: Option<usize>,
}

impl RenderOptions {
    /// The options a scene file asks for.
    pub fn from_scene(scene: &Scene) -> RenderOptions {
        let s = &scene.settings;
        RenderOptions {
            mode: s.mode,
            spp: s.spp,
            seed: s.seed,
            max_distance: s.max_distance,
            ro_exponent: s.ro_exponent,
            strategy: s.strategy,
            ris: RisCandidates::default(),
            compensated: s.compensated,
            threads: None,
        }
    }
}
