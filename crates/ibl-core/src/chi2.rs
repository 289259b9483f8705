//! Chi-square goodness-of-fit tests for direction samplers (feature `chi2`).
//!
//! The test bins the sphere around an axis in (warped polar angle, azimuth), counts where a
//! sampler's directions land, integrates the sampler's claimed pdf over each bin, and asks
//! whether the counts could have come from that pdf (Pearson's χ² with low-expectation bins
//! pooled, as in Mitsuba's `ChiSquareTest`). A sampler whose pdf disagrees with what it
//! draws — the bug that silently biases MIS — fails it.
//!
//! Bins are uniform in `b = (s / s_max)^γ` with `s = (1 − cos α)/2`: γ = 1 and `s_max = 1`
//! give equal-solid-angle bins over the sphere. Sharp lobes (Phong n = 10 000) are tested with
//! a small `s_max` (the bins cover only a cap around the axis, and everything outside it
//! forms one more bin), so that the lobe spans many bins while f32 directions still resolve
//! each bin.

use crate::Frame;
use glam::Vec3;
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// How to bin and how hard to look.
#[derive(Clone, Debug)]
pub struct Chi2Config {
    /// The binning axis (the pole of the polar coordinate).
    pub axis: Vec3,
    /// Warp exponent of the polar coordinate (1 = equal solid angle).
    pub gamma: f64,
    /// The binned cap: `s = (1 − cos α)/2` up to this value (1 = the whole sphere).
    pub s_max: f64,
    /// Bins along the polar coordinate.
    pub theta_bins: usize,
    /// Bins along the azimuth.
    pub phi_bins: usize,
    /// Number of samples drawn.
    pub samples: u32,
    /// Midpoint-rule subdivisions per bin and axis when integrating the pdf.
    pub subdivisions: usize,
    /// Significance level of the test (before correction for multiple tests).
    pub significance: f64,
    /// Number of tests run in the same suite (Šidák correction).
    pub tests_in_suite: u32,
}

impl Default for Chi2Config {
    fn default() -> Self {
        Chi2Config {
            axis: Vec3::Z,
            gamma: 1.0,
            s_max: 1.0,
            theta_bins: 20,
            phi_bins: 40,
            samples: 1_000_000,
            subdivisions: 16,
            significance: 0.01,
            tests_in_suite: 1,
        }
    }
}

/// The outcome of a test that passed.
#[derive(Clone, Debug)]
pub struct Chi2Report {
    /// The χ² statistic.
    pub statistic: f64,
    /// Degrees of freedom after pooling.
    pub dof: usize,
    /// The p-value.
    pub p_value: f64,
    /// ∫ pdf dω over the sphere, as integrated over the bins.
    pub pdf_integral: f64,
    /// Fraction of draws the sampler rejected (returned `None`).
    pub rejected: f64,
}

struct Binning {
    frame: Frame,
    gamma: f64,
    s_max: f64,
    nt: usize,
    np: usize,
}

impl Binning {
    fn bin_of(&self, d: Vec3) -> usize {
        let l = self.frame.to_local(d.normalize());
        let s = ((1.0 - l.z.clamp(-1.0, 1.0) as f64) * 0.5).clamp(0.0, 1.0);
        if s >= self.s_max && self.s_max < 1.0 {
            return self.nt * self.np; // the outside bin
        }
        let b = (s / self.s_max).powf(self.gamma);
        let phi = (l.y as f64)
            .atan2(l.x as f64)
            .rem_euclid(std::f64::consts::TAU);
        let it = ((b * self.nt as f64) as usize).min(self.nt - 1);
        let ip = ((phi / std::f64::consts::TAU * self.np as f64) as usize).min(self.np - 1);
        it * self.np + ip
    }

    /// Direction and solid-angle Jacobian dω / (db dφ) at bin coordinates (b, φ).
    fn direction(&self, b: f64, phi: f64) -> (Vec3, f64) {
        let s = self.s_max * b.powf(1.0 / self.gamma);
        // d cos / d b = 2 · s_max · (1/γ) · b^(1/γ − 1)
        let jac = 2.0 * self.s_max / self.gamma * b.powf(1.0 / self.gamma - 1.0);
        (self.at(s, phi), jac)
    }

    fn at(&self, s: f64, phi: f64) -> Vec3 {
        let cos = 1.0 - 2.0 * s;
        let sin = (4.0 * s * (1.0 - s)).max(0.0).sqrt();
        let l = Vec3::new(
            (sin * phi.cos()) as f32,
            (sin * phi.sin()) as f32,
            cos as f32,
        );
        self.frame.to_world(l)
    }
}

/// Runs the test: `sample(i)` draws the i-th direction (or `None` when the sampler rejects
/// the draw, e.g. below a surface; rejections must be accounted for in the pdf), `pdf(d)` is
/// the sampler's claimed density of a direction. Returns the report, or a message saying why
/// the sampler fails.
pub fn chi2_test(
    cfg: &Chi2Config,
    mut sample: impl FnMut(u32) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f64,
) -> Result<Chi2Report, String> {
    let bins = Binning {
        frame: Frame::from_normal(cfg.axis.normalize()),
        gamma: cfg.gamma,
        s_max: cfg.s_max.clamp(1e-12, 1.0),
        nt: cfg.theta_bins,
        np: cfg.phi_bins,
    };
    let nbins = bins.nt * bins.np + 1;
    let mut observed = vec![0f64; nbins];
    let mut rejected = 0u32;
    for i in 0..cfg.samples {
        match sample(i) {
            Some(d) if d.is_finite() && d.length_squared() > 0.0 => observed[bins.bin_of(d)] += 1.0,
            Some(d) => return Err(format!("sample {i} is not a direction: {d:?}")),
            None => rejected += 1,
        }
    }
    let mut expected = vec![0f64; nbins];
    let sub = cfg.subdivisions;
    let db = 1.0 / (bins.nt * sub) as f64;
    let dphi = std::f64::consts::TAU / (bins.np * sub) as f64;
    for it in 0..bins.nt {
        for ip in 0..bins.np {
            let mut acc = 0.0;
            for a in 0..sub {
                for c in 0..sub {
                    let b = (it * sub + a) as f64 * db + 0.5 * db;
                    let phi = (ip * sub + c) as f64 * dphi + 0.5 * dphi;
                    let (d, jac) = bins.direction(b, phi);
                    let p = pdf(d);
                    if !p.is_finite() || p < 0.0 {
                        return Err(format!("pdf({d:?}) = {p}"));
                    }
                    acc += p * jac;
                }
            }
            expected[it * bins.np + ip] = acc * db * dphi;
        }
    }
    if bins.s_max < 1.0 {
        // The outside bin, integrated in s (dω = 2 ds dφ) with a geometric grid that resolves
        // the tail next to the cap.
        let (ns, np) = (4000usize, 64usize);
        let ratio = (1.0 / bins.s_max).powf(1.0 / ns as f64);
        let mut acc = 0.0;
        for k in 0..ns {
            let (s0, s1) = (
                bins.s_max * ratio.powi(k as i32),
                bins.s_max * ratio.powi(k as i32 + 1),
            );
            for c in 0..np {
                let phi = (c as f64 + 0.5) / np as f64 * std::f64::consts::TAU;
                acc += pdf(bins.at(0.5 * (s0 + s1), phi)) * 2.0 * (s1 - s0) * std::f64::consts::TAU
                    / np as f64;
            }
        }
        expected[nbins - 1] = acc;
    }
    let pdf_integral: f64 = expected.iter().sum();
    let n = cfg.samples as f64;
    // Pool bins with small expectations; samples in a zero-pdf bin are an outright failure.
    let mut stat = 0.0;
    let mut dof = 0usize;
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    let mut order: Vec<usize> = (0..nbins).collect();
    order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    for &k in &order {
        let e = expected[k] * n;
        let o = observed[k];
        if e == 0.0 {
            if o > (n * 1e-5).max(0.0) {
                return Err(format!(
                    "{o} samples landed in bin {k}, where the pdf integrates to 0"
                ));
            }
            continue;
        }
        if e < 5.0 || pool_e > 0.0 && pool_e < 5.0 {
            pool_o += o;
            pool_e += e;
            continue;
        }
        stat += (o - e) * (o - e) / e;
        dof += 1;
    }
    if pool_e > 0.0 {
        stat += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        dof += 1;
    }
    let dof = dof.saturating_sub(1).max(1);
    let p_value = 1.0
        - ChiSquared::new(dof as f64)
            .map_err(|e| e.to_string())?
            .cdf(stat);
    let alpha = 1.0 - (1.0 - cfg.significance).powf(1.0 / cfg.tests_in_suite as f64);
    let report = Chi2Report {
        statistic: stat,
        dof,
        p_value,
        pdf_integral,
        rejected: rejected as f64 / n,
    };
    if p_value < alpha {
        return Err(format!(
            "χ² rejects the sampler: {report:?} (significance {alpha:.2e})"
        ));
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{SampleStream, warp};

    #[test]
    fn accepts_a_correct_sampler_and_rejects_a_wrong_pdf() {
        let cfg = Chi2Config {
            samples: 200_000,
            ..Default::default()
        };
        let s = |i| {
            Some(warp::square_to_cosine_hemisphere(
                SampleStream::from_seed(5, i).next_2d(),
            ))
        };
        let ok = chi2_test(&cfg, s, |d| warp::cosine_hemisphere_pdf(d.z) as f64).unwrap();
        assert!((ok.pdf_integral - 1.0).abs() < 1e-3);
        // Claiming a uniform hemisphere for a cosine sampler must fail.
        assert!(
            chi2_test(&cfg, s, |d| if d.z > 0.0 {
                warp::uniform_hemisphere_pdf() as f64
            } else {
                0.0
            })
            .is_err()
        );
    }

    #[test]
    fn warped_bins_resolve_a_sharp_lobe() {
        let axis = Vec3::new(0.3, 0.2, 0.9).normalize();
        let f = Frame::from_normal(axis);
        let n = 10_000.0f32;
        let cfg = Chi2Config {
            axis,
            gamma: 0.5,
            s_max: 20.0 / n as f64,
            samples: 300_000,
            ..Default::default()
        };
        let r = chi2_test(
            &cfg,
            |i| {
                Some(f.to_world(warp::square_to_phong_lobe(
                    SampleStream::from_seed(2, i).next_2d(),
                    n,
                )))
            },
            |d| warp::phong_lobe_pdf(d.dot(axis), n) as f64,
        )
        .unwrap();
        assert!(r.dof > 50, "lobe spans too few bins: {r:?}");
        // A lobe 10 % too wide fails.
        assert!(
            chi2_test(
                &cfg,
                |i| Some(f.to_world(warp::square_to_phong_lobe(
                    SampleStream::from_seed(2, i).next_2d(),
                    n * 0.9
                ))),
                |d| warp::phong_lobe_pdf(d.dot(axis), n) as f64,
            )
            .is_err()
        );
    }
}
