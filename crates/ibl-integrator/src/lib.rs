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
pub use estimators::Estimator;
pub use film::{Accumulators, Film};
/// The render options are the scene's settings type (one type, one validation): re-exported
/// so that a program using the integrator needs no second import.
pub use ibl_scene::{InvalidOption, MAX_RIS_CANDIDATES, RenderOptions, RisCandidates};
pub use lighting::{AnalyticLight, Lighting, Sun};
pub use tiles::{Control, Progress, RenderStats, render, render_passes};
