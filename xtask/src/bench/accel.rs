//! `cargo xtask bench accel`: the ray-query engine on a generated ~1M-triangle mesh.
//!
//! Reports BVH build time and closest-hit / occlusion throughput for coherent (pinhole camera,
//! row-major) and incoherent (cosine-hemisphere rays leaving random surface points, in random
//! order: AO/shadow-like) rays, on rayon pools of 1 and N threads. Every figure is a median
//! over `--reps` runs; the ratios show the parallel speed-up and what the runtime-selected SIMD
//! kernel gains over the portable one. The mesh and rays are deterministic (no files, no RNG
//! state shared with anything else), so runs are comparable across commits.
//!
//! Then degenerate input at 1M triangles — a fan (a triangulated polygon), a flat sheet, one
//! triangle repeated, long slivers crossing each other — each with its build time and
//! closest-hit / occlusion rate on rays aimed into its bounds: the build must stay
//! near-linear there (docs/accel.md, "Degenerate input").
//!
//! Speed against Embree is measured with shared/tools/raybench (same meshes and rays for
//! both); the ratios are in docs/accel.md.

use super::{BenchArgs, median, time_median};
use ibl_accel::hard_meshes::{self, duplicates, slivers};
use ibl_accel::{Accel, BuildOptions, Kernel};
use ibl_core::{Frame, Ray, Vec2, Vec3, hash::hash_u32, warp};
use rayon::prelude::*;
use std::time::Instant;

/// Uniform float in [0, 1) from a counter-based hash (deterministic, no RNG state).
fn unit(i: u32, salt: u32) -> f32 {
    (hash_u32(i.wrapping_mul(0x9E37_79B9) ^ hash_u32(salt)) >> 8) as f32 / (1u32 << 24) as f32
}

/// Smooth deterministic displacement: a few octaves of products of sines.
fn displacement(p: Vec3) -> f32 {
    let mut d = 0.0;
    let mut f = 2.5;
    let mut a = 0.3;
    for o in 0..6 {
        let q = p * f + Vec3::splat(o as f32 * 1.7);
        d += a * (q.x.sin() * q.y.cos() + q.y.sin() * q.z.cos() + q.z.sin() * q.x.cos()) / 3.0;
        f *= 2.03;
        a *= 0.5;
    }
    d
}

/// A cube-sphere of 6·n²·2 triangles, radially displaced ("blob", as in raybench).
pub(crate) fn blob(n: usize) -> Vec<[Vec3; 3]> {
    let mut tris = Vec::with_capacity(6 * n * n * 2);
    let faces = [
        (Vec3::X, Vec3::Y, Vec3::Z),
        (-Vec3::X, Vec3::Z, Vec3::Y),
        (Vec3::Y, Vec3::Z, Vec3::X),
        (-Vec3::Y, Vec3::X, Vec3::Z),
        (Vec3::Z, Vec3::X, Vec3::Y),
        (-Vec3::Z, Vec3::Y, Vec3::X),
    ];
    for (normal, u, v) in faces {
        let vert = |i: usize, j: usize| {
            let a = 2.0 * i as f32 / n as f32 - 1.0;
            let b = 2.0 * j as f32 / n as f32 - 1.0;
            let s = (normal + u * a + v * b).normalize();
            s * (1.0 + displacement(s))
        };
        let grid: Vec<Vec3> = (0..=n)
            .flat_map(|i| (0..=n).map(move |j| (i, j)))
            .map(|(i, j)| vert(i, j))
            .collect();
        let at = |i: usize, j: usize| grid[i * (n + 1) + j];
        for i in 0..n {
            for j in 0..n {
                tris.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                tris.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
    }
    tris
}

/// One ray per pixel centre of a w×w pinhole camera looking at the blob from +Z.
fn camera_rays(w: usize) -> Vec<Ray> {
    let from = Vec3::new(0.3, 0.4, 3.2);
    let fwd = (Vec3::ZERO - from).normalize();
    let right = fwd.cross(Vec3::Y).normalize();
    let up = right.cross(fwd);
    let tan = (40f32.to_radians() * 0.5).tan();
    (0..w * w)
        .map(|k| {
            let (x, y) = ((k % w) as f32 + 0.5, (k / w) as f32 + 0.5);
            let sx = (2.0 * x / w as f32 - 1.0) * tan;
            let sy = (1.0 - 2.0 * y / w as f32) * tan;
            Ray::new(
                from,
                (fwd + right * sx + up * sy).normalize(),
                f32::INFINITY,
            )
        })
        .collect()
}

/// Cosine-distributed rays leaving random surface points (offset along the normal), in
/// random order: what AO and shadow rays look like to the BVH.
fn surface_rays(tris: &[[Vec3; 3]], n: usize) -> Vec<Ray> {
    (0..n as u32)
        .map(|k| {
            let t = &tris[(hash_u32(k ^ 0xA5A5_1234) as usize) % tris.len()];
            let (mut b1, mut b2) = (unit(k, 1), unit(k, 2));
            if b1 + b2 > 1.0 {
                (b1, b2) = (1.0 - b1, 1.0 - b2);
            }
            let (p, p_error) = ibl_accel::triangle_hit_point(t, b1, b2);
            let ng = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
            let ng = if ng.dot(p) < 0.0 { -ng } else { ng }; // outward
            let d = Frame::from_normal(ng).to_world(warp::square_to_cosine_hemisphere(Vec2::new(
                unit(k, 3),
                unit(k, 4),
            )));
            Ray::new(
                ibl_core::ray::offset_origin(p, p_error, ng, d),
                d,
                f32::INFINITY,
            )
        })
        .collect()
}

#[derive(Clone, Copy)]
enum Query {
    Closest,
    Occluded,
    /// `intersect_batch` over chunks of BATCH rays.
    ClosestBatch,
    /// `occluded_batch` over chunks of BATCH rays.
    OccludedBatch,
    /// `occluded2` over consecutive pairs (how the integrator traces AO and RO rays).
    OccludedPairs,
}

/// Rays per batched call (what an integrator would hand over per tile or pixel block).
const BATCH: usize = 256;

/// Traces all rays once, returns the number of hits (so the work cannot be optimised away).
fn trace(accel: &Accel, rays: &[Ray], q: Query, parallel: bool) -> usize {
    let chunk = |c: &[Ray]| -> usize {
        match q {
            Query::Closest => c.iter().filter(|r| accel.intersect(r).is_some()).count(),
            Query::Occluded => c.iter().filter(|r| accel.occluded(r)).count(),
            Query::ClosestBatch => c
                .chunks(BATCH)
                .map(|b| {
                    let mut out = [None; BATCH];
                    accel.intersect_batch(b, &mut out[..b.len()]);
                    out.iter().filter(|h| h.is_some()).count()
                })
                .sum(),
            Query::OccludedBatch => c
                .chunks(BATCH)
                .map(|b| {
                    let mut out = [false; BATCH];
                    accel.occluded_batch(b, &mut out[..b.len()]);
                    out.iter().filter(|&&o| o).count()
                })
                .sum(),
            Query::OccludedPairs => c
                .chunks(2)
                .map(|p| match p {
                    [a, b] => accel.occluded2(a, b).iter().filter(|&&o| o).count(),
                    [a] => usize::from(accel.occluded(a)),
                    _ => unreachable!("chunks of two"),
                })
                .sum(),
        }
    };
    if parallel {
        rays.par_chunks(1024).map(chunk).sum()
    } else {
        chunk(rays)
    }
}

/// Median Mrays/s over `reps` passes.
fn rate(accel: &Accel, rays: &[Ray], q: Query, parallel: bool, reps: usize) -> (f64, usize) {
    let mut hits = 0;
    let times: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            hits = std::hint::black_box(trace(accel, rays, q, parallel));
            t.elapsed().as_secs_f64()
        })
        .collect();
    (rays.len() as f64 / median(times) / 1e6, hits)
}

/// The CPU's model name (Linux `/proc/cpuinfo`), for the figures' context.
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("model name")?.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// The fan of n triangles in z = 0 (flat boxes, every one holding the centre).
fn fan(n: usize) -> Vec<[Vec3; 3]> {
    hard_meshes::fan(n, 0.0)
}

/// A flat grid of about n triangles in z = 0 (zero-thickness boxes, two per square alike).
fn sheet(n: usize) -> Vec<[Vec3; 3]> {
    hard_meshes::grid(((n / 2) as f64).sqrt() as usize)
}

/// n rays from a sphere around the mesh's bounds, each aimed at a random point inside them.
fn probe_rays(accel: &Accel, n: usize) -> Vec<Ray> {
    let (lo, hi) = accel.bounds();
    let (c, r) = ((lo + hi) * 0.5, (hi - lo).length().max(1e-3));
    (0..n as u32)
        .map(|k| {
            let from = c + warp::square_to_uniform_sphere(Vec2::new(unit(k, 5), unit(k, 6))) * r;
            let to = lo + (hi - lo) * Vec3::new(unit(k, 7), unit(k, 8), unit(k, 9));
            Ray::new(from, (to - from).normalize(), f32::INFINITY)
        })
        .collect()
}

/// The degenerate-input table: build time (1 and `threads` threads), the build's shape and
/// work, and single-ray rates at 1 thread. `rays` per case is small where every ray must
/// pass over most triangles (boxes that all overlap: inherent to axis-aligned boxes, which
/// spatial splits cannot separate either — docs/accel.md, "Fans and spatial splits").
fn degenerate(args: &BenchArgs, threads: usize) -> anyhow::Result<()> {
    let (n, reps) = if args.quick {
        (100_000, args.reps.min(3))
    } else {
        (1_000_000, args.reps.min(3))
    };
    println!("\n### accel: degenerate input, {n} triangles each, single rays (medians of {reps})");
    println!(
        "\n| mesh | build, 1 thread s | build, {threads} threads s | binary depth | count splits | references / spatial splits | 8-wide nodes / depth | rays | closest Mrays/s | occluded Mrays/s | hit fraction |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    type Mesh = fn(usize) -> Vec<[Vec3; 3]>;
    let cases: [(&str, Mesh, usize); 4] = [
        ("fan", fan, 1024),
        ("sheet", sheet, 65_536),
        ("duplicates", duplicates, 256),
        ("slivers", slivers, 256),
    ];
    let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let pooln = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    for (name, mesh, n_rays) in cases {
        let tris = mesh(n);
        let mut accel = None;
        let b1 = time_median(reps, || {
            drop(accel.take());
            accel = Some(pool1.install(|| Accel::build(&tris, &[])));
        });
        let bn = time_median(reps, || {
            drop(accel.take());
            accel = Some(pooln.install(|| Accel::build(&tris, &[])));
        });
        let accel = accel.expect("built");
        let s = accel.build_stats();
        let rays = probe_rays(&accel, n_rays);
        let (closest, hits) = pool1.install(|| rate(&accel, &rays, Query::Closest, false, reps));
        let (occluded, hits_o) =
            pool1.install(|| rate(&accel, &rays, Query::Occluded, false, reps));
        anyhow::ensure!(
            hits == hits_o,
            "{name}: occlusion disagrees with closest hits"
        );
        println!(
            "| {name} | {b1:.3} | {bn:.3} | {} | {} | {} / {} | {} / {} | {n_rays} | {closest:.4} | {occluded:.3} | {:.3} |",
            s.binary_depth,
            s.count_splits,
            s.references,
            s.spatial_splits,
            s.nodes,
            s.depth,
            hits as f64 / rays.len() as f64
        );
    }
    Ok(())
}

/// Runs the accel benchmark group.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    println!("\nCPU: {}", cpu_model());
    let (n, w, n_inc, reps) = if args.quick {
        (91, 256, 65_536, args.reps.min(3))
    } else {
        (289, 1024, 1 << 20, args.reps)
    };
    let tris = blob(n);
    let cam = camera_rays(w);
    let inc = surface_rays(&tris, n_inc);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "\n## accel: {} triangles (displaced cube-sphere), {} camera rays, {} surface rays, kernel {:?}",
        tris.len(),
        cam.len(),
        inc.len(),
        Kernel::best()
    );

    let mut builds = Vec::new();
    let mut accel = None;
    for &th in &[1, threads] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(th).build()?;
        let s = time_median(reps, || {
            drop(accel.take());
            accel = Some(pool.install(|| Accel::build(&tris, &[])));
        });
        builds.push((th, s));
    }
    let mut accel = accel.expect("built");
    println!(
        "BVH memory: {:.1} MiB ({:.0} bytes per triangle)",
        accel.memory_bytes() as f64 / (1 << 20) as f64,
        accel.memory_bytes() as f64 / tris.len() as f64
    );
    for (th, s) in &builds {
        println!("BVH build, {th} thread(s): {s:.3} s (median of {reps})");
    }

    println!(
        "\n| rays | query | 1 thread Mrays/s | {threads} threads Mrays/s | speed-up | scalar kernel, 1 thread | SIMD / scalar | batched ({BATCH}), 1 thread | batched / single | hit fraction |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let best = accel.kernel();
    for (name, rays) in [("coherent", &cam), ("incoherent", &inc)] {
        for (qname, q, qb) in [
            ("closest", Query::Closest, Query::ClosestBatch),
            ("occluded", Query::Occluded, Query::OccludedBatch),
        ] {
            accel.set_kernel(best);
            let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
            let pooln = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?;
            let (r1, hits) = pool1.install(|| rate(&accel, rays, q, false, reps));
            let (rn, _) = pooln.install(|| rate(&accel, rays, q, true, reps));
            accel.set_kernel(Kernel::Scalar);
            let (rs, _) = pool1.install(|| rate(&accel, rays, q, false, reps));
            accel.set_kernel(best);
            let (rb, hits_b) = pool1.install(|| rate(&accel, rays, qb, false, reps));
            anyhow::ensure!(
                hits_b == hits,
                "batched {qname} queries disagree with single-ray ones"
            );
            println!(
                "| {name} | {qname} | {r1:.2} | {rn:.2} | {:.2}x | {rs:.2} | {:.2}x | {rb:.2} | {:.2}x | {:.3} |",
                rn / r1,
                r1 / rs,
                rb / r1,
                hits as f64 / rays.len() as f64
            );
        }
    }
    println!();
    for (name, rays) in [("coherent", &cam), ("incoherent", &inc)] {
        let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        let (single, hits) = pool1.install(|| rate(&accel, rays, Query::Occluded, false, reps));
        let (pairs, hits_p) =
            pool1.install(|| rate(&accel, rays, Query::OccludedPairs, false, reps));
        anyhow::ensure!(
            hits_p == hits,
            "paired occlusion queries disagree with single ones"
        );
        println!(
            "{name} occlusion in pairs (occluded2, as AO/RO trace), 1 thread: {pairs:.2} Mrays/s, {:.2}x single ({single:.2})",
            pairs / single
        );
    }
    spatial_splits(&tris, [&cam, &inc], reps)?;
    degenerate(args, threads)
}

/// Spatial splits on and off (`split_budget` default vs 0), interleaved round by round at
/// 1 thread: build time, references, and single-ray rates per ray set and query (medians).
/// The answers must agree (same hit counts).
fn spatial_splits(tris: &[[Vec3; 3]], sets: [&[Ray]; 2], reps: usize) -> anyhow::Result<()> {
    let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let variants = [
        ("on", BuildOptions::default()),
        ("off", BuildOptions { split_budget: 0.0 }),
    ];
    let queries = [Query::Closest, Query::Occluded];
    // [variant][build, then 2 sets × 2 queries] → seconds or Mrays/s per round.
    let mut figures = vec![vec![Vec::new(); 5]; 2];
    let mut hits = [[0; 4]; 2];
    let mut stats = [None; 2];
    for _ in 0..reps.max(1) {
        for (v, (_, opts)) in variants.iter().enumerate() {
            let t = Instant::now();
            let accel = pool1.install(|| Accel::build_with(tris, &[], opts));
            figures[v][0].push(t.elapsed().as_secs_f64());
            stats[v] = Some(accel.build_stats());
            for (k, (rays, q)) in sets
                .iter()
                .flat_map(|r| queries.map(|q| (r, q)))
                .enumerate()
            {
                let (r, h) = pool1.install(|| rate(&accel, rays, q, false, 1));
                figures[v][1 + k].push(r);
                hits[v][k] = h;
            }
        }
    }
    anyhow::ensure!(
        hits[0] == hits[1],
        "spatial splits changed the answers: {hits:?}"
    );
    println!(
        "
### accel: spatial splits on / off, 1 thread, interleaved (medians of {reps})
"
    );
    println!(
        "| splits | build s | references | spatial splits | coherent closest | coherent occluded | incoherent closest | incoherent occluded |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let med: Vec<Vec<f64>> = figures
        .into_iter()
        .map(|f| f.into_iter().map(median).collect())
        .collect();
    for (v, (name, _)) in variants.iter().enumerate() {
        let s = stats[v].expect("built");
        let m = &med[v];
        println!(
            "| {name} | {:.3} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} |",
            m[0], s.references, s.spatial_splits, m[1], m[2], m[3], m[4]
        );
    }
    let ratio: Vec<String> = (0..5)
        .map(|k| format!("{:.3}", med[0][k] / med[1][k]))
        .collect();
    println!(
        "| on / off | {} | | | {} |",
        ratio[0],
        ratio[1..].join(" | ")
    );
    Ok(())
}
