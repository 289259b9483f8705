//! Walker/Vose alias tables: O(1) discrete sampling.
//!
//! The alternative to [`crate::distribution`]'s CDF inversion when the number of outcomes is
//! large and sampling speed matters more than preserving the stratification of the input
//! sample (an alias table scrambles neighbouring `u` values across outcomes).

/// One slot of the table: keep outcome `i` with probability `q`, else take `alias`.
#[derive(Clone, Copy, Debug)]
struct Slot {
    q: f32,
    alias: u32,
}

/// An alias table over `n` outcomes with weights `w[i] ≥ 0`.
#[derive(Clone, Debug)]
pub struct AliasTable {
    slots: Vec<Slot>,
    pmf: Vec<f32>,
}

impl AliasTable {
    /// Builds the table (Vose's O(n) method). Non-finite or negative weights count as 0; an
    /// all-zero table is uniform.
    ///
    /// # Panics
    /// If `weights` is empty or longer than `u32::MAX`.
    pub fn new(weights: &[f32]) -> Self {
        let n = weights.len();
        assert!(n > 0 && n <= u32::MAX as usize, "bad alias table size");
        let clean = |w: f32| {
            if w.is_finite() && w > 0.0 {
                w as f64
            } else {
                0.0
            }
        };
        let total: f64 = weights.iter().map(|&w| clean(w)).sum();
        let pmf: Vec<f32> = if total > 0.0 {
            weights.iter().map(|&w| (clean(w) / total) as f32).collect()
        } else {
            vec![1.0 / n as f32; n]
        };
        let mut scaled: Vec<f64> = pmf.iter().map(|&p| p as f64 * n as f64).collect();
        let mut slots = vec![Slot { q: 1.0, alias: 0 }; n];
        let (mut small, mut large): (Vec<u32>, Vec<u32>) =
            (0..n as u32).partition(|&i| scaled[i as usize] < 1.0);
        while let (Some(&s), Some(&l)) = (small.last(), large.last()) {
            small.pop();
            slots[s as usize] = Slot {
                q: scaled[s as usize] as f32,
                alias: l,
            };
            scaled[l as usize] -= 1.0 - scaled[s as usize];
            if scaled[l as usize] < 1.0 {
                large.pop();
                small.push(l);
            }
        }
        // Leftovers are 1 up to rounding.
        for i in small.into_iter().chain(large) {
            slots[i as usize] = Slot { q: 1.0, alias: i };
        }
        AliasTable { slots, pmf }
    }

    /// Number of outcomes.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Always false: a table has at least one outcome.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Probability of outcome `i`.
    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.pmf[i]
    }

    /// Samples an outcome: returns `(index, pmf, u_remapped)`.
    #[inline]
    pub fn sample(&self, u: f32) -> (usize, f32, f32) {
        let n = self.slots.len();
        let x = u * n as f32;
        let i = (x as usize).min(n - 1);
        let frac = (x - i as f32).min(crate::ONE_MINUS_EPSILON);
        let slot = self.slots[i];
        if frac < slot.q {
            let du = (frac / slot.q).min(crate::ONE_MINUS_EPSILON);
            (i, self.pmf[i], du)
        } else {
            let du = ((frac - slot.q) / (1.0 - slot.q)).clamp(0.0, crate::ONE_MINUS_EPSILON);
            let a = slot.alias as usize;
            (a, self.pmf[a], du)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alias_frequencies_match_weights_exactly_on_a_grid() {
        // Sampling u on a fine regular grid reproduces each pmf to within the grid spacing:
        // the table is an exact rearrangement of [0, 1).
        let w = [1.0, 0.0, 5.0, 2.0, 0.5, 1.5];
        let t = AliasTable::new(&w);
        let total: f32 = w.iter().sum();
        let m = 600_000;
        let mut hist = [0u32; 6];
        for k in 0..m {
            let (i, pmf, du) = t.sample((k as f32 + 0.5) / m as f32);
            assert!((pmf - w[i] / total).abs() < 1e-6);
            assert!((0.0..1.0).contains(&du));
            hist[i] += 1;
        }
        for i in 0..6 {
            assert!(
                (hist[i] as f32 / m as f32 - w[i] / total).abs() < 1e-4,
                "outcome {i}"
            );
        }
        assert_eq!(hist[1], 0);
    }
}
