//! How an image was merged, as header attributes of the output (EXR header attributes, or
//! `.hdr` header variables; see `ibl_image::Attributes`):
//!
//! | name | type | content |
//! |---|---|---|
//! | `ibl:exposures` | text | the photos' relative exposures X = t·(ISO/100)/N², shortest first, comma-separated |
//! | `ibl:response` | text | where the response came from: `debevec`, `robertson`, `file NAME`, `linear` |
//! | `ibl:response_r`, `_g`, `_b` | text | f(z) at the 256 knots, comma-separated (the response file's columns) |
//! | `ibl:clipped_px`, `ibl:dark_px` | int | pixels no photo measured (see [`crate::merge`]) |
//! | `ibl:shifts` | text | with `--align`: `dx,dy` per photo, `;`-separated, shortest first |
//! | `ibl:white_gains` | text | with `--white`: the R,G,B gains applied |

use crate::align::Shift;
use crate::response::{KNOTS, Response};
use anyhow::{Context, Result, bail};
use ibl_image::{AttrValue, Attributes};

/// What a merge did, for the output's header.
#[derive(Clone, Debug)]
pub struct Record<'a> {
    /// Relative exposures, shortest first.
    pub exposures: &'a [f64],
    /// The response used.
    pub response: &'a Response,
    /// Where it came from (`debevec`, `robertson`, `file NAME`, `linear`).
    pub source: String,
    /// Clipped and dark pixel counts.
    pub clipped: usize,
    /// Pixels dark in every photo.
    pub dark: usize,
    /// Alignment shifts, if the photos were aligned.
    pub shifts: Option<&'a [Shift]>,
    /// White-balance gains, if applied.
    pub white_gains: Option<[f32; 3]>,
}

fn list(v: impl IntoIterator<Item = String>, sep: &str) -> String {
    v.into_iter().collect::<Vec<_>>().join(sep)
}

impl Record<'_> {
    /// The attributes (names and formats in the module docs).
    pub fn attributes(&self) -> Result<Attributes> {
        let mut a = Attributes::new();
        let text = |s: String| AttrValue::Text(s);
        a.set(
            "ibl:exposures",
            text(list(self.exposures.iter().map(|x| format!("{x:e}")), ",")),
        )?;
        a.set("ibl:response", text(self.source.clone()))?;
        for (c, name) in ["ibl:response_r", "ibl:response_g", "ibl:response_b"]
            .iter()
            .enumerate()
        {
            let curve = &self.response.curves[c];
            a.set(
                name,
                text(list(curve.iter().map(|f| format!("{f:.5e}")), ",")),
            )?;
        }
        let count = |n: usize| AttrValue::Int(n.min(i32::MAX as usize) as i32);
        a.set("ibl:clipped_px", count(self.clipped))?;
        a.set("ibl:dark_px", count(self.dark))?;
        if let Some(s) = self.shifts {
            let v = s.iter().map(|s| format!("{},{}", s.dx, s.dy));
            a.set("ibl:shifts", text(list(v, ";")))?;
        }
        if let Some(g) = self.white_gains {
            a.set(
                "ibl:white_gains",
                text(list(g.iter().map(|g| g.to_string()), ",")),
            )?;
        }
        Ok(a)
    }
}

/// The response recorded in a merged file's attributes (to re-use it: `--response` takes the
/// same numbers as a CSV file, [`Response::to_csv`]).
pub fn response_from(attrs: &Attributes) -> Result<Response> {
    let mut curves: [Vec<f64>; 3] = Default::default();
    for (c, name) in ["ibl:response_r", "ibl:response_g", "ibl:response_b"]
        .iter()
        .enumerate()
    {
        let t = attrs
            .text(name)
            .with_context(|| format!("no {name} attribute"))?;
        curves[c] = t
            .split(',')
            .map(|v| v.parse::<f64>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("{name}: not a list of numbers"))?;
        if curves[c].len() != KNOTS {
            bail!("{name}: {} values, expected {KNOTS}", curves[c].len());
        }
    }
    Ok(Response { curves })
}
