//! Single-ray traversal of the 8-wide BVH for closest-hit and occlusion queries,
//! monomorphised per kernel and per dominant ray axis.
//!
//! Each visit tests all 8 children of a node at once, tests the node's hit *leaves* right
//! away (one SIMD pass per shared triangle block: a closest-hit search shrinks `tmax` early,
//! an occlusion query may end), then descends into a hit inner child (for closest hits the
//! nearest) and stacks the others (with their entry distances, for closest hits).
//! Closest-hit queries drop stacked nodes whose entry lies beyond the best hit found since
//! (Embree's distance stack). The `AVX2 = true` instances are only reachable through the
//! `#[target_feature]` entry points below, which `Accel` calls only after runtime detection.
//!
//! What the walk is tuned against (measured on the renderer's own AO and shadow rays, see
//! docs/accel.md): per visited node, the dependency chain from the node's loads through the
//! slab test to the next node's address, and mispredicted branches over data-dependent child
//! and leaf counts. Hence the next node comes from [`Node8::first_child`] (no load after the
//! test), occlusion stacks its other hit children in one branch-free store
//! ([`Walk::push_set_avx2`]), and a node's hit triangle lanes are gathered in one SIMD pass
//! ([`hit_lanes_avx2`]) instead of a loop over its leaves. The leaf tests themselves run in
//! the shadow of the node chain (out-of-order execution overlaps them).

use crate::bvh8::{self, Node8, NodeRay, range_parts};
use crate::query_ray::QueryRay;
use crate::{Accel, Blas, Hit, PrimRef, SphereData, sphere, triangle};

/// Stack entries: the stack holds at most 7 pending siblings per node on the current path,
/// and trees are at most `bvh8::MAX_DEPTH` = 32 levels deep (`bvh8::build_tree`), so
/// 8 · 32 covers every tree.
pub(crate) const STACK: usize = 256;

/// Row `m`: the indices of the set bits of `m`, in increasing order (then zeros). 2 KiB,
/// which stays in L1 next to the stack.
static SET_LANES: [[u8; 8]; 256] = {
    let mut t = [[0u8; 8]; 256];
    let mut m = 0;
    while m < 256 {
        let (mut i, mut k) = (0, 0);
        while i < 8 {
            if m >> i & 1 != 0 {
                t[m][k] = i as u8;
                k += 1;
            }
            i += 1;
        }
        m += 1;
    }
    t
};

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
    /// The hit lanes of each of the node's blocks are tested together, in one pass per block.
    #[inline(always)]
    fn test(&mut self, node: &Node8, leaves: u32, tmax: &mut f32) -> bool {
        for (block, lanes) in hit_blocks(node, hit_lanes::<AVX2>(node, leaves)) {
            if self.block(block, lanes, tmax) {
                return true;
            }
        }
        false
    }
}

/// The triangle lanes of a node's hit leaves `leaves` (see [`hit_lanes_scalar`]), with the
/// kernel's gathering.
#[inline(always)]
pub(crate) fn hit_lanes<const AVX2: bool>(node: &Node8, leaves: u32) -> u32 {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: as in `node_test`.
        return unsafe { hit_lanes_avx2(node, leaves) };
    }
    hit_lanes_scalar(node, leaves)
}

/// The blocks that node lanes `lanes` touch, in block order: (block index, its 4-bit lane
/// mask).
#[inline(always)]
pub(crate) fn hit_blocks(node: &Node8, mut lanes: u32) -> impl Iterator<Item = (u32, u32)> {
    let first = node.first_block;
    std::iter::from_fn(move || {
        (lanes != 0).then(|| {
            let b = lanes.trailing_zeros() / 4;
            let block_lanes = (lanes >> (4 * b)) & 0xf;
            lanes &= !(0xf << (4 * b));
            (first + b, block_lanes)
        })
    })
}

/// The triangle lanes of a node's hit leaves `leaves` (a slot mask): the union of their
/// references, 4 bits per block (lanes of block `first_block + b` in bits `4b..4b + 4`).
/// Gathering them first makes the leaf test one loop over hit blocks (usually one or two)
/// instead of a loop over hit leaves that merges neighbours sharing a block: fewer
/// data-dependent branches.
#[inline(always)]
fn hit_lanes_scalar(node: &Node8, mut leaves: u32) -> u32 {
    let mut lanes = 0;
    while leaves != 0 {
        lanes |= node.child[leaves.trailing_zeros() as usize];
        leaves &= leaves - 1;
    }
    lanes
}

/// [`hit_lanes_scalar`] in one AVX2 pass over the 8 slots.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn hit_lanes_avx2(node: &Node8, leaves: u32) -> u32 {
    use std::arch::x86_64::*;
    // SAFETY: `child` holds 8 u32s.
    let refs = unsafe { _mm256_loadu_si256(node.child.as_ptr() as *const __m256i) };
    let sel = _mm256_cmpgt_epi32(
        _mm256_and_si256(
            _mm256_set1_epi32(leaves as i32),
            _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128),
        ),
        _mm256_setzero_si256(),
    );
    let v = _mm256_and_si256(refs, sel);
    let v = _mm_or_si128(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
    let v = _mm_or_si128(v, _mm_shuffle_epi32::<0b01_00_11_10>(v));
    let v = _mm_or_si128(v, _mm_shuffle_epi32::<0b10_11_00_01>(v));
    _mm_cvtsi128_si32(v) as u32
}

/// One traversal in progress: the stack of nodes still to visit (with their entry distances,
/// for closest-hit queries) and the current `tmax` (the best hit's distance for closest-hit
/// queries). Node references and distances are separate arrays, so that occlusion queries,
/// which need no distances, store only the references.
pub(crate) struct Walk {
    nodes: [std::mem::MaybeUninit<u32>; STACK + 8],
    entry: [std::mem::MaybeUninit<f32>; STACK],
    sp: usize,
    pub(crate) tmax: f32,
}

impl Walk {
    #[inline(always)]
    pub(crate) fn new(tmax: f32) -> Self {
        Walk {
            nodes: [const { std::mem::MaybeUninit::uninit() }; STACK + 8],
            entry: [const { std::mem::MaybeUninit::uninit() }; STACK],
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
    pub(crate) fn after_test<const AVX2: bool, const CLOSEST: bool>(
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
            if inner == 0 {
                return self.pop::<false>();
            }
            let next = node.first_child + inner.trailing_zeros();
            self.push_set::<AVX2>(node.first_child, inner & (inner - 1));
            return Some(next);
        }
        let mut best: Option<(u32, f32)> = None;
        while inner != 0 {
            let ch = inner.trailing_zeros() as usize;
            inner &= inner - 1;
            let t = entry[ch];
            if t > self.tmax {
                continue;
            }
            let c = (node.first_child + ch as u32, t);
            match best {
                None => best = Some(c),
                Some(b) => {
                    let (near, far) = if t < b.1 { (c, b) } else { (b, c) };
                    best = Some(near);
                    self.push::<true>(far.0, far.1);
                }
            }
        }
        match best {
            Some((n, _)) => Some(n),
            None => self.pop::<true>(),
        }
    }

    /// Stacks nodes `first + i` for every bit `i` of `set` (an 8-bit slot mask), in slot
    /// order, without entry distances. AVX2 does it in one 8-lane store with no branch on the
    /// number of hit children (measured: +8 % on occlusion rays against the loop).
    #[inline(always)]
    fn push_set<const AVX2: bool>(&mut self, first: u32, mut set: u32) {
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: as in `node_test`.
            unsafe { self.push_set_avx2(first, set) };
            return;
        }
        while set != 0 {
            self.push::<false>(first + set.trailing_zeros(), 0.0);
            set &= set - 1;
        }
    }

    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn push_set_avx2(&mut self, first: u32, set: u32) {
        use std::arch::x86_64::*;
        debug_assert!(set < 256 && self.sp + set.count_ones() as usize <= STACK);
        // SAFETY: rows of `SET_LANES` are 8 bytes; the 8-lane store at `sp` ≤ STACK stays
        // inside `nodes`, which has 8 entries past `STACK` for it (see `push` for the bound).
        unsafe {
            let row = _mm_loadl_epi64(SET_LANES.as_ptr().add(set as usize) as *const __m128i);
            let v = _mm256_add_epi32(_mm256_cvtepu8_epi32(row), _mm256_set1_epi32(first as i32));
            _mm256_storeu_si256(self.nodes.as_mut_ptr().add(self.sp) as *mut __m256i, v);
        }
        self.sp += set.count_ones() as usize;
    }

    /// Stacks node `n` (with its entry distance `t` when `DIST`).
    #[inline(always)]
    fn push<const DIST: bool>(&mut self, n: u32, t: f32) {
        debug_assert!(self.sp < STACK);
        // SAFETY: `sp < STACK`: the stack holds ≤ 7 siblings per level of a tree of at most
        // `bvh8::MAX_DEPTH` levels (see `STACK`), which `bvh8::build_tree` guarantees.
        unsafe {
            self.nodes.get_unchecked_mut(self.sp).write(n);
            if DIST {
                self.entry.get_unchecked_mut(self.sp).write(t);
            }
        }
        self.sp += 1;
    }

    /// The next stacked node; `CULL` skips those whose entry lies beyond `tmax` (and is only
    /// used on stacks filled with distances).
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
            return Some(unsafe { self.nodes.get_unchecked(self.sp).assume_init() });
        }
        while self.sp > 0 {
            self.sp -= 1;
            // SAFETY: entries below `sp` have all been written, with distances (`CULL`).
            let t = unsafe { self.entry.get_unchecked(self.sp).assume_init() };
            if t <= self.tmax {
                // SAFETY: as above.
                return Some(unsafe { self.nodes.get_unchecked(self.sp).assume_init() });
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
    // The root exists: only non-flat BVHs are walked.
    walk_on::<AVX2, CLOSEST>(nodes, r, &nr, &mut w, Some(0), leaf);
    w.tmax
}

/// Continues walk `w` at node `k` (`None`: nothing left) until it ends.
#[inline(always)]
fn walk_on<const AVX2: bool, const CLOSEST: bool>(
    nodes: &[Node8],
    r: &QueryRay,
    nr: &NodeRay,
    w: &mut Walk,
    mut k: Option<u32>,
    leaf: &mut impl LeafTest,
) {
    while let Some(n) = k {
        // SAFETY: node indices come from the BVH itself.
        let node = unsafe { nodes.get_unchecked(n as usize) };
        let (mask, entry) = node_test::<AVX2>(node, r, nr, w.tmax);
        k = w.after_test::<AVX2, CLOSEST>(node, mask, &entry, leaf);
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
    #[inline(always)]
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
    #[inline(always)]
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

/// Two occlusion walks advanced in lockstep, one node each per step, so that the CPU overlaps
/// their node-to-node dependency chains; the one left runs alone.
#[inline(always)]
fn any_tri2<const AVX2: bool, const KA: usize, const KB: usize>(
    b: &Blas<triangle::Tri4>,
    ra: &QueryRay,
    rb: &QueryRay,
) -> [bool; 2] {
    let nodes = &b.nodes;
    let (na, nb) = (NodeRay::new(ra), NodeRay::new(rb));
    let (mut wa, mut wb) = (Walk::new(ra.tmax), Walk::new(rb.tmax));
    let mut la = TriLeaves::<AVX2, KA, false>::new(b, ra);
    let mut lb = TriLeaves::<AVX2, KB, false>::new(b, rb);
    let (mut ka, mut kb) = (Some(0u32), Some(0u32));
    while let (Some(a), Some(c)) = (ka, kb) {
        // SAFETY: node indices come from the BVH itself.
        let (node_a, node_b) = unsafe {
            (
                nodes.get_unchecked(a as usize),
                nodes.get_unchecked(c as usize),
            )
        };
        let (ma, ea) = node_test::<AVX2>(node_a, ra, &na, wa.tmax);
        let (mb, eb) = node_test::<AVX2>(node_b, rb, &nb, wb.tmax);
        ka = wa.after_test::<AVX2, false>(node_a, ma, &ea, &mut la);
        kb = wb.after_test::<AVX2, false>(node_b, mb, &eb, &mut lb);
    }
    walk_on::<AVX2, false>(nodes, ra, &na, &mut wa, ka, &mut la);
    walk_on::<AVX2, false>(nodes, rb, &nb, &mut wb, kb, &mut lb);
    [la.hit, lb.hit]
}

impl Accel {
    /// Two occlusion queries at once (see `any_tri2`), dispatched on both rays' axes.
    #[inline(always)]
    pub(crate) fn occluded2_impl<const AVX2: bool>(
        &self,
        ra: &QueryRay,
        rb: &QueryRay,
    ) -> [bool; 2] {
        let Some(b) = self
            .tris
            .as_ref()
            .filter(|b| !b.is_flat() && self.spheres.is_none())
        else {
            return [
                self.occluded_impl::<AVX2>(ra),
                self.occluded_impl::<AVX2>(rb),
            ];
        };
        macro_rules! pair {
            ($($a:literal $b:literal),*) => {
                match (ra.kz, rb.kz) {
                    $(($a, $b) => any_tri2::<AVX2, $a, $b>(b, ra, rb),)*
                    _ => unreachable!("axes are 0..3"),
                }
            };
        }
        pair!(0 0, 0 1, 0 2, 1 0, 1 1, 1 2, 2 0, 2 1, 2 2)
    }

    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(crate) unsafe fn occluded2_avx2(&self, ra: &QueryRay, rb: &QueryRay) -> [bool; 2] {
        self.occluded2_impl::<true>(ra, rb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A triangle BVH over a random soup, big enough for nodes with many leaf slots.
    fn random_blas(n: usize) -> Blas<triangle::Tri4> {
        let mut r = rand_pcg::Pcg64::seed_from_u64(9);
        let mut v = || Vec3A::new(r.random(), r.random(), r.random()) * 10.0;
        let tris: Vec<_> = (0..n)
            .map(|_| {
                let c = v();
                [c, c + v() * 0.05, c + v() * 0.05].map(glam::Vec3::from)
            })
            .collect();
        crate::triangle_blas(&tris, crate::sah::SPLIT_BUDGET)
            .unwrap()
            .0
    }

    use glam::Vec3A;

    #[test]
    fn hit_lanes_are_the_union_of_the_hit_leaves_lanes() {
        let b = random_blas(3000);
        let mut checked = 0;
        for node in b.nodes.iter().filter(|n| n.leaf_mask != 0) {
            let leaf_mask = u32::from(node.leaf_mask);
            // Every subset of the node's leaf slots.
            for leaves in (0..256u32).filter(|m| m & !leaf_mask == 0) {
                let lanes = hit_lanes_scalar(node, leaves);
                let want = (0..8)
                    .filter(|ch| leaves >> ch & 1 != 0)
                    .fold(0, |acc, ch| acc | node.child[ch]);
                assert_eq!(lanes, want);
                if crate::Kernel::Avx2.is_supported() {
                    // SAFETY: AVX2 was detected.
                    assert_eq!(unsafe { hit_lanes_avx2(node, leaves) }, lanes);
                } else if checked == 0 {
                    eprintln!(
                        "NOTICE: no AVX2 + FMA on this CPU: only the scalar leaf lanes are checked"
                    );
                }
                checked += 1;
            }
        }
        assert!(checked > 1000, "{checked}");
    }

    #[test]
    fn stacking_a_slot_set_pushes_its_nodes_in_slot_order() {
        for set in 0..256u32 {
            for kernel_avx2 in [false, true] {
                if kernel_avx2 && !crate::Kernel::Avx2.is_supported() {
                    if set == 0 {
                        eprintln!(
                            "NOTICE: no AVX2 + FMA on this CPU: only the scalar push is checked"
                        );
                    }
                    continue;
                }
                let mut w = Walk::new(1.0);
                w.push::<false>(7, 0.0);
                if kernel_avx2 {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: AVX2 was detected.
                    unsafe {
                        w.push_set_avx2(100, set)
                    };
                } else {
                    w.push_set::<false>(100, set);
                }
                let mut popped = vec![];
                while let Some(n) = w.pop::<false>() {
                    popped.push(n);
                }
                let mut want: Vec<u32> = (0..8)
                    .filter(|i| set >> i & 1 != 0)
                    .map(|i| 100 + i)
                    .collect();
                want.reverse();
                want.push(7);
                assert_eq!(popped, want, "set {set:08b}");
            }
        }
    }

    #[test]
    fn nodes_keep_the_layout_the_walk_assumes() {
        // obvhs' tree (a soup) and the balanced fallback (a pile of identical triangles).
        let pile = {
            let t = [glam::Vec3::ZERO, glam::Vec3::X, glam::Vec3::Y];
            crate::triangle_blas(&vec![t; 2000], crate::sah::SPLIT_BUDGET)
                .unwrap()
                .0
        };
        for (b, n) in [(random_blas(3000), 3000), (pile, 2000)] {
            let mut seen = vec![false; b.nodes.len()];
            let mut named = vec![0u64; n];
            for node in b.nodes.iter() {
                let leaf_mask = u32::from(node.leaf_mask);
                let inner = (0..8)
                    .filter(|&ch| node.bounds[0][ch] <= node.bounds[1][ch])
                    .filter(|&ch| leaf_mask >> ch & 1 == 0);
                for (i, ch) in inner.enumerate() {
                    // Inner children first, stored next to each other from `first_child`.
                    assert_eq!(ch, i);
                    assert_eq!(node.child[ch], node.first_child + ch as u32);
                    assert!(!std::mem::replace(&mut seen[node.child[ch] as usize], true));
                }
                // Leaves: disjoint lane sets; blocks in range.
                let mut lanes = 0u32;
                for ch in (0..8).filter(|ch| leaf_mask >> ch & 1 != 0) {
                    let l = node.child[ch];
                    assert!(l != 0 && lanes & l == 0 && l.count_ones() <= crate::MAX_LEAF);
                    lanes |= l;
                    for i in (0..32).filter(|i| l >> i & 1 != 0) {
                        let slot = (node.first_block + i / 4) as usize * 4 + (i % 4) as usize;
                        named[b.ids[slot] as usize] += 1;
                    }
                }
            }
            // Every triangle in some leaf; every reference in one (spatial splits may give a
            // triangle several).
            assert!(named.iter().all(|&n| n > 0), "a triangle in no leaf");
            assert_eq!(named.iter().sum::<u64>(), b.stats.references);
            // Every node but the root is some node's child, exactly once.
            assert!(!seen[0] && seen[1..].iter().all(|&s| s));
        }
    }
}
