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
//!
//! ```
//! use ibl_capture::{Response, bracket::from_codes, merge};
//! use ibl_image::{CodeData, Codes};
//! // Three pixels 7 stops apart, photographed by a linear 8-bit camera at exposures 1/8, 1, 8.
//! let radiance = [0.02f64, 0.3, 2.5];
//! let photo = |x: f64| {
//!     let codes = radiance.iter().flat_map(|v| [(255.0 * (v * x).min(1.0)).round() as u8; 3]);
//!     (Codes { width: 3, height: 1, data: CodeData::U8(codes.collect()) }, x)
//! };
//! let bracket = from_codes(vec![photo(0.125), photo(1.0), photo(8.0)])?;
//! let merged = merge(&bracket, &Response::linear(), &[])?;
//! // Each pixel comes back from the photos that saw it unclipped, to within their rounding.
//! for (x, v) in radiance.iter().enumerate() {
//!     let e = merged.image.get(x, 0).x as f64;
//!     assert!((e / v - 1.0).abs() < 0.03, "pixel {x}: {e} vs {v}");
//! }
//! assert_eq!((merged.clipped, merged.dark), (0, 0));
//! # Ok::<(), anyhow::Error>(())
//! ```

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
