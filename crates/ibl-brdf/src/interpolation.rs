//! Positions on table axes whose nodes sit at bin centres: the two neighbouring nodes and the
//! linear weight between them, either clamped at the ends (polar angles) or wrapped (azimuths).

/// Two neighbouring nodes of an axis and the weight of the second.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct AxisPos {
    pub i0: usize,
    pub i1: usize,
    pub t: f32,
}

impl AxisPos {
    /// `x` is the position in bin units (bin k covers [k, k+1), its node is at k + 0.5).
    /// Outside the first and last node the end value is held.
    #[inline]
    pub fn clamped(x: f32, n: usize) -> Self {
        let c = (x - 0.5).clamp(0.0, (n - 1) as f32);
        let i0 = (c as usize).min(n - 1);
        let i1 = (i0 + 1).min(n - 1);
        AxisPos {
            i0,
            i1,
            t: c - i0 as f32,
        }
    }

    /// As [`AxisPos::clamped`] for a periodic axis of `n` bins: the last node's neighbour is
    /// the first.
    #[inline]
    pub fn wrapped(x: f32, n: usize) -> Self {
        let c = x - 0.5;
        let f = c.floor();
        let t = c - f;
        let i0 = (f as i64).rem_euclid(n as i64) as usize;
        AxisPos {
            i0,
            i1: (i0 + 1) % n,
            t,
        }
    }

    /// A polar axis (θ ∈ [0, π/2], `n` bins): like [`AxisPos::clamped`] at the horizon end,
    /// but below the first centre it interpolates across the pole towards the first node on
    /// the opposite azimuth (θ = −θ₀ is the node (θ₀, φ + π)): returns `(node, weight,
    /// across_pole)` pairs. Holding the end value there instead would freeze a lobe for ωo
    /// within half a bin of the normal.
    #[inline]
    pub fn polar(x: f32, n: usize) -> [(usize, f32, bool); 2] {
        let c = x - 0.5;
        if c < 0.0 {
            let c = c.max(-0.5);
            [(0, -c, true), (0, 1.0 + c, false)]
        } else {
            let p = Self::clamped(x, n);
            [(p.i0, 1.0 - p.t, false), (p.i1, p.t, false)]
        }
    }

    /// The bin containing `x` (nearest node), clamped to the axis.
    #[inline]
    pub fn nearest_clamped(x: f32, n: usize) -> usize {
        if x <= 0.0 || x.is_nan() {
            return 0;
        }
        (x as usize).min(n - 1)
    }

    /// The bin containing `x` on a periodic axis.
    #[inline]
    pub fn nearest_wrapped(x: f32, n: usize) -> usize {
        (x.floor() as i64).rem_euclid(n as i64) as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nodes_at_bin_centres() {
        let p = AxisPos::clamped(2.5, 4);
        assert_eq!((p.i0, p.t), (2, 0.0));
        let p = AxisPos::clamped(0.1, 4);
        assert_eq!((p.i0, p.i1, p.t), (0, 1, 0.0));
        let p = AxisPos::clamped(3.9, 4);
        assert_eq!((p.i0, p.i1, p.t), (3, 3, 0.0));
        let p = AxisPos::wrapped(0.25, 4);
        assert_eq!((p.i0, p.i1), (3, 0));
        assert!((p.t - 0.75).abs() < 1e-6);
        let p = AxisPos::wrapped(3.75, 4);
        assert_eq!((p.i0, p.i1), (3, 0));
        assert!((p.t - 0.25).abs() < 1e-6);
        assert_eq!(AxisPos::nearest_wrapped(-0.5, 4), 3);
        assert_eq!(AxisPos::nearest_clamped(7.0, 4), 3);
    }
}
