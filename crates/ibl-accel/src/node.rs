//! Ray/node tests for obvhs' compressed 8-wide BVH nodes (`CwBvhNode`).
//!
//! obvhs' own node test clamps the entry distance to an absolute 1e-4, which silently culls
//! geometry closer than 1e-4 scene units to the ray origin; ours clamp to the ray's `tmin`, so
//! scenes modelled in any unit are traced exactly. Each function returns the child hit mask
//! that `obvhs::traverse!` expects (inner children in the top byte, leaf primitives below).
//!
//! Slab tests in floating point are not watertight: where two sibling boxes share a face, a
//! ray crossing that face at a surface point can be rounded out of both. A child's slab
//! distance is `q·adj_d + adj_o` (quantised plane `q`, per-node constants), whose rounding
//! error is below a few ulps of `|adj_o| + 255·|adj_d|`; [`slab_pad`] widens every slab by
//! that bound (in the broadcast constants, so it costs nothing per child), which makes the
//! traversal conservative (Ize 2013 does the same with a relative tmax scale).

use crate::query_ray::QueryRay;
use glam::Vec3A;
use obvhs::cwbvh::node::CwBvhNode;

/// Portable node test, one child at a time.
#[inline(always)]
pub(crate) fn intersect_node_scalar(
    node: &CwBvhNode,
    r: &QueryRay,
    tmax: f32,
    oct_inv4: u32,
) -> u32 {
    let adj_d = node.compute_extent() * r.inv_d;
    let adj_o = (Vec3A::from(node.p) - r.o) * r.inv_d;
    let pad = slab_pad(adj_d, adj_o);
    let (o_near, o_far) = (adj_o - pad, adj_o + pad);
    let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
    let neg = r.inv_d.cmplt(Vec3A::ZERO);
    let mut mask = 0u32;
    for ch in 0..8 {
        let lo = Vec3A::new(
            node.child_min_x[ch] as f32,
            node.child_min_y[ch] as f32,
            node.child_min_z[ch] as f32,
        );
        let hi = Vec3A::new(
            node.child_max_x[ch] as f32,
            node.child_max_y[ch] as f32,
            node.child_max_z[ch] as f32,
        );
        let near = Vec3A::select(neg, hi, lo) * adj_d + o_near;
        let far = Vec3A::select(neg, lo, hi) * adj_d + o_far;
        let t0 = near.max_element().max(r.tmin);
        let t1 = far.min_element().min(tmax);
        if t0 <= t1 {
            let bits = ((child_bits8 >> (ch * 8)) & 0xff) as u32;
            let index = ((bit_index8 >> (ch * 8)) & 0xff) as u32;
            mask |= bits << index;
        }
    }
    mask
}

/// Per-axis bound on the rounding error of a child's slab distance `q·adj_d + adj_o`
/// (`adj_o` carries two roundings of `(p − o)/d`, the product and the sum one each; 8 ulps
/// of the largest magnitude involved covers them with margin).
#[inline(always)]
pub(crate) fn slab_pad(adj_d: Vec3A, adj_o: Vec3A) -> Vec3A {
    (adj_o.abs() + adj_d.abs() * 255.0) * (8.0 * f32::EPSILON)
}
