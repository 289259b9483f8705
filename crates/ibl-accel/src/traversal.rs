//! CWBVH traversal for closest-hit and occlusion queries, monomorphised per kernel.
//!
//! The loops are obvhs' `traverse!` macro (its stack and child ordering by ray octant) with our
//! node and primitive tests plugged in. The `AVX2 = true` instances are only reachable through
//! the `#[target_feature]` entry points below, which `Accel` calls only after runtime detection.

use crate::query_ray::QueryRay;
use crate::{Accel, Hit, PrimRef, node, sphere, triangle};
use glam::UVec2;
use obvhs::cwbvh::{Traversal, node::CwBvhNode};

/// Fresh traversal state at the root (only called for non-empty BVHs).
#[inline(always)]
fn new_traversal(r: &QueryRay) -> Traversal {
    let mut t = Traversal::default();
    t.reinit(r.d);
    t
}

#[inline(always)]
pub(crate) fn node_test<const AVX2: bool>(
    node: &CwBvhNode,
    r: &QueryRay,
    tmax: f32,
    oct_inv4: u32,
) -> u32 {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: AVX2 = true is only instantiated inside `#[target_feature(enable = "avx2,fma")]`
        // functions, which are only called after detecting both features.
        return unsafe { node::intersect_node_avx2(node, r, tmax, oct_inv4) };
    }
    node::intersect_node_scalar(node, r, tmax, oct_inv4)
}

/// Asks the memory system for the nodes of the hit inner children and the triangles of the
/// hit leaves right after a node test, so that their loads overlap instead of each one waiting
/// for the traversal decision before it (incoherent rays are bound by memory latency).
#[inline(always)]
pub(crate) fn prefetch_hits<P: Copy>(
    b: &crate::Blas<P>,
    node: &CwBvhNode,
    hitmask: u32,
    oct_inv4: u32,
) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let mut inner = hitmask >> 24;
        while inner != 0 {
            let bit = inner.trailing_zeros();
            inner &= inner - 1;
            let slot = bit ^ (oct_inv4 & 0x7);
            let rel = (node.imask as u32 & !(u32::MAX << slot)).count_ones();
            let p = b
                .nodes
                .as_ptr()
                .wrapping_add((node.child_base_idx + rel) as usize)
                as *const i8;
            // SAFETY: prefetching is a hint and never faults, whatever the address.
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(p);
                _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(64));
            }
        }
        let prims = hitmask & 0x00ff_ffff;
        if prims != 0 {
            let lo = prims.trailing_zeros();
            let hi = 31 - prims.leading_zeros();
            let base = b
                .prims
                .as_ptr()
                .wrapping_add((node.primitive_base_idx + lo) as usize)
                as *const i8;
            let bytes = (hi - lo + 1) as usize * size_of::<P>();
            let mut off = 0;
            while off < bytes {
                // SAFETY: as above.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(base.wrapping_add(off)) };
                off += 64;
            }
        }
    }
}

#[inline(always)]
fn node_test_t<const AVX2: bool>(
    node: &CwBvhNode,
    r: &QueryRay,
    tmax: f32,
    oct_inv4: u32,
) -> (u32, [f32; 8]) {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: as in `node_test`.
        return unsafe { node::intersect_node_avx2_t(node, r, tmax, oct_inv4) };
    }
    node::intersect_node_scalar_t(node, r, tmax, oct_inv4)
}

/// The ray's octant code as obvhs' child ordering wants it (three bits, inverted, repeated in
/// each byte).
#[inline(always)]
fn oct_inv4(r: &QueryRay) -> u32 {
    (if r.d.x < 0.0 { 0 } else { 0x0404_0404 })
        | (if r.d.y < 0.0 { 0 } else { 0x0202_0202 })
        | (if r.d.z < 0.0 { 0 } else { 0x0101_0101 })
}

/// Up to this many primitives, a BVH is not traversed but its primitives tested in a flat
/// loop: the root node's test and the traversal set-up cost more than a few primitive tests
/// (shipped scenes of a few spheres on a plane trace 2–3× faster so).
const FLAT: usize = 8;

impl<P: Copy> crate::Blas<P> {
    /// Whether this BVH is small enough to test its primitives in a flat loop ([`FLAT`]).
    #[inline(always)]
    pub(crate) fn is_flat(&self) -> bool {
        self.prims.len() <= FLAT
    }
}

/// Whether `r` hits sphere `s` within its range.
#[inline(always)]
fn hits_sphere(s: &crate::SphereData, r: &QueryRay) -> bool {
    sphere::intersect_sphere(s.center, s.radius, r.o, r.d, r.tmin, r.tmax).is_some()
}

/// Stack entries of the closest-hit traversal; CWBVH trees from obvhs are far shallower
/// (obvhs itself validates depth < 32), the rest is margin.
const STACK: usize = 64;

/// Closest triangle hit: obvhs' `traverse!` loop (same child order), plus each stacked group
/// remembers the smallest entry distance of the children left in it, and groups whose entry
/// lies beyond the best hit found since are dropped when popped instead of having each child
/// node loaded and tested (as Embree does with its distance stack). Returns the BVH-order id
/// of the best triangle (usize::MAX: none) and its barycentrics; `tmax` becomes its distance.
#[inline(always)]
fn closest_tris<const AVX2: bool, const KZ: usize>(
    b: &crate::Blas<crate::TriVerts>,
    r: &QueryRay,
    tmax: &mut f32,
) -> (usize, f32, f32) {
    if b.is_flat() {
        let mut best = (usize::MAX, 0.0, 0.0);
        for (id, p) in b.prims.iter().enumerate() {
            let v = &p.v;
            if let Some(h) = triangle::intersect_triangle::<KZ>(r, v[0], v[1], v[2], *tmax) {
                *tmax = h.t;
                best = (id, h.b1, h.b2);
            }
        }
        return best;
    }
    let oct_inv4 = oct_inv4(r);
    let mut stack = [(UVec2::ZERO, 0f32); STACK];
    let mut sp = 0usize;
    let mut current = UVec2::new(0, 0x8000_0000);
    // Entry distances of the current group's children, by child slot.
    let mut entry = [f32::NEG_INFINITY; 8];
    let mut prims = UVec2::ZERO;
    let mut best = (usize::MAX, 0.0, 0.0);
    loop {
        while prims.y != 0 {
            let bit = 31 - prims.y.leading_zeros();
            prims.y &= !(1u32 << bit);
            let id = (prims.x + bit) as usize;
            // SAFETY: primitive ids from the BVH index its own primitive array.
            let v = &unsafe { b.prims.get_unchecked(id) }.v;
            if let Some(h) = triangle::intersect_triangle::<KZ>(r, v[0], v[1], v[2], *tmax) {
                *tmax = h.t;
                best = (id, h.b1, h.b2);
            }
        }
        if current.y & 0xff00_0000 != 0 {
            let hits_imask = current.y;
            let child_index_offset = 31 - hits_imask.leading_zeros();
            current.y &= !(1u32 << child_index_offset);
            if current.y & 0xff00_0000 != 0 {
                let mut rest = current.y >> 24;
                let mut t = f32::INFINITY;
                while rest != 0 {
                    let bit = rest.trailing_zeros();
                    rest &= rest - 1;
                    t = t.min(entry[(bit ^ (oct_inv4 & 7)) as usize]);
                }
                stack[sp] = (current, t);
                sp += 1;
            }
            let slot_index = (child_index_offset - 24) ^ (oct_inv4 & 0xff);
            let relative_index = (hits_imask & !(0xffff_ffffu32 << slot_index)).count_ones();
            let k = (current.x + relative_index) as usize;
            // SAFETY: node indices come from the BVH itself.
            let node = unsafe { b.nodes.get_unchecked(k) };
            let (m, e) = node_test_t::<AVX2>(node, r, *tmax, oct_inv4);
            prefetch_hits(b, node, m, oct_inv4);
            current = UVec2::new(node.child_base_idx, (m & 0xff00_0000) | node.imask as u32);
            entry = e;
            prims = UVec2::new(node.primitive_base_idx, m & 0x00ff_ffff);
        } else {
            current = UVec2::ZERO;
        }
        if prims.y == 0 && current.y & 0xff00_0000 == 0 {
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let (g, t) = stack[sp];
                if t <= *tmax {
                    // Per-child entries of a popped group are not kept: its recorded minimum
                    // is a lower bound for any subset of its children, which is all it can
                    // be pushed again with.
                    current = g;
                    entry = [t; 8];
                    break;
                }
            }
        }
    }
}

/// Any triangle hit: the same loop as [`closest_tris`] without distances, returning at the
/// first hit (a hand-written loop generates tighter code than `traverse!` with a labelled
/// break here).
#[inline(always)]
fn any_tri<const AVX2: bool, const KZ: usize>(
    b: &crate::Blas<crate::TriVerts>,
    r: &QueryRay,
) -> bool {
    if b.is_flat() {
        return b.prims.iter().any(|p| {
            let v = &p.v;
            triangle::intersect_triangle::<KZ>(r, v[0], v[1], v[2], r.tmax).is_some()
        });
    }
    let oct_inv4 = oct_inv4(r);
    let mut stack = [UVec2::ZERO; STACK];
    let mut sp = 0usize;
    let mut current = UVec2::new(0, 0x8000_0000);
    let mut prims = UVec2::ZERO;
    loop {
        while prims.y != 0 {
            let bit = 31 - prims.y.leading_zeros();
            prims.y &= !(1u32 << bit);
            // SAFETY: primitive ids from the BVH index its own primitive array.
            let v = &unsafe { b.prims.get_unchecked((prims.x + bit) as usize) }.v;
            if triangle::intersect_triangle::<KZ>(r, v[0], v[1], v[2], r.tmax).is_some() {
                return true;
            }
        }
        if current.y & 0xff00_0000 != 0 {
            let hits_imask = current.y;
            let child_index_offset = 31 - hits_imask.leading_zeros();
            current.y &= !(1u32 << child_index_offset);
            if current.y & 0xff00_0000 != 0 {
                stack[sp] = current;
                sp += 1;
            }
            let slot_index = (child_index_offset - 24) ^ (oct_inv4 & 0xff);
            let relative_index = (hits_imask & !(0xffff_ffffu32 << slot_index)).count_ones();
            // SAFETY: node indices come from the BVH itself.
            let node = unsafe { b.nodes.get_unchecked((current.x + relative_index) as usize) };
            let m = node_test::<AVX2>(node, r, r.tmax, oct_inv4);
            prefetch_hits(b, node, m, oct_inv4);
            current = UVec2::new(node.child_base_idx, (m & 0xff00_0000) | node.imask as u32);
            prims = UVec2::new(node.primitive_base_idx, m & 0x00ff_ffff);
        } else {
            current = UVec2::ZERO;
        }
        if prims.y == 0 && current.y & 0xff00_0000 == 0 {
            if sp == 0 {
                return false;
            }
            sp -= 1;
            current = stack[sp];
        }
    }
}

/// Tests BVH-order sphere `id`; a hit nearer than `tmax` becomes `best` and shrinks `tmax`.
#[inline(always)]
fn closer_sphere(
    b: &crate::Blas<crate::SphereData>,
    id: usize,
    r: &QueryRay,
    tmax: &mut f32,
    best: &mut Option<Hit>,
) {
    let s = &b.prims[id];
    if let Some(t) = sphere::intersect_sphere(s.center, s.radius, r.o, r.d, r.tmin, *tmax) {
        *tmax = t;
        *best = Some(Hit {
            t,
            prim: PrimRef::Sphere(b.ids[id]),
            b1: 0.0,
            b2: 0.0,
        });
    }
}

impl Accel {
    /// Closest hit: spheres first (few, cheap, and a hit shortens the triangle search), then
    /// triangles with `tmax` shrunk to the best hit so far.
    #[inline(always)]
    pub(crate) fn closest_kz<const AVX2: bool, const KZ: usize>(
        &self,
        r: &QueryRay,
    ) -> Option<Hit> {
        let mut best = self.closest_spheres(r);
        let mut tmax = best.map_or(r.tmax, |h| h.t);
        if let Some(b) = &self.tris {
            let (best_id, b1, b2) = closest_tris::<AVX2, KZ>(b, r, &mut tmax);
            if best_id != usize::MAX {
                best = Some(Hit {
                    t: tmax,
                    prim: PrimRef::Triangle(b.ids[best_id]),
                    b1,
                    b2,
                });
            }
        }
        best
    }

    /// Any hit, with early exit: spheres first, then triangles.
    #[inline(always)]
    pub(crate) fn occluded_kz<const AVX2: bool, const KZ: usize>(&self, r: &QueryRay) -> bool {
        if self.spheres.is_some() && self.occluded_spheres(r) {
            return true;
        }
        match &self.tris {
            Some(b) => any_tri::<AVX2, KZ>(b, r),
            None => false,
        }
    }

    /// The closest sphere hit (scalar node test: sphere BVHs are tiny).
    pub(crate) fn closest_spheres(&self, r: &QueryRay) -> Option<Hit> {
        let b = self.spheres.as_ref()?;
        let mut best = None;
        let mut tmax = r.tmax;
        if b.is_flat() {
            for id in 0..b.prims.len() {
                closer_sphere(b, id, r, &mut tmax, &mut best);
            }
            return best;
        }
        let mut state = new_traversal(r);
        let mut node;
        obvhs::traverse!(
            b,
            node,
            state,
            node_test::<false>(node, r, tmax, state.oct_inv4),
            closer_sphere(b, state.primitive_id as usize, r, &mut tmax, &mut best)
        );
        best
    }

    /// Whether any sphere is hit (scalar node test: sphere BVHs are tiny).
    pub(crate) fn occluded_spheres(&self, r: &QueryRay) -> bool {
        let Some(b) = &self.spheres else {
            return false;
        };
        if b.is_flat() {
            return b.prims.iter().any(|s| hits_sphere(s, r));
        }
        let mut state = new_traversal(r);
        let mut node;
        let mut hit = false;
        'spheres: {
            obvhs::traverse!(
                b,
                node,
                state,
                node_test::<false>(node, r, r.tmax, state.oct_inv4),
                if hits_sphere(&b.prims[state.primitive_id as usize], r) {
                    hit = true;
                    break 'spheres;
                }
            );
        }
        hit
    }

    /// Closest hit, dispatched once per ray on its dominant axis.
    #[inline(always)]
    pub(crate) fn closest_impl<const AVX2: bool>(&self, r: &QueryRay) -> Option<Hit> {
        match r.kz {
            0 => self.closest_kz::<AVX2, 0>(r),
            1 => self.closest_kz::<AVX2, 1>(r),
            _ => self.closest_kz::<AVX2, 2>(r),
        }
    }

    /// Occlusion, dispatched once per ray on its dominant axis.
    #[inline(always)]
    pub(crate) fn occluded_impl<const AVX2: bool>(&self, r: &QueryRay) -> bool {
        match r.kz {
            0 => self.occluded_kz::<AVX2, 0>(r),
            1 => self.occluded_kz::<AVX2, 1>(r),
            _ => self.occluded_kz::<AVX2, 2>(r),
        }
    }

    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(crate) unsafe fn closest_avx2(&self, r: &QueryRay) -> Option<Hit> {
        self.closest_impl::<true>(r)
    }

    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(crate) unsafe fn occluded_avx2(&self, r: &QueryRay) -> bool {
        self.occluded_impl::<true>(r)
    }
}
