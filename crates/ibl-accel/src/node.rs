//! Ray/node tests for obvhs' compressed 8-wide BVH nodes (`CwBvhNode`).
//!
//! obvhs' own node test clamps the entry distance to an absolute 1e-4, which silently culls
//! geometry closer than 1e-4 scene units to the ray origin; ours clamp to the ray's `tmin`, so
//! scenes modelled in any unit are traced exactly. Each function returns the child hit mask
//! that `obvhs::traverse!` expects (inner children in the top byte, leaf primitives below).
//!
//! Slab tests in floating point are not watertight: where two sibling boxes share a face, a
//! ray crossing that face at a surface point can be rounded out of both. A child's slab
//! distance is `q·adj_d + adj_o` (quantised plane `q`, per-node constants), whose rounding
//! error is below a few ulps of `|adj_o| + 255·|adj_d|`; [`slab_pad`] widens every slab by
//! that bound (in the broadcast constants, so it costs nothing per child), which makes the
//! traversal conservative (Ize 2013 does the same with a relative tmax scale).

use crate::query_ray::QueryRay;
use glam::Vec3A;
use obvhs::cwbvh::node::CwBvhNode;

/// Portable node test, one child at a time.
#[inline(always)]
pub(crate) fn intersect_node_scalar(
    node: &CwBvhNode,
    r: &QueryRay,
    tmax: f32,
    oct_inv4: u32,
) -> u32 {
    // The entry distances are dead here and fold away once inlined.
    intersect_node_scalar_t(node, r, tmax, oct_inv4).0
}

/// Per-axis bound on the rounding error of a child's slab distance `q·adj_d + adj_o`
/// (`adj_o` carries two roundings of `(p − o)/d`, the product and the sum one each; 8 ulps
/// of the largest magnitude involved covers them with margin).
#[inline(always)]
pub(crate) fn slab_pad(adj_d: Vec3A, adj_o: Vec3A) -> Vec3A {
    (adj_o.abs() + adj_d.abs() * 255.0) * (8.0 * f32::EPSILON)
}

/// The same test for all 8 children at once with AVX2 + FMA (runtime-detected): one 256-bit
/// pass over the quantised planes and a branch-free hit mask (obvhs' SSE test does 2×4 children
/// and assembles the mask with 8 data-dependent branches). Learned from the `cwbvh_avx2`
/// variant of shared/tools/raybench, plus the `tmin` clamp and the conservative padding above.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn intersect_node_avx2(
    node: &CwBvhNode,
    r: &QueryRay,
    tmax: f32,
    oct_inv4: u32,
) -> u32 {
    // The entry distances are dead here and their store folds away once inlined.
    // SAFETY: same target features as this function.
    unsafe { intersect_node_avx2_t(node, r, tmax, oct_inv4).0 }
}

/// [`intersect_node_scalar`] that also returns every child's entry distance (by child slot;
/// meaningful for hit children only), so that the closest-hit traversal can drop stacked
/// children once a hit closer than all of them has been found.
#[inline(always)]
pub(crate) fn intersect_node_scalar_t(
    node: &CwBvhNode,
    r: &QueryRay,
    tmax: f32,
    oct_inv4: u32,
) -> (u32, [f32; 8]) {
    let adj_d = node.compute_extent() * r.inv_d;
    let adj_o = (Vec3A::from(node.p) - r.o) * r.inv_d;
    let pad = slab_pad(adj_d, adj_o);
    let (o_near, o_far) = (adj_o - pad, adj_o + pad);
    let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
    let neg = r.inv_d.cmplt(Vec3A::ZERO);
    let mut mask = 0u32;
    let mut entry = [0f32; 8];
    #[allow(clippy::needless_range_loop)] // ch indexes seven parallel arrays
    for ch in 0..8 {
        let lo = Vec3A::new(
            node.child_min_x[ch] as f32,
            node.child_min_y[ch] as f32,
            node.child_min_z[ch] as f32,
        );
        let hi = Vec3A::new(
            node.child_max_x[ch] as f32,
            node.child_max_y[ch] as f32,
            node.child_max_z[ch] as f32,
        );
        let near = Vec3A::select(neg, hi, lo) * adj_d + o_near;
        let far = Vec3A::select(neg, lo, hi) * adj_d + o_far;
        let t0 = near.max_element().max(r.tmin);
        let t1 = far.min_element().min(tmax);
        entry[ch] = t0;
        if t0 <= t1 {
            let bits = ((child_bits8 >> (ch * 8)) & 0xff) as u32;
            let index = ((bit_index8 >> (ch * 8)) & 0xff) as u32;
            mask |= bits << index;
        }
    }
    (mask, entry)
}

/// [`intersect_node_avx2`] that also returns the children's entry distances (see
/// [`intersect_node_scalar_t`]).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn intersect_node_avx2_t(
    node: &CwBvhNode,
    r: &QueryRay,
    tmax: f32,
    oct_inv4: u32,
) -> (u32, [f32; 8]) {
    use std::arch::x86_64::*;
    #[inline(always)]
    fn load8(b: &[u8; 8]) -> __m256 {
        // SAFETY: reads exactly the 8 bytes of `b`; AVX2 is enabled in the caller.
        unsafe {
            _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(
                b.as_ptr() as *const __m128i
            )))
        }
    }
    let adj_d = node.compute_extent() * r.inv_d;
    let adj_o = (Vec3A::from(node.p) - r.o) * r.inv_d;
    let pad = slab_pad(adj_d, adj_o);
    let (o_near, o_far) = (adj_o - pad, adj_o + pad);
    let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
    let (lx, hx) = (load8(&node.child_min_x), load8(&node.child_max_x));
    let (ly, hy) = (load8(&node.child_min_y), load8(&node.child_max_y));
    let (lz, hz) = (load8(&node.child_min_z), load8(&node.child_max_z));
    let (nx, fx) = if r.inv_d.x < 0.0 { (hx, lx) } else { (lx, hx) };
    let (ny, fy) = if r.inv_d.y < 0.0 { (hy, ly) } else { (ly, hy) };
    let (nz, fz) = if r.inv_d.z < 0.0 { (hz, lz) } else { (lz, hz) };
    let s = _mm256_set1_ps;
    let tminx = _mm256_fmadd_ps(nx, s(adj_d.x), s(o_near.x));
    let tminy = _mm256_fmadd_ps(ny, s(adj_d.y), s(o_near.y));
    let tminz = _mm256_fmadd_ps(nz, s(adj_d.z), s(o_near.z));
    let tmaxx = _mm256_fmadd_ps(fx, s(adj_d.x), s(o_far.x));
    let tmaxy = _mm256_fmadd_ps(fy, s(adj_d.y), s(o_far.y));
    let tmaxz = _mm256_fmadd_ps(fz, s(adj_d.z), s(o_far.z));
    let t0 = _mm256_max_ps(_mm256_max_ps(tminx, tminy), _mm256_max_ps(tminz, s(r.tmin)));
    let t1 = _mm256_min_ps(_mm256_min_ps(tmaxx, tmaxy), _mm256_min_ps(tmaxz, s(tmax)));
    let hit = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(t0, t1));
    let cb = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(child_bits8 as i64));
    let bi = _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(bit_index8 as i64));
    let v = _mm256_and_si256(_mm256_sllv_epi32(cb, bi), hit);
    let v = _mm_or_si128(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
    let v = _mm_or_si128(v, _mm_unpackhi_epi64(v, v));
    let v = _mm_or_si128(v, _mm_srli_epi64::<32>(v));
    let mut entry = [0f32; 8];
    // SAFETY: `entry` has room for the 8 lanes.
    unsafe { _mm256_storeu_ps(entry.as_mut_ptr(), t0) };
    (_mm_cvtsi128_si32(v) as u32, entry)
}
