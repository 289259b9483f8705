//! Robertson, Borman & Stevenson 2003, "Estimation-theoretic approach to dynamic range
//! enhancement using multiple exposures": alternate the maximum-likelihood radiance of each
//! sample pixel given the response,
//!
//! E_i = Σ_j w(Z_ij) X_j f(Z_ij) / Σ_j w(Z_ij) X_j²,
//!
//! and the response given the radiances, f̂(m) = mean of E_i X_j over the samples with
//! Z_ij = m; normalise f(128) = 1 after each round. Starts from a linear response.
//!
//! One change to the paper: f̂ is smoothed before the next round. When every exposure ratio of
//! a bracket is the same r (the usual ±k EV bracket), a response modulated by any function
//! periodic in ln f with period ln r fits the data exactly, and the plain iteration keeps
//! whatever such ripple its start had (±20 % on a 2-stop bracket, measured). The smoothing
//! is the same prior as Debevec's: ln f is the weighted least-squares fit to ln f̂ (weights:
//! sample count × w) plus λ² Σ [w̃(z) (ln f)''(z)]², solved as one 256×256 SPD system
//! (`nalgebra` Cholesky); knots no sample reached are filled by the same fit.

use crate::debevec::smoothness;
use crate::response::{KNOTS, weight};
use crate::samples::Samples;
use anyhow::{Result, bail};
use nalgebra::{DMatrix, DVector};

/// Runs at most `iterations` rounds (stops once no knot changes by more than 1e-6
/// relatively) with smoothness weight `lambda` (as Debevec's), and returns f at the knots.
pub fn solve(samples: &Samples, iterations: usize, lambda: f64) -> Result<Vec<f64>> {
    if samples.codes.len() < 2 {
        bail!(
            "only {} pixel(s) are within the trusted range in two photos or more",
            samples.codes.len()
        );
    }
    let x = &samples.exposures;
    let w: Vec<f64> = (0..KNOTS).map(|z| weight(z as u16, 255)).collect();
    let mut f: Vec<f64> = (0..KNOTS).map(|z| z as f64 / 128.0).collect();
    for _ in 0..iterations.max(1) {
        let mut sum = vec![0.0f64; KNOTS];
        let mut count = vec![0usize; KNOTS];
        for pixel in &samples.codes {
            let (mut num, mut den) = (0.0, 0.0);
            for (&z, &xj) in pixel.iter().zip(x) {
                let wz = w[z as usize];
                num += wz * xj * f[z as usize];
                den += wz * xj * xj;
            }
            if den <= 0.0 || num <= 0.0 {
                continue;
            }
            let e = num / den;
            for (&z, &xj) in pixel.iter().zip(x) {
                sum[z as usize] += e * xj;
                count[z as usize] += 1;
            }
        }
        let next = smooth(&sum, &count, &w, lambda)?;
        let change = next
            .iter()
            .zip(&f)
            .map(|(a, b)| (a - b).abs() / b.abs().max(1e-9))
            .fold(0.0f64, f64::max);
        f = next;
        if change < 1e-6 {
            break;
        }
    }
    Ok(f)
}

/// The smoothed response from the per-knot sums and counts, normalised to f(128) = 1.
fn smooth(sum: &[f64], count: &[usize], w: &[f64], lambda: f64) -> Result<Vec<f64>> {
    let mut a = DMatrix::<f64>::zeros(KNOTS, KNOTS);
    let mut b = DVector::<f64>::zeros(KNOTS);
    let mut rows = 0.0;
    for z in 0..KNOTS {
        let q = count[z] as f64 * w[z];
        if q > 0.0 && sum[z] > 0.0 {
            a[(z, z)] += q;
            b[z] += q * (sum[z] / count[z] as f64).ln();
            rows += q;
        }
    }
    if rows <= 0.0 {
        bail!("no sample is within the trusted range");
    }
    smoothness(&mut a, lambda, rows);
    let Some(chol) = a.cholesky() else {
        bail!("the smoothing system is singular (too few distinct codes in the bracket)");
    };
    let h = chol.solve(&b);
    let h128 = h[128];
    let f: Vec<f64> = h.iter().map(|&v| (v - h128).exp()).collect();
    if f.iter().any(|v| !v.is_finite()) {
        bail!("the response is not finite");
    }
    Ok(f)
}
