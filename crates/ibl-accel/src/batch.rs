//! Batched occlusion queries: several rays traversed in lock-step, round robin, so that the
//! memory latency of one ray's next node is hidden behind the work of the others.
//!
//! Incoherent shadow and AO rays over a large scene are bound by memory latency, not
//! arithmetic: each node visit waits for a cache miss whose address depends on the previous
//! node test. Interleaving `LANES` independent traversals and prefetching each lane's next
//! node before switching to the next lane turns that chain of dependent misses into
//! overlapping ones (the "group prefetching" of database hash joins, applied to BVHs). Each
//! lane runs exactly the single-ray algorithm, so the answers are identical to
//! [`Accel::occluded`](crate::Accel::occluded).

use crate::query_ray::QueryRay;
use crate::traversal::{node_test, prefetch_hits};
use crate::{Accel, Blas, Hit, Kernel, PrimRef, TriVerts, triangle};
use glam::uvec2;
use obvhs::cwbvh::Traversal;
use obvhs::faststack::FastStack;

/// Rays in flight per batch traversal (enough misses in flight to cover the latency of the
/// last-level cache, few enough that the lanes' stacks stay in L1).
const LANES: usize = 8;
const NO_NODE: u32 = u32::MAX;

/// One ray's traversal in progress.
struct Lane {
    r: QueryRay,
    st: Traversal,
    /// Node whose test is due (already prefetched), or NO_NODE.
    pending: u32,
    /// Index of the ray in the batch.
    idx: usize,
    /// Closest-hit queries: BVH-order id of the best triangle so far (u32::MAX: none) and its
    /// barycentrics; `r.tmax` is its distance.
    best: u32,
    bary: (f32, f32),
}

/// Removes the nearest child from `group` and returns its node index (obvhs' traverse! order).
#[inline(always)]
fn pick_child(st: &mut Traversal) -> u32 {
    let hits_imask = st.current_group.y;
    let child_index_offset = 31 - hits_imask.leading_zeros();
    st.current_group.y &= !(1u32 << child_index_offset);
    if st.current_group.y & 0xff00_0000 != 0 {
        st.stack.push(st.current_group);
    }
    let slot_index = (child_index_offset - 24) ^ (st.oct_inv4 & 0xff);
    let relative_index = (hits_imask & !(0xffff_ffffu32 << slot_index)).count_ones();
    st.current_group.x + relative_index
}

#[inline(always)]
fn prefetch_node<P: Copy>(b: &Blas<P>, k: u32) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = b.nodes.as_ptr().wrapping_add(k as usize) as *const i8;
        // SAFETY: prefetching is a hint and never faults.
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(64));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (b, k);
}

/// Advances one lane by one node test or one round of primitive tests. Returns whether
/// something was hit when the lane's traversal has finished (for `CLOSEST`, after the whole
/// tree was searched with `tmax` shrinking to the best hit; otherwise at the first hit).
#[inline(always)]
fn step<const AVX2: bool, const KZ: usize, const CLOSEST: bool>(
    b: &Blas<TriVerts>,
    l: &mut Lane,
) -> Option<bool> {
    if l.pending != NO_NODE {
        // SAFETY: node indices come from the BVH itself.
        let node = unsafe { b.nodes.get_unchecked(l.pending as usize) };
        l.pending = NO_NODE;
        let m = node_test::<AVX2>(node, &l.r, l.r.tmax, l.st.oct_inv4);
        prefetch_hits(b, node, m, l.st.oct_inv4);
        l.st.current_group = uvec2(node.child_base_idx, (m & 0xff00_0000) | node.imask as u32);
        l.st.primitive_group = uvec2(node.primitive_base_idx, m & 0x00ff_ffff);
        if l.st.primitive_group.y != 0 {
            return None; // test the (prefetched) triangles on this lane's next turn
        }
    } else {
        while l.st.primitive_group.y != 0 {
            let bit = 31 - l.st.primitive_group.y.leading_zeros();
            l.st.primitive_group.y &= !(1u32 << bit);
            let id = (l.st.primitive_group.x + bit) as usize;
            // SAFETY: primitive ids from the BVH index its own primitive array.
            let v = &unsafe { b.prims.get_unchecked(id) }.v;
            if let Some(h) = triangle::intersect_triangle::<KZ>(&l.r, v[0], v[1], v[2], l.r.tmax) {
                if !CLOSEST {
                    return Some(true);
                }
                l.r.tmax = h.t;
                l.best = id as u32;
                l.bary = (h.b1, h.b2);
            }
        }
    }
    if l.st.current_group.y & 0xff00_0000 == 0 {
        if l.st.stack.is_empty() {
            return Some(l.best != u32::MAX);
        }
        l.st.current_group = l.st.stack.pop_fast();
    }
    let k = pick_child(&mut l.st);
    prefetch_node(b, k);
    l.pending = k;
    None
}

impl Accel {
    /// The triangle BVH when batches should traverse it: none for flat (tiny) triangle sets,
    /// which have no traversal to interleave, and whose single-ray path also breaks ties
    /// between equal-distance hits its own way.
    fn batch_tris(&self) -> Option<&Blas<TriVerts>> {
        self.tris.as_ref().filter(|b| !b.is_flat())
    }

    /// Closest hits for many rays at once: `out[i] = self.intersect(&rays[i])`, computed with
    /// several traversals interleaved to hide memory latency (helps incoherent rays such as
    /// bounce rays; camera rays are usually as fast one at a time). Identical answers.
    ///
    /// # Panics
    /// If `out` and `rays` differ in length.
    pub fn intersect_batch(&self, rays: &[ibl_core::Ray], out: &mut [Option<Hit>]) {
        assert_eq!(
            rays.len(),
            out.len(),
            "intersect_batch: rays and out differ in length"
        );
        let Some(b) = self.batch_tris() else {
            for (o, r) in out.iter_mut().zip(rays) {
                *o = self.intersect(r);
            }
            return;
        };
        let mut by_axis: [Vec<(u32, QueryRay)>; 3] = Default::default();
        for (i, ray) in rays.iter().enumerate() {
            let mut r = QueryRay::new(ray);
            out[i] = None;
            if !r.is_traceable() {
                continue;
            }
            // Spheres first, as in `intersect`: their best hit bounds the triangle search.
            out[i] = self.closest_spheres(&r);
            if let Some(h) = out[i] {
                r.tmax = h.t;
            }
            by_axis[r.kz].push((i as u32, r));
        }
        for (kz, list) in by_axis.iter().enumerate() {
            match (self.kernel, kz) {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `Kernel::Avx2` is only ever set after detecting AVX2 and FMA.
                (Kernel::Avx2, 0) => unsafe { closest_lanes_avx2::<0>(b, list, out) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as above.
                (Kernel::Avx2, 1) => unsafe { closest_lanes_avx2::<1>(b, list, out) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as above.
                (Kernel::Avx2, _) => unsafe { closest_lanes_avx2::<2>(b, list, out) },
                (_, 0) => closest_lanes::<false, 0>(b, list, out),
                (_, 1) => closest_lanes::<false, 1>(b, list, out),
                _ => closest_lanes::<false, 2>(b, list, out),
            }
        }
    }

    /// Occlusion for many rays at once: `out[i] = self.occluded(&rays[i])`, computed with
    /// several traversals interleaved to hide memory latency (faster for incoherent rays such
    /// as AO and shadow rays over large scenes; identical answers).
    ///
    /// # Panics
    /// If `out` and `rays` differ in length.
    pub fn occluded_batch(&self, rays: &[ibl_core::Ray], out: &mut [bool]) {
        assert_eq!(
            rays.len(),
            out.len(),
            "occluded_batch: rays and out differ in length"
        );
        let Some(b) = self.batch_tris() else {
            for (o, r) in out.iter_mut().zip(rays) {
                *o = self.occluded(r);
            }
            return;
        };
        // Spheres (few, cheap) and untraceable rays are answered directly; the rest is
        // grouped by dominant axis so the triangle test stays monomorphic.
        let mut by_axis: [Vec<(u32, QueryRay)>; 3] = Default::default();
        for (i, ray) in rays.iter().enumerate() {
            let r = QueryRay::new(ray);
            out[i] = false;
            if !r.is_traceable() {
                continue;
            }
            if self.spheres.is_some() && self.occluded_spheres(&r) {
                out[i] = true;
                continue;
            }
            by_axis[r.kz].push((i as u32, r));
        }
        for (kz, list) in by_axis.iter().enumerate() {
            match (self.kernel, kz) {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: `Kernel::Avx2` is only ever set after detecting AVX2 and FMA.
                (Kernel::Avx2, 0) => unsafe { occluded_lanes_avx2::<0>(b, list, out) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as above.
                (Kernel::Avx2, 1) => unsafe { occluded_lanes_avx2::<1>(b, list, out) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as above.
                (Kernel::Avx2, _) => unsafe { occluded_lanes_avx2::<2>(b, list, out) },
                (_, 0) => occluded_lanes::<false, 0>(b, list, out),
                (_, 1) => occluded_lanes::<false, 1>(b, list, out),
                _ => occluded_lanes::<false, 2>(b, list, out),
            }
        }
    }
}

/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn occluded_lanes_avx2<const KZ: usize>(
    b: &Blas<TriVerts>,
    rays: &[(u32, QueryRay)],
    out: &mut [bool],
) {
    occluded_lanes::<true, KZ>(b, rays, out)
}

fn occluded_lanes<const AVX2: bool, const KZ: usize>(
    b: &Blas<TriVerts>,
    rays: &[(u32, QueryRay)],
    out: &mut [bool],
) {
    run_lanes::<AVX2, KZ, false>(b, rays, |l, hit| out[l.idx] = hit);
}

/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn closest_lanes_avx2<const KZ: usize>(
    b: &Blas<TriVerts>,
    rays: &[(u32, QueryRay)],
    out: &mut [Option<Hit>],
) {
    closest_lanes::<true, KZ>(b, rays, out)
}

fn closest_lanes<const AVX2: bool, const KZ: usize>(
    b: &Blas<TriVerts>,
    rays: &[(u32, QueryRay)],
    out: &mut [Option<Hit>],
) {
    run_lanes::<AVX2, KZ, true>(b, rays, |l, hit| {
        if hit {
            out[l.idx] = Some(Hit {
                t: l.r.tmax,
                prim: PrimRef::Triangle(b.ids[l.best as usize]),
                b1: l.bary.0,
                b2: l.bary.1,
            });
        }
    });
}

/// The round-robin loop: keeps up to LANES traversals in flight, refilling finished lanes;
/// `done` receives each finished lane and whether it hit.
#[inline(always)]
fn run_lanes<const AVX2: bool, const KZ: usize, const CLOSEST: bool>(
    b: &Blas<TriVerts>,
    rays: &[(u32, QueryRay)],
    mut done: impl FnMut(&Lane, bool),
) {
    let mut next = 0;
    let start = |next: &mut usize| -> Option<Lane> {
        let &(idx, r) = rays.get(*next)?;
        *next += 1;
        let mut st = Traversal::default();
        st.reinit(r.d);
        // The root is node 0: pick it through the same path as every other node.
        let k = pick_child(&mut st);
        prefetch_node(b, k);
        Some(Lane {
            r,
            st,
            pending: k,
            idx: idx as usize,
            best: u32::MAX,
            bary: (0.0, 0.0),
        })
    };
    let mut lanes: Vec<Lane> = (0..LANES).map_while(|_| start(&mut next)).collect();
    while !lanes.is_empty() {
        let mut i = 0;
        while i < lanes.len() {
            if let Some(hit) = step::<AVX2, KZ, CLOSEST>(b, &mut lanes[i]) {
                done(&lanes[i], hit);
                match start(&mut next) {
                    Some(l) => lanes[i] = l,
                    None => {
                        lanes.swap_remove(i);
                        continue;
                    }
                }
            }
            i += 1;
        }
    }
}
