//! Ray queries for the ibl renderer: closest hit and occlusion (any hit) against triangle
//! meshes and analytic spheres.
//!
//! [`Accel::build`] takes world-space triangles and spheres and builds two compressed 8-wide
//! BVHs (CWBVH, Ylitie et al. 2017) with `obvhs`' PLOC builder: one over the triangles, one over
//! the spheres (scenes have few spheres; a separate tree keeps the triangle leaves uniform).
//! Traversal reuses obvhs' `traverse!` macro (stack, octant child order) with our own tests:
//!
//! * **Node test** clamped to the ray's `tmin` instead of obvhs' absolute 1e-4, so scenes in
//!   small units are traced exactly, and *conservative*: every slab is widened by a bound on
//!   its rounding error, so rays through the shared face of two sibling boxes (a shared mesh
//!   edge) cannot slip between them. An AVX2 + FMA version tests all 8 children at once; it is
//!   chosen at run time ([`Kernel::best`], `is_x86_feature_detected!`), never at compile time.
//! * **Triangles**: the watertight test of Woop, Benthin and Wald (JCGT 2013), monomorphised
//!   on the ray's dominant axis. No cracks along shared edges or at shared vertices.
//! * **Spheres** are exact (Ray Tracing Gems ch. 7 quadratic), because the AO tests compare
//!   against closed forms such as 1 − r³/D³; rays from inside a sphere hit its far side.
//! * Degenerate triangles (zero area, non-finite vertices) and spheres with a radius that is
//!   not finite and positive are left out of the BVH: never hit, never a NaN.
//! * Node and triangle arrays live in 2 MiB huge pages (`madvise`), and each node test
//!   prefetches the hit children; [`Accel::occluded_batch`] and [`Accel::intersect_batch`]
//!   interleave 8 traversals to hide memory latency (1.4–1.6× on incoherent occlusion rays).
//!
//! Ranges are inclusive: a hit at `t` counts when `tmin ≤ t ≤ tmax`. Directions need not be
//! normalised for correctness, but `Hit::t` is in units of the direction's length.
//!
//! See `docs/accel.md` for the design and the measured speed against Embree.

mod batch;
mod huge_pages;
mod node;
mod query_ray;
mod sphere;
mod traversal;
mod triangle;

pub use sphere::Sphere;

use glam::{Vec3, Vec3A};
use huge_pages::HugeSlice;
use obvhs::{BvhBuildParams, aabb::Aabb, cwbvh::CwBvh, cwbvh::node::CwBvhNode, triangle::Triangle};
use query_ray::QueryRay;
use std::time::Duration;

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

/// One BVH with its primitives stored in BVH leaf order, plus the map back to input indices.
pub(crate) struct Blas<P: Copy> {
    /// obvhs' CWBVH nodes, copied into huge pages (the field name is what `traverse!` uses).
    pub(crate) nodes: HugeSlice<CwBvhNode>,
    /// Primitive data in BVH order (`bvh.primitive_indices` already applied).
    pub(crate) prims: HugeSlice<P>,
    /// Input index of each BVH-order primitive.
    pub(crate) ids: Vec<u32>,
}

impl<P: Copy> Blas<P> {
    /// Takes over `bvh`'s nodes; `prims` are in BVH order, `input_ids` map the builder's
    /// primitive numbers to the caller's indices.
    fn new(bvh: &CwBvh, prims: impl Iterator<Item = P>, input_ids: &[u32]) -> Self {
        let n = bvh.primitive_indices.len();
        Blas {
            nodes: HugeSlice::from_iter(bvh.nodes.len(), bvh.nodes.iter().copied()),
            prims: HugeSlice::from_iter(n, prims),
            ids: bvh
                .primitive_indices
                .iter()
                .map(|&i| input_ids[i as usize])
                .collect(),
        }
    }
}

/// A triangle in BVH order: its three vertices (16-byte aligned for SIMD loads).
#[derive(Clone, Copy)]
pub(crate) struct TriVerts {
    pub(crate) v: [Vec3A; 3],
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
    pub(crate) tris: Option<Blas<TriVerts>>,
    pub(crate) spheres: Option<Blas<SphereData>>,
    triangle_count: usize,
    sphere_count: usize,
    bounds: (Vec3, Vec3),
    kernel: Kernel,
}

fn build_params() -> BvhBuildParams {
    // The sweep in shared/tools/raybench: presets beyond `medium` trace ≤ 10 % faster for
    // 2–6× the build time.
    BvhBuildParams::medium_build()
}

impl Accel {
    /// Builds the acceleration structure. Empty scenes are allowed (every ray misses);
    /// degenerate triangles and spheres with a non-positive or non-finite radius are never hit.
    /// The build runs on the current rayon pool.
    pub fn build(triangles: &[[Vec3; 3]], spheres: &[Sphere]) -> Accel {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);

        let mut tri_in = Vec::new();
        let mut tri_ids = Vec::new();
        for (i, t) in triangles.iter().enumerate() {
            if triangle::is_valid_triangle(t) {
                tri_in.push(Triangle {
                    v0: t[0].into(),
                    v1: t[1].into(),
                    v2: t[2].into(),
                });
                tri_ids.push(i as u32);
                for p in t {
                    lo = lo.min(*p);
                    hi = hi.max(*p);
                }
            }
        }
        let tris = (!tri_in.is_empty()).then(|| {
            let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
                &tri_in,
                build_params(),
                &mut Duration::default(),
            );
            let prims = bvh.primitive_indices.iter().map(|&i| {
                let t = &tri_in[i as usize];
                TriVerts {
                    v: [t.v0, t.v1, t.v2],
                }
            });
            Blas::new(&bvh, prims, &tri_ids)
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
        let spheres_blas = (!sph_in.is_empty()).then(|| {
            let bvh = obvhs::cwbvh::builder::build_cwbvh(
                &sph_boxes,
                build_params(),
                &mut Duration::default(),
            );
            let prims = bvh.primitive_indices.iter().map(|&i| sph_in[i as usize]);
            Blas::new(&bvh, prims, &sph_ids)
        });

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

    /// Whether anything is hit with `t` in `[ray.tmin, ray.tmax]`; stops at the first hit found.
    #[inline]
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

    /// Number of spheres given to [`Accel::build`].
    pub fn sphere_count(&self) -> usize {
        self.sphere_count
    }
}
