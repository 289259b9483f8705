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

use crate::bvh8::{Node8, NodeRay};
use crate::query_ray::QueryRay;
use crate::traversal::{TriLeaves, Walk, hit_blocks, hit_lanes, node_test, prefetch};
use crate::triangle::Tri4;
use crate::{Accel, Blas, Hit, Kernel, PrimRef};

/// Rays in flight per batch traversal (enough misses in flight to cover the latency of the
/// last-level cache, few enough that the lanes' stack tops stay in L1).
const LANES: usize = 8;

/// One ray's traversal in progress.
struct Lane {
    r: QueryRay,
    nr: NodeRay,
    w: Walk,
    /// The node being visited (already prefetched).
    node: u32,
    /// Whether `node`'s test is due; else its test result below waits for `after_test`.
    test_due: bool,
    mask: u32,
    entry: [f32; 8],
    /// Index of the ray in the batch.
    idx: usize,
    /// Whether an occlusion query found a hit.
    hit: bool,
    /// Closest-hit queries: BVH-order slot of the best triangle so far (u32::MAX: none) and
    /// its barycentrics; `w.tmax` is its distance.
    best: u32,
    bary: (f32, f32),
}

/// Cache lines of one node and of one leaf block.
const NODE_LINES: usize = size_of::<Node8>() / 64;
const BLOCK_LINES: usize = size_of::<Tri4>().div_ceil(64);

/// Advances one lane by one node test or by the leaf tests and child choice that follow it.
/// Returns whether something was hit when the lane's traversal has finished (for `CLOSEST`,
/// after the whole tree was searched; otherwise at the first hit). The lane runs exactly the
/// steps of the single-ray walk, so the answers are the same.
#[inline(always)]
fn step<const AVX2: bool, const KZ: usize, const CLOSEST: bool>(
    b: &Blas<Tri4>,
    l: &mut Lane,
) -> Option<bool> {
    // SAFETY: node indices come from the BVH itself.
    let node = unsafe { b.nodes.get_unchecked(l.node as usize) };
    if l.test_due {
        (l.mask, l.entry) = node_test::<AVX2>(node, &l.r, &l.nr, l.w.tmax);
        l.test_due = false;
        let leaves = l.mask & u32::from(node.leaf_mask);
        if leaves != 0 {
            for (block, _) in hit_blocks(node, hit_lanes::<AVX2>(node, leaves)) {
                prefetch(b.prims.as_ptr().wrapping_add(block as usize), BLOCK_LINES);
            }
            return None; // test the (prefetched) triangles on this lane's next turn
        }
    }
    let mut leaves = TriLeaves::<AVX2, KZ, CLOSEST> {
        b,
        r: &l.r,
        hit: l.hit,
        best: l.best,
        bary: l.bary,
    };
    let next =
        l.w.after_test::<AVX2, CLOSEST>(node, l.mask, &l.entry, &mut leaves);
    (l.hit, l.best, l.bary) = (leaves.hit, leaves.best, leaves.bary);
    match next {
        Some(n) => {
            prefetch(b.nodes.as_ptr().wrapping_add(n as usize), NODE_LINES);
            l.node = n;
            l.test_due = true;
            None
        }
        None => Some(if CLOSEST { l.best != u32::MAX } else { l.hit }),
    }
}

impl Accel {
    /// The triangle BVH when batches should traverse it: none for flat (tiny) triangle sets,
    /// which have no traversal to interleave, and whose single-ray path also breaks ties
    /// between equal-distance hits its own way.
    fn batch_tris(&self) -> Option<&Blas<Tri4>> {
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
    b: &Blas<Tri4>,
    rays: &[(u32, QueryRay)],
    out: &mut [bool],
) {
    occluded_lanes::<true, KZ>(b, rays, out)
}

fn occluded_lanes<const AVX2: bool, const KZ: usize>(
    b: &Blas<Tri4>,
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
    b: &Blas<Tri4>,
    rays: &[(u32, QueryRay)],
    out: &mut [Option<Hit>],
) {
    closest_lanes::<true, KZ>(b, rays, out)
}

fn closest_lanes<const AVX2: bool, const KZ: usize>(
    b: &Blas<Tri4>,
    rays: &[(u32, QueryRay)],
    out: &mut [Option<Hit>],
) {
    run_lanes::<AVX2, KZ, true>(b, rays, |l, hit| {
        if hit {
            out[l.idx] = Some(Hit {
                t: l.w.tmax,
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
    b: &Blas<Tri4>,
    rays: &[(u32, QueryRay)],
    mut done: impl FnMut(&Lane, bool),
) {
    let mut next = 0;
    let start = |next: &mut usize| -> Option<Lane> {
        let &(idx, r) = rays.get(*next)?;
        *next += 1;
        prefetch(b.nodes.as_ptr(), NODE_LINES);
        Some(Lane {
            r,
            nr: NodeRay::new(&r),
            w: Walk::new(r.tmax),
            node: 0,
            test_due: true,
            mask: 0,
            entry: [0.0; 8],
            idx: idx as usize,
            hit: false,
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
