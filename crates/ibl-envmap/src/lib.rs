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
//! Texels that are NaN, infinite or negative are treated as 0, so they can never reach a render,
//! and counted ([`EnvMap::bad_texels`]): the crate prints nothing, the tools report the count.

#![warn(missing_docs)]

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
pub use mapping::Mapping;
pub use sampling::SamplerKind;
pub use transform::{Transform, rotation_xyz};
