//! Single-ray traversal of the 8-wide BVH for closest-hit and occlusion queries,
//! monomorphised per kernel and per dominant ray axis.
//!
//! Each visit tests all 8 children of a node at once, tests the node's hit *leaves* right
//! away (one SIMD pass per shared triangle block: a closest-hit search shrinks `tmax` early,
//! an occlusion query may end), then descends into a hit inner child (for closest hits the
//! nearest) and stacks the others with their entry distances. Closest-hit queries drop stacked nodes whose entry lies beyond the best hit
//! found since (Embree's distance stack). The `AVX2 = true` instances are only reachable
//! through the `#[target_feature]` entry points below, which `Accel` calls only after runtime
//! detection.

use crate::bvh8::{self, Node8, NodeRay, block_parts, range_parts};
use crate::query_ray::QueryRay;
use crate::{Accel, Blas, Hit, PrimRef, SphereData, sphere, triangle};

/// Stack entries: the stack holds at most 7 pending siblings per node on the current path,
/// and trees are at most `bvh8::MAX_DEPTH` = 32 levels deep (`bvh8::build_tree`), so
/// 8 · 32 covers every tree.
pub(crate) const STACK: usize = 256;

/// The node test of the kernel.
#[inline(always)]
pub(crate) fn node_test<const AVX2: bool>(
    node: &Node8,
    r: &QueryRay,
    nr: &NodeRay,
    tmax: f32,
) -> (u32, [f32; 8]) {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: AVX2 = true is only instantiated inside `#[target_feature(enable = "avx2,fma")]`
        // functions, which are only called after detecting both features.
        return unsafe { bvh8::intersect_avx2(node, r, nr, tmax) };
    }
    bvh8::intersect_scalar(node, r, nr, tmax)
}

/// Asks the memory system for `lines` cache lines at `p` (a hint: never faults).
#[inline(always)]
pub(crate) fn prefetch<T>(p: *const T, lines: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = p as *const i8;
        for i in 0..lines {
            // SAFETY: prefetching is a hint and never faults, whatever the address.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(64 * i)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (p, lines);
}

/// What a traversal does with a node's hit leaves (bit mask `leaves` over its child slots):
/// test their primitives, shrink `tmax` to a closer hit; true ends the query. A trait with
/// `#[inline(always)]` methods rather than a closure, so that the SIMD primitive tests are
/// inlined into the traversal loop.
pub(crate) trait LeafTest {
    fn test(&mut self, node: &Node8, leaves: u32, tmax: &mut f32) -> bool;
}

/// A closure over one leaf reference at a time is a leaf test (the sphere BVHs use them:
/// they are small and scalar).
pub(crate) struct FnLeaf<F>(pub(crate) F);

impl<F: FnMut(u32, &mut f32) -> bool> LeafTest for FnLeaf<F> {
    #[inline(always)]
    fn test(&mut self, node: &Node8, mut leaves: u32, tmax: &mut f32) -> bool {
        while leaves != 0 {
            let ch = leaves.trailing_zeros() as usize;
            leaves &= leaves - 1;
            if (self.0)(node.child[ch], tmax) {
                return true;
            }
        }
        false
    }
}

/// The triangle leaf test: `CLOSEST` keeps the nearest hit (`best`, its BVH-order slot, and
/// `bary`), otherwise `hit` records the first hit and ends the query.
pub(crate) struct TriLeaves<'a, const AVX2: bool, const KZ: usize, const CLOSEST: bool> {
    pub(crate) b: &'a Blas<triangle::Tri4>,
    pub(crate) r: &'a QueryRay,
    pub(crate) hit: bool,
    pub(crate) best: u32,
    pub(crate) bary: (f32, f32),
}

impl<'a, const AVX2: bool, const KZ: usize, const CLOSEST: bool> TriLeaves<'a, AVX2, KZ, CLOSEST> {
    #[inline(always)]
    pub(crate) fn new(b: &'a Blas<triangle::Tri4>, r: &'a QueryRay) -> Self {
        TriLeaves {
            b,
            r,
            hit: false,
            best: u32::MAX,
            bary: (0.0, 0.0),
        }
    }

    /// Tests lanes `lanes` of block `blk` in one pass.
    #[inline(always)]
    fn block(&mut self, blk: u32, lanes: u32, tmax: &mut f32) -> bool {
        // SAFETY: block indices come from the BVH itself.
        let block = unsafe { self.b.prims.get_unchecked(blk as usize) };
        let r = self.r;
        if CLOSEST {
            #[cfg(target_arch = "x86_64")]
            let hit = if AVX2 {
                // SAFETY: as in `node_test`.
                unsafe { triangle::closest_in_block_sse::<KZ>(r, block, lanes, *tmax) }
            } else {
                triangle::closest_in_block_scalar::<KZ>(r, block, lanes, *tmax)
            };
            #[cfg(not(target_arch = "x86_64"))]
            let hit = triangle::closest_in_block_scalar::<KZ>(r, block, lanes, *tmax);
            if let Some((lane, h)) = hit {
                *tmax = h.t;
                self.best = blk * 4 + lane;
                self.bary = (h.b1, h.b2);
            }
            false
        } else {
            #[cfg(target_arch = "x86_64")]
            let hit = if AVX2 {
                // SAFETY: as in `node_test`.
                unsafe { triangle::any_in_block_sse::<KZ>(r, block, lanes) }
            } else {
                triangle::any_in_block_scalar::<KZ>(r, block, lanes)
            };
            #[cfg(not(target_arch = "x86_64"))]
            let hit = triangle::any_in_block_scalar::<KZ>(r, block, lanes);
            self.hit = hit;
            hit
        }
    }
}

impl<const AVX2: bool, const KZ: usize, const CLOSEST: bool> LeafTest
    for TriLeaves<'_, AVX2, KZ, CLOSEST>
{
    /// Hit leaves that share a block (adjacent slots, see `pack_leaves`) are tested together.
    #[inline(always)]
    fn test(&mut self, node: &Node8, mut leaves: u32, tmax: &mut f32) -> bool {
        while leaves != 0 {
            let (blk, mut lanes) = block_parts(node.child[leaves.trailing_zeros() as usize]);
            leaves &= leaves - 1;
            while leaves != 0 {
                let (b2, l2) = block_parts(node.child[leaves.trailing_zeros() as usize]);
                if b2 != blk {
                    break;
                }
                lanes |= l2;
                leaves &= leaves - 1;
            }
            if self.block(blk, lanes, tmax) {
                return true;
            }
        }
        false
    }
}

/// One traversal in progress: the stack of (node, entry distance) still to visit and the
/// current `tmax` (the best hit's distance for closest-hit queries).
pub(crate) struct Walk {
    stack: [std::mem::MaybeUninit<(u32, f32)>; STACK],
    sp: usize,
    pub(crate) tmax: f32,
}

impl Walk {
    #[inline(always)]
    pub(crate) fn new(tmax: f32) -> Self {
        Walk {
            stack: [const { std::mem::MaybeUninit::uninit() }; STACK],
            sp: 0,
            tmax,
        }
    }

    /// Everything after a node test with hit mask `mask` and entry distances `entry`: tests
    /// the hit leaves with `leaf` (which may shrink `tmax`, and returns true to end the
    /// query), then returns the next node to visit — the nearest hit inner child, the others
    /// stacked — or `None` when the query is over. `CLOSEST` drops nodes whose entry lies
    /// beyond `tmax`.
    #[inline(always)]
    pub(crate) fn after_test<const CLOSEST: bool>(
        &mut self,
        node: &Node8,
        mask: u32,
        entry: &[f32; 8],
        leaf: &mut impl LeafTest,
    ) -> Option<u32> {
        let leaves = mask & u32::from(node.leaf_mask);
        if leaves != 0 && leaf.test(node, leaves, &mut self.tmax) {
            return None;
        }
        let mut inner = mask & !leaves;
        if !CLOSEST {
            // Occlusion: every hit child is searched unless a hit ends the query, and the
            // order was measured not to matter; slot order needs no distances.
            if inner != 0 {
                let first = node.child[inner.trailing_zeros() as usize];
                inner &= inner - 1;
                while inner != 0 {
                    let ch = inner.trailing_zeros() as usize;
                    inner &= inner - 1;
                    self.push((node.child[ch], 0.0));
                }
                return Some(first);
            }
            return self.pop::<false>();
        }
        let mut best: Option<(u32, f32)> = None;
        while inner != 0 {
            let ch = inner.trailing_zeros() as usize;
            inner &= inner - 1;
            let t = entry[ch];
            if t > self.tmax {
                continue;
            }
            let c = (node.child[ch], t);
            match best {
                None => best = Some(c),
                Some(b) => {
                    let (near, far) = if t < b.1 { (c, b) } else { (b, c) };
                    best = Some(near);
                    self.push(far);
                }
            }
        }
        match best {
            Some((n, _)) => Some(n),
            None => self.pop::<true>(),
        }
    }

    #[inline(always)]
    fn push(&mut self, entry: (u32, f32)) {
        self.stack[self.sp] = std::mem::MaybeUninit::new(entry);
        self.sp += 1;
    }

    /// The next stacked node; `CULL` skips those whose entry lies beyond `tmax`.
    #[inline(always)]
    fn pop<const CULL: bool>(&mut self) -> Option<u32> {
        if !CULL {
            // No loop: the first stacked node is the answer (measured: the loop form cost
            // 3–4 % on occlusion rays).
            if self.sp == 0 {
                return None;
            }
            self.sp -= 1;
            // SAFETY: entries below `sp` have all been written.
            return Some(unsafe { self.stack[self.sp].assume_init() }.0);
        }
        while self.sp > 0 {
            self.sp -= 1;
            // SAFETY: entries below `sp` have all been written.
            let (n, t) = unsafe { self.stack[self.sp].assume_init() };
            if !CULL || t <= self.tmax {
                return Some(n);
            }
        }
        None
    }
}

/// Runs a whole traversal from the root; `leaf` as in [`Walk::after_test`].
#[inline(always)]
fn walk<const AVX2: bool, const CLOSEST: bool>(
    nodes: &[Node8],
    r: &QueryRay,
    tmax: f32,
    leaf: &mut impl LeafTest,
) -> f32 {
    let nr = NodeRay::new(r);
    let mut w = Walk::new(tmax);
    let mut k = 0usize;
    loop {
        // SAFETY: node indices come from the BVH itself; the root exists (non-flat BVH).
        let node = unsafe { nodes.get_unchecked(k) };
        let (mask, entry) = node_test::<AVX2>(node, r, &nr, w.tmax);
        match w.after_test::<CLOSEST>(node, mask, &entry, leaf) {
            Some(n) => k = n as usize,
            None => return w.tmax,
        }
    }
}

/// Closest triangle hit: BVH-order slot of the best triangle (u32::MAX: none) and its
/// barycentrics; `tmax` becomes its distance.
#[inline(always)]
fn closest_tris<const AVX2: bool, const KZ: usize>(
    b: &Blas<triangle::Tri4>,
    r: &QueryRay,
    tmax: &mut f32,
) -> (u32, f32, f32) {
    if b.is_flat() {
        let mut best = (u32::MAX, 0.0, 0.0);
        for (i, v) in b.flat_tris.iter().enumerate() {
            if let Some(h) = triangle::intersect_triangle::<KZ>(r, v[0], v[1], v[2], *tmax) {
                *tmax = h.t;
                best = (i as u32, h.b1, h.b2);
            }
        }
        return best;
    }
    let mut leaves = TriLeaves::<AVX2, KZ, true>::new(b, r);
    *tmax = walk::<AVX2, true>(&b.nodes, r, *tmax, &mut leaves);
    (leaves.best, leaves.bary.0, leaves.bary.1)
}

/// Any triangle hit, returning at the first one found.
#[inline(always)]
fn any_tri<const AVX2: bool, const KZ: usize>(b: &Blas<triangle::Tri4>, r: &QueryRay) -> bool {
    if b.is_flat() {
        return b
            .flat_tris
            .iter()
            .any(|v| triangle::intersect_triangle::<KZ>(r, v[0], v[1], v[2], r.tmax).is_some());
    }
    let mut leaves = TriLeaves::<AVX2, KZ, false>::new(b, r);
    walk::<AVX2, false>(&b.nodes, r, r.tmax, &mut leaves);
    leaves.hit
}

/// Tests BVH-order sphere `id`; a hit nearer than `tmax` becomes `best` and shrinks `tmax`.
#[inline(always)]
fn closer_sphere(
    b: &Blas<SphereData>,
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

/// Whether `r` hits sphere `s` within its range.
#[inline(always)]
fn hits_sphere(s: &SphereData, r: &QueryRay) -> bool {
    sphere::intersect_sphere(s.center, s.radius, r.o, r.d, r.tmin, r.tmax).is_some()
}

/// The BVH-order primitive indices of a leaf reference over plain primitives (spheres).
#[inline(always)]
fn leaf_range(lr: u32) -> std::ops::Range<usize> {
    let (first, count) = range_parts(lr);
    first as usize..(first + count) as usize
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
            let (slot, b1, b2) = closest_tris::<AVX2, KZ>(b, r, &mut tmax);
            if slot != u32::MAX {
                best = Some(Hit {
                    t: tmax,
                    prim: PrimRef::Triangle(b.ids[slot as usize]),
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
        let mut leaves = FnLeaf(|lr, tmax: &mut f32| {
            for id in leaf_range(lr) {
                closer_sphere(b, id, r, tmax, &mut best);
            }
            false
        });
        walk::<false, true>(&b.nodes, r, tmax, &mut leaves);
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
        let mut hit = false;
        let mut leaves = FnLeaf(|lr, _: &mut f32| {
            hit = leaf_range(lr).any(|id| hits_sphere(&b.prims[id], r));
            hit
        });
        walk::<false, false>(&b.nodes, r, r.tmax, &mut leaves);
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
