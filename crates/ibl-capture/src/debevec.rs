//! Debevec & Malik 1997, "Recovering High Dynamic Range Radiance Maps from Photographs":
//! find g = ln f at the 256 knots and ln E_i of each sample pixel minimising
//!
//! Σ_ij [w(Z_ij) (g(Z_ij) − ln E_i − ln X_j)]² + λ² Σ_z [w̃(z) g''(z)]² + g(128)²,
//!
//! with w the merge weight (zero at the clip ends) and w̃ = max(w, 0.05) so that the ends of
//! the curve, which no data term reaches, are extrapolated smoothly instead of left free.
//!
//! The solve: the normal equations of this least-squares problem have the block form
//! [[G, C], [Cᵀ, D]] with D diagonal (each ln E_i meets only its own pixel's terms), so the
//! ln E_i are eliminated exactly (Schur complement S = G − C D⁻¹ Cᵀ, 256×256, symmetric
//! positive definite once g(128) is pinned) and S is factored by Cholesky (`nalgebra`). That is
//! the same minimiser as the paper's SVD of the full (N·P + 255) × (256 + N) system, at a
//! fraction of the cost; the conditioning is fine in f64 (weights are O(1), λ O(10)).
//!
//! λ is scaled by √(data weight / 256), so that it sets the balance between the smoothness
//! of a knot and the data that knot sees whatever the number of samples: without that, more
//! samples mean a rougher curve. λ = 100 was chosen on a 7-photo 2-stop JPEG bracket of a
//! Poly Haven map (worst knot error over codes 32..=223, three channels: 2.8–4.0 % at λ = 10,
//! 1.3 % at 30, 0.7–0.9 % at 100, 1.6–2.6 % at 300, 8–10 % at 1000; Robertson's smoothing:
//! 11–13 %, 4.1–4.5 %, 0.4–1.1 %, 0.5–1.2 %, 5–6 %).

use crate::response::{KNOTS, weight};
use crate::samples::Samples;
use anyhow::{Result, bail};
use nalgebra::{DMatrix, DVector};

/// The floor of the smoothness weight, relative to the mid-range data weight 1.
const SMOOTH_FLOOR: f64 = 0.05;

/// Adds the normal equations of the smoothness rows λ' w̃(z) (g(z−1) − 2 g(z) + g(z+1)) for
/// z = 1..=254, with λ' = λ √(data weight / 256) (see the module docs).
pub(crate) fn smoothness(a: &mut DMatrix<f64>, lambda: f64, data_weight: f64) {
    let scale = lambda * (data_weight / KNOTS as f64).sqrt();
    for z in 1..KNOTS - 1 {
        let k = scale * weight(z as u16, 255).max(SMOOTH_FLOOR);
        let v = [(z - 1, k), (z, -2.0 * k), (z + 1, k)];
        for &(i, vi) in &v {
            for &(j, vj) in &v {
                a[(i, j)] += vi * vj;
            }
        }
    }
}

/// Solves for f = exp(g) at the knots, normalised so that f(128) = 1.
pub fn solve(samples: &Samples, lambda: f64) -> Result<Vec<f64>> {
    if samples.codes.len() < 2 {
        bail!(
            "only {} pixel(s) are within the trusted range in two photos or more",
            samples.codes.len()
        );
    }
    let n = KNOTS;
    let mut s = DMatrix::<f64>::zeros(n, n);
    let mut rhs = DVector::<f64>::zeros(n);
    let mut rows = 0.0;
    let ln_x: Vec<f64> = samples.exposures.iter().map(|x| x.ln()).collect();
    for pixel in &samples.codes {
        // This pixel's data terms: (knot, w², ln X).
        let terms: Vec<(usize, f64, f64)> = pixel
            .iter()
            .zip(&ln_x)
            .map(|(&z, &l)| (z as usize, weight(z as u16, 255).powi(2), l))
            .filter(|t| t.1 > 0.0)
            .collect();
        let d: f64 = terms.iter().map(|t| t.1).sum();
        rows += d;
        let be: f64 = -terms.iter().map(|t| t.1 * t.2).sum::<f64>();
        for &(z, q, l) in &terms {
            s[(z, z)] += q;
            rhs[z] += q * l;
            // Eliminating ln E_i: S −= c cᵀ / D and rhs −= c · bE / D, with c_z = −q_z.
            rhs[z] += q * be / d;
            for &(z2, q2, _) in &terms {
                s[(z, z2)] -= q * q2 / d;
            }
        }
    }
    smoothness(&mut s, lambda, rows);
    s[(128, 128)] += 1.0;
    let Some(chol) = s.cholesky() else {
        bail!("the least-squares system is singular (too few distinct codes in the bracket)");
    };
    let g = chol.solve(&rhs);
    if g.iter().any(|v| !v.is_finite()) {
        bail!("the least-squares solution is not finite");
    }
    let g128 = g[128];
    Ok(g.iter().map(|&v| (v - g128).exp()).collect())
}
