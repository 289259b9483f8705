//! Spatial splits (SBVH, Stich, Friedrich and Dietrich 2009): a node may be cut by a plane
//! through its box, each triangle reference that straddles the plane becoming two, clipped to
//! either side.
//!
//! Why: an object split can only group whole triangles, so where long triangles overlap —
//! the slivers of a polygon's fan, which all hold its first vertex, or long diagonal
//! triangles — every box of the tree overlaps every other near them and a ray there visits
//! most leaves. Cutting the references makes boxes that hold only a piece of each triangle.
//! `sah` tries a spatial split only where the best object split's children overlap by more
//! than [`ALPHA`] of the root's area (the paper's criterion: elsewhere the object split
//! cannot be beaten), and only while the reference budget lasts.
//!
//! A reference's box is *conservative*: it holds the part of its triangle it stands for in
//! exact arithmetic (the clipped crossings are widened by their rounding error), so the
//! union of a triangle's references covers it and every hit is found in some leaf. The same
//! triangle in two leaves is tested from the same vertices there, so both give the same
//! `t` and barycentrics: closest hits stay exact.

use crate::sah::{Bounds, Corners, EMPTY_BOX, Ref};
use glam::Vec3A;
use obvhs::aabb::Aabb;
use obvhs::triangle::Triangle;

/// Tried only where the object split's children overlap by more than this fraction of the
/// root's surface area (the paper's α; 10⁻⁵ gave it the best trees at a modest budget).
pub(crate) const ALPHA: f32 = 1e-5;

/// Slabs per axis of a spatial split's binning (Embree takes 16 as well).
const SLABS: usize = 16;

/// Tried only where the object split's children overlap over at least this fraction of the
/// node's extent on every axis (on which the node is not flat): 4 of the 16 slabs. A split
/// that moves a child's face by a fraction w of the node's extent changes its SAH cost by
/// about a fraction w, which thin overlaps cannot make worth the clipping. On smooth meshes
/// the children of an object split overlap only in such a thin slab (the triangles that
/// straddle its plane), yet its half area passes [`ALPHA`]: there, spatial binning was ~45 %
/// of the build for 0.5 % more references and no fewer node visits; long triangles across
/// small ones overlap their whole node and keep every split that paid (the same counted
/// work with 0, 1/16 and 4/16: `spatial_splits_cut_the_work_on_long_triangles_across_small_ones`).
pub(crate) const MIN_OVERLAP_WIDTH: f32 = 4.0 / SLABS as f32;

/// References crossing at most this many slab planes are clipped exactly when binned;
/// longer ones count with their box cut to each slab (an upper bound of the pieces' boxes,
/// so such splits look dearer than they are). Clipping a sliver that spans the node at
/// every plane of every node made a 200 000-triangle fan build 30× slower, for 1.5×
/// faster rays (docs/accel.md).
const EXACT_SPAN: usize = 2;

/// A chosen spatial split: the plane between slab `last` and `last + 1` on `axis`, and its
/// SAH cost (half area × references, summed over both sides).
#[derive(Clone, Copy)]
pub(crate) struct Plan {
    pub(crate) cost: f32,
    axis: usize,
    last: usize,
    slabs: Slabs,
}

/// The slabs of one axis of a node's box: `count` equal ones from `lo`, `width` wide.
#[derive(Clone, Copy)]
struct Slabs {
    lo: f32,
    ext: f32,
    scale: f32,
}

impl Slabs {
    fn new(lo: f32, ext: f32) -> Slabs {
        Slabs {
            lo,
            ext,
            scale: SLABS as f32 * (1.0 - f32::EPSILON) / ext,
        }
    }

    /// The slab holding coordinate `x` (clamped to the node).
    #[inline(always)]
    fn of(self, x: f32) -> usize {
        (((x - self.lo) * self.scale).max(0.0) as usize).min(SLABS - 1)
    }

    /// The plane between slab `k` and `k + 1`.
    #[inline(always)]
    fn plane(self, k: usize) -> f32 {
        self.lo + self.ext * ((k + 1) as f32 / SLABS as f32)
    }
}

/// One slab's tally: the union of the reference pieces in it, how many references start in
/// it and how many end in it.
#[derive(Clone, Copy)]
struct Slab {
    bounds: Aabb,
    enter: u32,
    exit: u32,
}

/// The cheapest spatial split of `refs` (a node with box `b`), if one exists whose two sides
/// hold at most `n + room` references.
pub(crate) fn plan(tris: &[Corners], refs: &[Ref], b: &Bounds, room: usize) -> Option<Plan> {
    let ext = b.bounds.diagonal();
    let mut best: Option<Plan> = None;
    for axis in (0..3).filter(|&a| ext[a] > 0.0) {
        let slabs = Slabs::new(b.bounds.min[axis], ext[axis]);
        let tally = bin(tris, refs, axis, slabs);
        if let Some((cost, last)) = sweep(&tally, refs.len() + room)
            && best.is_none_or(|p| cost < p.cost)
        {
            best = Some(Plan {
                cost,
                axis,
                last,
                slabs,
            });
        }
    }
    best
}

/// Bins every reference's pieces into the slabs of `axis` (a reference spanning a few is
/// clipped at each plane between them; a longer one counts with its box cut to each slab).
fn bin(tris: &[Corners], refs: &[Ref], axis: usize, slabs: Slabs) -> [Slab; SLABS] {
    let mut tally = [Slab {
        bounds: EMPTY_BOX,
        enter: 0,
        exit: 0,
    }; SLABS];
    // Long references grouped by their first and last slab: cutting the group's union to a
    // slab is the union of its members' cuts (min and max commute with the cut), so each
    // reference costs one union instead of one per slab it spans (a fan's slivers span
    // the node: that loop was most of a fan's build).
    let mut long = [[EMPTY_BOX; SLABS]; SLABS];
    for r in refs {
        let (b0, b1) = (slabs.of(r.lo[axis]), slabs.of(r.hi[axis]));
        tally[b0].enter += 1;
        tally[b1].exit += 1;
        if b1 - b0 > EXACT_SPAN {
            long[b0][b1] = long[b0][b1].union(&r.bounds());
            continue;
        }
        let mut rest = r.bounds();
        for (k, slab) in tally.iter_mut().enumerate().take(b1).skip(b0) {
            let (l, right) = clip(
                &triangle(&tris[r.prim as usize]),
                &rest,
                axis,
                slabs.plane(k),
            );
            slab.bounds = slab.bounds.union(&l);
            rest = right;
        }
        tally[b1].bounds = tally[b1].bounds.union(&rest);
    }
    for (b0, row) in long.iter().enumerate() {
        for (b1, group) in row.iter().enumerate().filter(|(_, g)| g.valid()) {
            // The group's box cut to each slab it spans (an upper bound of the pieces there).
            for (k, slab) in tally.iter_mut().enumerate().take(b1 + 1).skip(b0) {
                let mut piece = *group;
                if k > b0 {
                    piece.min[axis] = piece.min[axis].max(slabs.plane(k - 1));
                }
                if k < b1 {
                    piece.max[axis] = piece.max[axis].min(slabs.plane(k));
                }
                slab.bounds = slab.bounds.union(&piece);
            }
        }
    }
    tally
}

/// The cheapest plane of one axis' tally whose sides hold at most `most` references:
/// (cost, last slab of the left side).
fn sweep(tally: &[Slab; SLABS], most: usize) -> Option<(f32, usize)> {
    // right[k]: (half area × count, count) of slabs k.. .
    let mut right = [(0f32, 0usize); SLABS];
    let (mut bounds, mut count) = (EMPTY_BOX, 0);
    for k in (1..SLABS).rev() {
        bounds = bounds.union(&tally[k].bounds);
        count += tally[k].exit as usize;
        right[k] = (bounds.half_area() * count as f32, count);
    }
    let mut best: Option<(f32, usize)> = None;
    let (mut bounds, mut count) = (EMPTY_BOX, 0);
    for k in 0..SLABS - 1 {
        bounds = bounds.union(&tally[k].bounds);
        count += tally[k].enter as usize;
        let (r_cost, r_count) = right[k + 1];
        if count == 0 || r_count == 0 || count + r_count > most {
            continue;
        }
        let cost = bounds.half_area() * count as f32 + r_cost;
        if cost.is_finite() && best.is_none_or(|b| cost < b.0) {
            best = Some((cost, k));
        }
    }
    best
}

/// Applies `plan` to the node's `n` references at the front of `refs` (the rest is free
/// room, enough for every straddling reference's second piece): left references first, then
/// the right ones. Straddling references are clipped to each side; one whose triangle turns
/// out to lie on one side only (its box straddled, the triangle did not) goes there, with
/// its box clipped. Returns both sides' sizes and bounds.
pub(crate) fn apply(
    tris: &[Corners],
    refs: &mut [Ref],
    n: usize,
    plan: &Plan,
) -> (usize, usize, Bounds, Bounds) {
    let (axis, slabs) = (plan.axis, plan.slabs);
    let plane = slabs.plane(plan.last);
    let (mut lb, mut rb) = (Bounds::EMPTY, Bounds::EMPTY);
    // [0, lo): left only; [lo, mid): left pieces of split ones; [mid, hi): not yet seen;
    // [hi, n): right only; [n, tail): right pieces of split ones.
    let (mut lo, mut mid, mut hi, mut tail) = (0, 0, n, n);
    while mid < hi {
        let r = refs[mid];
        let (b0, b1) = (slabs.of(r.lo[axis]), slabs.of(r.hi[axis]));
        let side = if b1 <= plan.last {
            Side::Left
        } else if b0 > plan.last {
            Side::Right
        } else {
            let (l, right) = clip(&triangle(&tris[r.prim as usize]), &r.bounds(), axis, plane);
            match (l.valid(), right.valid()) {
                (true, true) => {
                    refs[mid] = r.with_bounds(&l);
                    refs[tail] = r.with_bounds(&right);
                    rb.grow(&refs[tail]);
                    tail += 1;
                    Side::Both
                }
                (false, true) => {
                    refs[mid] = r.with_bounds(&right);
                    Side::Right
                }
                (true, false) => {
                    refs[mid] = r.with_bounds(&l);
                    Side::Left
                }
                // Only by rounding: keep the reference whole, on the left.
                (false, false) => Side::Left,
            }
        };
        match side {
            Side::Left => {
                lb.grow(&refs[mid]);
                refs.swap(lo, mid);
                lo += 1;
                mid += 1;
            }
            Side::Both => {
                lb.grow(&refs[mid]);
                mid += 1;
            }
            Side::Right => {
                rb.grow(&refs[mid]);
                hi -= 1;
                refs.swap(mid, hi);
            }
        }
    }
    (mid, tail - mid, lb, rb)
}

/// Where a reference goes in [`apply`].
enum Side {
    Left,
    Right,
    Both,
}

/// A triangle given by its corners, as obvhs' type.
#[inline(always)]
pub(crate) fn triangle(c: &Corners) -> Triangle {
    let [v0, v1, v2] = c.map(Vec3A::from);
    Triangle { v0, v1, v2 }
}

/// The boxes of the parts of triangle `t` below and above the plane `x[axis] = pos`, each
/// cut to `within` (the reference's box); an empty part gets [`EMPTY_BOX`]. Conservative:
/// each box holds its part in exact arithmetic.
pub(crate) fn clip(t: &Triangle, within: &Aabb, axis: usize, pos: f32) -> (Aabb, Aabb) {
    let v = [t.v0, t.v1, t.v2];
    let (mut l, mut r) = (EMPTY_BOX, EMPTY_BOX);
    for i in 0..3 {
        let (a, b) = (v[i], v[(i + 1) % 3]);
        if a[axis] <= pos {
            l.extend(a);
        }
        if a[axis] >= pos {
            r.extend(a);
        }
        if (a[axis] < pos) != (b[axis] < pos) && a[axis] != pos && b[axis] != pos {
            let (lo, hi) = crossing(a, b, axis, pos);
            for p in [lo, hi] {
                l.extend(p);
                r.extend(p);
            }
        }
    }
    let cut = |mut part: Aabb, below: bool| {
        part.min = part.min.max(within.min);
        part.max = part.max.min(within.max);
        if below {
            part.max[axis] = part.max[axis].min(pos);
        } else {
            part.min[axis] = part.min[axis].max(pos);
        }
        if part.valid() { part } else { EMPTY_BOX }
    };
    (cut(l, true), cut(r, false))
}

/// Where edge `a`–`b` crosses the plane `x[axis] = pos` (strictly between them), as a box
/// `(lo, hi)` sure to hold the exact point: the interpolated coordinates widened by their
/// rounding error (a few ε of `|a| + |b|`) but kept within the edge's own range, and the
/// plane's coordinate exact.
fn crossing(a: Vec3A, b: Vec3A, axis: usize, pos: f32) -> (Vec3A, Vec3A) {
    let s = (pos - a[axis]) / (b[axis] - a[axis]);
    let p = a + (b - a) * s;
    let err = (a.abs() + b.abs()) * (4.0 * f32::EPSILON);
    let mut lo = (p - err).max(a.min(b));
    let mut hi = (p + err).min(a.max(b));
    lo[axis] = pos;
    hi[axis] = pos;
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Whether box `b` holds point `p` (f64, exact for f32 inputs).
    fn holds(b: &Aabb, p: [f64; 3]) -> bool {
        (0..3).all(|a| b.min[a] as f64 <= p[a] && p[a] <= b.max[a] as f64)
    }

    #[test]
    fn clipped_boxes_hold_every_point_of_their_side() {
        // Random triangles at scales 1e-3..1e3, offset from the origin, cut at random planes:
        // points of the triangle (computed in f64) on each side must lie in that side's box.
        let mut r = rand_pcg::Pcg64::seed_from_u64(5);
        let mut pieces = 0;
        for k in 0..4000 {
            let s = [1e-3f32, 1.0, 1e3][k % 3];
            let off = Vec3A::new(r.random(), r.random(), r.random()) * 100.0 * s;
            let mut v = || off + Vec3A::new(r.random(), r.random(), r.random()) * s;
            let t = Triangle {
                v0: v(),
                v1: v(),
                v2: v(),
            };
            let whole = Aabb::new(t.v0.min(t.v1).min(t.v2), t.v0.max(t.v1).max(t.v2));
            let axis = k % 3;
            let pos = whole.min[axis] + (whole.max[axis] - whole.min[axis]) * r.random::<f32>();
            let (l, h) = clip(&t, &whole, axis, pos);
            pieces += usize::from(l.valid()) + usize::from(h.valid());
            let f = |p: Vec3A| [p.x as f64, p.y as f64, p.z as f64];
            let (a, b, c) = (f(t.v0), f(t.v1), f(t.v2));
            for i in 0..200 {
                // Barycentric samples, and the exact edge crossings of the plane.
                let (u, w) = if i < 3 {
                    [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)][i]
                } else {
                    let (u, w): (f64, f64) = (r.random(), r.random());
                    if u + w > 1.0 {
                        (1.0 - u, 1.0 - w)
                    } else {
                        (u, w)
                    }
                };
                let p: [f64; 3] =
                    std::array::from_fn(|j| a[j] + (b[j] - a[j]) * u + (c[j] - a[j]) * w);
                if p[axis] <= pos as f64 {
                    assert!(holds(&l, p), "{t:?} at {pos} on {axis}: {p:?} not in {l:?}");
                }
                if p[axis] >= pos as f64 {
                    assert!(holds(&h, p), "{t:?} at {pos} on {axis}: {p:?} not in {h:?}");
                }
            }
            for (p, q) in [(a, b), (b, c), (c, a)] {
                let (pa, qa, x) = (p[axis], q[axis], pos as f64);
                if (pa - x) * (qa - x) < 0.0 {
                    let s = (x - pa) / (qa - pa);
                    let m: [f64; 3] = std::array::from_fn(|j| p[j] + (q[j] - p[j]) * s);
                    let m = {
                        let mut m = m;
                        m[axis] = x;
                        m
                    };
                    assert!(holds(&l, m) && holds(&h, m), "{t:?}: crossing {m:?}");
                }
            }
        }
        assert!(pieces > 6000, "{pieces}");
    }

    #[test]
    fn a_triangle_clear_of_the_plane_within_its_box_has_one_piece() {
        // The right triangle (0,0)-(1,0)-(0,1) in z = 0: its box straddles x = 0.75 in the
        // strip y ∈ [0.5, 1], but the triangle does not reach x = 0.75 there.
        let t = Triangle {
            v0: Vec3A::ZERO,
            v1: Vec3A::X,
            v2: Vec3A::Y,
        };
        let strip = Aabb::new(Vec3A::new(0.0, 0.5, 0.0), Vec3A::new(1.0, 1.0, 0.0));
        let (l, r) = clip(&t, &strip, 0, 0.75);
        assert!(!r.valid(), "{r:?}");
        assert_eq!((l.min, l.max), (strip.min, Vec3A::new(0.75, 1.0, 0.0)));
    }
}
