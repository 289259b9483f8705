//! Watertight ray/triangle intersection (Woop, Benthin, Wald, JCGT 2013).
//!
//! The ray is sheared so that it runs along +z through the origin; the three 2D edge functions
//! are then computed from the sheared vertices. An edge shared by two triangles yields exactly
//! negated edge-function values in both (the products are the same, only the subtraction is
//! reversed), and a zero counts as inside, so a ray through a shared edge or vertex always hits
//! at least one of the triangles: no cracks. (The paper's double-precision re-evaluation of
//! exact zeros only makes such boundary cases pick one side precisely; without it both sides
//! may report the hit, which is harmless for closest-hit and occlusion queries.)

use crate::query_ray::QueryRay;
use glam::Vec3A;

/// A hit on one triangle: distance and the barycentric weights of v1 and v2.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TriHit {
    pub t: f32,
    pub b1: f32,
    pub b2: f32,
}

/// Whether a triangle can ever be hit: finite vertices and a non-zero area.
pub(crate) fn is_valid_triangle(v: &[glam::Vec3; 3]) -> bool {
    let finite = v.iter().all(|p| p.is_finite());
    let n = (v[1] - v[0]).cross(v[2] - v[0]);
    finite && n.is_finite() && n.length_squared() > 0.0
}

/// The watertight test of one triangle against `r`, accepting `t` in `[r.tmin, tmax]`.
///
/// `KZ` is the ray's dominant axis (`r.kz`), a constant so that the axis permutation compiles
/// to plain field accesses; callers dispatch on it once per ray. The test is two-sided, so the
/// paper's kx/ky swap (which only preserves the winding sign) is not needed: `(kx, ky)` is
/// always `(KZ+1, KZ+2) mod 3`, and a flipped winding just flips the signs of U, V, W, det.
#[inline(always)]
pub(crate) fn intersect_triangle<const KZ: usize>(
    r: &QueryRay,
    v0: Vec3A,
    v1: Vec3A,
    v2: Vec3A,
    tmax: f32,
) -> Option<TriHit> {
    let a = v0 - r.o;
    let b = v1 - r.o;
    let c = v2 - r.o;
    let (kx, ky, kz) = ((KZ + 1) % 3, (KZ + 2) % 3, KZ);
    // The shear as one fused multiply-add per coordinate: a vertex shared by two triangles is
    // sheared identically in both, which is all watertightness needs.
    let ax = (-r.sx).mul_add(a[kz], a[kx]);
    let ay = (-r.sy).mul_add(a[kz], a[ky]);
    let bx = (-r.sx).mul_add(b[kz], b[kx]);
    let by = (-r.sy).mul_add(b[kz], b[ky]);
    let cx = (-r.sx).mul_add(c[kz], c[kx]);
    let cy = (-r.sy).mul_add(c[kz], c[ky]);
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 || det.is_nan() {
        return None;
    }
    let az = r.sz * a[kz];
    let bz = r.sz * b[kz];
    let cz = r.sz * c[kz];
    let t_scaled = w.mul_add(cz, v.mul_add(bz, u * az));
    // Compare t = t_scaled / det against the range without dividing: flip signs so det > 0.
    let sign = det.to_bits() & 0x8000_0000;
    let ts = f32::from_bits(t_scaled.to_bits() ^ sign);
    let adet = det.abs();
    if !(ts >= r.tmin * adet && ts <= tmax * adet) {
        return None;
    }
    let inv = 1.0 / det;
    Some(TriHit {
        // Rounding of the division may step one ulp outside the accepted range: clamp.
        t: (t_scaled * inv).clamp(r.tmin, tmax),
        b1: v * inv,
        b2: w * inv,
    })
}

/// Four triangles side by side (structure of arrays): `v[vertex][axis][lane]`. A BVH node's
/// leaves are packed into a few consecutive blocks (`pack_leaves`), so one SIMD pass tests
/// all hit leaves of a block. Unused lanes are never tested (leaf references are lane sets).
#[derive(Clone, Copy)]
#[repr(C, align(16))]
pub(crate) struct Tri4 {
    pub(crate) v: [[[f32; 4]; 3]; 3],
}

impl Tri4 {
    /// A block of `tris` (at most 4; the rest of the lanes repeat the first triangle, so they
    /// hold finite data).
    pub(crate) fn new(tris: &[[Vec3A; 3]]) -> Tri4 {
        debug_assert!((1..=4).contains(&tris.len()));
        let at = |lane: usize| tris.get(lane).unwrap_or(&tris[0]);
        Tri4 {
            v: std::array::from_fn(|k| {
                std::array::from_fn(|axis| std::array::from_fn(|lane| at(lane)[k][axis]))
            }),
        }
    }

    /// The vertices of one lane.
    #[inline(always)]
    pub(crate) fn lane(&self, l: usize) -> [Vec3A; 3] {
        let p = |k: usize| Vec3A::new(self.v[k][0][l], self.v[k][1][l], self.v[k][2][l]);
        [p(0), p(1), p(2)]
    }
}

/// The nearest hit among lanes `lanes` (a bit mask) of `blk` with `t` in `[r.tmin, tmax]`: the
/// lane and its hit. Every lane is tested against the same `tmax`; of equal distances the
/// lowest lane wins, exactly as [`closest_in_block_sse`] decides.
#[inline(always)]
pub(crate) fn closest_in_block_scalar<const KZ: usize>(
    r: &QueryRay,
    blk: &Tri4,
    lanes: u32,
    tmax: f32,
) -> Option<(u32, TriHit)> {
    let mut best: Option<(u32, TriHit)> = None;
    let mut m = lanes;
    while m != 0 {
        let l = m.trailing_zeros();
        m &= m - 1;
        let v = blk.lane(l as usize);
        if let Some(h) = intersect_triangle::<KZ>(r, v[0], v[1], v[2], tmax)
            && best.is_none_or(|(_, b)| h.t < b.t)
        {
            best = Some((l, h));
        }
    }
    best
}

/// Whether any of lanes `lanes` of `blk` is hit with `t` in `[r.tmin, r.tmax]`.
#[inline(always)]
pub(crate) fn any_in_block_scalar<const KZ: usize>(r: &QueryRay, blk: &Tri4, lanes: u32) -> bool {
    (0..4).filter(|l| lanes >> l & 1 != 0).any(|l| {
        let v = blk.lane(l);
        intersect_triangle::<KZ>(r, v[0], v[1], v[2], r.tmax).is_some()
    })
}

/// The watertight test of [`intersect_triangle`] on 4 lanes at once, with the same operations
/// in the same order (so the same roundings): returns the mask of accepted lanes and, per
/// lane, `t_scaled` and `det` for the caller to finish.
///
/// # Safety
/// The CPU must support AVX2 (SSE4.1 and below suffice).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn block_sse<const KZ: usize>(
    r: &QueryRay,
    blk: &Tri4,
    lanes: u32,
    tmax: f32,
) -> (
    i32,
    std::arch::x86_64::__m128,
    std::arch::x86_64::__m128,
    std::arch::x86_64::__m128,
    std::arch::x86_64::__m128,
) {
    use std::arch::x86_64::*;
    let (kx, ky, kz) = ((KZ + 1) % 3, (KZ + 2) % 3, KZ);
    // SAFETY: rows are 4 floats, 16-byte aligned (`Tri4` is `align(16)`).
    let ld = |k: usize, axis: usize| unsafe { _mm_load_ps(blk.v[k][axis].as_ptr()) };
    let s = _mm_set1_ps;
    let o = [r.o.x, r.o.y, r.o.z];
    let (sx, sy, sz) = (s(r.sx), s(r.sy), s(r.sz));
    let rel = |k: usize, axis: usize| _mm_sub_ps(ld(k, axis), s(o[axis]));
    let (az0, bz0, cz0) = (rel(0, kz), rel(1, kz), rel(2, kz));
    let ax = _mm_fnmadd_ps(sx, az0, rel(0, kx));
    let ay = _mm_fnmadd_ps(sy, az0, rel(0, ky));
    let bx = _mm_fnmadd_ps(sx, bz0, rel(1, kx));
    let by = _mm_fnmadd_ps(sy, bz0, rel(1, ky));
    let cx = _mm_fnmadd_ps(sx, cz0, rel(2, kx));
    let cy = _mm_fnmadd_ps(sy, cz0, rel(2, ky));
    let u = _mm_sub_ps(_mm_mul_ps(cx, by), _mm_mul_ps(cy, bx));
    let v = _mm_sub_ps(_mm_mul_ps(ax, cy), _mm_mul_ps(ay, cx));
    let w = _mm_sub_ps(_mm_mul_ps(bx, ay), _mm_mul_ps(by, ax));
    let z = _mm_setzero_ps();
    let any_neg = _mm_or_ps(
        _mm_or_ps(_mm_cmplt_ps(u, z), _mm_cmplt_ps(v, z)),
        _mm_cmplt_ps(w, z),
    );
    let any_pos = _mm_or_ps(
        _mm_or_ps(_mm_cmpgt_ps(u, z), _mm_cmpgt_ps(v, z)),
        _mm_cmpgt_ps(w, z),
    );
    let det = _mm_add_ps(_mm_add_ps(u, v), w);
    // det == 0 or NaN rejects: `det != 0` ordered is false for both.
    let det_ok = _mm_cmp_ps::<_CMP_NEQ_OQ>(det, z);
    let t_scaled = _mm_fmadd_ps(
        w,
        _mm_mul_ps(sz, cz0),
        _mm_fmadd_ps(v, _mm_mul_ps(sz, bz0), _mm_mul_ps(u, _mm_mul_ps(sz, az0))),
    );
    let sign = _mm_and_ps(det, s(-0.0));
    let ts = _mm_xor_ps(t_scaled, sign);
    let adet = _mm_andnot_ps(s(-0.0), det);
    let in_range = _mm_and_ps(
        _mm_cmpge_ps(ts, _mm_mul_ps(s(r.tmin), adet)),
        _mm_cmple_ps(ts, _mm_mul_ps(s(tmax), adet)),
    );
    let ok = _mm_and_ps(
        _mm_andnot_ps(_mm_and_ps(any_neg, any_pos), det_ok),
        in_range,
    );
    (_mm_movemask_ps(ok) & lanes as i32, t_scaled, det, v, w)
}

/// [`any_in_block_scalar`] in one SSE pass.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn any_in_block_sse<const KZ: usize>(
    r: &QueryRay,
    blk: &Tri4,
    lanes: u32,
) -> bool {
    // SAFETY: same target features.
    unsafe { block_sse::<KZ>(r, blk, lanes, r.tmax).0 != 0 }
}

/// [`closest_in_block_scalar`] in one SSE pass (same answers).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn closest_in_block_sse<const KZ: usize>(
    r: &QueryRay,
    blk: &Tri4,
    lanes: u32,
    tmax: f32,
) -> Option<(u32, TriHit)> {
    use std::arch::x86_64::*;
    // SAFETY: same target features.
    let (mask, t_scaled, det, v, w) = unsafe { block_sse::<KZ>(r, blk, lanes, tmax) };
    if mask == 0 {
        return None;
    }
    let inv = _mm_div_ps(_mm_set1_ps(1.0), det);
    let t = _mm_min_ps(
        _mm_max_ps(_mm_mul_ps(t_scaled, inv), _mm_set1_ps(r.tmin)),
        _mm_set1_ps(tmax),
    );
    let mut ta = [0f32; 4];
    // SAFETY: `ta` holds 4 floats.
    unsafe { _mm_storeu_ps(ta.as_mut_ptr(), t) };
    let mut m = mask as u32;
    let mut l = m.trailing_zeros();
    m &= m - 1;
    while m != 0 {
        let k = m.trailing_zeros();
        m &= m - 1;
        if ta[k as usize] < ta[l as usize] {
            l = k;
        }
    }
    let mut va = [0f32; 4];
    let mut wa = [0f32; 4];
    let mut ia = [0f32; 4];
    // SAFETY: as above.
    unsafe {
        _mm_storeu_ps(va.as_mut_ptr(), v);
        _mm_storeu_ps(wa.as_mut_ptr(), w);
        _mm_storeu_ps(ia.as_mut_ptr(), inv);
    }
    let i = l as usize;
    Some((
        l,
        TriHit {
            t: ta[i],
            b1: va[i] * ia[i],
            b2: wa[i] * ia[i],
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn simd_block_tests_equal_the_scalar_ones() {
        if !crate::Kernel::Avx2.is_supported() {
            eprintln!("no AVX2 + FMA on this CPU: only the scalar block tests exist here");
            return;
        }
        let mut r = rand_pcg::Pcg64::seed_from_u64(5);
        let rv =
            |r: &mut rand_pcg::Pcg64| Vec3A::new(r.random(), r.random(), r.random()) * 2.0 - 1.0;
        let mut hits = 0;
        for k in 0..20_000 {
            // Four triangles near the origin; some share an edge with the first, as mesh
            // neighbours do, so equal distances happen.
            let t0 = [rv(&mut r), rv(&mut r), rv(&mut r)];
            let tris: Vec<[Vec3A; 3]> = (0..4)
                .map(|i| match (i, k % 3) {
                    (0, _) => t0,
                    (_, 0) => [t0[0], t0[1], rv(&mut r)],
                    _ => [rv(&mut r), rv(&mut r), rv(&mut r)],
                })
                .collect();
            let blk = Tri4::new(&tris);
            let lanes = 1 + (k as u32 % 15);
            let target = (t0[0] + t0[1] + t0[2]) / 3.0 + rv(&mut r) * 0.2;
            let d = rv(&mut r).normalize();
            let ray = ibl_core::Ray::new((target - d * 3.0).into(), d.into(), f32::INFINITY);
            let q = QueryRay::new(&ray);
            let tmax = if k % 4 == 0 { 3.0 } else { f32::INFINITY };
            let key = |h: Option<(u32, TriHit)>| {
                h.map(|(l, h)| (l, h.t.to_bits(), h.b1.to_bits(), h.b2.to_bits()))
            };
            let (scalar, simd, any_s, any_v) = match q.kz {
                0 => (
                    closest_in_block_scalar::<0>(&q, &blk, lanes, tmax),
                    // SAFETY: AVX2 and FMA were detected above.
                    unsafe { closest_in_block_sse::<0>(&q, &blk, lanes, tmax) },
                    any_in_block_scalar::<0>(&q, &blk, lanes),
                    // SAFETY: AVX2 and FMA were detected at the top of the test.
                    unsafe { any_in_block_sse::<0>(&q, &blk, lanes) },
                ),
                1 => (
                    closest_in_block_scalar::<1>(&q, &blk, lanes, tmax),
                    // SAFETY: AVX2 and FMA were detected at the top of the test.
                    unsafe { closest_in_block_sse::<1>(&q, &blk, lanes, tmax) },
                    any_in_block_scalar::<1>(&q, &blk, lanes),
                    // SAFETY: AVX2 and FMA were detected at the top of the test.
                    unsafe { any_in_block_sse::<1>(&q, &blk, lanes) },
                ),
                _ => (
                    closest_in_block_scalar::<2>(&q, &blk, lanes, tmax),
                    // SAFETY: AVX2 and FMA were detected at the top of the test.
                    unsafe { closest_in_block_sse::<2>(&q, &blk, lanes, tmax) },
                    any_in_block_scalar::<2>(&q, &blk, lanes),
                    // SAFETY: AVX2 and FMA were detected at the top of the test.
                    unsafe { any_in_block_sse::<2>(&q, &blk, lanes) },
                ),
            };
            assert_eq!(key(scalar), key(simd), "{ray:?} lanes {lanes:b}");
            assert_eq!(any_s, any_v);
            if tmax == f32::INFINITY {
                assert_eq!(any_s, scalar.is_some());
            }
            hits += usize::from(scalar.is_some());
        }
        assert!(hits > 5_000, "{hits}");
    }
}
