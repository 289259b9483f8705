//! The camera response: for each channel, the relative exposure f(z) that produced code z,
//! tabulated at 256 knots over the code range (8-bit codes index it directly; 16-bit codes
//! interpolate between knots at z·255/65535).
//!
//! Recovered responses are known only up to a scale per channel; both methods fix it by
//! f(128) = 1 (Debevec's g(128) = 0), so code 128 means "relative exposure 1" in each channel.
//!
//! The response file (`--response`, `--save-response`) is CSV: optional `#` comment lines, a
//! header `code,r,g,b`, then 256 rows `z,f_r(z),f_g(z),f_b(z)` for z = 0..=255 in order, with
//! f the *linear* relative exposure (≥ 0, finite). Linear rather than log because a linear
//! camera's f(0) = 0 has no logarithm, and because OpenCV's `CalibrateDebevec` returns the
//! same quantity (its 256×1×3 response), so curves can be compared directly.

use crate::bracket::Bracket;
use anyhow::{Context, Result, bail};
use std::path::Path;

/// Knots of a response table.
pub const KNOTS: usize = 256;
/// Codes at or below this fraction of full scale are too dark to trust: weight 0.
pub const DARK: f64 = 3.0 / 255.0;
/// Codes at or above this fraction of full scale may be clipped: weight 0. Below 255 on
/// purpose: JPEG ringing and chroma rounding turn a clipped 255 into 251..254.
pub const CLIP: f64 = 250.0 / 255.0;

/// The merge and calibration weight of a code: a hat over (DARK, CLIP) with its peak (1) at
/// the middle and **zero** at and beyond both ends, so clipped and black codes never leak
/// into a merge.
pub fn weight(code: u16, max_code: u16) -> f64 {
    let p = code as f64 / max_code as f64;
    if p <= DARK || p >= CLIP {
        return 0.0;
    }
    let mid = 0.5 * (DARK + CLIP);
    let half = 0.5 * (CLIP - DARK);
    1.0 - (p - mid).abs() / half
}

/// Whether a code is at the clipped end (weight 0 because it may be saturated).
pub fn is_clipped(code: u16, max_code: u16) -> bool {
    code as f64 / max_code as f64 >= CLIP
}

/// A per-channel camera response, f(z) linear relative exposure at [`KNOTS`] knots.
#[derive(Clone, Debug, PartialEq)]
pub struct Response {
    /// f for R, G, B, each [`KNOTS`] long.
    pub curves: [Vec<f64>; 3],
}

/// How to obtain a response from a bracket.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Calibration {
    /// Debevec & Malik 1997: least squares on log exposure with a smoothness term of weight
    /// `lambda` (relative to a data term of weight 1 at mid-range).
    Debevec {
        /// Smoothness weight.
        lambda: f64,
    },
    /// Robertson, Borman & Stevenson 2003: alternating estimates of radiance and response.
    Robertson {
        /// Iterations at most (stops earlier once the response changes by < 1e-6).
        iterations: usize,
        /// Weight of the smoothing between iterations (as Debevec's `lambda`).
        lambda: f64,
    },
}

impl Calibration {
    /// The method's short name (`debevec`, `robertson`).
    pub fn name(&self) -> &'static str {
        match self {
            Calibration::Debevec { .. } => "debevec",
            Calibration::Robertson { .. } => "robertson",
        }
    }
}

/// Recovers the response from the bracket's own pixels.
pub fn calibrate(bracket: &Bracket, method: Calibration) -> Result<Response> {
    let mut curves: [Vec<f64>; 3] = Default::default();
    for (c, curve) in curves.iter_mut().enumerate() {
        // Debevec's system grows with the samples (it needs N·(P−1) ≳ 256 equations);
        // Robertson's iterations are linear in them, so it takes many more.
        let p = bracket.photos.len();
        *curve = match method {
            Calibration::Debevec { lambda } => {
                let per_bin = 64usize.div_ceil(p - 1).max(8);
                crate::debevec::solve(&crate::samples::stratified(bracket, c, per_bin), lambda)
            }
            Calibration::Robertson { iterations, lambda } => {
                let s = crate::samples::stratified(bracket, c, 64);
                crate::robertson::solve(&s, iterations, lambda)
            }
        }
        .with_context(|| {
            let ch = ["red", "green", "blue"][c];
            format!("cannot recover the {ch} response ({})", method.name())
        })?;
    }
    Ok(Response { curves })
}

impl Response {
    /// A linear camera: f(z) = z / 255 at the knots (1 = full scale), for linear 16-bit input.
    pub fn linear() -> Response {
        let c: Vec<f64> = (0..KNOTS).map(|z| z as f64 / 255.0).collect();
        Response {
            curves: [c.clone(), c.clone(), c],
        }
    }

    /// f of channel `c` at every code 0..=max_code: the knots for 8-bit codes, linear
    /// interpolation between them for 16-bit ones.
    pub fn table(&self, c: usize, max_code: u16) -> Vec<f32> {
        let f = &self.curves[c];
        if max_code as usize == KNOTS - 1 {
            return f.iter().map(|&v| v as f32).collect();
        }
        (0..=max_code as usize)
            .map(|z| {
                let p = z as f64 * (KNOTS - 1) as f64 / max_code as f64;
                let i = (p.floor() as usize).min(KNOTS - 2);
                let t = p - i as f64;
                (f[i] * (1.0 - t) + f[i + 1] * t) as f32
            })
            .collect()
    }

    /// The response as CSV text (the format in the module docs).
    pub fn to_csv(&self) -> String {
        let mut s = String::from(
            "# ibl camera response: linear relative exposure f(z) per 8-bit code z\ncode,r,g,b\n",
        );
        for z in 0..KNOTS {
            let [r, g, b] = [0, 1, 2].map(|c| self.curves[c][z]);
            s.push_str(&format!("{z},{r:e},{g:e},{b:e}\n"));
        }
        s
    }

    /// Parses the CSV format; errors name the line and say what is wrong.
    pub fn from_csv(text: &str) -> Result<Response> {
        let mut curves: [Vec<f64>; 3] = Default::default();
        let mut header = false;
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            if !header {
                if line.replace(' ', "") != "code,r,g,b" {
                    bail!("line {}: expected the header `code,r,g,b`", n + 1);
                }
                header = true;
                continue;
            }
            let v: Vec<&str> = line.split(',').map(str::trim).collect();
            let z = curves[0].len();
            if v.len() != 4 || v[0].parse::<usize>().ok() != Some(z) {
                bail!("line {}: expected `{z},f_r,f_g,f_b`", n + 1);
            }
            for c in 0..3 {
                let f: f64 = v[c + 1]
                    .parse()
                    .ok()
                    .filter(|f: &f64| f.is_finite() && *f >= 0.0)
                    .with_context(|| {
                        format!("line {}: {:?} is not a finite number ≥ 0", n + 1, v[c + 1])
                    })?;
                curves[c].push(f);
            }
            if z + 1 > KNOTS {
                bail!("line {}: more than {KNOTS} rows", n + 1);
            }
        }
        if curves[0].len() != KNOTS {
            bail!(
                "{} rows of codes, expected {KNOTS} (0..=255)",
                curves[0].len()
            );
        }
        if curves.iter().any(|c| c[128] <= 0.0) {
            bail!("f(128) must be > 0 in every channel");
        }
        Ok(Response { curves })
    }

    /// Loads a response file.
    pub fn load(path: &Path) -> Result<Response> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read the response file {}", path.display()))?;
        Response::from_csv(&text).with_context(|| format!("response file {}", path.display()))
    }

    /// Writes the response file atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = self.to_csv();
        ibl_atomic::write_atomically(path, |f| {
            use std::io::Write;
            f.write_all(text.as_bytes())?;
            Ok(())
        })
        .with_context(|| format!("cannot write the response file {}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_zero_at_both_clip_ends_and_peak_in_the_middle() {
        assert_eq!(weight(0, 255), 0.0);
        assert_eq!(weight(3, 255), 0.0);
        assert!(weight(4, 255) > 0.0);
        assert!(weight(249, 255) > 0.0);
        assert_eq!(weight(250, 255), 0.0);
        assert_eq!(weight(255, 255), 0.0);
        assert_eq!(weight(65535, 65535), 0.0);
        // The peak is half-way between the ends, code 126.5 of 255.
        assert!((weight(32511, 65535) - 1.0).abs() < 1e-3);
        assert!(is_clipped(251, 255) && !is_clipped(249, 255));
    }

    #[test]
    fn csv_round_trips_and_bad_files_name_the_line() {
        let mut r = Response::linear();
        r.curves[1][7] = 0.123456789;
        let back = Response::from_csv(&r.to_csv()).unwrap();
        assert_eq!(back, r);
        let text = r.to_csv().replace("\n7,", "\n8,");
        let e = format!("{:#}", Response::from_csv(&text).unwrap_err());
        assert!(e.contains("line 10"), "{e}");
        let text = r.to_csv().replace("\n200,", "\n200,-");
        assert!(Response::from_csv(&text).is_err());
        let short: String = r
            .to_csv()
            .lines()
            .take(100)
            .map(|l| format!("{l}\n"))
            .collect();
        assert!(Response::from_csv(&short).is_err());
    }

    #[test]
    fn sixteen_bit_tables_interpolate_the_knots() {
        let r = Response::linear();
        let t = r.table(0, 65535);
        assert_eq!(t.len(), 65536);
        assert!((t[65535] - 1.0).abs() < 1e-6 && t[0] == 0.0);
        assert!((t[32768] as f64 - 32768.0 / 65535.0).abs() < 1e-6);
    }
}
