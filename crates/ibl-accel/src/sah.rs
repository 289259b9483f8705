//! The binary tree that obvhs collapses to 8 wide, built top down by binned SAH.
//!
//! Why not obvhs' PLOC builder: PLOC merges two clusters only when each is the other's best
//! neighbour, pass after pass. Where boxes tie or nest — piles of identical triangles, a fan
//! around one vertex (a triangulated polygon), slivers crossing each other — a pass merges one
//! or two pairs, so n primitives take ~n passes of O(n) each: 20 000 identical triangles took
//! 12 s, 40 000 fan triangles 2.7 s, against 0.01 s for 40 000 ordinary ones.
//!
//! Here each node bins its primitives' centroids into [`BINS`] slots on each axis and takes the
//! cheapest surface-area split between slots (as Embree's and pbrt-v4's builders do); every
//! level of the tree is one pass over the primitives. Two cases where binning cannot work
//! get a split by count instead: all centroids equal on every axis (identical or concentric
//! primitives: the range is cut in the middle, Embree's fallback), and paths deeper than
//! [`SAH_DEPTH`] (binning that keeps peeling off a few primitives, as on centroids in a
//! geometric progression: object-median splits from there, halving the count per level).
//! So the tree is at most `SAH_DEPTH + log₂ n` levels deep and the build does O(n) work per
//! level — [`Stats::visits`] counts it.

use glam::Vec3A;
use obvhs::aabb::Aabb;
use obvhs::bvh2::{Bvh2, DEFAULT_MAX_STACK_DEPTH, node::Bvh2Node};

/// Centroid slots per axis (pbrt-v4 takes 12, Embree 32). With 16 the bench mesh's tree
/// costs 6 % fewer traversal instructions than obvhs' PLOC tree did (docs/accel.md).
const BINS: usize = 16;

/// Deepest level at which a node is still split by SAH; below it, by object median.
const SAH_DEPTH: u32 = 48;

/// Ranges at least this large build their two halves on separate rayon tasks.
const PARALLEL_MIN: usize = 4096;

/// What a build did: the bound its work is proven against.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Primitives passed over by the split passes: the sum, over inner nodes, of their
    /// primitive counts (binning or median selection, then partitioning).
    pub visits: u64,
    /// Levels of the binary tree (a single leaf: 1).
    pub depth: u32,
    /// Nodes split by count because all their centroids coincide or they lie below
    /// [`SAH_DEPTH`].
    pub count_splits: u64,
}

impl Stats {
    fn join(self, o: Stats) -> Stats {
        Stats {
            visits: self.visits + o.visits,
            depth: self.depth.max(o.depth),
            count_splits: self.count_splits + o.count_splits,
        }
    }
}

/// A primitive as the build moves it: its box and its input index, 32 bytes. The build
/// partitions these in place, so every pass over a node's primitives reads memory in order
/// (an index array into the boxes would make each pass a random gather).
#[derive(Clone, Copy)]
#[repr(C, align(16))]
struct Ref {
    lo: [f32; 3],
    prim: u32,
    hi: [f32; 3],
    _pad: u32,
}

impl Ref {
    #[inline(always)]
    fn bounds(&self) -> Aabb {
        Aabb::new(self.lo.into(), self.hi.into())
    }

    /// The box centre (as `Aabb::center`).
    #[inline(always)]
    fn centre(&self) -> Vec3A {
        (Vec3A::from(self.lo) + Vec3A::from(self.hi)) * 0.5
    }
}

/// A range of primitives about to become a node: its box and its centroids' box.
#[derive(Clone, Copy)]
struct Bounds {
    bounds: Aabb,
    centroids: Aabb,
}

/// Builds a binary BVH over `boxes` (all finite), one primitive per leaf, nodes in
/// breadth-first order (root first, siblings adjacent), as obvhs' reinsertion and
/// conversion to CWBVH expect of a PLOC tree. Deterministic: the same tree on any number of
/// threads.
pub(crate) fn build(boxes: &[Aabb]) -> (Bvh2, Stats) {
    let n = boxes.len();
    if n == 0 {
        return (Bvh2::default(), Stats::default());
    }
    let mut refs: Vec<Ref> = (0u32..)
        .zip(boxes)
        .map(|(prim, b)| Ref {
            lo: b.min.into(),
            prim,
            hi: b.max.into(),
            _pad: 0,
        })
        .collect();
    let all = bounds_of(&refs);
    let mut nodes = vec![Bvh2Node::default(); 2 * n - 1];
    let (root, desc) = nodes.split_first_mut().expect("n ≥ 1");
    let stats = build_node(&mut refs, 0, all, 1, root, desc, 1);
    let bvh = Bvh2 {
        nodes: breadth_first(&nodes),
        primitive_indices: refs.iter().map(|r| r.prim).collect(),
        children_are_ordered_after_parents: true,
        max_depth: DEFAULT_MAX_STACK_DEPTH.max(stats.depth as usize + 1),
        ..Bvh2::default()
    };
    (bvh, stats)
}

/// Builds the subtree over `refs` (positions `first..` of the leaf order) at depth `depth`:
/// its root into `me`, its other nodes into `desc` (2n − 2 of them, the first at index
/// `desc_at` of the whole array). Children are adjacent: `me`'s are `desc[0]` and `desc[1]`,
/// then come the left child's descendants, then the right child's.
fn build_node(
    refs: &mut [Ref],
    first: u32,
    b: Bounds,
    depth: u32,
    me: &mut Bvh2Node,
    desc: &mut [Bvh2Node],
    desc_at: u32,
) -> Stats {
    let n = refs.len();
    if n == 1 {
        *me = Bvh2Node::new(b.bounds, 1, first);
        return Stats {
            visits: 0,
            depth,
            count_splits: 0,
        };
    }
    *me = Bvh2Node::new(b.bounds, 0, desc_at);
    let by_sah = if depth < SAH_DEPTH {
        sah_split(refs, &b)
    } else {
        None
    };
    let counted = by_sah.is_none();
    let (nl, lb, rb) = by_sah.unwrap_or_else(|| count_split(refs, &b));
    let (kids, rest) = desc.split_at_mut(2);
    let (kl, kr) = kids.split_at_mut(1);
    let (dl, dr) = rest.split_at_mut(2 * nl - 2);
    let (rl, rr) = refs.split_at_mut(nl);
    let (fl, fr) = (first, first + nl as u32);
    let (al, ar) = (desc_at + 2, desc_at + 2 * nl as u32);
    let mut left = || build_node(rl, fl, lb, depth + 1, &mut kl[0], dl, al);
    let mut right = || build_node(rr, fr, rb, depth + 1, &mut kr[0], dr, ar);
    let (sl, sr) = if n >= PARALLEL_MIN {
        rayon::join(left, right)
    } else {
        (left(), right())
    };
    let own = Stats {
        visits: n as u64,
        depth,
        count_splits: u64::from(counted),
    };
    own.join(sl).join(sr)
}

/// One centroid slot of one axis: how many primitives fell in and their boxes' union.
#[derive(Clone, Copy)]
struct Bin {
    count: u32,
    bounds: Aabb,
}

const EMPTY_BOX: Aabb = Aabb {
    min: Vec3A::INFINITY,
    max: Vec3A::NEG_INFINITY,
};

const EMPTY_BIN: Bin = Bin {
    count: 0,
    bounds: EMPTY_BOX,
};

impl Bin {
    fn add(&mut self, o: &Bin) {
        self.count += o.count;
        self.bounds = self.bounds.union(&o.bounds);
    }
}

/// Maps a centroid coordinate to its slot on one axis: `(c − lo)·scale`, clamped to the
/// `count` slots. With a positive extent the lowest centroid lands in slot 0 and the highest
/// in the last (a tiny extent gives an infinite scale: +∞ saturates to the last slot,
/// 0·∞ = NaN casts to 0).
#[derive(Clone, Copy)]
struct Slots {
    lo: f32,
    scale: f32,
    count: usize,
}

impl Slots {
    #[inline(always)]
    fn of(self, c: f32) -> usize {
        (((c - self.lo) * self.scale) as usize).min(self.count - 1)
    }
}

/// The cheapest SAH split of `refs` between centroid slots on any axis, applied: returns
/// the left part's size and both parts' bounds. `None` when every axis' centroids coincide
/// (nothing to bin). Small ranges use fewer slots: half the nodes hold 2 primitives and
/// most of the rest a few, where clearing and sweeping [`BINS`] slots would cost more
/// than binning them.
fn sah_split(refs: &mut [Ref], b: &Bounds) -> Option<(usize, Bounds, Bounds)> {
    match refs.len() {
        // One split only (1 | 1), unless the two centroids coincide.
        2 => (b.centroids.diagonal().max_element() > 0.0)
            .then(|| (1, bounds_of(&refs[..1]), bounds_of(&refs[1..]))),
        0..=4 => sah_split_in::<4>(refs, b),
        5..=8 => sah_split_in::<8>(refs, b),
        _ => sah_split_in::<BINS>(refs, b),
    }
}

/// [`sah_split`] with `S` slots per axis.
fn sah_split_in<const S: usize>(refs: &mut [Ref], b: &Bounds) -> Option<(usize, Bounds, Bounds)> {
    let ext = b.centroids.diagonal();
    let slots: [Option<Slots>; 3] = std::array::from_fn(|a| {
        (ext[a] > 0.0).then(|| Slots {
            lo: b.centroids.min[a],
            scale: S as f32 * (1.0 - f32::EPSILON) / ext[a],
            count: S,
        })
    });
    if slots.iter().all(Option::is_none) {
        return None;
    }
    let mut bins = [[EMPTY_BIN; S]; 3];
    for r in refs.iter() {
        let (c, bx) = (r.centre(), r.bounds());
        for (a, s) in slots.iter().enumerate() {
            if let Some(s) = s {
                let bin = &mut bins[a][s.of(c[a])];
                bin.count += 1;
                bin.bounds = bin.bounds.union(&bx);
            }
        }
    }
    // (cost, axis, last slot of the left part)
    let mut best: Option<(f32, usize, usize)> = None;
    for a in (0..3).filter(|&a| slots[a].is_some()) {
        let bins = &bins[a];
        // right[k]: the SAH term of slots k.. (k ≥ 1).
        let mut right = [0f32; S];
        let mut acc = EMPTY_BIN;
        for k in (1..S).rev() {
            acc.add(&bins[k]);
            right[k] = acc.bounds.half_area() * acc.count as f32;
        }
        let mut left = EMPTY_BIN;
        for k in 0..S - 1 {
            left.add(&bins[k]);
            if left.count == 0 || left.count as usize == refs.len() {
                continue;
            }
            let cost = left.bounds.half_area() * left.count as f32 + right[k + 1];
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, a, k));
            }
        }
    }
    let (_, axis, last) = best?;
    let s = slots[axis].expect("binned axis");
    Some(partition(refs, |r| s.of(r.centre()[axis]) <= last))
}

/// Splits `refs` by count: at the object median of the widest centroid axis, or, when all
/// centroids coincide, in the middle as it stands. Returns the left part's size and both
/// parts' bounds.
fn count_split(refs: &mut [Ref], b: &Bounds) -> (usize, Bounds, Bounds) {
    let mid = refs.len() / 2;
    let axis = b.centroids.largest_axis();
    if b.centroids.diagonal()[axis] > 0.0 {
        let key = |r: &Ref| r.centre()[axis];
        refs.select_nth_unstable_by(mid, |x, y| key(x).total_cmp(&key(y)));
    }
    let (l, r) = refs.split_at(mid);
    (mid, bounds_of(l), bounds_of(r))
}

/// The box and centroid box of `refs`.
fn bounds_of(refs: &[Ref]) -> Bounds {
    let mut b = Bounds {
        bounds: EMPTY_BOX,
        centroids: EMPTY_BOX,
    };
    for r in refs {
        b.grow(r);
    }
    b
}

impl Bounds {
    #[inline(always)]
    fn grow(&mut self, r: &Ref) {
        self.bounds = self.bounds.union(&r.bounds());
        self.centroids.extend(r.centre());
    }
}

/// Moves the refs satisfying `left` to the front, keeping no order; returns how many, and
/// the bounds of both parts (gathered on the way: the pass reads every ref anyway).
fn partition(refs: &mut [Ref], left: impl Fn(&Ref) -> bool) -> (usize, Bounds, Bounds) {
    let mut l = bounds_of(&[]);
    let mut r = l;
    let mut i = 0;
    for j in 0..refs.len() {
        if left(&refs[j]) {
            l.grow(&refs[j]);
            refs.swap(i, j);
            i += 1;
        } else {
            r.grow(&refs[j]);
        }
    }
    (i, l, r)
}

/// The tree renumbered breadth first (siblings stay adjacent). obvhs' reinsertion takes its
/// candidates from the front of the node array, expecting the top of the tree there, as
/// PLOC leaves it.
fn breadth_first(nodes: &[Bvh2Node]) -> Vec<Bvh2Node> {
    let mut out = Vec::with_capacity(nodes.len());
    out.push(nodes[0]);
    let mut i = 0;
    while i < out.len() {
        let node = out[i];
        if node.prim_count == 0 {
            let c = node.first_index as usize;
            out[i].first_index = out.len() as u32;
            out.extend_from_slice(&nodes[c..c + 2]);
        }
        i += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks the tree's structure: every primitive in exactly one leaf, siblings adjacent,
    /// each node's box the union of its children's, leaves' boxes their primitive's.
    fn check(bvh: &Bvh2, boxes: &[Aabb]) {
        let n = boxes.len();
        assert_eq!(bvh.nodes.len(), 2 * n - 1);
        let mut seen = vec![0; n];
        let mut pending = vec![0usize];
        while let Some(k) = pending.pop() {
            let node = &bvh.nodes[k];
            if node.prim_count > 0 {
                assert_eq!(node.prim_count, 1);
                let p = bvh.primitive_indices[node.first_index as usize] as usize;
                seen[p] += 1;
                assert_eq!(node.aabb().min, boxes[p].min);
                assert_eq!(node.aabb().max, boxes[p].max);
            } else {
                let c = node.first_index as usize;
                assert!(c > k && c % 2 == 1, "children after parents, in pairs");
                let u = bvh.nodes[c].aabb().union(bvh.nodes[c + 1].aabb());
                assert_eq!((u.min, u.max), (node.aabb().min, node.aabb().max));
                pending.extend([c, c + 1]);
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
    }

    fn unit_box(c: Vec3A) -> Aabb {
        Aabb::new(c - 0.5, c + 0.5)
    }

    #[test]
    fn identical_boxes_get_a_balanced_tree() {
        let boxes = vec![unit_box(Vec3A::ONE); 1000];
        let (bvh, s) = build(&boxes);
        check(&bvh, &boxes);
        // Cut in the middle every time: ⌈log₂ 1000⌉ + 1 levels, each passing over all 1000.
        assert_eq!(s.depth, 11);
        assert_eq!(s.count_splits, 999);
        assert!(s.visits <= 1000 * 10, "{s:?}");
    }

    #[test]
    fn a_geometric_progression_falls_back_to_median_splits() {
        // Centroids at 2⁻ⁱ: every binned split peels off the few in the top slots, so past
        // SAH_DEPTH levels the object median must take over and bound the depth.
        let boxes: Vec<Aabb> = (0..3000)
            .map(|i| {
                let c = Vec3A::new(0.5f32.powi(i / 20), 0.0, 0.0);
                Aabb::new(c, c + 1e-9)
            })
            .collect();
        let (bvh, s) = build(&boxes);
        check(&bvh, &boxes);
        assert!(s.depth <= SAH_DEPTH + 13, "{s:?}");
        assert!(s.visits <= 3000 * (SAH_DEPTH as u64 + 13), "{s:?}");
    }

    #[test]
    fn the_tree_does_not_depend_on_the_thread_count() {
        let boxes: Vec<Aabb> = (0..20_000u32)
            .map(|i| {
                let h = |s: u32| (ibl_core::hash::hash_u32(i ^ s) >> 8) as f32 / 16_777_216.0;
                unit_box(Vec3A::new(h(1), h(2), h(3)) * 100.0)
            })
            .collect();
        let build_on = |t| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build();
            pool.expect("pool").install(|| build(&boxes))
        };
        let ((a, sa), (b, sb)) = (build_on(1), build_on(3));
        check(&a, &boxes);
        assert_eq!(sa, sb);
        assert_eq!(a.primitive_indices, b.primitive_indices);
        let key = |n: &Bvh2Node| (n.aabb().min, n.aabb().max, n.prim_count, n.first_index);
        assert!(a.nodes.iter().zip(&b.nodes).all(|(x, y)| key(x) == key(y)));
    }
}
