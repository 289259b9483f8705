//! Piecewise-constant distributions in 1D and 2D (pbrt's `Distribution1D/2D`), the workhorse
//! of environment-map and tabulated-BRDF importance sampling.
//!
//! A distribution over `n` equal bins of [0, 1) with bin weights `f[i] ≥ 0` has the density
//! `p(x) = f[i] / (Σf / n)` on bin `i`. Sampling inverts the CDF with a binary search
//! (O(log n), but started from a guide table so that it touches one or two CDF entries on
//! average); the density of any point is O(1), and the two agree exactly, which multiple
//! importance sampling relies on.

use glam::Vec2;

/// A piecewise-constant density over [0, 1) with `n` equal bins.
#[derive(Clone, Debug)]
pub struct Distribution1D {
    /// Number of bins. (The weights themselves are not kept: the CDF holds all a draw and
    /// a pmf need, and a 4096×2048 map's rows would spend 32 MiB on them.)
    n: usize,
    /// `cdf[0] = 0`, `cdf[n] = 1`, non-decreasing.
    cdf: Vec<f32>,
    /// `guide[k]` = how many CDF entries are ≤ k/n, for k = 0..=n: the answer of the search
    /// for a `u` in [k/n, (k+1)/n) lies between `guide[k]` and `guide[k+1]` (Chen and Asau's
    /// guide table; the inversion, and so every sample, is exactly the plain binary search's).
    guide: Vec<u32>,
    /// ∫₀¹ f = Σf / n.
    integral: f64,
}

impl Distribution1D {
    /// Builds the distribution of the given non-negative weights. Non-finite or negative
    /// weights count as 0. If every weight is 0, the distribution is uniform (so a sampler
    /// built from an all-black map still returns valid directions) and [`Self::integral`]
    /// reports 0.
    ///
    /// # Panics
    /// If `func` is empty.
    pub fn new(func: &[f32]) -> Self {
        assert!(!func.is_empty(), "Distribution1D needs at least one bin");
        let n = func.len();
        let func: Vec<f32> = func
            .iter()
            .map(|&f| if f.is_finite() && f > 0.0 { f } else { 0.0 })
            .collect();
        let mut cdf = Vec::with_capacity(n + 1);
        cdf.push(0.0f32);
        let mut acc = 0.0f64;
        for &f in &func {
            acc += f as f64;
            cdf.push(acc as f32);
        }
        let total = acc;
        if total > 0.0 {
            let inv = 1.0 / total;
            let mut acc = 0.0f64;
            for (i, &f) in func.iter().enumerate() {
                acc += f as f64;
                cdf[i + 1] = (acc * inv) as f32;
            }
        } else {
            for (i, c) in cdf.iter_mut().enumerate() {
                *c = i as f32 / n as f32;
            }
        }
        cdf[n] = 1.0;
        let mut guide = Vec::with_capacity(n + 1);
        let mut count = 0usize;
        for k in 0..=n {
            let t = k as f32 / n as f32;
            while count < cdf.len() && cdf[count] <= t {
                count += 1;
            }
            guide.push(count as u32);
        }
        Distribution1D {
            n,
            cdf,
            guide,
            integral: total / n as f64,
        }
    }

    /// Number of bins.
    #[inline]
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false: a distribution has at least one bin.
    #[inline]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// ∫₀¹ f(x) dx (0 for an all-zero function).
    #[inline]
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// The bin containing `u`: the `i` with `cdf[i] ≤ u < cdf[i+1]`, skipping empty bins.
    #[inline]
    fn find(&self, u: f32) -> usize {
        let n = self.n;
        let k = ((u * n as f32) as usize).min(n - 1);
        let (lo, hi) = (self.guide[k] as usize, self.guide[k + 1] as usize);
        // The guide's bounds hold unless rounding put `u` across a k/n boundary (or u is out
        // of [0, 1)): check them, and fall back to the whole search then.
        let i = if (lo == 0 || self.cdf[lo - 1] <= u) && (hi >= self.cdf.len() || self.cdf[hi] > u)
        {
            lo + self.cdf[lo..hi].partition_point(|&c| c <= u)
        } else {
            self.cdf.partition_point(|&c| c <= u)
        };
        i.saturating_sub(1).min(n - 1)
    }

    /// Probability of bin `i` (discrete sampling).
    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.cdf[i + 1] - self.cdf[i]
    }

    /// Asks the CPU to bring what [`Self::pmf`]`(i)` reads into cache (a hint: no effect on
    /// any value, never faults).
    #[inline]
    pub fn prefetch_pmf(&self, i: usize) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: prefetching is a hint and never faults, whatever the address.
        unsafe {
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            _mm_prefetch::<_MM_HINT_T0>(self.cdf.as_ptr().wrapping_add(i).cast());
        }
    }

    /// Samples a bin: returns `(index, pmf, u_remapped)` where `u_remapped` in [0, 1) is the
    /// position of `u` inside the chosen bin's CDF step, reusable as a fresh uniform sample.
    #[inline]
    pub fn sample_discrete(&self, u: f32) -> (usize, f32, f32) {
        let i = self.find(u);
        let pmf = self.pmf(i);
        let du = if pmf > 0.0 {
            ((u - self.cdf[i]) / pmf).clamp(0.0, crate::ONE_MINUS_EPSILON)
        } else {
            0.5
        };
        (i, pmf, du)
    }

    /// Samples a point of [0, 1): returns `(x, pdf(x), bin)`.
    #[inline]
    pub fn sample_continuous(&self, u: f32) -> (f32, f32, usize) {
        let (i, _, du) = self.sample_discrete(u);
        let x = ((i as f32 + du) / self.n as f32).min(crate::ONE_MINUS_EPSILON);
        (x, self.pdf_bin(i), i)
    }

    /// Density of bin `i` with respect to x ∈ [0, 1).
    #[inline]
    pub fn pdf_bin(&self, i: usize) -> f32 {
        self.pmf(i) * self.n as f32
    }

    /// Density at `x` ∈ [0, 1) (points outside are clamped to the end bins).
    #[inline]
    pub fn pdf(&self, x: f32) -> f32 {
        let n = self.n;
        let i = ((x * n as f32) as isize).clamp(0, n as isize - 1) as usize;
        self.pdf_bin(i)
    }
}

/// [`Distribution1D::sample_discrete`] of `N` lanes at once, lane `l` drawing from `d[l]` with
/// `u[l]`: the same `(index, pmf, u_remapped)`, bit for bit, lane by lane.
///
/// Why: one draw is a chain of dependent loads (guide entry → CDF entries → bin) with a
/// data-dependent search loop whose branches mispredict; here the lanes' searches advance in
/// lockstep, each step a select, so `N` independent chains overlap and no branch depends on
/// the data. The search's answer is the unique partition point of the non-decreasing CDF, so
/// any order of probing finds the index the scalar search finds.
#[inline(always)]
// Lane loops index several lane arrays in step: clearer as indices than as zips.
#[allow(clippy::needless_range_loop)]
pub fn sample_discrete_lanes<const N: usize>(
    d: [&Distribution1D; N],
    u: [f32; N],
) -> ([usize; N], [f32; N], [f32; N]) {
    // Each lane's search range [base, base + len) of CDF entries: the guide's bounds, or the
    // whole CDF where rounding put u across a guide boundary (as `find` falls back).
    let mut base = [0usize; N];
    let mut len = [0usize; N];
    for l in 0..N {
        let (dl, ul) = (d[l], u[l]);
        let n = dl.n;
        let k = ((ul * n as f32) as usize).min(n - 1);
        let (lo, hi) = (dl.guide[k] as usize, dl.guide[k + 1] as usize);
        let last = dl.cdf.len() - 1;
        let lo_ok = (lo == 0) | (dl.cdf[lo.saturating_sub(1)] <= ul);
        let hi_ok = (hi > last) | (dl.cdf[hi.min(last)] > ul);
        let ok = lo_ok & hi_ok;
        base[l] = if ok { lo } else { 0 };
        len[l] = if ok { hi - lo } else { dl.cdf.len() };
    }
    // Binary search for the first entry > u, all lanes one step at a time.
    while len.iter().any(|&n| n > 0) {
        for l in 0..N {
            let cdf = &d[l].cdf;
            let half = len[l] / 2;
            let probe = cdf[(base[l] + half).min(cdf.len() - 1)];
            let right = (len[l] > 0) & (probe <= u[l]);
            base[l] = if right { base[l] + half + 1 } else { base[l] };
            len[l] = if right { len[l] - half - 1 } else { half };
        }
    }
    let mut idx = [0usize; N];
    let mut pmf = [0.0f32; N];
    let mut du = [0.0f32; N];
    for l in 0..N {
        let dl = d[l];
        let i = base[l].saturating_sub(1).min(dl.n - 1);
        let p = dl.pmf(i);
        idx[l] = i;
        pmf[l] = p;
        du[l] = if p > 0.0 {
            ((u[l] - dl.cdf[i]) / p).clamp(0.0, crate::ONE_MINUS_EPSILON)
        } else {
            0.5
        };
    }
    (idx, pmf, du)
}

/// A piecewise-constant density over [0, 1)², row by row: a marginal distribution over rows
/// `v` and one conditional distribution over columns `u` per row.
#[derive(Clone, Debug)]
pub struct Distribution2D {
    conditional: Vec<Distribution1D>,
    marginal: Distribution1D,
}

impl Distribution2D {
    /// Builds the distribution of a `width × height` grid of weights stored row-major
    /// (`func[v * width + u]`).
    ///
    /// # Panics
    /// If `width` or `height` is 0 or `func.len() != width * height`.
    pub fn new(func: &[f32], width: usize, height: usize) -> Self {
        assert!(
            width > 0 && height > 0 && func.len() == width * height,
            "bad Distribution2D size"
        );
        let conditional: Vec<Distribution1D> =
            func.chunks_exact(width).map(Distribution1D::new).collect();
        let row_weights: Vec<f32> = conditional.iter().map(|c| c.integral() as f32).collect();
        let marginal = Distribution1D::new(&row_weights);
        Distribution2D {
            conditional,
            marginal,
        }
    }

    /// Grid width (bins along u).
    pub fn width(&self) -> usize {
        self.conditional[0].len()
    }

    /// Grid height (bins along v).
    pub fn height(&self) -> usize {
        self.marginal.len()
    }

    /// ∫∫ f over the unit square.
    pub fn integral(&self) -> f64 {
        self.marginal.integral()
    }

    /// Samples a point of [0, 1)²: returns `(point, pdf(point))`.
    #[inline]
    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let (v, pdf_v, row) = self.marginal.sample_continuous(u.y);
        let (x, pdf_u, _) = self.conditional[row].sample_continuous(u.x);
        (Vec2::new(x, v), pdf_v * pdf_u)
    }

    /// Samples a grid cell: returns `(column, row, probability of the cell)`.
    #[inline]
    pub fn sample_cell(&self, u: Vec2) -> (usize, usize, f32, Vec2) {
        let (row, pv, dv) = self.marginal.sample_discrete(u.y);
        let (col, pu, du) = self.conditional[row].sample_discrete(u.x);
        (col, row, pv * pu, Vec2::new(du, dv))
    }

    /// Density at a point of [0, 1)².
    #[inline]
    pub fn pdf(&self, p: Vec2) -> f32 {
        let h = self.height();
        let row = ((p.y * h as f32) as isize).clamp(0, h as isize - 1) as usize;
        self.marginal.pdf_bin(row) * self.conditional[row].pdf(p.x)
    }

    /// Probability of cell `(column, row)`.
    #[inline]
    pub fn cell_pmf(&self, col: usize, row: usize) -> f32 {
        self.marginal.pmf(row) * self.conditional[row].pmf(col)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SampleStream;

    #[test]
    fn one_d_pdf_matches_histogram_and_skips_empty_bins() {
        let f = [0.0, 1.0, 0.0, 0.0, 3.0, 0.0];
        let d = Distribution1D::new(&f);
        assert!((d.integral() - 4.0 / 6.0).abs() < 1e-9);
        let n = 40_000;
        let mut hist = [0u32; 6];
        for i in 0..n {
            let (x, pdf, bin) = d.sample_continuous(SampleStream::from_seed(0, i).next_1d());
            assert!(f[bin] > 0.0, "sampled an empty bin");
            assert_eq!((x * 6.0) as usize, bin);
            assert!((pdf - d.pdf(x)).abs() < 1e-6);
            hist[bin] += 1;
        }
        assert!((hist[1] as f64 / n as f64 - 0.25).abs() < 0.01);
        assert!((hist[4] as f64 / n as f64 - 0.75).abs() < 0.01);
        // The pdf integrates to one.
        let total: f32 = (0..6).map(|i| d.pdf_bin(i) / 6.0).sum();
        assert!((total - 1.0).abs() < 1e-6);
    }

    #[test]
    fn guided_search_is_the_plain_binary_search() {
        // Peaked, sparse and flat weights; u on a fine grid, at every CDF value and its float
        // neighbours (where rounding can put u across a guide boundary), and out of range.
        let mut h = 0x9e37_79b9u32;
        let mut rnd = move || {
            h ^= h << 13;
            h ^= h >> 17;
            h ^= h << 5;
            h
        };
        for n in [1usize, 2, 3, 7, 64, 500] {
            for shape in 0..3 {
                let f: Vec<f32> = (0..n)
                    .map(|i| match shape {
                        0 if i == n / 3 => 1e6,
                        1 if rnd() % 4 == 0 => (rnd() % 1000) as f32,
                        1 => 0.0,
                        _ => 1.0,
                    })
                    .collect();
                let d = Distribution1D::new(&f);
                let plain = |u: f32| {
                    let i = d.cdf.partition_point(|&c| c <= u);
                    i.saturating_sub(1).min(n - 1)
                };
                let mut us: Vec<f32> = (0..=4096).map(|k| k as f32 / 4096.0).collect();
                for &c in &d.cdf {
                    us.extend([
                        c,
                        f32::from_bits(c.to_bits().saturating_sub(1)),
                        f32::from_bits(c.to_bits() + 1),
                    ]);
                }
                us.extend([-0.5, 1.0, 1.5, crate::ONE_MINUS_EPSILON, f32::NAN]);
                for u in us {
                    assert_eq!(d.find(u), plain(u), "n {n} shape {shape} u {u:e}");
                }
            }
        }
    }

    #[test]
    fn lane_draws_are_the_scalar_draws_bit_for_bit() {
        // Lanes of different distributions (peaked, sparse, flat, all-zero; sizes 1 to 500)
        // and u on a grid, at CDF values and their float neighbours, and out of range.
        let mut h = 0x2545_f491u32;
        let mut rnd = move || {
            h ^= h << 13;
            h ^= h >> 17;
            h ^= h << 5;
            h
        };
        let dists: Vec<Distribution1D> = [1usize, 2, 3, 7, 64, 500]
            .iter()
            .flat_map(|&n| (0..4).map(move |shape| (n, shape)))
            .map(|(n, shape)| {
                let f: Vec<f32> = (0..n)
                    .map(|i| match shape {
                        0 if i == n / 3 => 1e6,
                        1 if rnd() % 4 == 0 => (rnd() % 1000) as f32,
                        1 | 3 => 0.0,
                        _ => 1.0 + (i % 5) as f32,
                    })
                    .collect();
                Distribution1D::new(&f)
            })
            .collect();
        let mut us: Vec<f32> = (0..=2048).map(|k| k as f32 / 2048.0).collect();
        for d in &dists {
            for &c in &d.cdf {
                us.extend([
                    c,
                    f32::from_bits(c.to_bits().saturating_sub(1)),
                    f32::from_bits(c.to_bits() + 1),
                ]);
            }
        }
        us.extend([-0.5, 1.0, 1.5, crate::ONE_MINUS_EPSILON, 0.0]);
        let bits = |(i, p, du): (usize, f32, f32)| (i, p.to_bits(), du.to_bits());
        let mut checked = 0;
        for (k, chunk) in us.chunks_exact(8).enumerate() {
            let d: [&Distribution1D; 8] =
                std::array::from_fn(|l| &dists[(k * 3 + l * 5 + (rnd() as usize)) % dists.len()]);
            let u: [f32; 8] = std::array::from_fn(|l| chunk[l]);
            let (i, p, du) = sample_discrete_lanes(d, u);
            for l in 0..8 {
                assert_eq!(
                    bits((i[l], p[l], du[l])),
                    bits(d[l].sample_discrete(u[l])),
                    "u {:e} n {}",
                    u[l],
                    d[l].len()
                );
                checked += 1;
            }
        }
        assert!(checked > 8_000, "{checked}");
    }

    #[test]
    fn all_zero_is_uniform() {
        let d = Distribution1D::new(&[0.0; 4]);
        assert_eq!(d.integral(), 0.0);
        assert!((d.pdf(0.3) - 1.0).abs() < 1e-6);
        let (i, _, _) = d.sample_discrete(0.8);
        assert_eq!(i, 3);
    }

    #[test]
    fn two_d_single_cell() {
        let mut f = vec![0.0f32; 8 * 4];
        f[2 * 8 + 5] = 2.0;
        let d = Distribution2D::new(&f, 8, 4);
        for i in 0..256 {
            let (p, pdf) = d.sample(SampleStream::from_seed(9, i).next_2d());
            assert_eq!(((p.x * 8.0) as usize, (p.y * 4.0) as usize), (5, 2));
            assert!((pdf - 32.0).abs() < 1e-3);
            assert!((d.pdf(p) - pdf).abs() < 1e-4);
        }
        assert!((d.cell_pmf(5, 2) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn two_d_pdf_matches_weights() {
        let (w, h) = (5, 3);
        let f: Vec<f32> = (0..w * h).map(|i| (i % 4) as f32 + 0.5).collect();
        let d = Distribution2D::new(&f, w, h);
        let total: f32 = f.iter().sum();
        for r in 0..h {
            for c in 0..w {
                let p = Vec2::new((c as f32 + 0.5) / w as f32, (r as f32 + 0.5) / h as f32);
                let expected = f[r * w + c] / total * (w * h) as f32;
                assert!((d.pdf(p) - expected).abs() < 1e-4);
            }
        }
    }
}
