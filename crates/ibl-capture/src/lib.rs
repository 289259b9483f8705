//! Photographs to scene-linear HDR images: a bracket of LDR exposures of one scene (JPEG, 8/16-bit
//! PNG, TIFF) becomes one float image whose values are proportional to scene radiance.
//!
//! The steps, each its own module:
//! - [`bracket`]: decode the photos' raw code values in parallel and find each one's relative
//!   exposure from EXIF ([`exposure`]) or from given times; refuse brackets that cannot be merged.
//! - [`response`]: the camera response f (code → relative exposure), recovered from the
//!   bracket by Debevec–Malik ([`debevec`]) or Robertson ([`robertson`]) on stratified pixel
//!   samples ([`samples`]), loaded from a CSV file, or linear.
//! - [`align`]: translation alignment of hand-held brackets (Ward's median threshold bitmaps).
//! - [`merge`]: the weighted merge, with weights zero at both clip ends, and counts of the
//!   pixels no exposure measured.
//! - [`white`]: white balance from a region that should be neutral.
//! - [`record`]: the header attributes that record how an image was merged.
//! - [`synth`]: synthetic brackets through a known camera (tests, benchmarks, docs).
//!
//! Units: a merged value E is the relative exposure f(z) that a photo taken at 1 s, f/1,
//! ISO 100 would have recorded — radiance up to the response's own unknown scale, which
//! recovered responses fix by f(128) = 1 (see [`response`]). Warnings and counts are returned
//! for the tool to print; nothing here prints.

#![warn(missing_docs)]

pub mod align;
pub mod bracket;
pub mod debevec;
pub mod exposure;
pub mod merge;
pub mod record;
pub mod response;
pub mod robertson;
pub mod samples;
pub mod synth;
pub mod white;

pub use align::{Shift, align};
pub use bracket::{Bracket, Photo, Warning, load_bracket};
pub use merge::{Merged, merge};
pub use response::{Calibration, Response, calibrate, weight};
