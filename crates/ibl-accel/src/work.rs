//! What one query costs in the triangle BVH, counted rather than timed: node visits and
//! triangle lanes tested. Timings on this shared machine drift ±15 %; counts do not, so tests
//! can bound a query's work on degenerate meshes (fans, sheets) and benchmarks can say *why*
//! a ray set is slow.
//!
//! The counting walk is the scalar kernel's own walk (same node test, same child order, same
//! early exits), with a counter on each step: it visits exactly the nodes `intersect` and
//! `occluded` visit.

use crate::bvh8::NodeRay;
use crate::query_ray::QueryRay;
use crate::traversal::{LeafTest, TriLeaves, Walk, hit_lanes, node_test};
use crate::{Accel, Blas, bvh8::Node8, triangle::Tri4};

/// The work of one query in the triangle BVH ([`Accel::closest_work`],
/// [`Accel::occlusion_work`]), as if the scene had no spheres (a sphere hit would only
/// shorten or end the search). Flat sets (≤ 8 triangles, no tree) count every triangle and
/// no node.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueryWork {
    /// 8-wide nodes whose children were tested.
    pub nodes: u32,
    /// Triangle lanes of hit leaves tested.
    pub triangles: u32,
}

/// A leaf test that counts the lanes it is asked to test, then runs `inner`.
struct Counting<'a, L> {
    inner: L,
    triangles: &'a mut u32,
}

impl<L: LeafTest> LeafTest for Counting<'_, L> {
    #[inline(always)]
    fn test(&mut self, node: &Node8, leaves: u32, tmax: &mut f32) -> bool {
        *self.triangles += hit_lanes::<false>(node, leaves).count_ones();
        self.inner.test(node, leaves, tmax)
    }
}

/// Walks `b` from its root as the scalar kernel does, counting.
fn counted_walk<const CLOSEST: bool>(
    b: &Blas<Tri4>,
    r: &QueryRay,
    leaf: impl LeafTest,
) -> QueryWork {
    let mut work = QueryWork::default();
    if b.is_flat() {
        work.triangles = b.flat_tris.len() as u32;
        return work;
    }
    let mut leaf = Counting {
        inner: leaf,
        triangles: &mut work.triangles,
    };
    let nr = NodeRay::new(r);
    let mut w = Walk::new(r.tmax);
    let mut k = Some(0u32);
    let mut nodes = 0;
    while let Some(n) = k {
        let node = &b.nodes[n as usize];
        nodes += 1;
        let (mask, entry) = node_test::<false>(node, r, &nr, w.tmax);
        k = w.after_test::<false, CLOSEST>(node, mask, &entry, &mut leaf);
    }
    work.nodes = nodes;
    work
}

/// [`counted_walk`] with the triangle test of the ray's dominant axis.
fn work_of<const CLOSEST: bool>(b: &Blas<Tri4>, r: &QueryRay) -> QueryWork {
    match r.kz {
        0 => counted_walk::<CLOSEST>(b, r, TriLeaves::<false, 0, CLOSEST>::new(b, r)),
        1 => counted_walk::<CLOSEST>(b, r, TriLeaves::<false, 1, CLOSEST>::new(b, r)),
        _ => counted_walk::<CLOSEST>(b, r, TriLeaves::<false, 2, CLOSEST>::new(b, r)),
    }
}

impl Accel {
    /// The work [`Accel::intersect`] does on `ray` in the triangle BVH (for tests that bound
    /// traversal cost without timing it, and for benchmarks).
    pub fn closest_work(&self, ray: &ibl_core::Ray) -> QueryWork {
        self.work::<true>(ray)
    }

    /// The work [`Accel::occluded`] does on `ray` in the triangle BVH.
    pub fn occlusion_work(&self, ray: &ibl_core::Ray) -> QueryWork {
        self.work::<false>(ray)
    }

    fn work<const CLOSEST: bool>(&self, ray: &ibl_core::Ray) -> QueryWork {
        let r = QueryRay::new(ray);
        match &self.tris {
            Some(b) if r.is_traceable() => work_of::<CLOSEST>(b, &r),
            _ => QueryWork::default(),
        }
    }
}
