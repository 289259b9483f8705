//! Import of the Cornell Program of Computer Graphics measured BRDFs (the scattered spectral
//! samples pbrt-v2 ships, e.g. `cayman.brdf`).
//!
//! Format (text; `#` starts a comment): the number of wavelengths N, the N wavelengths in nm,
//! then records of `θi φi θs φs` (radians) and N spectral fr values. The samples are scattered
//! and isotropic, so they are interpolated as pbrt-v2's `IrregIsotropicBRDF` does: in the
//! remapped space (sin θi sin θo, Δφ/π folded to [0, 1], cos θi cos θo), which is symmetric
//! under reciprocity and under Δφ → −Δφ, the samples within a radius (0.01, grown by √2 until
//! at least three are found) are averaged with weights exp(−100 d²). `brdf-pack --from
//! cornell` tabulates that function at table nodes.
//!
//! Spectra become linear Rec.709 RGB through the CIE 1931 colour-matching functions in the
//! multi-lobe Gaussian fit of Wyman, Sloan & Shirley (2013, about 1 % from the tabulated
//! functions), integrated over the file's wavelengths and balanced so that a constant
//! spectrum maps to grey of the same luminance.

use anyhow::{Context, Result, bail};
use ibl_core::{Rgb, Vec3};
use std::path::Path;

/// One scattered sample: the remapped coordinates and the colour.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sample {
    p: Vec3,
    rgb: Rgb,
}

/// A Cornell measured BRDF: scattered isotropic samples with pbrt-v2's interpolation.
#[derive(Clone)]
pub struct CornellBrdf {
    samples: Vec<Sample>,
}

/// Piecewise Gaussian of the Wyman et al. fit.
fn g(x: f64, mu: f64, s1: f64, s2: f64) -> f64 {
    let t = (x - mu) / if x < mu { s1 } else { s2 };
    (-0.5 * t * t).exp()
}

/// CIE 1931 x̄, ȳ, z̄ at wavelength `l` nm (Wyman, Sloan & Shirley 2013, multi-lobe fit).
pub fn cie_xyz(l: f64) -> [f64; 3] {
    [
        1.056 * g(l, 599.8, 37.9, 31.0) + 0.362 * g(l, 442.0, 16.0, 26.7)
            - 0.065 * g(l, 501.1, 20.4, 26.2),
        0.821 * g(l, 568.8, 46.9, 40.5) + 0.286 * g(l, 530.9, 16.3, 31.1),
        1.217 * g(l, 437.0, 11.8, 36.0) + 0.681 * g(l, 459.0, 26.0, 13.8),
    ]
}

fn xyz_to_rgb(x: f64, y: f64, z: f64) -> [f64; 3] {
    [
        3.2406 * x - 1.5372 * y - 0.4986 * z,
        -0.9689 * x + 1.8758 * y + 0.0415 * z,
        0.0557 * x - 0.2040 * y + 1.0570 * z,
    ]
}

/// Converts spectral samples to RGB; see the module docs.
pub struct SpectrumToRgb {
    weights: Vec<[f64; 3]>,
}

impl SpectrumToRgb {
    /// Conversion weights for the given wavelengths (nm, increasing).
    pub fn new(wls: &[f64]) -> Self {
        let n = wls.len();
        // Trapezoid widths.
        let width = |i: usize| {
            if n == 1 {
                1.0
            } else if i == 0 {
                0.5 * (wls[1] - wls[0])
            } else if i == n - 1 {
                0.5 * (wls[n - 1] - wls[n - 2])
            } else {
                0.5 * (wls[i + 1] - wls[i - 1])
            }
        };
        let xyz: Vec<[f64; 3]> = (0..n)
            .map(|i| cie_xyz(wls[i]).map(|c| c * width(i)))
            .collect();
        let ysum: f64 = xyz.iter().map(|c| c[1]).sum();
        let white = {
            let s = xyz
                .iter()
                .fold([0.0; 3], |a, c| [a[0] + c[0], a[1] + c[1], a[2] + c[2]]);
            xyz_to_rgb(s[0] / ysum, s[1] / ysum, s[2] / ysum)
        };
        let weights = xyz
            .iter()
            .map(|c| {
                let rgb = xyz_to_rgb(c[0] / ysum, c[1] / ysum, c[2] / ysum);
                [0, 1, 2].map(|k| rgb[k] / white[k])
            })
            .collect();
        SpectrumToRgb { weights }
    }

    /// RGB of a spectrum sampled at the wavelengths given to [`SpectrumToRgb::new`]
    /// (negative channels clamped to 0).
    pub fn convert(&self, values: &[f64]) -> Rgb {
        let mut acc = [0.0f64; 3];
        for (w, v) in self.weights.iter().zip(values) {
            for k in 0..3 {
                acc[k] += w[k] * v;
            }
        }
        Rgb::new(acc[0] as f32, acc[1] as f32, acc[2] as f32).max(Rgb::ZERO)
    }
}

/// pbrt-v2's `BRDFRemap`.
fn remap(wi: Vec3, wo: Vec3) -> Vec3 {
    let sin = |w: Vec3| (w.x * w.x + w.y * w.y).sqrt();
    let phi = |w: Vec3| w.y.atan2(w.x);
    let mut dphi = (phi(wi) - phi(wo)).rem_euclid(std::f32::consts::TAU);
    if dphi > std::f32::consts::PI {
        dphi = std::f32::consts::TAU - dphi;
    }
    Vec3::new(sin(wi) * sin(wo), dphi / std::f32::consts::PI, wi.z * wo.z)
}

fn dir(theta: f64, phi: f64) -> Vec3 {
    Vec3::new(
        (theta.sin() * phi.cos()) as f32,
        (theta.sin() * phi.sin()) as f32,
        theta.cos() as f32,
    )
}

impl CornellBrdf {
    /// Reads a Cornell `.brdf` file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read Cornell BRDF {}", path.display()))?;
        Self::parse(&text)
            .with_context(|| format!("{} is not a valid Cornell .brdf file", path.display()))
    }

    /// Parses the text of a Cornell `.brdf` file.
    pub fn parse(text: &str) -> Result<Self> {
        let mut values = Vec::new();
        for (ln, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("");
            for tok in line.split_whitespace() {
                let v: f64 = tok
                    .parse()
                    .with_context(|| format!("line {}: {tok:?} is not a number", ln + 1))?;
                if !v.is_finite() {
                    bail!("line {}: {tok} is not finite", ln + 1);
                }
                values.push(v);
            }
        }
        let Some(&nw) = values.first() else {
            bail!("no data");
        };
        if nw.fract() != 0.0 || !(1.0..=10_000.0).contains(&nw) {
            bail!("wavelength count {nw} is not a positive integer");
        }
        let nw = nw as usize;
        if values.len() < 1 + nw {
            bail!("{} numbers, too few for {nw} wavelengths", values.len());
        }
        let rest = values.len() - 1 - nw;
        if rest == 0 || !rest.is_multiple_of(4 + nw) {
            bail!(
                "{rest} numbers after the wavelengths do not form records of 4 angles + {nw} values"
            );
        }
        let wls = &values[1..1 + nw];
        let conv = SpectrumToRgb::new(wls);
        let mut samples = Vec::with_capacity(rest / (4 + nw));
        for (k, rec) in values[1 + nw..].chunks_exact(4 + nw).enumerate() {
            let (ti, pi, to, po) = (rec[0], rec[1], rec[2], rec[3]);
            let limit = std::f64::consts::FRAC_PI_2 + 1e-3;
            if !(0.0..=limit).contains(&ti) || !(0.0..=limit).contains(&to) {
                bail!("record {k}: polar angles {ti}, {to} are outside [0, π/2]");
            }
            samples.push(Sample {
                p: remap(dir(ti, pi), dir(to, po)),
                rgb: conv.convert(&rec[4..]),
            });
        }
        Ok(CornellBrdf { samples })
    }

    /// Number of measured samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there are no samples (never, after a successful parse).
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// fr(ωi, ωo) by pbrt-v2's scattered-data interpolation (no hemisphere test).
    pub fn eval(&self, wi: Vec3, wo: Vec3) -> Rgb {
        let m = remap(wi, wo);
        let d2: Vec<f32> = self
            .samples
            .iter()
            .map(|s| (s.p - m).length_squared())
            .collect();
        // The smallest radius 0.01·√2^k holding at least three samples (or beyond 1.5).
        let mut r = 0.01f32;
        loop {
            let found = d2.iter().filter(|&&d| d <= r * r).count();
            if found > 2 || r > 1.5 {
                break;
            }
            r *= std::f32::consts::SQRT_2;
        }
        let (mut v, mut w) = (Rgb::ZERO, 0.0f32);
        for (s, &d) in self.samples.iter().zip(&d2) {
            if d <= r * r {
                let k = (-100.0 * d).exp();
                v += s.rgb * k;
                w += k;
            }
        }
        if w > 0.0 { v / w } else { Rgb::ZERO }
    }
}

/// A summary, not the samples.
impl std::fmt::Debug for CornellBrdf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CornellBrdf")
            .field("samples", &self.samples.len())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_spectrum_is_grey_and_primaries_have_hue() {
        let wls: Vec<f64> = (0..31).map(|i| 400.0 + 10.0 * i as f64).collect();
        let c = SpectrumToRgb::new(&wls);
        let grey = c.convert(&[0.5; 31]);
        assert!(
            (grey - Rgb::splat(0.5)).abs().max_element() < 1e-5,
            "{grey}"
        );
        let red: Vec<f64> = wls
            .iter()
            .map(|&l| if l >= 600.0 { 1.0 } else { 0.0 })
            .collect();
        let r = c.convert(&red);
        assert!(r.x > 3.0 * r.y && r.x > 3.0 * r.z, "{r}");
        let blue: Vec<f64> = wls
            .iter()
            .map(|&l| if l <= 470.0 { 1.0 } else { 0.0 })
            .collect();
        let b = c.convert(&blue);
        assert!(b.z > 3.0 * b.x && b.z > b.y, "{b}");
    }

    #[test]
    fn parses_and_interpolates_a_known_function() {
        // fr = 0.1 + 0.2·cosθi·cosθo (grey), sampled on a coarse grid of directions.
        let mut text = String::from("# test\n2\n500 600\n");
        for a in 0..8 {
            for b in 0..8 {
                for c in 0..6 {
                    let (ti, to) = (a as f64 * 0.2, b as f64 * 0.2);
                    let po = c as f64 * 0.6;
                    let v = 0.1 + 0.2 * ti.cos() * to.cos();
                    text += &format!("{ti} 0 {to} {po} {v} {v}\n");
                }
            }
        }
        let brdf = CornellBrdf::parse(&text).unwrap();
        assert_eq!(brdf.len(), 8 * 8 * 6);
        let wi = dir(0.4, 0.0);
        let wo = dir(0.6, 1.2);
        let want = 0.1 + 0.2 * 0.4f32.cos() * 0.6f32.cos();
        // A weighted average of neighbours: close, not exact, where fr varies between them.
        assert!(
            (brdf.eval(wi, wo).y - want).abs() < 5e-3,
            "{}",
            brdf.eval(wi, wo)
        );
        // Reciprocal by construction.
        assert!((brdf.eval(wi, wo) - brdf.eval(wo, wi)).abs().max_element() < 1e-6);
        for bad in [
            "",
            "2\n500 600\n0 0 0",
            "x",
            "2.5\n1 2",
            "2\n500 600\n3 0 0 0 1 1\n",
        ] {
            assert!(CornellBrdf::parse(bad).is_err(), "{bad:?}");
        }
    }
}
