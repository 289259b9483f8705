//! The 8-wide BVH the queries traverse: the collapsed tree's topology with exact float boxes.
//!
//! Our binned-SAH binary tree (`sah`), collapsed to 8 children by the SAH-optimal
//! programme obvhs uses (`wide`, ≤ 3 primitives per leaf). obvhs' own CWBVH nodes store
//! child boxes quantised to 8 bits, which costs a decode per node and loosens every box; we
//! store each node as eight exact float boxes in structure-of-arrays form, recomputed
//! bottom-up from the primitives: a node test is then six loads and six FMAs for all eight
//! children (one AVX2 pass), and tighter boxes mean fewer nodes visited. Should the collapsed tree still be too
//! deep for the traversal's stack, [`build_tree`] builds a balanced one instead.
//!
//! The slab test is *conservative* in floating point (after Ize 2013, "Robust BVH ray
//! traversal"; see [`NodeRay`]): a ray that touches a box in exact arithmetic hits it in
//! floating point too, so rays through a shared mesh edge cannot slip between two sibling
//! boxes. Entry distances are clamped to the ray's `tmin` (not to an absolute epsilon), so
//! scenes modelled in any unit are traced exactly.

use crate::huge_pages::HugeSlice;
use crate::query_ray::QueryRay;
use glam::Vec3A;
#[cfg(test)]
use obvhs::cwbvh::CwBvh;

/// The slab test's relative margin (ε = 2⁻²⁴): entry distances come out scaled by `1 − 8ε`
/// (see [`NodeRay`]), which covers the roundings of `1/d`, of the FMA and of the scaling
/// itself — the margin of Ize 2013. Folding it into the per-ray constants keeps any multiply
/// off the node-to-node dependency chain.
pub(crate) const NEAR_SCALE: f32 = 1.0 - 8.0 * 5.960_464_5e-8;

/// Child references: a node index, or for leaf slots (see [`Node8::leaf_mask`]) what the
/// leaf's primitive tests need. A triangle leaf is a set of lanes of the node's [`Tri4`]
/// blocks, which are consecutive from [`Node8::first_block`]: bit `4b + l` stands for lane
/// `l` of block `first_block + b` (at most 8 blocks a node; a leaf of more than 4 triangles
/// spans several). Other leaves are ranges of the primitive array ([`range_ref`]: first
/// index, count − 1 in the top 2 bits).
///
/// [`Tri4`]: crate::triangle::Tri4
const COUNT_SHIFT: u32 = 30;

/// Most blocks one node's triangle leaves use: a leaf reference has 32 lane bits.
pub(crate) const NODE_BLOCKS: u32 = 8;

/// A leaf of `count` (1..=4) consecutive primitives from `first`.
#[inline(always)]
pub(crate) fn range_ref(first: u32, count: u32) -> u32 {
    debug_assert!(first < 1 << COUNT_SHIFT && (1..=4).contains(&count));
    ((count - 1) << COUNT_SHIFT) | first
}

/// The (first, count) a range leaf reference stands for.
#[inline(always)]
pub(crate) fn range_parts(r: u32) -> (u32, u32) {
    (r & ((1 << COUNT_SHIFT) - 1), (r >> COUNT_SHIFT) + 1)
}

/// One node: the bounds of up to 8 children, SoA (`bounds[2·axis]` = minima,
/// `bounds[2·axis + 1]` = maxima, one lane per child), and what each child is. Empty slots
/// have the inverted box (+∞, −∞), which no ray hits. 256 bytes, cache-line aligned.
#[derive(Clone, Copy)]
#[repr(C, align(64))]
pub(crate) struct Node8 {
    pub(crate) bounds: [[f32; 8]; 6],
    pub(crate) child: [u32; 8],
    /// Bit i set: child i is a leaf (its reference is a primitive range), else a node.
    pub(crate) leaf_mask: u8,
    /// The node in slot 0: inner children fill the first slots and are stored next to each
    /// other, so inner child `i` is node `first_child + i` (`child[i]` too). The walk computes
    /// the next node from this field, loaded early, instead of loading `child[i]` after the
    /// slab test: one load fewer on the node-to-node dependency chain.
    pub(crate) first_child: u32,
    /// Triangle BVHs: the first of the node's leaf blocks (see the child references).
    pub(crate) first_block: u32,
}

impl Node8 {
    /// Puts a child with reference `child` and bounds `(lo, hi)` into slot `*slot`, and
    /// advances it.
    fn put(&mut self, slot: &mut usize, child: u32, (lo, hi): (Vec3A, Vec3A)) {
        for axis in 0..3 {
            self.bounds[2 * axis][*slot] = lo[axis];
            self.bounds[2 * axis + 1][*slot] = hi[axis];
        }
        self.child[*slot] = child;
        *slot += 1;
    }

    const EMPTY: Node8 = Node8 {
        bounds: [
            [f32::INFINITY; 8],
            [f32::NEG_INFINITY; 8],
            [f32::INFINITY; 8],
            [f32::NEG_INFINITY; 8],
            [f32::INFINITY; 8],
            [f32::NEG_INFINITY; 8],
        ],
        child: [0; 8],
        leaf_mask: 0,
        first_child: 0,
        first_block: 0,
    };
}

/// Deepest tree the traversal walks: its fixed stack holds the ≤ 7 pending siblings of every
/// node on the current path (see `traversal::STACK`).
pub(crate) const MAX_DEPTH: usize = 32;

/// The 8-wide tree over primitives `0..n`: obvhs' collapse (`cw`) of our binary tree,
/// unless that is deeper than [`MAX_DEPTH`] — the binary tree may be ~60 levels deep (see
/// `sah`) and the SAH-optimal collapse need not cut its depth by three — and then a
/// balanced one by median splits. `prim_box(j)` gives the bounds of primitive `j` (an
/// index in `cw.primitive_indices`: for our trees a reference, whose box may be the clipped
/// part of a triangle, and which may share its triangle with references in other leaves).
/// Bottom nodes of at most `max_leaf` primitives become leaves of their parents
/// ([`collapse`]). `pack(leaves, order)` stores the leaves of one node (ranges of `order`,
/// the leaf-order permutation of the primitives) and returns, in the slot order
/// it wants, each leaf's position in `leaves` and its reference, and the node's
/// [`Node8::first_block`]. Returns the nodes (root first), `order` and the tree's shape.
pub(crate) fn build_tree(
    (mut topo, mut order): Topology,
    prim_box: impl Fn(usize) -> (Vec3A, Vec3A),
    max_leaf: u32,
    mut pack: impl FnMut(&[(u32, u32)], &[u32]) -> (Vec<(usize, u32)>, u32),
) -> (HugeSlice<Node8>, Vec<u32>, Shape) {
    let balanced_fallback = tree_shape(&topo).1 > MAX_DEPTH;
    if balanced_fallback {
        rebuild_balanced(&mut topo, &mut order, &prim_box);
    }
    collapse(0, &mut topo, max_leaf);
    let (reachable, depth) = tree_shape(&topo);
    let mut nodes = HugeSlice::from_iter(reachable, std::iter::repeat(Node8::EMPTY));
    let mut next = 1;
    emit(
        0,
        0,
        &mut next,
        &topo,
        &mut nodes,
        &|i| prim_box(order[i] as usize),
        &mut |l| pack(l, &order),
    );
    debug_assert_eq!(next, reachable);
    let shape = Shape {
        nodes: reachable,
        depth,
        balanced_fallback,
    };
    (nodes, order, shape)
}

/// The shape of a built 8-wide tree.
pub(crate) struct Shape {
    /// Nodes.
    pub(crate) nodes: usize,
    /// Levels (the root alone: 1).
    pub(crate) depth: usize,
    /// Whether the tree came from the balanced fallback ([`MAX_DEPTH`]).
    pub(crate) balanced_fallback: bool,
}

/// A child in a tree's topology: a leaf range `(first, count)` of the leaf order, or a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Child {
    Leaf(u32, u32),
    Node(usize),
}

/// A node's children by slot (fixed size: one allocation for a whole tree's topology).
pub(crate) type Children = [Option<Child>; 8];

/// An 8-wide tree as [`build_tree`] takes it: each node's children (node 0 the root), and
/// the leaf order of the primitives that the leaf ranges index.
pub(crate) type Topology = (Vec<Children>, Vec<u32>);

/// obvhs' tree as a topology (node `k`'s children, in slot order: its indices are kept) and
/// its leaf order, as [`build_tree`] takes them (for trees obvhs built: the tests compare).
#[cfg(test)]
pub(crate) fn topology_of(bvh: CwBvh) -> Topology {
    let children = |node: &obvhs::cwbvh::node::CwBvhNode| {
        std::array::from_fn(|ch| {
            (!node.is_child_empty(ch)).then(|| {
                if node.is_leaf(ch) {
                    let (first, count) = node.child_primitives(ch);
                    Child::Leaf(first, count)
                } else {
                    Child::Node(node.child_node_index(ch) as usize)
                }
            })
        })
    };
    (
        bvh.nodes.iter().map(children).collect(),
        bvh.primitive_indices,
    )
}

/// The number of nodes reachable from node 0 and the depth of that tree (the root alone: 1),
/// without recursion (obvhs' trees can be thousands of levels deep).
fn tree_shape(topo: &[Children]) -> (usize, usize) {
    let (mut count, mut max) = (0, 0);
    let mut pending = vec![(0usize, 1usize)];
    while let Some((k, d)) = pending.pop() {
        count += 1;
        max = max.max(d);
        for c in topo[k].iter().flatten() {
            if let Child::Node(n) = *c {
                pending.push((n, d + 1));
            }
        }
    }
    (count, max)
}

/// Blocks a leaf of `count` triangles takes at most (see `pack_leaves`).
fn leaf_blocks(count: u32) -> u32 {
    count.div_ceil(4)
}

/// Turns bottom nodes (all children leaves, their primitives one contiguous range) of at most
/// `max_leaf` primitives into single leaves of their parents, smallest first, as long as the
/// parent's leaves fit [`NODE_BLOCKS`] blocks. Leaf tests run in the shadow of the
/// node-to-node chain, so a shallower tree with larger leaves is faster (docs/accel.md).
/// Returns node `k`'s range when `k` itself is such a node. Recursive: trees are at most
/// [`MAX_DEPTH`] levels here.
fn collapse(k: usize, topo: &mut [Children], max_leaf: u32) -> Option<(u32, u32)> {
    // Fixed arrays, not vectors: this runs once per node of the tree, serially.
    let mut candidates = [(0u32, 0usize, 0u32); 8];
    let mut n = 0;
    for slot in 0..8 {
        if let Some(Child::Node(c)) = topo[k][slot]
            && let Some((first, count)) = collapse(c, topo, max_leaf)
        {
            candidates[n] = (count, slot, first);
            n += 1;
        }
    }
    let candidates = &mut candidates[..n];
    let blocks_of = |c: &Option<Child>| match c {
        Some(Child::Leaf(_, count)) => leaf_blocks(*count),
        _ => 0,
    };
    let mut used: u32 = topo[k].iter().map(blocks_of).sum();
    candidates.sort_unstable();
    for &mut (count, slot, first) in candidates {
        if used + leaf_blocks(count) <= NODE_BLOCKS {
            used += leaf_blocks(count);
            topo[k][slot] = Some(Child::Leaf(first, count));
        }
    }
    let mut ranges = [(0u32, 0u32); 8];
    let mut m = 0;
    for c in topo[k].iter().flatten() {
        match *c {
            Child::Leaf(first, count) => ranges[m] = (first, count),
            Child::Node(_) => return None,
        }
        m += 1;
    }
    let ranges = &mut ranges[..m];
    ranges.sort_unstable();
    let contiguous = ranges.windows(2).all(|w| w[0].0 + w[0].1 == w[1].0);
    let total: u32 = ranges.iter().map(|r| r.1).sum();
    (contiguous && total <= max_leaf).then(|| (ranges[0].0, total))
}

/// Splits `order[lo..hi]` into up to 8 parts by repeated median splits of the largest part
/// along its widest centroid axis (≤ 3 primitives make a leaf), recursing into the rest;
/// appends the node's children to `topo` and returns its index. Depth ≈ log₈(n / 3).
/// `topo` replaced by a balanced tree of median splits over the primitives `order` holds,
/// reordered in place. Over `order`'s own entries, not `0..order.len()`: a tree with spatial
/// splits names only the references its build used, which are scattered over a larger array
/// (`sah::Built::refs`).
fn rebuild_balanced(
    topo: &mut Vec<Children>,
    order: &mut [u32],
    prim_box: &impl Fn(usize) -> (Vec3A, Vec3A),
) {
    topo.clear();
    split_balanced(0, order.len(), order, prim_box, topo);
}

fn split_balanced(
    lo: usize,
    hi: usize,
    order: &mut [u32],
    prim_box: &impl Fn(usize) -> (Vec3A, Vec3A),
    topo: &mut Vec<Children>,
) -> usize {
    let me = topo.len();
    topo.push([None; 8]);
    let centre = |j: u32| {
        let (l, h) = prim_box(j as usize);
        (l + h) * 0.5
    };
    let mut parts = vec![(lo, hi)];
    while parts.len() < 8 {
        let (i, &(a, b)) = parts
            .iter()
            .enumerate()
            .max_by_key(|(_, (a, b))| b - a)
            .expect("non-empty");
        if b - a <= 3 {
            break;
        }
        let (mut cl, mut ch) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
        for &j in &order[a..b] {
            (cl, ch) = (cl.min(centre(j)), ch.max(centre(j)));
        }
        let axis = (ch - cl).max_position();
        let mid = (a + b) / 2;
        order[a..b].select_nth_unstable_by(mid - a, |&x, &y| {
            centre(x)[axis].total_cmp(&centre(y)[axis])
        });
        parts[i] = (a, mid);
        parts.push((mid, b));
    }
    let mut children = [None; 8];
    for (slot, (a, b)) in parts.into_iter().enumerate() {
        children[slot] = Some(if b - a <= 3 {
            Child::Leaf(a as u32, (b - a) as u32)
        } else {
            Child::Node(split_balanced(a, b, order, prim_box, topo))
        });
    }
    topo[me] = children;
    me
}

/// Writes node `k` of `topo` and its subtree as 8-wide nodes, node `k` at index `at` and its
/// inner children at the next free indices (`*next` onwards), next to each other in slot
/// order (see [`Node8::first_child`]). Bounds are exact, recomputed from the primitives
/// (`prim_box(i)`: leaf-order primitive `i`); inner children take the first slots, then the
/// leaves follow in `pack`'s order. Returns the subtree's bounds. Recursive: only called on
/// trees of at most [`MAX_DEPTH`] levels.
fn emit(
    k: usize,
    at: usize,
    next: &mut usize,
    topo: &[Children],
    nodes: &mut [Node8],
    prim_box: &impl Fn(usize) -> (Vec3A, Vec3A),
    pack: &mut impl FnMut(&[(u32, u32)]) -> (Vec<(usize, u32)>, u32),
) -> (Vec3A, Vec3A) {
    let mut out = Node8::EMPTY;
    let mut slot = 0;
    let mut all = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
    let inner = topo[k]
        .iter()
        .flatten()
        .filter(|c| matches!(c, Child::Node(_)))
        .count();
    let first_child = *next;
    *next += inner;
    out.first_child = first_child as u32;
    let mut leaves = [(0u32, 0u32); 8];
    let mut leaf_boxes = [(Vec3A::ZERO, Vec3A::ZERO); 8];
    let mut n = 0;
    for c in topo[k].iter().flatten() {
        let b = match *c {
            Child::Leaf(first, count) => {
                let mut b = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
                for i in first..first + count {
                    let (l, h) = prim_box(i as usize);
                    b = (b.0.min(l), b.1.max(h));
                }
                (leaves[n], leaf_boxes[n]) = ((first, count), b);
                n += 1;
                b
            }
            Child::Node(n) => {
                let idx = first_child + slot;
                let b = emit(n, idx, next, topo, nodes, prim_box, pack);
                out.put(&mut slot, idx as u32, b);
                b
            }
        };
        all = (all.0.min(b.0), all.1.max(b.1));
    }
    if n > 0 {
        let first_leaf = slot;
        let (refs, first_block) = pack(&leaves[..n]);
        out.first_block = first_block;
        for (i, r) in refs {
            out.put(&mut slot, r, leaf_boxes[i]);
        }
        out.leaf_mask = (((1u32 << slot) - 1) & !((1u32 << first_leaf) - 1)) as u8;
    }
    nodes[at] = out;
    all
}

/// Per-ray constants of the node test: which bound array is the near one on each axis, and
/// the constants that make each slab distance one FMA, `bound·(1/d) − o/d`, and keep the test
/// conservative without a multiply on its critical path.
///
/// Why it is conservative (ε = 2⁻²⁴, after Ize 2013): a slab distance is
/// `t = (b − o)·(1/d)`. Its FMA form rounds `1/d`, `o/d` and the FMA itself; since
/// `|b·(1/d)| ≤ |t| + |o/d|`, every rounding is bounded by a few ε of `|t|` plus a few ε of
/// `|o/d|`. The `|o/d|` part is absorbed per ray: far planes use `o/d` rounded down by 6ε of
/// itself (`o_far`: exit distances can only come out larger), near planes `o/d` rounded up by
/// 8ε (`o_near`: entry distances smaller). The `|t|` part is absorbed by scaling the near
/// planes' `1/d` and `o/d` (and `tmin`) by [`NEAR_SCALE`] = `1 − 8ε`, which leaves every
/// entry distance at most `1 − 5ε` of its exact value and every exit distance at least
/// `1 − 3ε` of its own. A ray touching a box in exact arithmetic therefore passes `t0 ≤ t1`.
///
/// The max, min and `≤` of the test compare the floats' bit patterns as signed integers,
/// which is exact float order for non-negative values and puts every negative one (and −0)
/// below them. Since `tmin ≥ +0` joins the max, `t0` is the float maximum and non-negative;
/// a negative `t1` means a miss in both orders, and only `t1 = −0` against `t0 = +0` would
/// differ. So exit distances are kept from being −0: `o_far` is never +0 (a zero becomes
/// −[`f32::MIN_POSITIVE`], a larger exit, so still conservative), and `tmax` never −0
/// ([`QueryRay::new`]). No value is NaN: bounds are finite or ±∞ (empty slots), `1/d` is
/// finite, and rays whose `o/d` overflows are not traced ([`QueryRay::is_traceable`]).
#[derive(Clone, Copy)]
pub(crate) struct NodeRay {
    /// `bounds` rows holding the near (entry) planes on x, y, z; far = near ^ 1.
    pub(crate) near: [usize; 3],
    /// `(1/d)·NEAR_SCALE`, for near planes.
    pub(crate) inv_near: Vec3A,
    /// `o/d·NEAR_SCALE` rounded up, for near planes.
    pub(crate) o_near: Vec3A,
    /// `o/d` rounded down (and never +0), for far planes.
    pub(crate) o_far: Vec3A,
    /// `tmin·NEAR_SCALE`.
    pub(crate) tmin: f32,
}

impl NodeRay {
    #[inline(always)]
    pub(crate) fn new(r: &QueryRay) -> Self {
        let n = |i: f32| usize::from(i < 0.0);
        let od = r.o * r.inv_d;
        let inv_near = r.inv_d * NEAR_SCALE;
        let od_near = r.o * inv_near;
        let eps = f32::EPSILON / 2.0;
        NodeRay {
            near: [n(r.inv_d.x), 2 + n(r.inv_d.y), 4 + n(r.inv_d.z)],
            inv_near,
            o_near: od_near + od_near.abs() * (8.0 * eps),
            o_far: {
                let o_far = od - od.abs() * (6.0 * eps);
                Vec3A::select(
                    o_far.cmpeq(Vec3A::ZERO),
                    Vec3A::splat(-f32::MIN_POSITIVE),
                    o_far,
                )
            },
            tmin: r.tmin * NEAR_SCALE,
        }
    }
}

/// Portable node test, one child at a time: the hit mask (bit per child slot) and each
/// child's entry distance (meaningful for hit children). The same arithmetic as
/// [`intersect_avx2`], so the same answers.
#[inline(always)]
pub(crate) fn intersect_scalar(
    node: &Node8,
    r: &QueryRay,
    nr: &NodeRay,
    tmax: f32,
) -> (u32, [f32; 8]) {
    let b = &node.bounds;
    let inv = r.inv_d;
    let mut mask = 0;
    let mut entry = [0f32; 8];
    // As integers, like the SIMD kernel (see `NodeRay`).
    let bits = |t: f32| t.to_bits() as i32;
    let float = |b: i32| f32::from_bits(b as u32);
    for ch in 0..8 {
        let near = |a: usize| bits(b[nr.near[a]][ch].mul_add(nr.inv_near[a], -nr.o_near[a]));
        let far = |a: usize| bits(b[nr.near[a] ^ 1][ch].mul_add(inv[a], -nr.o_far[a]));
        let t0 = near(0).max(near(1)).max(near(2).max(bits(nr.tmin)));
        let t1 = far(0).min(far(1)).min(far(2).min(bits(tmax)));
        entry[ch] = float(t0);
        mask |= u32::from(t0 <= t1) << ch;
    }
    (mask, entry)
}

/// [`intersect_scalar`] for all 8 children in one AVX2 pass.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(crate) unsafe fn intersect_avx2(
    node: &Node8,
    r: &QueryRay,
    nr: &NodeRay,
    tmax: f32,
) -> (u32, [f32; 8]) {
    use std::arch::x86_64::*;
    let b = &node.bounds;
    // SAFETY: every row is 8 floats; `Node8` is 64-byte aligned, so rows are 32-byte aligned.
    let row = |i: usize| unsafe { _mm256_load_ps(b.get_unchecked(i).as_ptr()) };
    let s = _mm256_set1_ps;
    let (inv, ni, on, of) = (r.inv_d, nr.inv_near, nr.o_near, nr.o_far);
    let slab = |i: usize, inv: f32, o: f32| _mm256_fmsub_ps(row(i), s(inv), s(o));
    let nx = slab(nr.near[0], ni.x, on.x);
    let ny = slab(nr.near[1], ni.y, on.y);
    let nz = slab(nr.near[2], ni.z, on.z);
    let fx = slab(nr.near[0] ^ 1, inv.x, of.x);
    let fy = slab(nr.near[1] ^ 1, inv.y, of.y);
    let fz = slab(nr.near[2] ^ 1, inv.z, of.z);
    // Integer max/min/compare on the bit patterns (see `NodeRay`: the same answers as float
    // ones here, at 1 instead of 4 cycles each on the node-to-node dependency chain).
    let i = _mm256_castps_si256;
    let t0 = _mm256_max_epi32(
        _mm256_max_epi32(i(nx), i(ny)),
        _mm256_max_epi32(i(nz), i(s(nr.tmin))),
    );
    let t1 = _mm256_min_epi32(
        _mm256_min_epi32(i(fx), i(fy)),
        _mm256_min_epi32(i(fz), i(s(tmax))),
    );
    let miss = _mm256_cmpgt_epi32(t0, t1);
    let mask = _mm256_movemask_ps(_mm256_castsi256_ps(miss)) as u32 ^ 0xff;
    let t0 = _mm256_castsi256_ps(t0);
    let mut entry = [0f32; 8];
    // SAFETY: `entry` holds 8 floats.
    unsafe { _mm256_storeu_ps(entry.as_mut_ptr(), t0) };
    (mask, entry)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_balanced_rebuild_keeps_the_primitives_the_tree_names() {
        // A tree's leaf order may name scattered entries of a larger reference array (the
        // unused slots of a spatial-split build): the rebuild must keep exactly those.
        let order: Vec<u32> = (0..500).map(|i| i * 3 + 7).collect();
        let prim_box = |j: usize| {
            let c = Vec3A::new((j % 17) as f32, (j % 5) as f32, (j / 17) as f32);
            (c, c + Vec3A::splat(0.5))
        };
        let (mut topo, mut rebuilt) = (Vec::new(), order.clone());
        rebuild_balanced(&mut topo, &mut rebuilt, &prim_box);
        let mut sorted = rebuilt.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, order);
        // Its leaves cover the leaf order exactly once, within the traversal's depth.
        let mut seen = vec![0u32; order.len()];
        for c in topo.iter().flatten().flatten() {
            if let Child::Leaf(first, n) = *c {
                (first..first + n).for_each(|i| seen[i as usize] += 1);
            }
        }
        assert!(seen.iter().all(|&k| k == 1));
        assert!(tree_shape(&topo).1 <= MAX_DEPTH);
    }

    /// A node with `n` random child boxes (the rest empty) around the origin, extent ~`s`.
    fn random_node(r: &mut rand_pcg::Pcg64, n: usize, s: f32) -> Node8 {
        let mut node = Node8::EMPTY;
        let mut slot = 0;
        for _ in 0..n {
            let c = Vec3A::new(r.random(), r.random(), r.random()) * 2.0 * s - s;
            let e = Vec3A::new(r.random(), r.random(), r.random()) * 0.3 * s;
            // Some boxes are flat on an axis, as a planar mesh's are.
            let e = if r.random_bool(0.2) {
                e * Vec3A::new(1.0, 0.0, 1.0)
            } else {
                e
            };
            let id = slot as u32;
            node.put(&mut slot, id, (c - e, c + e));
        }
        node
    }

    #[test]
    fn simd_node_test_equals_the_scalar_one() {
        if !crate::Kernel::Avx2.is_supported() {
            eprintln!("no AVX2 + FMA on this CPU: only the scalar node test exists here");
            return;
        }
        let mut r = rand_pcg::Pcg64::seed_from_u64(3);
        let mut hits = 0;
        for k in 0..20_000 {
            let s = [1e-3, 1.0, 1e3][k % 3];
            let node = random_node(&mut r, 1 + k % 8, s);
            let o = Vec3A::new(r.random(), r.random(), r.random()) * 4.0 * s - 2.0 * s;
            // Aimed near one child's centre, so that most rays hit something.
            let ch = k % (1 + k % 8);
            let centre = |a: usize| (node.bounds[2 * a][ch] + node.bounds[2 * a + 1][ch]) / 2.0;
            let target = Vec3A::new(centre(0), centre(1), centre(2));
            let jitter = Vec3A::new(r.random(), r.random(), r.random()) * 0.2 * s;
            let mut d = target + jitter - o;
            if k % 5 == 0 {
                d.x = 0.0; // axis-parallel rays take the ±1e20 reciprocal
            }
            let ray = ibl_core::Ray::new(o.into(), d.normalize().into(), f32::INFINITY);
            let q = QueryRay::new(&ray);
            let nr = NodeRay::new(&q);
            let tmax = if k % 2 == 0 { f32::INFINITY } else { s };
            let (m0, e0) = intersect_scalar(&node, &q, &nr, tmax);
            // SAFETY: AVX2 and FMA were detected above.
            let (m1, e1) = unsafe { intersect_avx2(&node, &q, &nr, tmax) };
            assert_eq!(m0, m1, "ray {ray:?}");
            for ch in 0..8 {
                if m0 >> ch & 1 != 0 {
                    assert_eq!(e0[ch].to_bits(), e1[ch].to_bits());
                }
            }
            hits += m0.count_ones();
        }
        assert!(hits > 4_000, "{hits}");
    }

    #[test]
    fn the_node_test_never_misses_a_box_the_ray_touches() {
        // Rays aimed at points on box faces, edges and corners (exactly representable), from
        // far away and from near: the conservative slabs must report every one as hit.
        let mut r = rand_pcg::Pcg64::seed_from_u64(4);
        for k in 0..20_000 {
            let s = [1e-4, 1.0, 1e4][k % 3];
            let node = random_node(&mut r, 8, s);
            let ch = k % 8;
            let lo = Vec3A::new(node.bounds[0][ch], node.bounds[2][ch], node.bounds[4][ch]);
            let hi = Vec3A::new(node.bounds[1][ch], node.bounds[3][ch], node.bounds[5][ch]);
            let pick = |a: f32, b: f32, r: &mut rand_pcg::Pcg64| match r.random_range(0..3) {
                0 => a,
                1 => b,
                _ => a + (b - a) * r.random::<f32>(),
            };
            let target = Vec3A::new(
                pick(lo.x, hi.x, &mut r),
                pick(lo.y, hi.y, &mut r),
                pick(lo.z, hi.z, &mut r),
            );
            let d = (Vec3A::new(r.random(), r.random(), r.random()) * 2.0 - 1.0).normalize();
            let o = target - d * s * r.random_range(0.01..100.0);
            // From the world origin (o/d = 0), only the relative margin protects the test.
            let (o, d) = if k % 4 == 0 && target != Vec3A::ZERO {
                (Vec3A::ZERO, target.normalize())
            } else {
                (o, d)
            };
            let ray = ibl_core::Ray::new(o.into(), d.into(), f32::INFINITY);
            let q = QueryRay::new(&ray);
            let (m, _) = intersect_scalar(&node, &q, &NodeRay::new(&q), f32::INFINITY);
            assert!(
                m >> ch & 1 != 0,
                "box {ch} missed by {ray:?} aimed at {target:?}"
            );
        }
    }

    #[test]
    fn a_ray_leaving_a_box_face_at_its_start_touches_the_box() {
        // The integer comparisons differ from float ones only at an exit distance of −0,
        // which the slabs give for a face at −0 left by a ray starting on it at +0 (and the
        // mirror case): the ray touches the box at t = 0 = tmin, so the box must be hit.
        for (lo, hi, o, d) in [
            // Face x = −0 (the box's maximum), ray from x = +0 going +x.
            (-1.0, -0.0, 0.0, 1.0),
            // Face x = +0 (the minimum), ray from x = −0 going −x.
            (0.0, 1.0, -0.0, -1.0),
        ] {
            let mut node = Node8::EMPTY;
            let mut slot = 0;
            node.put(
                &mut slot,
                0,
                (Vec3A::new(lo, -1.0, -1.0), Vec3A::new(hi, 1.0, 1.0)),
            );
            let dir = Vec3A::new(d, 0.25, -0.5).normalize();
            let ray = ibl_core::Ray::new(Vec3A::new(o, 0.5, 0.25).into(), dir.into(), 10.0);
            let q = QueryRay::new(&ray);
            let nr = NodeRay::new(&q);
            assert_eq!(intersect_scalar(&node, &q, &nr, q.tmax).0, 1, "{ray:?}");
            if crate::Kernel::Avx2.is_supported() {
                // SAFETY: AVX2 and FMA were detected.
                assert_eq!(unsafe { intersect_avx2(&node, &q, &nr, q.tmax) }.0, 1);
            } else {
                eprintln!(
                    "NOTICE: no AVX2 + FMA on this CPU: only the scalar slab test is checked"
                );
            }
        }
    }
}
