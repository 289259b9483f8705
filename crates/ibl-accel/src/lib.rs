//! Ray queries for the ibl renderer: closest hit and occlusion (any hit) against triangle
//! meshes and analytic spheres.
//!
//! [`Accel::build`] takes world-space triangles and spheres and builds two 8-wide BVHs, one
//! over the triangles, one over the spheres (scenes have few spheres; a separate tree keeps
//! the triangle leaves uniform). `sah.rs` builds each binary tree top down by binned SAH
//! (near-linear on fans, sheets, piles and slivers; with spatial splits of triangle
//! references, within a budget, where children would overlap), `wide.rs` collapses it to 8
//! children (the SAH-optimal collapse of obvhs' CWBVH builder); `bvh8.rs` stores that with
//! exact float boxes, which is what the queries traverse:
//!
//! * **Node test**: all 8 children in one AVX2 pass (one FMA per slab), clamped to the ray's
//!   `tmin` (not to an absolute epsilon, so scenes in small units are traced exactly) and
//!   *conservative* in floating point, so rays through the shared face of two sibling boxes
//!   (a shared mesh edge) cannot slip between them. The kernel is chosen at run time
//!   ([`Kernel::best`], `is_x86_feature_detected!`); the scalar fallback gives the same
//!   answers.
//! * **Triangles**: the watertight test of Woop, Benthin and Wald (JCGT 2013), monomorphised
//!   on the ray's dominant axis, on 4 triangles at once: a node's leaves share 4-lane
//!   `Tri4` blocks, and its hit leaves are tested a block at a time. No cracks along shared
//!   edges or at shared vertices.
//! * **Traversal**: nearest hit child first, the rest stacked with their entry distances;
//!   closest-hit queries drop stacked nodes beyond the best hit (Embree's distance stack),
//!   occlusion queries stop at the first hit. [`Accel::occluded2`] runs two occlusion
//!   queries in lockstep so that their dependency chains overlap (how the integrator traces
//!   AO and RO rays).
//! * **Spheres** are exact (Ray Tracing Gems ch. 7 quadratic), because the AO tests compare
//!   against closed forms such as 1 − r³/D³; rays from inside a sphere hit its far side.
//! * Degenerate triangles (zero area, non-finite vertices) and spheres with a radius that is
//!   not finite and positive are left out of the BVH: never hit, never a NaN.
//! * Node and triangle arrays live in 2 MiB huge pages (`madvise`);
//!   [`Accel::occluded_batch`] and [`Accel::intersect_batch`] interleave 8 traversals to hide
//!   memory latency (faster on large scenes' random incoherent rays, slower on coherent ones).
//!
//! Ranges are inclusive: a hit at `t` counts when `tmin ≤ t ≤ tmax`. Directions need not be
//! normalised for correctness, but `Hit::t` is in units of the direction's length.
//!
//! See `docs/accel.md` for the design and the measured speed against Embree.
//!
//! ```
//! use ibl_accel::{Accel, PrimRef, Sphere};
//! use ibl_core::{Ray, Vec3};
//! let tri = [[Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0)]];
//! let ball = [Sphere { center: Vec3::new(0.0, 0.0, -5.0), radius: 1.0 }];
//! let accel = Accel::build(&tri, &ball);
//! // Down −Z from z = 3: the triangle at the origin, 3 away, at barycentrics (¼, ½) of v1, v2.
//! let hit = accel.intersect(&Ray::new(Vec3::new(0.0, 0.0, 3.0), -Vec3::Z, f32::INFINITY)).unwrap();
//! assert_eq!(hit.prim, PrimRef::Triangle(0));
//! assert!((hit.t - 3.0).abs() < 1e-6 && (hit.b1 - 0.25).abs() < 1e-6 && (hit.b2 - 0.5).abs() < 1e-6);
//! // From behind the triangle the sphere's near side is at z = −4, 3 away: inside a range of
//! // 3.5 it occludes, inside 2.5 it does not.
//! let behind = |tmax| Ray::new(Vec3::new(0.0, 0.0, -1.0), -Vec3::Z, tmax);
//! assert_eq!(accel.intersect(&behind(f32::INFINITY)).unwrap().prim, PrimRef::Sphere(0));
//! assert!(accel.occluded(&behind(3.5)) && !accel.occluded(&behind(2.5)));
//! ```

mod batch;
mod bvh8;
pub mod hard_meshes;
mod hit_point;
mod huge_pages;
mod query_ray;
mod sah;
mod spatial_split;
mod sphere;
mod traversal;
mod triangle;
mod wide;
mod work;

pub use hit_point::{
    TRIANGLE_MARGIN_ROUNDOFFS, sphere_hit_point, triangle_hit_point, triangle_hit_point_with_area,
};
pub use sphere::Sphere;
pub use work::QueryWork;

use bvh8::Node8;
use glam::{Vec3, Vec3A};
use huge_pages::HugeSlice;
use obvhs::aabb::Aabb;
use query_ray::QueryRay;
use rayon::prelude::*;
use triangle::Tri4;

/// Which input primitive a hit refers to: an index into the slices given to [`Accel::build`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PrimRef {
    /// Index into the `triangles` slice.
    Triangle(u32),
    /// Index into the `spheres` slice.
    Sphere(u32),
}

/// The closest hit of a ray.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// Distance along the ray (the ray's direction is unit, so also the Euclidean distance).
    pub t: f32,
    /// The primitive hit.
    pub prim: PrimRef,
    /// Barycentric weight of the triangle's v1 (0 for spheres).
    pub b1: f32,
    /// Barycentric weight of the triangle's v2 (0 for spheres); v0's weight is 1 − b1 − b2.
    pub b2: f32,
}

/// The instruction-set variant of the node and primitive tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// Portable code, one BVH child at a time.
    Scalar,
    /// x86-64 AVX2 + FMA: all 8 children of a node in one pass.
    Avx2,
}

impl Kernel {
    /// The fastest kernel this CPU supports (runtime detection, not compile-time flags, so one
    /// binary runs everywhere).
    pub fn best() -> Kernel {
        if Kernel::Avx2.is_supported() {
            Kernel::Avx2
        } else {
            Kernel::Scalar
        }
    }

    /// Whether this CPU can run the kernel.
    pub fn is_supported(self) -> bool {
        match self {
            Kernel::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Kernel::Avx2 => false,
        }
    }
}

/// Up to this many primitives, a BVH is not built: its primitives are tested in a flat loop
/// (the root's node test and the traversal set-up cost more than a few primitive tests;
/// shipped scenes of a few spheres on a plane trace 2–3× faster so).
const FLAT: usize = 8;

/// One BVH over one kind of primitive, stored in leaf order, plus the map back to input
/// indices.
pub(crate) struct Blas<P: Copy> {
    /// The 8-wide nodes, root first, in huge pages (empty when flat).
    pub(crate) nodes: HugeSlice<Node8>,
    /// Primitive data in leaf order: `Tri4` blocks (shared by a node's leaves) or spheres;
    /// for a flat set of spheres, the spheres in input order.
    pub(crate) prims: HugeSlice<P>,
    /// Input index of each primitive slot (for triangles, block · 4 + lane).
    pub(crate) ids: Vec<u32>,
    /// A flat triangle set's triangles, one after the other (empty otherwise): a few
    /// triangles are tested fastest one at a time with early exits, straight from their
    /// vertices (the default scene's ground plane: a few % of the whole render against
    /// `Tri4` lanes, interleaved runs).
    pub(crate) flat_tris: Vec<[Vec3A; 3]>,
    /// What building it did (zero when flat).
    pub(crate) stats: BuildStats,
}

impl<P: Copy> Blas<P> {
    /// Whether this BVH is small enough to test its primitives in a flat loop ([`FLAT`]):
    /// then it has no nodes.
    #[inline(always)]
    pub(crate) fn is_flat(&self) -> bool {
        self.nodes.is_empty()
    }
}

/// A BVH over plain primitives (no flat triangles).
fn blas_from_parts<P: Copy>(
    nodes: HugeSlice<Node8>,
    prims: Vec<P>,
    ids: Vec<u32>,
    stats: BuildStats,
) -> Blas<P> {
    Blas {
        nodes,
        prims: HugeSlice::from_iter(prims.len(), prims),
        ids,
        flat_tris: Vec::new(),
        stats,
    }
}

/// The triangle BVH over the valid triangles of `triangles` (the others are left out;
/// primitives keep their input index), with those triangles' bounds; `None` without any.
/// Flat for a few triangles, else the collapsed tree whose leaves share [`Tri4`] blocks
/// ([`pack_leaves`]).
fn triangle_blas(triangles: &[[Vec3; 3]], split_budget: f32) -> Option<(Blas<Tri4>, Bounds)> {
    let verts = |i: usize| triangles[i].map(Vec3A::from);
    let valid_ids = || {
        (0u32..)
            .zip(triangles)
            .filter(|(_, t)| triangle::is_valid_triangle(t))
            .map(|(i, _)| i)
    };
    let mut bounds = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    let mut grow = |b: &Aabb| bounds = (bounds.0.min(b.min.into()), bounds.1.max(b.max.into()));
    // Flat when at most FLAT are valid (looking no further than the first FLAT + 1).
    if valid_ids().nth(FLAT).is_none() {
        let ids: Vec<u32> = valid_ids().collect();
        let flat_tris: Vec<_> = ids.iter().map(|&i| verts(i as usize)).collect();
        flat_tris.iter().for_each(|t| grow(&Aabb::from_points(t)));
        let blas = Blas {
            nodes: HugeSlice::from_iter(0, std::iter::empty()),
            prims: HugeSlice::from_iter(0, std::iter::empty()),
            flat_tris,
            ids,
            stats: BuildStats::default(),
        };
        return (!blas.ids.is_empty()).then_some((blas, bounds));
    }
    // Each valid triangle is found, and its box made, once: for the tree and the bounds.
    let prims = valid_ids().map(|i| {
        let b = spatial_split::triangle(&triangles[i as usize]).aabb();
        grow(&b);
        (i, b)
    });
    let (topo, refs, stats) = wide_tree(prims, Some(triangles), split_budget);
    let mut blocks = Vec::new();
    let (nodes, _, shape) = bvh8::build_tree(
        topo,
        |j| ref_box(&refs[j]),
        MAX_LEAF,
        |leaves, order| pack_leaves(leaves, order, &mut blocks),
    );
    // Blocks hold references; their lanes test the referenced triangles. (In parallel: a
    // million triangles' blocks took 0.1 s on one thread.)
    let tri_of = |r: u32| refs[r as usize].prim;
    let prims = HugeSlice::from_fn_par(blocks.len(), |b| {
        let (m, n) = blocks[b];
        let v = m.map(|r| verts(tri_of(r) as usize));
        Tri4::new(&v[..n as usize])
    });
    let ids = blocks
        .par_iter()
        .flat_map_iter(|(m, _)| m.map(tri_of))
        .collect();
    let blas = Blas {
        nodes,
        prims,
        ids,
        flat_tris: Vec::new(),
        stats: BuildStats::new(stats, shape),
    };
    Some((blas, bounds))
}

/// Smallest and largest corner of a box.
type Bounds = (Vec3, Vec3);

/// A block's triangles (input indices; unused lanes repeat lane 0) and how many lanes it uses.
type BlockMembers = ([u32; 4], u32);

/// Most triangles in one leaf (see `bvh8::collapse`). Measured on the renderer's AO and
/// shadow rays over 1M triangles (docs/accel.md).
const MAX_LEAF: u32 = 8;

/// Packs the leaves of one node (BVH-order ranges of triangles) into consecutive 4-lane
/// blocks appended to `blocks`, by first-fit decreasing: a leaf of 4 or more triangles
/// starts a fresh block and runs on into the next ones, a smaller one (≤ 3, obvhs' leaves)
/// goes into the first block with room, never straddling two. Shared blocks save memory (a
/// third of it against one block per small leaf, so more of the tree stays in cache) and let
/// one SIMD pass test several hit leaves. Returns each leaf's index in `leaves` with its
/// reference (lane bits relative to the node's first block, see `bvh8::NODE_BLOCKS`), and
/// that first block.
fn pack_leaves(
    leaves: &[(u32, u32)],
    order: &[u32],
    blocks: &mut Vec<BlockMembers>,
) -> (Vec<(usize, u32)>, u32) {
    let first_block = blocks.len();
    assert!(first_block < u32::MAX as usize, "too many BVH leaves");
    let mut by_size: [usize; 8] = std::array::from_fn(|i| i);
    let by_size = &mut by_size[..leaves.len()];
    by_size.sort_by_key(|&i| std::cmp::Reverse(leaves[i].1));
    // The node's blocks: leaf-order primitives per lane (u32::MAX: free) and lanes used.
    let mut bins: Vec<([u32; 4], u32)> = Vec::new();
    let mut refs = Vec::with_capacity(leaves.len());
    for &mut i in by_size {
        let (first, count) = leaves[i];
        let fit = (count < 4)
            .then(|| bins.iter().position(|(_, used)| used + count <= 4))
            .flatten();
        let bin = fit.unwrap_or_else(|| {
            let bin = bins.len();
            bins.resize(bin + count.div_ceil(4) as usize, ([u32::MAX; 4], 0));
            bin
        });
        let start = 4 * bin as u32 + bins[bin].1;
        for k in 0..count {
            let (b, l) = (((start + k) / 4) as usize, ((start + k) % 4) as usize);
            bins[b].0[l] = order[(first + k) as usize];
            bins[b].1 += 1;
        }
        refs.push((i, (((1u64 << count) - 1) << start) as u32));
    }
    assert!(
        bins.len() as u32 <= bvh8::NODE_BLOCKS,
        "a node's leaves overflow its blocks"
    );
    for (lanes, used) in bins {
        let pad = lanes[0];
        blocks.push((lanes.map(|l| if l == u32::MAX { pad } else { l }), used));
    }
    (refs, first_block as u32)
}

/// The sphere BVH: flat for a few spheres, else the collapsed tree over their boxes.
fn sphere_blas(spheres: &[SphereData], boxes: &[Aabb], input_ids: &[u32]) -> Blas<SphereData> {
    if spheres.len() <= FLAT {
        let empty = HugeSlice::from_iter(0, std::iter::empty());
        let (spheres, ids) = (spheres.to_vec(), input_ids.to_vec());
        return blas_from_parts(empty, spheres, ids, BuildStats::default());
    }
    let (topo, refs, stats) = wide_tree((0u32..).zip(boxes.iter().copied()), None, 0.0);
    let (nodes, order, shape) = bvh8::build_tree(
        topo,
        |j| ref_box(&refs[j]),
        4,
        |leaves, _| {
            let refs = leaves
                .iter()
                .map(|&(first, count)| bvh8::range_ref(first, count));
            (refs.enumerate().collect(), 0)
        },
    );
    // One reference per sphere (no spatial splits): `order` maps to them.
    let sphere_of = |r: u32| refs[r as usize].prim as usize;
    let prims = order.iter().map(|&r| spheres[sphere_of(r)]).collect();
    let ids = order.iter().map(|&r| input_ids[sphere_of(r)]).collect();
    blas_from_parts(nodes, prims, ids, BuildStats::new(stats, shape))
}

/// A sphere in BVH order.
#[derive(Clone, Copy)]
pub(crate) struct SphereData {
    pub(crate) center: Vec3A,
    pub(crate) radius: f32,
}

/// The ray-query engine over one scene; immutable after [`Accel::build`], shared by all
/// render threads (`Send + Sync`).
pub struct Accel {
    pub(crate) tris: Option<Blas<Tri4>>,
    pub(crate) spheres: Option<Blas<SphereData>>,
    triangle_count: usize,
    sphere_count: usize,
    bounds: (Vec3, Vec3),
    kernel: Kernel,
}

/// A reference's box, as `bvh8::build_tree` takes boxes.
fn ref_box(r: &sah::Ref) -> (Vec3A, Vec3A) {
    (r.lo.into(), r.hi.into())
}

/// The 8-wide topology over `boxes` (finite) and its leaf order, as `bvh8::build_tree` takes
/// them: our binned-SAH binary tree ([`sah`]: near-linear on any input, where obvhs' PLOC is
/// quadratic on fans and piles; with spatial splits when `tris` are given), collapsed by the
/// SAH-optimal conversion obvhs uses ([`wide`]). Its "primitives" are the returned
/// references (index into them; each names its input primitive and holds its box, the part
/// of a clipped triangle it stands for). No reinsertion pass: on this tree it changed
/// nothing the traversal feels (80 489 vs 80 490 nodes on the bench mesh, the same
/// instruction count on its rays), and its search is itself superlinear on overlapping
/// boxes (2 s for 200 000 random coplanar triangles).
fn wide_tree(
    prims: impl Iterator<Item = (u32, Aabb)>,
    tris: Option<&[[Vec3; 3]]>,
    split_budget: f32,
) -> (bvh8::Topology, Vec<sah::Ref>, sah::Stats) {
    let b = sah::build(prims, tris, split_budget);
    (wide::collapse(&b.bvh, &b.choices), b.refs, b.stats)
}

/// What building the BVHs did and made ([`Accel::build_stats`]): the work of the binary
/// build, and the shape of the 8-wide trees traversed. Sums (visits, splits, nodes) or
/// maxima (depths) over the triangle and sphere BVHs; all zero for flat sets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BuildStats {
    /// Primitives passed over by the binary build's split passes (the sum of every inner
    /// node's primitive count): at most n times its depth.
    pub visits: u64,
    /// Levels of the binary tree.
    pub binary_depth: u32,
    /// Binary nodes split by count instead of by SAH (coinciding centroids, or too deep).
    pub count_splits: u64,
    /// Binary nodes split by a plane, the triangles crossing it clipped into two
    /// references (spatial splits, SBVH).
    pub spatial_splits: u64,
    /// Primitive references in the leaves: the (valid) primitive count plus one per
    /// clipped reference; at most `1 + SPLIT_BUDGET` (2) times the triangle count, plus the
    /// sphere count.
    pub references: u64,
    /// 8-wide nodes.
    pub nodes: usize,
    /// Levels of the 8-wide tree (the root alone: 1).
    pub depth: usize,
    /// Whether the 8-wide tree was too deep for the traversal and rebuilt balanced.
    pub balanced_fallback: bool,
}

impl BuildStats {
    fn new(s: sah::Stats, shape: bvh8::Shape) -> BuildStats {
        BuildStats {
            visits: s.visits,
            binary_depth: s.depth,
            count_splits: s.count_splits,
            spatial_splits: s.spatial_splits,
            references: s.references,
            nodes: shape.nodes,
            depth: shape.depth,
            balanced_fallback: shape.balanced_fallback,
        }
    }

    fn join(self, o: BuildStats) -> BuildStats {
        BuildStats {
            visits: self.visits + o.visits,
            binary_depth: self.binary_depth.max(o.binary_depth),
            count_splits: self.count_splits + o.count_splits,
            spatial_splits: self.spatial_splits + o.spatial_splits,
            references: self.references + o.references,
            nodes: self.nodes + o.nodes,
            depth: self.depth.max(o.depth),
            balanced_fallback: self.balanced_fallback || o.balanced_fallback,
        }
    }
}

/// How [`Accel::build_with`] builds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildOptions {
    /// Spatial splits may add at most this many triangle references per triangle
    /// (clamped to 0..=4; 0 turns spatial splits off). Default 0.5: at most 1.5 references
    /// per triangle.
    pub split_budget: f32,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            split_budget: sah::SPLIT_BUDGET,
        }
    }
}

impl Accel {
    /// Builds the acceleration structure with the default [`BuildOptions`]. Empty scenes are
    /// allowed (every ray misses); degenerate triangles and spheres with a non-positive or
    /// non-finite radius are never hit. The build runs on the current rayon pool.
    pub fn build(triangles: &[[Vec3; 3]], spheres: &[Sphere]) -> Accel {
        Accel::build_with(triangles, spheres, &BuildOptions::default())
    }

    /// [`Accel::build`] with explicit options (for benchmarks and tests: every option gives
    /// the same query answers).
    pub fn build_with(triangles: &[[Vec3; 3]], spheres: &[Sphere], opts: &BuildOptions) -> Accel {
        let split_budget = opts.split_budget.clamp(0.0, 4.0);
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);

        let tris = triangle_blas(triangles, split_budget).map(|(blas, (tlo, thi))| {
            (lo, hi) = (tlo, thi);
            blas
        });

        let mut sph_in = Vec::new();
        let mut sph_boxes = Vec::new();
        let mut sph_ids = Vec::new();
        for (i, s) in spheres.iter().enumerate() {
            if s.is_valid() {
                let r = Vec3::splat(s.radius);
                lo = lo.min(s.center - r);
                hi = hi.max(s.center + r);
                sph_boxes.push(Aabb::new((s.center - r).into(), (s.center + r).into()));
                sph_in.push(SphereData {
                    center: s.center.into(),
                    radius: s.radius,
                });
                sph_ids.push(i as u32);
            }
        }
        let spheres_blas = (!sph_in.is_empty()).then(|| sphere_blas(&sph_in, &sph_boxes, &sph_ids));

        let bounds = if lo.cmple(hi).all() {
            (lo, hi)
        } else {
            (Vec3::ZERO, Vec3::ZERO)
        };
        Accel {
            tris,
            spheres: spheres_blas,
            triangle_count: triangles.len(),
            sphere_count: spheres.len(),
            bounds,
            kernel: Kernel::best(),
        }
    }

    /// The closest hit with `t` in `[ray.tmin, ray.tmax]`, if any.
    #[inline]
    pub fn intersect(&self, ray: &ibl_core::Ray) -> Option<Hit> {
        let r = QueryRay::new(ray);
        if !r.is_traceable() {
            return None;
        }
        match self.kernel {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Kernel::Avx2` is only ever set after detecting AVX2 and FMA.
            Kernel::Avx2 => unsafe { self.closest_avx2(&r) },
            _ => self.closest_impl::<false>(&r),
        }
    }

    /// `[self.occluded(a), self.occluded(b)]`, with the two traversals interleaved so that
    /// their memory and dependency latencies overlap.
    #[inline]
    pub fn occluded2(&self, a: &ibl_core::Ray, b: &ibl_core::Ray) -> [bool; 2] {
        let (ra, rb) = (QueryRay::new(a), QueryRay::new(b));
        if !ra.is_traceable() || !rb.is_traceable() {
            return [self.occluded(a), self.occluded(b)];
        }
        match self.kernel {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Kernel::Avx2` is only ever set after detecting AVX2 and FMA.
            Kernel::Avx2 => unsafe { self.occluded2_avx2(&ra, &rb) },
            _ => self.occluded2_impl::<false>(&ra, &rb),
        }
    }

    /// Whether anything is hit with `t` in `[ray.tmin, ray.tmax]`; stops at the first hit found.
    // Always inlined: a thin dispatch run once per shadow ray, which the callers' growth
    // (offset origins) had pushed out of line.
    #[inline(always)]
    pub fn occluded(&self, ray: &ibl_core::Ray) -> bool {
        let r = QueryRay::new(ray);
        if !r.is_traceable() {
            return false;
        }
        match self.kernel {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Kernel::Avx2` is only ever set after detecting AVX2 and FMA.
            Kernel::Avx2 => unsafe { self.occluded_avx2(&r) },
            _ => self.occluded_impl::<false>(&r),
        }
    }

    /// The SIMD kernel in use (chosen at build time from the CPU's features).
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Selects the SIMD kernel; returns false (and keeps the current one) when the CPU lacks
    /// the features it needs. For tests and benchmarks: every kernel gives the same answers.
    pub fn set_kernel(&mut self, kernel: Kernel) -> bool {
        if kernel.is_supported() {
            self.kernel = kernel;
            true
        } else {
            false
        }
    }

    /// Axis-aligned bounds of every primitive that can be hit, as (min, max); a zero box at
    /// the origin for an empty scene.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }

    /// Number of triangles given to [`Accel::build`] (degenerate ones included, so every
    /// [`PrimRef::Triangle`] index is below it).
    pub fn triangle_count(&self) -> usize {
        self.triangle_count
    }

    /// Bytes held by the BVHs: nodes, primitive blocks and index maps (what traversal
    /// touches, for memory budgets and benchmarks).
    pub fn memory_bytes(&self) -> usize {
        fn blas<P: Copy>(b: &Blas<P>) -> usize {
            size_of_val(&*b.nodes) + size_of_val(&*b.prims) + size_of_val(&b.ids[..])
        }
        self.tris.as_ref().map_or(0, blas) + self.spheres.as_ref().map_or(0, blas)
    }

    /// Number of spheres given to [`Accel::build`].
    pub fn sphere_count(&self) -> usize {
        self.sphere_count
    }

    /// What the build did and made: its work and the trees' shape (for tests that bound
    /// the build's cost without timing it, and for benchmarks).
    pub fn build_stats(&self) -> BuildStats {
        let tris = self.tris.as_ref().map(|b| b.stats).unwrap_or_default();
        let spheres = self.spheres.as_ref().map(|b| b.stats).unwrap_or_default();
        tris.join(spheres)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use obvhs::triangle::Triangle;

    /// Checks `pack_leaves` on `counts`: every leaf lies in one block, in lanes of its own,
    /// holding exactly its triangles; returns the number of blocks.
    fn check_packing(counts: &[u32]) -> usize {
        let mut first = 0;
        let leaves: Vec<(u32, u32)> = counts
            .iter()
            .map(|&c| {
                first += c;
                (first - c, c)
            })
            .collect();
        // A leaf-order permutation, so that a block's lanes must follow `order`.
        let order: Vec<u32> = (0..first).rev().map(|i| i + 100).collect();
        // Blocks of an earlier node come first: references are relative to the node's own.
        let mut blocks = vec![([0; 4], 4); 3];
        let (refs, first_block) = pack_leaves(&leaves, &order, &mut blocks);
        assert_eq!(first_block, 3);
        let blocks = &blocks[3..];
        let mut seen: Vec<usize> = refs.iter().map(|r| r.0).collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..leaves.len()).collect::<Vec<_>>(), "{counts:?}");
        let mut used = 0u32;
        for &(i, lanes) in &refs {
            let (first, count) = leaves[i];
            assert_eq!(lanes.count_ones(), count);
            assert_eq!(used & lanes, 0, "{counts:?}: lanes shared");
            used |= lanes;
            // The leaf's triangles, in leaf order, in its lanes (block by block).
            let got: Vec<u32> = (0..32)
                .filter(|l| lanes >> l & 1 != 0)
                .map(|l| blocks[l / 4].0[l % 4])
                .collect();
            let want: Vec<u32> = (first..first + count).map(|k| order[k as usize]).collect();
            assert_eq!(got, want, "{counts:?}");
            // Small leaves stay in one block.
            if count < 4 {
                assert_eq!(lanes.trailing_zeros() / 4, (31 - lanes.leading_zeros()) / 4);
            }
        }
        for (b, &(_, n)) in blocks.iter().enumerate() {
            assert_eq!(
                used >> (4 * b) & 0xf,
                (1 << n) - 1,
                "{counts:?}: block lanes not packed from 0"
            );
        }
        blocks.len()
    }

    /// Depth of an 8-wide tree (the root alone: 1).
    fn depth(nodes: &[Node8]) -> usize {
        let mut max = 0;
        let mut pending = vec![(0usize, 1usize)];
        while let Some((k, d)) = pending.pop() {
            max = max.max(d);
            let n = &nodes[k];
            for ch in 0..8 {
                if n.bounds[0][ch].is_finite() && n.leaf_mask >> ch & 1 == 0 {
                    pending.push((n.child[ch] as usize, d + 1));
                }
            }
        }
        max
    }

    /// How often each of `n` input triangles appears in the leaves of `b`.
    fn leaf_counts(b: &Blas<Tri4>, n: usize) -> Vec<u32> {
        let mut seen = vec![0; n];
        for node in b.nodes.iter() {
            for ch in 0..8 {
                if node.leaf_mask >> ch & 1 != 0 {
                    let lanes = node.child[ch];
                    for l in (0..32).filter(|l| lanes >> l & 1 != 0) {
                        let slot = (node.first_block + l / 4) as usize * 4 + (l % 4) as usize;
                        seen[b.ids[slot] as usize] += 1;
                    }
                }
            }
        }
        seen
    }

    fn pile(n: usize) -> Vec<[Vec3; 3]> {
        let t = [
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(0.0, 0.0, 1.0),
        ];
        vec![t; n]
    }

    #[test]
    fn piles_of_identical_triangles_get_a_shallow_tree() {
        // Identical centroids: the binary build cuts by count or by plane (SAH prefers
        // cutting the triangle in two pieces to halving the pile), so the tree is balanced
        // without the 8-wide fallback, and keeps every triangle, within the budget.
        let n = 2000;
        let (b, _) = triangle_blas(&pile(n), sah::SPLIT_BUDGET).unwrap();
        let stats = b.stats;
        let d = depth(&b.nodes);
        assert!(d <= 8 && !stats.balanced_fallback, "depth {d}, {stats:?}");
        assert_eq!(d, stats.depth);
        assert_eq!(b.nodes.len(), stats.nodes);
        let counts = leaf_counts(&b, n);
        assert!(counts.iter().all(|&c| c >= 1));
        assert_eq!(
            counts.iter().map(|&c| u64::from(c)).sum::<u64>(),
            stats.references
        );
        assert!(stats.references as f64 <= n as f64 * (1.0 + f64::from(sah::SPLIT_BUDGET)));
    }

    #[test]
    fn a_tree_too_deep_for_the_traversal_is_rebuilt_balanced() {
        // obvhs' PLOC makes 2000 identical triangles a chain ~290 levels deep: the fallback
        // must take over (whatever tree it is given), and keep every triangle exactly once.
        let n = 2000;
        let tris: Vec<Triangle> = pile(n).iter().map(spatial_split::triangle).collect();
        let cw = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            obvhs::BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        let mut blocks = Vec::new();
        let (nodes, _, shape) = bvh8::build_tree(
            bvh8::topology_of(cw),
            |j| {
                (
                    tris[j].v0.min(tris[j].v1).min(tris[j].v2),
                    tris[j].v0.max(tris[j].v1).max(tris[j].v2),
                )
            },
            MAX_LEAF,
            |leaves, order| pack_leaves(leaves, order, &mut blocks),
        );
        assert!(shape.balanced_fallback);
        let d = depth(&nodes);
        assert!(d <= bvh8::MAX_DEPTH && d == shape.depth, "depth {d}");
        let b = Blas {
            nodes,
            prims: HugeSlice::from_iter(0, std::iter::empty()),
            ids: blocks.iter().flat_map(|(m, _)| *m).collect(),
            flat_tris: Vec::new(),
            stats: BuildStats::default(),
        };
        assert!(leaf_counts(&b, n).iter().all(|&c| c == 1));
    }

    #[test]
    fn leaves_pack_into_as_few_blocks_as_their_sizes_allow() {
        // Sizes 1..=3 into 4 lanes: the optimum is at least ceil(total / 4) and at least one
        // block per 3-leaf, and first-fit decreasing reaches it for these.
        for (counts, blocks) in [
            (&[3, 1][..], 1),
            (&[2, 2, 2, 2][..], 2),
            (&[3, 2, 1, 2][..], 2),
            (&[3, 3, 3, 1, 1, 1][..], 3),
            (&[1, 1, 1, 1, 1, 1, 1, 1][..], 2),
            (&[3, 3, 3, 3, 3, 3, 3, 3][..], 8),
            (&[2, 3, 1, 2, 3, 1, 2][..], 4),
            // Leaves of 4 or more triangles (collapsed bottom nodes) take blocks of their own.
            (&[8, 3, 1][..], 3),
            (&[5, 2, 4, 1, 1][..], 4),
            (&[6, 6, 3, 1][..], 5),
        ] {
            assert_eq!(check_packing(counts), blocks, "{counts:?}");
        }
        // Every combination of six leaves of 1..=3 triangles packs validly, within one block
        // of the optimum.
        for mask in 0..3u32.pow(6) {
            let counts: Vec<u32> = (0..6).map(|i| mask / 3u32.pow(i) % 3 + 1).collect();
            let total: u32 = counts.iter().sum();
            let threes = counts.iter().filter(|&&c| c == 3).count();
            let n = check_packing(&counts);
            assert!(n >= total.div_ceil(4) as usize && n >= threes);
            assert!(
                n <= total.div_ceil(4) as usize + 1,
                "{counts:?}: {n} blocks"
            );
        }
    }
}
