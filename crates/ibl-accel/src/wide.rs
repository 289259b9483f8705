//! The binary tree collapsed to 8 wide by the SAH-optimal dynamic programme of Ylitie,
//! Karras and Laine (2017), exactly as obvhs' `bvh2_to_cwbvh` does it (same costs, same
//! choices, same child order, same primitive order: `the_collapse_is_obvhs_own`), but
//! without building obvhs' quantised CWBVH nodes that `bvh8` only read the topology of,
//! and with the costs computed inside the binary build, in parallel (`sah::build_node`).
//!
//! Why the same and not another collapse: opening the largest child instead (as Embree
//! builds wide trees) was measured to cost 9 % on camera rays (docs/accel.md).
//!
//! Each binary node has 7 costs: `cost[i]` is the cheapest way to turn its subtree into at
//! most `i + 1` children of an 8-wide node, with the [`Choice`] that reaches it — a leaf of
//! up to 3 primitives, an inner 8-wide node, or distributing the slots over its two children.

use crate::bvh8::{Child, Children, Topology};
use glam::Vec3A;
use obvhs::bvh2::Bvh2;

/// A node's costs, per number of slots (1..=7) it may take.
pub(crate) type Costs = [f32; 7];

/// A node's choices, per number of slots.
pub(crate) type Choices = [Choice; 7];

/// The SAH weight of a primitive test against a node test (obvhs' `PRIM_COST`).
const PRIM_COST: f32 = 0.3;

/// Most primitives in one leaf of the collapsed tree (obvhs' CWBVH maximum; `bvh8::collapse`
/// merges bottom nodes into larger leaves afterwards).
const MAX_PRIMS: u32 = 3;

/// One entry of the programme's table: what to do with a node given `i + 1` slots. Packed
/// in a byte (`kind` in bits 6–7, the slot counts − 1 of the left and right child in bits
/// 0–2 and 3–5), so the table costs 7 bytes per binary node.
#[derive(Clone, Copy, Default, PartialEq, Eq, Debug, bytemuck::Zeroable)]
pub(crate) struct Choice(u8);

const LEAF: u8 = 0;
const INTERNAL: u8 = 1;
const DISTRIBUTE: u8 = 2;

impl Choice {
    fn new(kind: u8, left: u8, right: u8) -> Choice {
        Choice(kind << 6 | (right & 7) << 3 | (left & 7))
    }
    fn kind(self) -> u8 {
        self.0 >> 6
    }
    fn left(self) -> usize {
        usize::from(self.0 & 7)
    }
    fn right(self) -> usize {
        usize::from(self.0 >> 3 & 7)
    }
}

/// The table entries of a binary leaf (one primitive) with box half area `half_area`.
pub(crate) fn leaf(half_area: f32) -> (Costs, Choices) {
    ([half_area * PRIM_COST; 7], [Choice::new(LEAF, 0, 0); 7])
}

/// The table entries of an inner binary node of `prims` primitives with box half area
/// `half_area`, from its children's costs (the same arithmetic in the same order as
/// obvhs' `calculate_cost_impl`, so the same f32 results and ties).
pub(crate) fn inner(half_area: f32, prims: u32, l: &Costs, r: &Costs) -> (Costs, Choices) {
    let mut cost = [0f32; 7];
    let mut choice = [Choice::default(); 7];
    let cost_leaf = if prims <= MAX_PRIMS {
        prims as f32 * half_area * PRIM_COST
    } else {
        f32::INFINITY
    };
    let (mut best, mut split) = (f32::INFINITY, (7u8, 7u8));
    for k in 0..7 {
        let c = l[k] + r[6 - k];
        if c < best {
            best = c;
            split = (k as u8, 6 - k as u8);
        }
    }
    let cost_internal = best + half_area;
    (cost[0], choice[0]) = if cost_leaf < cost_internal {
        (cost_leaf, Choice::new(LEAF, split.0, split.1))
    } else {
        (cost_internal, Choice::new(INTERNAL, split.0, split.1))
    };
    for i in 1..7 {
        let mut best = cost[i - 1];
        let mut split = None;
        for k in 0..i {
            let c = l[k] + r[i - k - 1];
            if c < best {
                best = c;
                split = Some((k as u8, (i - k - 1) as u8));
            }
        }
        (cost[i], choice[i]) = match split {
            Some((a, b)) => (best, Choice::new(DISTRIBUTE, a, b)),
            None => (cost[i - 1], choice[i - 1]),
        };
    }
    (cost, choice)
}

/// The 8-wide topology of binary tree `bvh` (one primitive per leaf, `choices[k]` the table
/// of node `k`), numbered as obvhs numbers CWBVH nodes (a node's inner children next to each
/// other, then their subtrees in slot order), and the leaf order of the primitives
/// (`bvh.primitive_indices` in the order the leaves take them): what `bvh8::build_tree`
/// takes.
pub(crate) fn collapse(bvh: &Bvh2, choices: &[Choices]) -> Topology {
    use rayon::prelude::*;
    let mut root = Collapse::new(bvh, choices);
    if bvh.nodes.is_empty() {
        return (root.topo, root.order);
    }
    // The root's inner children convert on tasks of their own, each numbered from 0, and
    // are then renumbered into one tree: the root's inner children at 1..=m, then the
    // first one's descendants, then the second's… (the numbering and leaf order of a
    // serial `convert(0, 0)`).
    let (out, inner) = root.slots(0);
    let parts: Vec<Collapse> = inner
        .par_iter()
        .map(|&c| {
            let mut part = Collapse::new(bvh, choices);
            part.convert(0, c);
            part
        })
        .collect();
    let m = inner.len();
    // Sized once: the parts are dropped as they are copied, so the peak is the tree and one
    // part, not twice the tree.
    let nodes = 1 + m + parts.iter().map(|p| p.topo.len() - 1).sum::<usize>();
    let mut topo = Vec::with_capacity(nodes);
    topo.resize(1 + m, [None; 8]);
    topo[0] = renumber(out, 0, |i| 1 + i);
    let mut order = root.order;
    order.reserve_exact(parts.iter().map(|p| p.order.len()).sum());
    let mut next = 1 + m;
    for (i, part) in parts.into_iter().enumerate() {
        let offset = order.len() as u32;
        let at = |local: usize| if local == 0 { 1 + i } else { next + local - 1 };
        for (local, kids) in part.topo.iter().enumerate() {
            let kids = renumber(*kids, offset, at);
            if local == 0 {
                topo[1 + i] = kids;
            } else {
                topo.push(kids);
            }
        }
        next += part.topo.len() - 1;
        order.extend(part.order);
    }
    (topo, order)
}

/// `kids` with its node children numbered by `at` and its leaf ranges moved by `offset`.
fn renumber(kids: Children, offset: u32, at: impl Fn(usize) -> usize) -> Children {
    kids.map(|c| {
        c.map(|c| match c {
            Child::Leaf(first, count) => Child::Leaf(first + offset, count),
            Child::Node(n) => Child::Node(at(n)),
        })
    })
}

struct Collapse<'a> {
    bvh: &'a Bvh2,
    choices: &'a [Choices],
    topo: Vec<Children>,
    order: Vec<u32>,
}

impl<'a> Collapse<'a> {
    fn new(bvh: &'a Bvh2, choices: &'a [Choices]) -> Collapse<'a> {
        Collapse {
            bvh,
            choices,
            topo: vec![[None; 8]],
            order: Vec::new(),
        }
    }

    /// Writes 8-wide node `at` for binary node `k` and recurses (obvhs'
    /// `convert_to_cwbvh_impl`).
    fn convert(&mut self, at: usize, k: usize) {
        let (out, inner) = self.slots(k);
        let first_inner = self.topo.len();
        self.topo[at] = renumber(out, 0, |i| first_inner + i);
        self.topo.resize(first_inner + inner.len(), [None; 8]);
        for (i, c) in inner.into_iter().enumerate() {
            self.convert(first_inner + i, c);
        }
    }

    /// The children of the 8-wide node made of binary node `k`, by slot: leaves (their
    /// primitives appended to the leaf order) and inner nodes, `Child::Node(i)` for the
    /// `i`th of the binary nodes returned.
    fn slots(&mut self, k: usize) -> (Children, Vec<usize>) {
        let mut kids = [u32::MAX; 8];
        let mut count = 0;
        self.children(k, 0, &mut kids, &mut count);
        let kids = self.ordered(k, kids, count);
        let mut out: Children = [None; 8];
        let mut inner = Vec::new();
        for (slot, &c) in kids.iter().enumerate() {
            if c == u32::MAX {
                continue;
            }
            if self.choices[c as usize][0].kind() == LEAF {
                let first = self.order.len() as u32;
                self.push_prims(c as usize);
                out[slot] = Some(Child::Leaf(first, self.order.len() as u32 - first));
            } else {
                out[slot] = Some(Child::Node(inner.len()));
                inner.push(c as usize);
            }
        }
        (out, inner)
    }

    /// The binary nodes that become node `k`'s children when it has `i + 1` slots (obvhs'
    /// `get_children`).
    fn children(&self, k: usize, i: usize, kids: &mut [u32; 8], count: &mut usize) {
        let node = &self.bvh.nodes[k];
        if node.is_leaf() {
            kids[*count] = k as u32;
            *count += 1;
            return;
        }
        let choice = self.choices[k][i];
        let first = node.first_index as usize;
        for (c, slots) in [(first, choice.left()), (first + 1, choice.right())] {
            if self.choices[c][slots].kind() == DISTRIBUTE {
                self.children(c, slots, kids, count);
            } else {
                kids[*count] = c as u32;
                *count += 1;
            }
        }
    }

    /// Node `k`'s `count` children placed in slots by the octant of their centres (obvhs'
    /// greedy `order_children`; empty slots hold `u32::MAX`).
    fn ordered(&self, k: usize, kids: [u32; 8], count: usize) -> [u32; 8] {
        let centre = |n: u32| self.bvh.nodes[n as usize].aabb().center();
        let p = self.bvh.nodes[k].aabb().center();
        // obvhs takes, pass after pass, the cheapest (child, slot) pair whose child and slot
        // are both free, the first in child-then-slot order on ties. Sorting every pair once
        // by (cost, child, slot) and taking each pair whose child and slot are still free
        // picks the same pairs: a pair passed over stays taken.
        let mut pairs = [u64::MAX; 64];
        for c in 0..count {
            let v = centre(kids[c]) - p;
            for s in 0..8 {
                let cost = octant(s).dot(v);
                // (Never-taken costs, ≥ f32::MAX or NaN, are left out, as obvhs' `<` leaves them.)
                if cost < f32::MAX {
                    pairs[c * 8 + s] = u64::from(ordered_bits(cost)) << 32 | (c * 8 + s) as u64;
                }
            }
        }
        let pairs = &mut pairs[..count * 8];
        pairs.sort_unstable();
        let mut slot_of = [usize::MAX; 8];
        let mut filled = [false; 8];
        for &key in pairs.iter().take_while(|&&key| key != u64::MAX) {
            let (c, s) = ((key as usize & 63) / 8, key as usize & 7);
            if slot_of[c] == usize::MAX && !filled[s] {
                filled[s] = true;
                slot_of[c] = s;
            }
        }
        let mut out = [u32::MAX; 8];
        for c in 0..count {
            out[slot_of[c]] = kids[c];
        }
        out
    }

    /// Appends the primitives of binary subtree `k` to the leaf order, left to right.
    fn push_prims(&mut self, k: usize) {
        let node = &self.bvh.nodes[k];
        if node.is_leaf() {
            self.order
                .push(self.bvh.primitive_indices[node.first_index as usize]);
            return;
        }
        let first = node.first_index as usize;
        self.push_prims(first);
        self.push_prims(first + 1);
    }
}

/// `x`'s bits, reordered so that unsigned integer order is float order; −0 and +0 are equal,
/// as they compare (finite or infinite `x` only).
fn ordered_bits(x: f32) -> u32 {
    let b = (x + 0.0).to_bits();
    if b >> 31 == 1 { !b } else { b | 1 << 31 }
}

/// The direction of octant `s` (bit 2: −x, bit 1: −y, bit 0: −z), as obvhs orders children.
fn octant(s: usize) -> Vec3A {
    let f = |bit: usize| if s & bit != 0 { -1.0 } else { 1.0 };
    Vec3A::new(f(0b100), f(0b010), f(0b001))
}

/// The programme's table for every node of `bvh`, serially (the build computes it in
/// parallel as it goes; this checks it).
#[cfg(test)]
pub(crate) fn choices_of(bvh: &Bvh2) -> Vec<Choices> {
    let mut out = vec![[Choice::default(); 7]; bvh.nodes.len()];
    if !bvh.nodes.is_empty() {
        costs_of(bvh, 0, &mut out);
    }
    out
}

/// Fills `out` for the subtree of node `k`; returns its costs and primitive count.
#[cfg(test)]
fn costs_of(bvh: &Bvh2, k: usize, out: &mut [Choices]) -> (Costs, u32) {
    let node = &bvh.nodes[k];
    let half_area = node.aabb().half_area();
    if node.is_leaf() {
        let (c, ch) = leaf(half_area);
        out[k] = ch;
        return (c, 1);
    }
    let first = node.first_index as usize;
    let (l, nl) = costs_of(bvh, first, out);
    let (r, nr) = costs_of(bvh, first + 1, out);
    let (c, ch) = inner(half_area, nl + nr, &l, &r);
    out[k] = ch;
    (c, nl + nr)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{hard_meshes, sah};
    use obvhs::triangle::Triangle;

    /// Binary trees of the kinds the build makes: a random soup, a fan, piles of duplicates
    /// (ties everywhere), each with spatial splits.
    fn trees() -> Vec<sah::Built> {
        let soup: Vec<[glam::Vec3; 3]> = (0..5000u32)
            .map(|i| {
                let h = |s: u32| (ibl_core::hash::hash_u32(i * 9 + s) >> 8) as f32 / 16_777_216.0;
                let c = glam::Vec3::new(h(0), h(1), h(2)) * 10.0;
                let e = |s: u32| glam::Vec3::new(h(s), h(s + 1), h(s + 2)) * 0.5;
                [c, c + e(3), c + e(6)]
            })
            .collect();
        [
            soup,
            hard_meshes::fan(3000, 0.3),
            hard_meshes::duplicates(2000),
        ]
        .iter()
        .map(|m| {
            let tris: Vec<Triangle> = m
                .iter()
                .map(|t| Triangle {
                    v0: t[0].into(),
                    v1: t[1].into(),
                    v2: t[2].into(),
                })
                .collect();
            let boxes: Vec<_> = tris.iter().map(Triangle::aabb).collect();
            let corners: Vec<_> = tris
                .iter()
                .map(|t| [t.v0, t.v1, t.v2].map(glam::Vec3::from))
                .collect();
            sah::build(
                (0u32..).zip(boxes.iter().copied()),
                Some(&corners),
                sah::SPLIT_BUDGET,
            )
        })
        .collect()
    }

    #[test]
    fn the_collapse_is_obvhs_own() {
        // The same topology (children by slot, leaf ranges) and leaf order as obvhs'
        // `bvh2_to_cwbvh` with ordered children, so the traversed tree is unchanged.
        for b in trees() {
            let cw = obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh(&b.bvh, MAX_PRIMS, true, false);
            let (want_topo, want_order) = crate::bvh8::topology_of(cw);
            // The build's own table (computed in parallel as it went) is the serial one.
            assert!(b.choices == choices_of(&b.bvh));
            let (topo, order) = collapse(&b.bvh, &b.choices);
            assert_eq!(order, want_order);
            assert_eq!(topo.len(), want_topo.len());
            assert!(topo == want_topo);
            assert!(topo.len() > 100, "{}", topo.len());
        }
    }
}
