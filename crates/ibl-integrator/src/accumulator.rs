//! Exact per-pixel sample sums: fixed-point integers, so that a pixel's value does not depend on
//! how its samples were split into passes, shards or threads, nor on the order the parts are
//! added.
//!
//! Each sample's RGB is quantized to an integer number of [`QUANTUM`]s (2⁻³², from the f64 of
//! the sample, rounded to nearest, ties to even) and summed in an `i128`; integer addition is
//! associative, so any split of a pixel's samples into ranges, summed in any order, gives the
//! same integers, and the same finished pixel.
//!
//! Range and resolution:
//! - A sample's magnitude is clamped below 2³¹ (≈ 2.1·10⁹): the quantum count then fits an `i64`.
//!   Radiance samples that large are outliers by nine orders of magnitude of any map we render
//!   (a sun of 10⁵ seen through a BRDF weight of 10³ is 10⁸); they saturate rather than wrap.
//! - Resolution 2⁻³² ≈ 2.3·10⁻¹⁰: f32 samples of magnitude ≥ 2⁻⁹ are represented exactly (their
//!   last bit is ≥ 2⁻³²), smaller ones within half a quantum, far below what an f32 pixel of any
//!   visible brightness resolves (a pixel of 10⁻⁶ keeps relative error ≤ 10⁻⁴).
//! - A pixel sums at most `u32::MAX` samples of less than 2⁶³ quanta each: below 2⁹⁵, so the
//!   `i128` sum cannot overflow.
//! - NaN and infinite samples count as no contribution (0), as they did before: a sample that
//!   failed numerically must not poison its pixel.
//!
//! The finished pixel is `sum · QUANTUM / spp`, rounded once to the nearest f32 (ties to even)
//! from the exact integers ([`mean`]).

use crate::catcher::{CatcherSum, alpha};
use ibl_core::{Rgb, Vec4};

/// log₂ of the reciprocal of [`QUANTUM`].
pub const QUANTUM_BITS: i32 = 32;

/// The fixed-point unit of a sample sum: 2⁻³².
pub const QUANTUM: f64 = 1.0 / (1u64 << QUANTUM_BITS) as f64;

/// Samples at or above this magnitude saturate at ±(2³¹ − 2⁻³²).
pub const SAMPLE_LIMIT: f64 = (1u64 << 31) as f64;

/// A sample value in quanta: `round(v / QUANTUM)`, saturated below ±2⁶³; 0 for NaN and ±inf.
#[inline]
pub fn quantize(v: f32) -> i64 {
    // Scaling by a power of two is exact in f64, so the rounding is the only inexact step.
    let x = f64::from(v) * (1u64 << QUANTUM_BITS) as f64;
    if x.abs() < LIMIT_QUANTA {
        // The common case, kept to a multiply, a rounding and a conversion per channel: every
        // sample of every pixel passes here.
        // SAFETY: |x| < 2^63 and x is not NaN, and an f64 below 2^63 rounds to at most
        // 2^63 - 1024 (f64s that large are whole numbers), so the integer fits an i64.
        unsafe { x.round_ties_even().to_int_unchecked::<i64>() }
    } else if v.is_finite() {
        if v > 0.0 { i64::MAX } else { -i64::MAX }
    } else {
        0
    }
}

/// 2⁶³ quanta = [`SAMPLE_LIMIT`].
const LIMIT_QUANTA: f64 = 9_223_372_036_854_775_808.0;

/// The exact sums of a pixel's camera samples: RGB in quanta, how many samples hit, and the
/// sums of those that saw a shadow catcher.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PixelSum {
    /// Σ quantize(sample) per channel.
    pub rgb: [i128; 3],
    /// Samples whose camera ray hit geometry (a synthetic object: catchers and holdouts are
    /// not counted here).
    pub hits: u32,
    /// Samples whose camera ray hit a shadow catcher.
    pub catchers: u32,
    /// Those samples' light (zero in a scene without catchers).
    pub catcher: CatcherSum,
}

impl PixelSum {
    /// Adds one camera sample: its value and whether its camera ray hit.
    #[inline]
    pub fn add(&mut self, v: Rgb, hit: bool) {
        self.rgb[0] += i128::from(quantize(v.x));
        self.rgb[1] += i128::from(quantize(v.y));
        self.rgb[2] += i128::from(quantize(v.z));
        self.hits += u32::from(hit);
    }

    /// Adds the sums of another, disjoint set of the pixel's samples. The caller keeps the
    /// total sample count within `u32` (so `hits` and `catchers` cannot overflow either).
    #[inline]
    pub fn merge(&mut self, other: &PixelSum) {
        for c in 0..3 {
            self.rgb[c] += other.rgb[c];
        }
        self.hits += other.hits;
        self.catchers += other.catchers;
        self.catcher.merge(&other.catcher);
    }

    /// The finished pixel over `spp` samples: RGB mean, A = fraction of samples that hit (a
    /// catcher sample counting 1 − the pixel's shadow, [`crate::catcher`]).
    pub fn mean(&self, spp: u32) -> Vec4 {
        Vec4::new(
            mean(self.rgb[0], spp),
            mean(self.rgb[1], spp),
            mean(self.rgb[2], spp),
            alpha(self, spp),
        )
    }
}

/// `sum · QUANTUM / spp`, correctly rounded to f32 (nearest, ties to even); 0 when `spp` is 0.
///
/// Computed in integers: the quotient is taken to 26–27 significant bits with the remainder
/// as a sticky bit, then rounded once to f32's 24. Every |sum| < 2¹²⁷ gives a normal f32
/// (the result lies in [2⁻⁶⁴, 2⁹⁵)), so the final scaling by a power of two is exact.
pub fn mean(sum: i128, spp: u32) -> f32 {
    if sum == 0 || spp == 0 {
        return 0.0;
    }
    let a = sum.unsigned_abs();
    let b = u128::from(spp);
    let bits = |v: u128| 128 - v.leading_zeros() as i32;
    // a·2^s / b lies in (2^25, 2^27): 26 or 27 bits, 2 or 3 of them below f32's precision.
    let s = 26 + bits(b) - bits(a);
    let (q, inexact) = if s >= 0 {
        let num = a << s; // at most 26 + 32 bits
        (num / b, !num.is_multiple_of(b))
    } else {
        let den = b << -s; // at most bits(a) - 26 bits
        (a / den, !a.is_multiple_of(den))
    };
    let extra = bits(q) - 24;
    let (mut m, rest, half) = (q >> extra, q & ((1 << extra) - 1), 1u128 << (extra - 1));
    if rest > half || (rest == half && (inexact || m & 1 == 1)) {
        m += 1; // may reach 2^24, still exact
    }
    let magnitude = (m as f64 * 2f64.powi(extra - s - QUANTUM_BITS)) as f32;
    if sum < 0 { -magnitude } else { magnitude }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn sum_of(samples: &[Rgb]) -> PixelSum {
        let mut p = PixelSum::default();
        for (i, &v) in samples.iter().enumerate() {
            p.add(v, i % 3 != 0);
        }
        p
    }

    /// Samples spread over many magnitudes, signs and a few non-finite values.
    fn samples(n: usize, seed: u64) -> Vec<Rgb> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        (0..n)
            .map(|i| {
                let mut c = || {
                    let e = rng.random_range(-40.0f32..30.0);
                    let s = if rng.random_bool(0.2) { -1.0 } else { 1.0 };
                    s * rng.random_range(1.0f32..2.0) * e.exp2()
                };
                let v = Rgb::new(c(), c(), c());
                match i % 97 {
                    5 => Rgb::new(f32::NAN, v.y, v.z),
                    6 => Rgb::new(v.x, f32::INFINITY, f32::NEG_INFINITY),
                    _ => v,
                }
            })
            .collect()
    }

    #[test]
    fn any_split_in_any_order_gives_the_same_sums() {
        let all = samples(1000, 1);
        let whole = sum_of(&all);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(2);
        for _ in 0..50 {
            // Random cut points, parts summed separately, then merged in a random order.
            let mut cuts: Vec<usize> = (0..rng.random_range(1..20))
                .map(|_| rng.random_range(0..=all.len()))
                .collect();
            cuts.extend([0, all.len()]);
            cuts.sort_unstable();
            let mut parts: Vec<PixelSum> = cuts
                .windows(2)
                .map(|w| {
                    let mut p = PixelSum::default();
                    for (i, &v) in all.iter().enumerate().take(w[1]).skip(w[0]) {
                        p.add(v, i % 3 != 0);
                    }
                    p
                })
                .collect();
            for i in (1..parts.len()).rev() {
                parts.swap(i, rng.random_range(0..=i));
            }
            let mut merged = PixelSum::default();
            for p in &parts {
                merged.merge(p);
            }
            assert_eq!(merged, whole);
            assert_eq!(
                merged.mean(1000).to_array().map(f32::to_bits),
                whole.mean(1000).to_array().map(f32::to_bits)
            );
        }
    }

    #[test]
    fn representable_values_are_exact() {
        // Multiples of the quantum below the limit: quantized without error, means exact
        // whenever the exact mean is an f32.
        for v in [
            0.0f32,
            1.0,
            -1.0,
            0.5,
            3.25,
            2f32.powi(-9),
            2f32.powi(-32),
            12345.678,
        ] {
            assert_eq!(quantize(v) as f64 * QUANTUM, f64::from(v), "{v}");
            assert_eq!(
                mean(i128::from(quantize(v)), 1).to_bits(),
                v.to_bits(),
                "{v}"
            );
        }
        // 0.1 is not a multiple of 2^-32: its quantization is the nearest multiple.
        let q = quantize(0.1);
        assert!((q as f64 * QUANTUM - f64::from(0.1f32)).abs() <= QUANTUM / 2.0);
        // The mean of k copies of v is v.
        let mut p = PixelSum::default();
        for _ in 0..7 {
            p.add(Rgb::new(0.75, 1.5, 1024.0), true);
        }
        assert_eq!(p.mean(7), Vec4::new(0.75, 1.5, 1024.0, 1.0));
        // Coverage 1/3 is the f32 nearest to 1/3.
        let mut p = PixelSum::default();
        p.add(Rgb::ZERO, true);
        p.add(Rgb::ZERO, false);
        p.add(Rgb::ZERO, false);
        assert_eq!(p.mean(3).w, 1.0 / 3.0);
    }

    #[test]
    fn non_finite_samples_count_as_nothing_and_large_ones_saturate() {
        assert_eq!(quantize(f32::NAN), 0);
        assert_eq!(quantize(f32::INFINITY), 0);
        assert_eq!(quantize(f32::NEG_INFINITY), 0);
        assert_eq!(quantize(f32::MAX), i64::MAX);
        assert_eq!(quantize(-f32::MAX), -i64::MAX);
        assert_eq!(quantize(SAMPLE_LIMIT as f32), i64::MAX);
        // Just below the limit is still exact (2^31 - 128 is an f32 and a multiple of 2^-32).
        let below = (SAMPLE_LIMIT - 128.0) as f32;
        assert_eq!(quantize(below) as f64 * QUANTUM, f64::from(below));
        // The most samples a pixel can take, all saturated, do not overflow the sum.
        let total = i128::from(i64::MAX) * i128::from(u32::MAX);
        let m = mean(total, u32::MAX);
        assert_eq!(m, (i64::MAX as f64 * QUANTUM) as f32);
    }

    #[test]
    fn the_mean_rounds_once_to_nearest_even() {
        let one = 1i128 << QUANTUM_BITS;
        // 1 + 2^-24 lies halfway between 1 and 1 + 2^-23: the tie goes to the even 1.
        assert_eq!(mean(one + (1 << 8), 1), 1.0);
        // 1 + 3·2^-24 is halfway between 1 + 2^-23 and 1 + 2^-22: even is the upper.
        assert_eq!(mean(one + 3 * (1 << 8), 1), 1.0 + 2f32.powi(-22));
        // A hair above the tie (visible only in the division's remainder) rounds up.
        assert_eq!(mean(3 * (one + (1 << 8)) + 1, 3), 1.0 + 2f32.powi(-23));
        assert_eq!(
            mean(-(3 * (one + (1 << 8)) + 1), 3),
            -(1.0 + 2f32.powi(-23))
        );
        // Against f64 division (itself correctly rounded; its second rounding to f32 can only
        // differ within 2^-53 of a tie, which random inputs do not reach).
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for _ in 0..100_000 {
            let n = rng.random_range(1i64..(1 << 53)) >> rng.random_range(0..50);
            let d: u32 = rng.random_range(1..=u32::MAX) >> rng.random_range(0..32);
            let d = d.max(1);
            let want = (n as f64 / f64::from(d) * QUANTUM) as f32;
            assert_eq!(mean(i128::from(n), d), want, "{n} / {d}");
            assert_eq!(mean(-i128::from(n), d), -want, "-{n} / {d}");
        }
    }
}
