//! The per-ray constants every node and triangle test shares, computed once per query.

use glam::Vec3A;

/// Smallest direction component magnitude used for the slab reciprocal. Replacing exact zeros
/// by this (sign kept) keeps every product in the node test finite (no `0·∞ = NaN`), while
/// being far smaller than any direction a renderer produces, so no box is culled wrongly.
const MIN_DIR: f32 = 1e-20;

/// A ray prepared for traversal: reciprocal direction for the slab tests and the shear
/// constants of the watertight triangle test (Woop, Benthin, Wald 2013).
#[derive(Clone, Copy, Debug)]
pub(crate) struct QueryRay {
    pub o: Vec3A,
    pub d: Vec3A,
    /// 1/d with zeros replaced by ±1/MIN_DIR (sign of the zero kept).
    pub inv_d: Vec3A,
    pub tmin: f32,
    pub tmax: f32,
    /// The dominant axis of `d`; the shear uses kx = kz+1, ky = kz+2 (mod 3).
    pub kz: usize,
    /// Shear constants: x' = x − sx·z, y' = y − sy·z, z' = sz·z.
    pub sx: f32,
    pub sy: f32,
    pub sz: f32,
}

impl QueryRay {
    #[inline]
    pub fn new(ray: &ibl_core::Ray) -> Self {
        let o = Vec3A::from(ray.o);
        let d = Vec3A::from(ray.d);
        // One vector division for the three lanes (the same quotients as three scalar ones).
        let a = d.abs();
        let safe = Vec3A::select(
            a.cmplt(Vec3A::splat(MIN_DIR)),
            Vec3A::splat(MIN_DIR).copysign(d),
            d,
        );
        let inv_d = Vec3A::ONE / safe;
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let kx = (kz + 1) % 3;
        let ky = (kz + 2) % 3;
        let sz = 1.0 / d[kz];
        QueryRay {
            o,
            d,
            inv_d,
            // +0, never −0 (or NaN), for the node test's integer comparisons (`NodeRay`).
            tmin: if ray.tmin > 0.0 { ray.tmin } else { 0.0 },
            tmax: ray.tmax + 0.0,
            kz,
            sx: d[kx] * sz,
            sy: d[ky] * sz,
            sz,
        }
    }

    /// Whether the ray can hit anything at all (finite origin and direction, non-empty range),
    /// and can be traced exactly: `o/d` must be finite for the slab test, which only fails for
    /// origins beyond ~10¹⁸ with an axis-parallel direction (where a float scene has no
    /// precision left).
    #[inline]
    pub fn is_traceable(&self) -> bool {
        self.o.is_finite()
            && self.d.is_finite()
            && self.d != Vec3A::ZERO
            && self.tmin <= self.tmax
            && (self.o * self.inv_d).is_finite()
    }
}
