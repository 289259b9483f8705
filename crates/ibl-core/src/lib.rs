//! Shared math of the ibl renderer.
//!
//! Every other crate builds on this one, and this one builds on nothing of ours: it holds the
//! vocabulary (vectors, colours, rays, frames) and the sampling machinery whose correctness the
//! whole renderer rests on. Sampling warps keep their pdfs beside them (as in pbrt-v4) so that a
//! sampler and its density can never drift apart.
//!
//! Conventions (see `docs/conventions.md` at the repository root): world space is right-handed
//! with +Y up, as glTF; local shading frames have z along the normal; directions are unit vectors
//! pointing *away* from the surface point.
//!
//! ```
//! use ibl_core::{PI, SampleStream, warp};
//! // ∫ cos θ dω over the hemisphere is π: estimated from 1024 uniform hemisphere directions,
//! // one low-discrepancy stream per sample of a pixel.
//! let n = 1024;
//! let sum: f32 = (0..n)
//!     .map(|i| {
//!         let w = warp::square_to_uniform_hemisphere(SampleStream::new(7, 0, 0, i).next_2d());
//!         w.z / warp::uniform_hemisphere_pdf()
//!     })
//!     .sum();
//! assert!((sum / n as f32 - PI).abs() < 1e-2, "{}", sum / n as f32);
//! // A sample's numbers depend only on (seed, pixel, index): any thread, any order.
//! let (a, b) = (SampleStream::new(7, 3, 4, 5).next_2d(), SampleStream::new(7, 3, 4, 5).next_2d());
//! assert_eq!(a, b);
//! ```

pub mod alias;
#[cfg(feature = "chi2")]
pub mod chi2;
pub mod color;
pub mod distribution;
pub mod frame;
pub mod hash;
pub mod lanes;
pub mod ray;
pub mod sampler;
pub mod trig;
pub mod warp;

pub use color::{Rgb, luminance};
pub use frame::Frame;
pub use glam::{Mat3, Mat4, Quat, UVec2, Vec2, Vec3, Vec3A, Vec4};
pub use ray::Ray;
pub use sampler::{PixelSeeds, SampleStream};

/// π as f32, re-exported so every crate spells it the same way.
pub const PI: f32 = std::f32::consts::PI;
/// 1/π.
pub const INV_PI: f32 = std::f32::consts::FRAC_1_PI;
/// 1/(2π).
pub const INV_2PI: f32 = 0.5 * std::f32::consts::FRAC_1_PI;
/// 1/(4π).
pub const INV_4PI: f32 = 0.25 * std::f32::consts::FRAC_1_PI;
/// The largest f32 strictly below 1: uniform samples are clamped to it so that `u * n` never
/// reaches `n`.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;
