//! Environment maps: captured light Lin(ω) for image-based lighting.
//!
//! An [`EnvMap`] stores radiance in one of the parameterizations people capture or download
//! ([`Mapping`]: lat-long, OpenEXR cube, OpenGL faces / cross / strip, mirror ball, angular),
//! looks it up with bilinear filtering that wraps in φ, continues across the poles, joins cube
//! faces without seams and ignores data outside a mirror ball's disc, places it in the world
//! with a [`Transform`], and importance-samples it with an exact pdf (plain or MIS-compensated;
//! alias tables or CDF inversion). [`convert`] resamples between parameterizations and
//! [`detect`] finds a chrome ball in a photograph; both back the `envmap-convert` tool.
//!
//! The conventions (OpenEXR's lat-long, OpenEXR's and OpenGL's cube faces, the mirror-ball and
//! angular discs, texel placement) are drawn and labelled in `docs/envmap.md`. In short: world
//! +Y up; a direction d points from the scene out to the environment; the lat-long image
//! centre is +Z, u = 1/4 is +X, the top row is +Y.
//!
//! Texels that are NaN, infinite or negative are counted ([`EnvMap::bad_texels`], for the
//! tools to report) and treated as 0, so they can never reach a render.
//!
//! ```
//! use ibl_core::{PI, SampleStream, Vec3, Vec4, warp};
//! use ibl_envmap::{EnvMap, Mapping, Transform};
//! // A 64 × 32 lat-long map: a sky of radiance 2 above the horizon, ground of 0.5 below.
//! let mut img = ibl_image::Image::new(64, 32)?;
//! for y in 0..32 {
//!     for x in 0..64 {
//!         let v = if y < 16 { 2.0 } else { 0.5 };
//!         img.set(x, y, Vec4::new(v, v, v, 1.0));
//!     }
//! }
//! let env = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default())?;
//! assert_eq!(env.eval(Vec3::Y).x, 2.0);
//! // Importance sampling with exact pdfs estimates ∫ L dω = 2·2π + 0.5·2π = 5π ...
//! let n = 4096;
//! let stream = |seed, i| SampleStream::new(seed, 0, 0, i).next_2d();
//! let sum: f32 = (0..n).map(|i| env.sample(stream(1, i))).map(|s| s.radiance.x / s.pdf).sum();
//! assert!((sum / n as f32 / (5.0 * PI) - 1.0).abs() < 1e-2, "{}", sum / n as f32);
//! // ... and the pdf is a density: it integrates to 1 over the sphere.
//! let total: f32 = (0..n)
//!     .map(|i| env.pdf(warp::square_to_uniform_sphere(stream(2, i))) / warp::uniform_sphere_pdf())
//!     .sum();
//! assert!((total / n as f32 - 1.0).abs() < 2e-2, "{}", total / n as f32);
//! # Ok::<(), anyhow::Error>(())
//! ```

pub mod angular;
pub mod ball;
pub mod chart;
pub mod convert;
pub mod cross;
pub mod cube;
pub mod detect;
pub mod disc;
mod envmap;
pub mod faces;
pub mod grid;
mod lanes;
pub mod latlong;
pub mod lights;
mod mapping;
pub mod mirror_ball;
pub mod sampling;
pub mod stats;
mod transform;
pub mod two_view;

pub use envmap::{
    BallView, EnvMap, EnvSample, KIND_ATTR, infer_mapping, kind_attributes, recorded_mapping,
};
pub use ibl_core::Rgb;
pub use lanes::Lanes;
pub use mapping::Mapping;
pub use sampling::SamplerKind;
pub use transform::{Transform, rotation_xyz};
