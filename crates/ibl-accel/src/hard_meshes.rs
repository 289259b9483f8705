//! Meshes that are hard for a BVH — fans, flat sheets, piles of duplicates, slivers —
//! generated deterministically (no RNG state), for the crate's tests and `cargo xtask bench
//! accel` alike, so that both measure the same input.
//!
//! Each stresses the build or the traversal differently (docs/accel.md, "Degenerate
//! input"): every box of a fan holds its centre; a flat sheet has zero-thickness boxes;
//! duplicates and slivers give many boxes one and the same centroid.

use glam::{Quat, Vec3};

/// n triangles around the origin: an n-gon of radius 1 triangulated as a fan (every
/// triangle holds the centre, as tobj triangulates a polygon), in the plane z = 0 rotated by
/// `tilt` radians about the x axis (0: exactly flat boxes; a tilt makes them thin slabs).
pub fn fan(n: usize, tilt: f32) -> Vec<[Vec3; 3]> {
    let rot = Quat::from_rotation_x(tilt);
    let p = |i: usize| {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        rot * Vec3::new(a.cos(), a.sin(), 0.0)
    };
    (0..n).map(|i| [Vec3::ZERO, p(i), p(i + 1)]).collect()
}

/// A flat grid of w×w squares over the unit square in z = 0, two triangles per square
/// (which share one box).
pub fn grid(w: usize) -> Vec<[Vec3; 3]> {
    let p = |i: usize, j: usize| Vec3::new(i as f32, j as f32, 0.0) / w as f32;
    (0..w * w)
        .flat_map(|k| {
            let (i, j) = (k % w, k / w);
            [
                [p(i, j), p(i + 1, j), p(i + 1, j + 1)],
                [p(i, j), p(i + 1, j + 1), p(i, j + 1)],
            ]
        })
        .collect()
}

/// n random, overlapping triangles over the unit square in the plane z = 0.5 (flat boxes,
/// coplanar hits); `seed` picks the set.
pub fn sheet(n: usize, seed: u32) -> Vec<[Vec3; 3]> {
    let mut k = 0u32;
    let mut v = || {
        k += 2;
        Vec3::new(unit(seed, k), unit(seed, k + 1), 0.5)
    };
    (0..n).map(|_| [v(), v(), v()]).collect()
}

/// n triangles, nine in ten of them copies of one (a mesh exported with its faces
/// repeated), the rest copies of two others (so that not every centroid is equal).
pub fn duplicates(n: usize) -> Vec<[Vec3; 3]> {
    let a = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let b = [Vec3::Z, Vec3::new(1.0, 0.0, 1.0), Vec3::ONE];
    let c = [
        Vec3::splat(0.2),
        Vec3::new(0.9, 0.3, 0.4),
        Vec3::new(0.1, 0.8, 0.6),
    ];
    (0..n)
        .map(|i| match i % 10 {
            3 => b,
            7 => c,
            _ => a,
        })
        .collect()
}

/// n long thin triangles across the unit cube, side by side, each leaning a little more:
/// their boxes all have the same centre.
pub fn slivers(n: usize) -> Vec<[Vec3; 3]> {
    let h = 1.0 / n as f32;
    (0..n)
        .map(|i| {
            let y = i as f32 * h;
            [
                Vec3::new(0.0, y, 0.0),
                Vec3::new(1.0, 1.0 - y, 1.0),
                Vec3::new(0.0, y + h, 0.0),
            ]
        })
        .collect()
}

/// A uniform float in [0, 1) from a counter-based hash of (`seed`, `k`).
fn unit(seed: u32, k: u32) -> f32 {
    let h = ibl_core::hash::hash_u32(k.wrapping_mul(0x9E37_79B9) ^ ibl_core::hash::hash_u32(seed));
    (h >> 8) as f32 / (1u32 << 24) as f32
}
