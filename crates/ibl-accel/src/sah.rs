//! The binary tree that `wide` collapses to 8 wide, built top down by binned SAH.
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
//!
//! Over triangles, a node may also be split by a plane, its straddling references clipped
//! into two ([`spatial_split`], SBVH), within a reference budget ([`SPLIT_BUDGET`]); the
//! leaves then hold references, several of which may name one triangle.

use crate::spatial_split;
use crate::wide::{self, Choices, Costs};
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

/// Spatial splits may add at most this many references per triangle by default (the
/// reference budget: at most `1 + SPLIT_BUDGET` times the triangle count in all). Each
/// subtree gets a share of what is left in proportion to its size, as in Embree.
pub(crate) const SPLIT_BUDGET: f32 = 0.5;

/// Nodes of fewer references are not split spatially: bottom nodes of up to 8 triangles
/// become single leaves (`bvh8::collapse`), so a plane through a small node mostly puts
/// two pieces of a triangle into one leaf. (Clipping there was also most of the cost.)
const SPATIAL_MIN: usize = 16;

/// What a build did: the bound its work is proven against.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// References passed over by the split passes: the sum, over inner nodes, of their
    /// reference counts (binning or median selection, then partitioning).
    pub visits: u64,
    /// Levels of the binary tree (a single leaf: 1).
    pub depth: u32,
    /// Nodes split by count because all their centroids coincide or they lie below
    /// [`SAH_DEPTH`].
    pub count_splits: u64,
    /// Nodes split by a plane, their straddling references clipped ([`spatial_split`]).
    pub spatial_splits: u64,
    /// References in the leaves: the primitive count plus one per clipped reference.
    pub references: u64,
}

impl Stats {
    fn join(self, o: Stats) -> Stats {
        Stats {
            visits: self.visits + o.visits,
            depth: self.depth.max(o.depth),
            count_splits: self.count_splits + o.count_splits,
            spatial_splits: self.spatial_splits + o.spatial_splits,
            references: self.references + o.references,
        }
    }
}

/// A primitive reference as the build moves it: a box (all of the primitive's, or the part
/// of a triangle a spatial split left it) and the input index, 32 bytes. The build
/// partitions these in place, so every pass over a node's references reads memory in order
/// (an index array into the boxes would make each pass a random gather).
#[derive(Clone, Copy)]
#[repr(C, align(16))]
pub(crate) struct Ref {
    pub(crate) lo: Vec3,
    pub(crate) prim: u32,
    pub(crate) hi: Vec3,
    _pad: u32,
}

/// Three floats, packed (`Vec3A` would pad `Ref` to 48 bytes).
type Vec3 = [f32; 3];

impl Ref {
    /// The reference's box.
    #[inline(always)]
    pub(crate) fn bounds(&self) -> Aabb {
        Aabb::new(self.lo.into(), self.hi.into())
    }

    /// The same primitive with box `b`.
    #[inline(always)]
    pub(crate) fn with_bounds(&self, b: &Aabb) -> Ref {
        Ref {
            lo: b.min.into(),
            hi: b.max.into(),
            ..*self
        }
    }

    /// The box centre (as `Aabb::center`).
    #[inline(always)]
    fn centre(&self) -> Vec3A {
        (Vec3A::from(self.lo) + Vec3A::from(self.hi)) * 0.5
    }
}

/// A range of references about to become a node: its box and its centroids' box.
#[derive(Clone, Copy)]
pub(crate) struct Bounds {
    pub(crate) bounds: Aabb,
    centroids: Aabb,
}

/// The tree and the references its leaves stand for.
pub(crate) struct Built {
    /// The binary tree: one reference per leaf, `primitive_indices` the identity (a leaf's
    /// "primitive" is its reference, an index into `refs`). Nodes stay where the build put
    /// them (root first, each node's two children adjacent after it), with unreachable
    /// slots where the reference budget was not spent: renumbering it breadth first, as
    /// obvhs' own passes would need, cost a copy of the tree at the build's memory peak.
    pub(crate) bvh: Bvh2,
    /// The references the leaves name: input index and box (unused slots where the budget
    /// was not spent).
    pub(crate) refs: Vec<Ref>,
    /// Each node's entries of the collapse to 8 wide ([`wide`]), computed bottom-up as
    /// the nodes are built (so in parallel, like them).
    pub(crate) choices: Vec<Choices>,
    /// What the build did.
    pub(crate) stats: Stats,
}

/// A triangle as the build takes it: its three corners.
pub(crate) type Corners = [glam::Vec3; 3];

/// What every node of one build shares.
struct Ctx<'a> {
    /// The triangles, when spatial splits are allowed (primitive `i` is `tris[i]`).
    tris: Option<&'a [Corners]>,
    /// Spatial splits are tried where the object split's children overlap by more than
    /// this half area ([`spatial_split::ALPHA`] of the root's).
    min_overlap: f32,
}

/// Builds a binary BVH over `prims` (each primitive's index and box, all finite), one
/// reference per leaf, nodes root first and siblings adjacent after their parent
/// ([`Built::bvh`]), with each node's entries of the collapse to 8 wide. With `tris` (the
/// primitives are these triangles: a primitive's index is its triangle's), nodes may be
/// split spatially within the reference budget, so a triangle may have several references:
/// at most `split_budget` more than there are triangles per triangle (0: no spatial
/// splits). Deterministic: the same tree on any number of threads.
pub(crate) fn build(
    prims: impl Iterator<Item = (u32, Aabb)>,
    tris: Option<&[Corners]>,
    split_budget: f32,
) -> Built {
    let budget = match tris {
        Some(_) => f64::from(split_budget.max(0.0)),
        None => 0.0,
    };
    let room_for = |n: usize| n + (n as f64 * budget) as usize;
    let most = prims.size_hint().1.unwrap_or(0);
    let mut refs: Vec<Ref> = Vec::with_capacity(room_for(most));
    refs.extend(prims.map(|(prim, b)| Ref {
        lo: b.min.into(),
        prim,
        hi: b.max.into(),
        _pad: 0,
    }));
    let n = refs.len();
    if n == 0 {
        return Built {
            bvh: Bvh2::default(),
            refs: Vec::new(),
            choices: Vec::new(),
            stats: Stats::default(),
        };
    }
    let cap = room_for(n);
    let all = bounds_of(&refs);
    refs.resize(cap, refs[0]);
    let ctx = Ctx {
        tris,
        min_overlap: spatial_split::ALPHA * all.bounds.half_area(),
    };
    // Zeroed, not filled: below `PARALLEL_MIN` a subtree's nodes fill the front of its
    // slots (`build_node`), so the slots the budget did not need are never written and
    // their pages never become resident (a third of these arrays for a mesh without
    // spatial splits: 55 MiB for 1M triangles).
    let mut nodes: Vec<Bvh2Node> = bytemuck::zeroed_vec(2 * cap - 1);
    let mut choices: Vec<Choices> = bytemuck::zeroed_vec(2 * cap - 1);
    let (root, desc) = nodes.split_first_mut().expect("n ≥ 1");
    let (root_c, desc_c) = choices.split_first_mut().expect("n ≥ 1");
    let at = Place {
        first: 0,
        desc_at: 1,
        depth: 1,
    };
    let out = Out {
        me: root,
        desc,
        me_c: root_c,
        desc_c,
    };
    let (stats, _, _) = build_node(&ctx, &mut refs, n, all, at, out);
    let bvh = Bvh2 {
        nodes,
        primitive_indices: (0..refs.len() as u32).collect(),
        children_are_ordered_after_parents: true,
        max_depth: DEFAULT_MAX_STACK_DEPTH.max(stats.depth as usize + 1),
        ..Bvh2::default()
    };
    Built {
        bvh,
        refs,
        choices,
        stats,
    }
}

/// Where a subtree goes: the position of its first reference slot in the whole reference
/// array, the index of its first descendant in the whole node array, and its root's depth.
#[derive(Clone, Copy)]
struct Place {
    first: u32,
    desc_at: u32,
    depth: u32,
}

/// Where a subtree's nodes go: its root and its root's entries of the collapse to 8 wide,
/// and its other nodes and theirs (the same slots of two parallel arrays).
struct Out<'a> {
    me: &'a mut Bvh2Node,
    desc: &'a mut [Bvh2Node],
    me_c: &'a mut Choices,
    desc_c: &'a mut [Choices],
}

/// Builds the subtree over the `n` references at the front of `refs` (the rest of `refs`
/// is room for clipped references' second pieces): its root into `out.me`, its other nodes
/// into `out.desc` (at least 2·refs.len() − 2 slots, enough for one leaf per slot of
/// `refs`). Children are adjacent: `me`'s are `desc[0]` and `desc[1]`, then come the left
/// child's descendants, then the right child's. Each child gets the room left in
/// proportion to its size. Ranges built on parallel tasks get node slots in that proportion
/// too (each task's place must be known before its sibling's is built); a range built
/// serially packs its nodes at the front of its slots, so unused slots gather at the ends
/// of the parallel ranges and stay unreachable. Returns the subtree's stats, its costs in
/// the collapse to 8 wide (each node's choices go to the `_c` slots beside it) and how
/// many of `desc`'s slots it used.
fn build_node(
    ctx: &Ctx,
    refs: &mut [Ref],
    n: usize,
    b: Bounds,
    at: Place,
    out: Out,
) -> (Stats, Costs, usize) {
    let Out {
        me,
        desc,
        me_c,
        desc_c,
    } = out;
    let half_area = b.bounds.half_area();
    if n == 1 {
        *me = Bvh2Node::new(b.bounds, 1, at.first);
        let (costs, choices) = wide::leaf(half_area);
        *me_c = choices;
        let stats = Stats {
            depth: at.depth,
            references: 1,
            ..Stats::default()
        };
        return (stats, costs, 0);
    }
    *me = Bvh2Node::new(b.bounds, 0, at.desc_at);
    let (nl, nr, lb, rb, kind) = split(ctx, refs, n, &b, at.depth);
    // The left child's room goes between the two parts.
    let cap = refs.len();
    let room = cap - nl - nr;
    let cap_l = nl + (room as u64 * nl as u64 / (nl + nr) as u64) as usize;
    if cap_l > nl {
        refs.copy_within(nl..nl + nr, cap_l);
    }
    let (kids, rest) = desc.split_at_mut(2);
    let (kl, kr) = kids.split_at_mut(1);
    let (kids_c, rest_c) = desc_c.split_at_mut(2);
    let (kl_c, kr_c) = kids_c.split_at_mut(1);
    let (rl, rr) = refs.split_at_mut(cap_l);
    let depth = at.depth + 1;
    let pl = Place {
        first: at.first,
        desc_at: at.desc_at + 2,
        depth,
    };
    // The right child's descendants start after `left_slots` of `rest`.
    let pr = |left_slots: usize| Place {
        first: at.first + cap_l as u32,
        desc_at: at.desc_at + 2 + left_slots as u32,
        depth,
    };
    let ((sl, cl, ul), (sr, cr, ur)) = if n >= PARALLEL_MIN {
        let (dl, dr) = rest.split_at_mut(2 * cap_l - 2);
        let (dl_c, dr_c) = rest_c.split_at_mut(2 * cap_l - 2);
        let out_l = Out {
            me: &mut kl[0],
            desc: dl,
            me_c: &mut kl_c[0],
            desc_c: dl_c,
        };
        let out_r = Out {
            me: &mut kr[0],
            desc: dr,
            me_c: &mut kr_c[0],
            desc_c: dr_c,
        };
        let at_r = pr(2 * cap_l - 2);
        rayon::join(
            || build_node(ctx, rl, nl, lb, pl, out_l),
            || build_node(ctx, rr, nr, rb, at_r, out_r),
        )
    } else {
        let out_l = Out {
            me: &mut kl[0],
            desc: &mut *rest,
            me_c: &mut kl_c[0],
            desc_c: &mut *rest_c,
        };
        let left = build_node(ctx, rl, nl, lb, pl, out_l);
        let out_r = Out {
            me: &mut kr[0],
            desc: &mut rest[left.2..],
            me_c: &mut kr_c[0],
            desc_c: &mut rest_c[left.2..],
        };
        (left, build_node(ctx, rr, nr, rb, pr(left.2), out_r))
    };
    // Leaves below: the references, which spatial splits further down may have multiplied.
    let prims = (sl.references + sr.references) as u32;
    let (costs, choices) = wide::inner(half_area, prims, &cl, &cr);
    *me_c = choices;
    let own = Stats {
        visits: n as u64,
        depth: at.depth,
        count_splits: u64::from(kind == Kind::Count),
        spatial_splits: u64::from(kind == Kind::Spatial),
        references: 0,
    };
    (own.join(sl).join(sr), costs, 2 + ul + ur)
}

/// How a node was split.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Object,
    Count,
    Spatial,
}

/// Splits the node's `n` references (the front of `refs`; the rest is room) into a left
/// part at the front and a right part right after it, by the cheapest of the binned object
/// split and, where that one's children overlap and the room allows, a spatial split.
/// Returns both parts' sizes and bounds, and the kind of split.
fn split(
    ctx: &Ctx,
    refs: &mut [Ref],
    n: usize,
    b: &Bounds,
    depth: u32,
) -> (usize, usize, Bounds, Bounds, Kind) {
    if depth >= SAH_DEPTH {
        let (nl, lb, rb) = count_split(&mut refs[..n], b);
        return (nl, n - nl, lb, rb, Kind::Count);
    }
    let object = object_plan(&refs[..n], b);
    // Without an object split (all centroids equal), the count split's halves both have
    // about the node's box.
    let (cost, overlap) = match &object {
        Some(p) => (p.cost, p.lb.intersection(&p.rb)),
        None => (b.bounds.half_area() * n as f32, b.bounds),
    };
    let worth_trying = overlap.valid()
        && overlap.half_area() > ctx.min_overlap
        && thinnest(&overlap, &b.bounds) >= spatial_split::MIN_OVERLAP_WIDTH;
    let room = refs.len() - n;
    let spatial = match ctx.tris {
        Some(tris) if n >= SPATIAL_MIN && room > 0 && worth_trying => {
            spatial_split::plan(tris, &refs[..n], b, room).filter(|s| s.cost < cost)
        }
        _ => None,
    };
    if let (Some(s), Some(tris)) = (spatial, ctx.tris) {
        let (nl, nr, lb, rb) = spatial_split::apply(tris, refs, n, &s);
        if nl > 0 && nr > 0 {
            return (nl, nr, lb, rb, Kind::Spatial);
        }
        // Every straddling triangle lay on one side after all: split what is there by count.
        let total = nl + nr;
        let (nl, lb, rb) = count_split(&mut refs[..total], b);
        return (nl, total - nl, lb, rb, Kind::Count);
    }
    match object {
        Some(p) => {
            let (nl, lb, rb) = apply_object(&mut refs[..n], &p);
            (nl, n - nl, lb, rb, Kind::Object)
        }
        None => {
            let (nl, lb, rb) = count_split(&mut refs[..n], b);
            (nl, n - nl, lb, rb, Kind::Count)
        }
    }
}

/// How thick box `overlap` is, as a fraction of `node`'s extent, on the axis where that
/// fraction is smallest (axes on which the node is flat do not count; 1 if it is flat on
/// every axis).
fn thinnest(overlap: &Aabb, node: &Aabb) -> f32 {
    let (o, d) = (overlap.diagonal(), node.diagonal());
    (0..3)
        .filter(|&a| d[a] > 0.0)
        .map(|a| o[a] / d[a])
        .fold(1.0, f32::min)
}

/// One centroid slot of one axis: how many primitives fell in and their boxes' union.
#[derive(Clone, Copy)]
struct Bin {
    count: u32,
    bounds: Aabb,
}

pub(crate) const EMPTY_BOX: Aabb = Aabb {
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
        slot((c - self.lo) * self.scale, (self.count - 1) as f32)
    }
}

/// Slot position `x` clamped to `0..=last` in floats, then truncated: the same slot as a
/// saturating cast then `min`, without the cast's range tests (`f32::max` takes NaN to 0).
#[inline(always)]
fn slot(x: f32, last: f32) -> usize {
    let x = x.max(0.0).min(last);
    // SAFETY: `x` is in [0, last] (not NaN), and `last` is a slot count, so it fits a u32.
    unsafe { x.to_int_unchecked::<u32>() as usize }
}

/// The three axes' [`Slots`] at once, for binning: one SIMD pass gives a centroid's three
/// slots, the same as [`Slots::of`] per axis. An axis whose centroids coincide (no
/// `Slots`) maps every centroid to slot 0, so its bins offer no split.
#[derive(Clone, Copy)]
struct Slots3 {
    lo: Vec3A,
    scale: Vec3A,
    last: Vec3A,
}

impl Slots3 {
    fn new(slots: &[Option<Slots>; 3]) -> Slots3 {
        let part = |f: fn(&Slots) -> f32| {
            Vec3A::from_array(std::array::from_fn(|a| slots[a].as_ref().map_or(0.0, f)))
        };
        Slots3 {
            lo: part(|s| s.lo),
            scale: part(|s| s.scale),
            last: part(|s| (s.count - 1) as f32),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn of(&self, c: Vec3A) -> [usize; 3] {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of x86-64.
        let i = unsafe {
            let x = _mm_mul_ps(_mm_sub_ps(c.into(), self.lo.into()), self.scale.into());
            // `maxps` gives its second operand when either is NaN: NaN → 0, as `Slots::of`.
            let x = _mm_min_ps(_mm_max_ps(x, _mm_setzero_ps()), self.last.into());
            let mut i = [0i32; 4];
            _mm_storeu_si128(i.as_mut_ptr().cast(), _mm_cvttps_epi32(x));
            i
        };
        [i[0] as usize, i[1] as usize, i[2] as usize]
    }

    #[cfg(not(target_arch = "x86_64"))]
    #[inline(always)]
    fn of(&self, c: Vec3A) -> [usize; 3] {
        std::array::from_fn(|a| slot((c[a] - self.lo[a]) * self.scale[a], self.last[a]))
    }
}

/// The cheapest SAH split of a node's references between centroid slots on any axis (not
/// applied yet): its cost (half area × count, summed over both sides), both sides' boxes,
/// and how to apply it.
struct ObjectPlan {
    cost: f32,
    lb: Aabb,
    rb: Aabb,
    how: ObjectSplit,
}

/// How an [`ObjectPlan`] divides the references.
enum ObjectSplit {
    /// Two references, one each side, as they stand.
    Pair,
    /// By centroid slot on `axis`: slots up to `last` go left.
    Binned {
        axis: usize,
        last: usize,
        slots: Slots,
    },
}

/// The cheapest object split of `refs`; `None` when every axis' centroids coincide
/// (nothing to bin). Small ranges use fewer slots: half the nodes hold 2 references and
/// most of the rest a few, where clearing and sweeping [`BINS`] slots would cost more
/// than binning them.
fn object_plan(refs: &[Ref], b: &Bounds) -> Option<ObjectPlan> {
    match refs.len() {
        // One split only (1 | 1), unless the two centroids coincide.
        2 => (b.centroids.diagonal().max_element() > 0.0).then(|| {
            let (lb, rb) = (refs[0].bounds(), refs[1].bounds());
            ObjectPlan {
                cost: lb.half_area() + rb.half_area(),
                lb,
                rb,
                how: ObjectSplit::Pair,
            }
        }),
        0..=4 => object_plan_in::<4>(refs, b),
        5..=8 => object_plan_in::<8>(refs, b),
        _ => object_plan_in::<BINS>(refs, b),
    }
}

/// [`object_plan`] with `S` slots per axis.
fn object_plan_in<const S: usize>(refs: &[Ref], b: &Bounds) -> Option<ObjectPlan> {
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
    let slots3 = Slots3::new(&slots);
    let bin_in = |bins: &mut [[Bin; S]; 3], r: &Ref| {
        let (c, bx) = (r.centre(), r.bounds());
        for (bins, k) in bins.iter_mut().zip(slots3.of(c)) {
            let bin = &mut bins[k.min(S - 1)];
            bin.count += 1;
            bin.bounds = bin.bounds.union(&bx);
        }
    };
    // Two sets of bins, for alternate references: neighbours often fall in the same slot,
    // and one set would chain each update on the last one's store. Unions and counts do
    // not depend on the order, so the merged bins are the same.
    let mut bins = [[EMPTY_BIN; S]; 3];
    if refs.len() < 512 {
        refs.iter().for_each(|r| bin_in(&mut bins, r));
        return best_split(&bins, &slots, refs.len());
    }
    let mut odd = [[EMPTY_BIN; S]; 3];
    let mut pairs = refs.chunks_exact(2);
    for p in &mut pairs {
        bin_in(&mut bins, &p[0]);
        bin_in(&mut odd, &p[1]);
    }
    if let [r] = pairs.remainder() {
        bin_in(&mut bins, r);
    }
    for (b, o) in bins.iter_mut().flatten().zip(odd.iter().flatten()) {
        b.add(o);
    }
    best_split(&bins, &slots, refs.len())
}

/// The cheapest split between the slots of `bins` (the bins of `n` references).
fn best_split<const S: usize>(
    bins: &[[Bin; S]; 3],
    slots: &[Option<Slots>; 3],
    n: usize,
) -> Option<ObjectPlan> {
    let mut best: Option<ObjectPlan> = None;
    for a in (0..3).filter(|&a| slots[a].is_some()) {
        let bins = &bins[a];
        // right[k]: the SAH term and box of slots k.. (k ≥ 1).
        let mut right = [(0f32, EMPTY_BOX); S];
        let mut acc = EMPTY_BIN;
        for k in (1..S).rev() {
            acc.add(&bins[k]);
            right[k] = (acc.bounds.half_area() * acc.count as f32, acc.bounds);
        }
        let mut left = EMPTY_BIN;
        for k in 0..S - 1 {
            left.add(&bins[k]);
            if left.count == 0 || left.count as usize == n {
                continue;
            }
            let cost = left.bounds.half_area() * left.count as f32 + right[k + 1].0;
            if best.as_ref().is_none_or(|b| cost < b.cost) {
                best = Some(ObjectPlan {
                    cost,
                    lb: left.bounds,
                    rb: right[k + 1].1,
                    how: ObjectSplit::Binned {
                        axis: a,
                        last: k,
                        slots: slots[a].expect("binned axis"),
                    },
                });
            }
        }
    }
    best
}

/// Applies an object split: the left side's references to the front. Returns the left
/// side's size and both sides' bounds.
fn apply_object(refs: &mut [Ref], p: &ObjectPlan) -> (usize, Bounds, Bounds) {
    match p.how {
        ObjectSplit::Pair => (1, bounds_of(&refs[..1]), bounds_of(&refs[1..])),
        // One loop per axis: the axis is not looked up per reference.
        ObjectSplit::Binned { axis, last, slots } => match axis {
            0 => partition(refs, |r| slots.of(r.centre().x) <= last),
            1 => partition(refs, |r| slots.of(r.centre().y) <= last),
            _ => partition(refs, |r| slots.of(r.centre().z) <= last),
        },
    }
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
    let mut b = Bounds::EMPTY;
    for r in refs {
        b.grow(r);
    }
    b
}

impl Bounds {
    /// No references.
    pub(crate) const EMPTY: Bounds = Bounds {
        bounds: EMPTY_BOX,
        centroids: EMPTY_BOX,
    };

    /// Adds a reference.
    #[inline(always)]
    pub(crate) fn grow(&mut self, r: &Ref) {
        self.bounds = self.bounds.union(&r.bounds());
        self.centroids.extend(r.centre());
    }
}

/// Moves the refs satisfying `left` to the front, keeping no order; returns how many, and
/// the bounds of both parts (gathered on the way: the pass reads every ref anyway).
fn partition(refs: &mut [Ref], left: impl Fn(&Ref) -> bool) -> (usize, Bounds, Bounds) {
    let mut sides = [Bounds::EMPTY; 2];
    let mut i = 0;
    for j in 0..refs.len() {
        // Without a branch on the side, a coin toss at most nodes: a reference that stays
        // right is swapped with itself (the same order as swapping only the left ones).
        let r = refs[j];
        let go = left(&r);
        let k = if go { i } else { j };
        refs[j] = refs[k];
        refs[k] = r;
        i += usize::from(go);
        sides[usize::from(!go)].grow(&r);
    }
    let [l, r] = sides;
    (i, l, r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use obvhs::triangle::Triangle;

    /// Primitives `0..` with these boxes.
    fn indexed(boxes: &[Aabb]) -> impl Iterator<Item = (u32, Aabb)> + '_ {
        (0u32..).zip(boxes.iter().copied())
    }

    /// The triangles' corners, as the build takes them.
    fn corners(tris: &[Triangle]) -> Vec<Corners> {
        tris.iter()
            .map(|t| [t.v0, t.v1, t.v2].map(glam::Vec3::from))
            .collect()
    }

    /// Checks the tree's structure: one reference per leaf, all of them used; siblings
    /// adjacent; each node's box the union of its children's; each leaf's box its
    /// reference's, inside its primitive's box. Returns each primitive's references.
    fn check_refs(b: &Built, boxes: &[Aabb]) -> Vec<Vec<Aabb>> {
        let bvh = &b.bvh;
        let m = b.stats.references as usize;
        assert_eq!(bvh.primitive_indices.len(), b.refs.len());
        assert!(
            bvh.primitive_indices
                .iter()
                .enumerate()
                .all(|(i, &p)| p == i as u32)
        );
        let mut seen = vec![Vec::new(); boxes.len()];
        let mut used = vec![false; b.refs.len()];
        let mut pending = vec![0usize];
        let mut reachable = 0;
        let mut reached = vec![false; bvh.nodes.len()];
        while let Some(k) = pending.pop() {
            reachable += 1;
            reached[k] = true;
            let node = &bvh.nodes[k];
            if node.prim_count > 0 {
                assert_eq!(node.prim_count, 1);
                let i = node.first_index as usize;
                assert!(!used[i], "reference {i} in two leaves");
                used[i] = true;
                let r = &b.refs[i];
                assert_eq!(node.aabb().min, r.bounds().min);
                assert_eq!(node.aabb().max, r.bounds().max);
                let whole = &boxes[r.prim as usize];
                assert!(whole.min.cmple(r.bounds().min).all());
                assert!(r.bounds().max.cmple(whole.max).all());
                seen[r.prim as usize].push(r.bounds());
            } else {
                let c = node.first_index as usize;
                assert!(c > k && c % 2 == 1, "children after parents, in pairs");
                let u = bvh.nodes[c].aabb().union(bvh.nodes[c + 1].aabb());
                assert_eq!((u.min, u.max), (node.aabb().min, node.aabb().max));
                pending.extend([c, c + 1]);
            }
        }
        assert_eq!(reachable, 2 * m - 1);
        // Slots the tree does not reach were never written (their pages need not exist).
        let zero = |n: &Bvh2Node| bytemuck::bytes_of(n).iter().all(|&x| x == 0);
        let stray = (bvh.nodes.iter().zip(&reached)).filter(|(n, r)| !**r && !zero(n));
        assert_eq!(stray.count(), 0, "unreachable node slots written");
        assert_eq!(used.iter().filter(|&&u| u).count(), m);
        assert!(seen.iter().all(|s| !s.is_empty()));
        seen
    }

    /// [`check_refs`] for a build without spatial splits: every primitive exactly once,
    /// with its own box.
    fn check(b: &Built, boxes: &[Aabb]) {
        let seen = check_refs(b, boxes);
        for (s, whole) in seen.iter().zip(boxes) {
            assert_eq!(s.len(), 1);
            assert_eq!((s[0].min, s[0].max), (whole.min, whole.max));
        }
    }

    fn unit_box(c: Vec3A) -> Aabb {
        Aabb::new(c - 0.5, c + 0.5)
    }

    #[test]
    fn identical_boxes_get_a_balanced_tree() {
        let boxes = vec![unit_box(Vec3A::ONE); 1000];
        let b = build(indexed(&boxes), None, SPLIT_BUDGET);
        check(&b, &boxes);
        let s = b.stats;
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
        let b = build(indexed(&boxes), None, SPLIT_BUDGET);
        check(&b, &boxes);
        let s = b.stats;
        assert!(s.depth <= SAH_DEPTH + 13, "{s:?}");
        assert!(s.visits <= 3000 * (SAH_DEPTH as u64 + 13), "{s:?}");
    }

    /// 20 000 random small triangles in a 100-unit cube and, across them, 200 long ones
    /// (spatial splits pay there).
    fn scattered_triangles() -> Vec<Triangle> {
        let h = |i: u32, s: u32| (ibl_core::hash::hash_u32(i ^ s) >> 8) as f32 / 16_777_216.0;
        let p = |i: u32, s: u32| Vec3A::new(h(i, s), h(i, s + 1), h(i, s + 2));
        (0..20_200u32)
            .map(|i| {
                let (c, size) = if i < 20_000 {
                    (p(i, 1) * 100.0, 1.0)
                } else {
                    (Vec3A::splat(50.0), 100.0)
                };
                Triangle {
                    v0: c + (p(i, 4) - 0.5) * size,
                    v1: c + (p(i, 7) - 0.5) * size,
                    v2: c + (p(i, 10) - 0.5) * size,
                }
            })
            .collect()
    }

    fn tri_box(t: &Triangle) -> Aabb {
        Aabb::new(t.v0.min(t.v1).min(t.v2), t.v0.max(t.v1).max(t.v2))
    }

    #[test]
    fn the_tree_does_not_depend_on_the_thread_count() {
        let tris = scattered_triangles();
        let boxes: Vec<Aabb> = tris.iter().map(tri_box).collect();
        let tris = corners(&tris);
        for spatial in [None, Some(&tris[..])] {
            let build_on = |t| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build();
                pool.expect("pool")
                    .install(|| build(indexed(&boxes), spatial, SPLIT_BUDGET))
            };
            let (a, b) = (build_on(1), build_on(3));
            check_refs(&a, &boxes);
            assert_eq!(a.stats, b.stats);
            assert!(a.choices == b.choices, "the collapse's table differs");
            assert_eq!(
                spatial.is_some(),
                a.stats.spatial_splits > 0,
                "{:?}",
                a.stats
            );
            let r = |r: &Ref| (r.prim, r.lo, r.hi);
            assert!(a.refs.iter().map(r).eq(b.refs.iter().map(r)));
            let key = |n: &Bvh2Node| (n.aabb().min, n.aabb().max, n.prim_count, n.first_index);
            assert!(a.bvh.nodes.iter().map(key).eq(b.bvh.nodes.iter().map(key)));
        }
    }

    #[test]
    fn slots_are_those_of_a_saturating_cast() {
        // The slot maps clamp in floats and truncate; the tree is the one the saturating
        // cast `((c − lo)·scale) as usize`, then `min`, gave: same slots everywhere,
        // including the coordinate at `lo` under an infinite scale (NaN) and +∞.
        let old = |s: Slots, c: f32| (((c - s.lo) * s.scale) as usize).min(s.count - 1);
        let scales = [1.0, 16.0 * (1.0 - f32::EPSILON) / 3.0, 1e30, f32::INFINITY];
        let cs = [
            0.0,
            1e-30,
            0.1,
            0.5,
            1.0,
            2.999,
            3.0,
            7.0,
            1e20,
            f32::MIN_POSITIVE,
        ];
        for count in [4, 8, BINS] {
            for &scale in &scales {
                for lo in [0.0, -1.5, 2.0] {
                    let s = Slots { lo, scale, count };
                    let s3 = Slots3::new(&[Some(s), None, Some(s)]);
                    for c in cs.iter().map(|&c| lo + c) {
                        assert_eq!(s.of(c), old(s, c), "{c} in {lo} × {scale}, {count}");
                        let k = s3.of(Vec3A::new(c, c, c));
                        assert_eq!(k, [old(s, c), 0, old(s, c)], "{c} in {lo} × {scale}");
                    }
                }
            }
        }
    }

    #[test]
    fn node_slots_the_budget_did_not_need_gather_into_whole_pages() {
        // A tessellated square: no spatial splits, so the budget's third of the node slots
        // goes unused. Serially built ranges pack their nodes at the front of their slots,
        // so most of that third is whole 4 KiB pages that are never written (allocated
        // zeroed, they never become resident). Filled in proportion down to the leaves,
        // the unused slots would be strewn over every page.
        let k = 160;
        let at = |i: usize, j: usize| Vec3A::new(i as f32, j as f32, 0.0);
        let tris: Vec<Triangle> = (0..k * k)
            .flat_map(|c| {
                let (i, j) = (c % k, c / k);
                let [a, b, d, e] = [at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)];
                [(a, b, e), (a, e, d)].map(|(v0, v1, v2)| Triangle { v0, v1, v2 })
            })
            .collect();
        let boxes: Vec<Aabb> = tris.iter().map(tri_box).collect();
        let b = build(indexed(&boxes), Some(&corners(&tris)), SPLIT_BUDGET);
        check(&b, &boxes);
        assert_eq!(b.stats.spatial_splits, 0);
        let per_page = 4096 / std::mem::size_of::<Bvh2Node>();
        let pages = b.bvh.nodes.chunks(per_page);
        let zero = |n: &Bvh2Node| bytemuck::bytes_of(n).iter().all(|&x| x == 0);
        let written = pages.clone().filter(|p| !p.iter().all(zero)).count();
        let share = written as f64 / pages.len() as f64;
        let needed = (2 * tris.len() - 1) as f64 / b.bvh.nodes.len() as f64;
        assert!(
            share < needed + 0.05,
            "{written} of {} pages written",
            pages.len()
        );
    }

    #[test]
    fn spatial_splits_cover_every_triangle_within_the_budget() {
        // Every point of a triangle must lie in one of its references' boxes (else a ray
        // could miss it), and the references stay within the budget.
        let tris = scattered_triangles();
        let boxes: Vec<Aabb> = tris.iter().map(tri_box).collect();
        let b = build(indexed(&boxes), Some(&corners(&tris)), SPLIT_BUDGET);
        let refs = check_refs(&b, &boxes);
        let n = tris.len() as f64;
        assert!(
            b.stats.references as f64 <= n * (1.0 + f64::from(SPLIT_BUDGET)),
            "{:?}",
            b.stats
        );
        let split = refs.iter().filter(|r| r.len() > 1).count();
        assert!(split >= 100, "only {split} triangles were split");
        for (k, (t, rs)) in tris.iter().zip(&refs).enumerate() {
            for i in 0..64u32 {
                let h = |s: u32| ibl_core::hash::hash_u32(i * 7 + s + k as u32 * 1000) >> 8;
                let (u, w) = (h(1) as f32 / 16_777_216.0, h(2) as f32 / 16_777_216.0);
                let (u, w) = if u + w > 1.0 {
                    (1.0 - u, 1.0 - w)
                } else {
                    (u, w)
                };
                let p = t.v0 + (t.v1 - t.v0) * u + (t.v2 - t.v0) * w;
                // The f32 point may round off the triangle by an ulp or so: a margin.
                let near = |r: &Aabb| {
                    let m = (r.min.abs().max(r.max.abs()) + 1e-30) * 4.0 * f32::EPSILON;
                    (r.min - m).cmple(p).all() && p.cmple(r.max + m).all()
                };
                assert!(rs.iter().any(near), "triangle {k}: {p:?} in none of {rs:?}");
            }
        }
    }
}
