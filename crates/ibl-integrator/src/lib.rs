//! The integrator: per-pixel Monte Carlo estimators over a [`World`], the exact sums they
//! add to, and the parallel tiling that runs them in passes.
//!
//! A [`World`] is a [`Scene`](ibl_scene::Scene) resolved once: the environment map and the
//! measured BRDFs it names loaded (or given as values made in memory), the environment's
//! samplers built on first use and kept. [`render`] and [`render_passes`] read no file and
//! print nothing, so one world serves any number of renders (frames, strategies, spp ladders).
//!
//! Determinism is structural: every pixel's value is a pure function of (world, seed, spp,
//! pixel), because each camera sample draws from its own [`ibl_core::SampleStream`] and adds
//! to exact integer sums ([`PixelSum`]), whose result does not depend on the order of the
//! additions. Threads and passes only decide *when* a sample is computed, never *what* it
//! contributes, so images are bit-identical for any thread count and pass schedule, and a
//! render stopped after K spp equals a render of K spp.
//!
//! The library prints nothing and handles no signals: [`render_passes`] takes a [`Control`]
//! (a stop request checked between passes, a progress callback) and returns the sums.
//!
//! A scene built entirely in code — a diffuse sphere under a uniform sky made in memory, no
//! file anywhere — renders to its closed form, Lo = a·L:
//!
//! ```
//! use ibl_core::{Rgb, Vec3};
//! use ibl_envmap::EnvMap;
//! use ibl_integrator::{RenderOptions, World, render};
//! use ibl_scene::{CameraDesc, Material, Mode, SceneBuilder, Strategy};
//!
//! let albedo = Rgb::new(0.8, 0.5, 0.25);
//! let mut b = SceneBuilder::new();
//! let m = b.material(Material::Diffuse { albedo, texture: None });
//! b.sphere(Vec3::ZERO, 1.0, m)?;
//! b.camera(CameraDesc {
//!     from: Some([0.0, 0.0, 4.0]),
//!     to: Some([0.0, 0.0, 0.0]),
//!     width: Some(16),
//!     height: Some(16),
//!     ..Default::default()
//! });
//! let sky = Rgb::splat(2.0);
//! let (world, report) = World::builder(b.build()?)
//!     .environment(EnvMap::constant(sky))
//!     .build()?;
//! assert!(report.warnings.is_empty());
//!
//! let opts = RenderOptions {
//!     mode: Mode::Direct,
//!     strategy: Strategy::Brdf,
//!     spp: 4,
//!     ..Default::default()
//! };
//! let (film, stats) = render(&world, &opts)?;
//! assert_eq!(stats.spp, 4);
//! // A convex diffuse surface under a uniform sky reflects a·L, and cosine-weighted BRDF
//! // sampling makes every sample exactly that (fr·cos/pdf = a), up to rounding. A pixel is
//! // its coverage A of that plus (1 − A) of the sky its other samples see.
//! for p in &film.pixels {
//!     let want = albedo * sky * p.w + sky * (1.0 - p.w);
//!     assert!((p.truncate() - want).abs().max_element() <= 1e-5 * sky.x, "{p} vs {want}");
//! }
//! assert!(film.pixels.iter().filter(|p| p.w == 1.0).count() > 50);
//! assert!(film.pixels.iter().any(|p| p.w == 0.0));
//! # anyhow::Ok(())
//! ```

// `!(x > 0.0)` is deliberate throughout: it is true for NaN, which must count as "no sample".
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod accumulator;
mod aov;
mod catcher;
mod direct;
mod estimators;
mod film;
mod lighting;
mod materials;
mod tiles;
mod world;

pub use accumulator::{PixelSum, QUANTUM, QUANTUM_BITS, SAMPLE_LIMIT, mean, quantize};
pub use aov::AovPlanes;
pub use catcher::CatcherSum;
pub use estimators::Estimator;
pub use film::{Accumulators, Crop, Film};
/// The render options are the scene's settings type (one type, one validation): re-exported
/// so that a program using the integrator needs no second import.
pub use ibl_scene::{Aov, AovSet, InvalidOption, MAX_RIS_CANDIDATES, RenderOptions, RisCandidates};
pub use lighting::{AnalyticLight, Lighting, Sun};
pub use tiles::{Control, Progress, RenderStats, render, render_passes};
pub use world::{LoadReport, World, WorldBuilder};
