//! Degenerate input for the BVH build — fans, coplanar sheets, duplicated triangles, long
//! slivers — must give the brute-force answers, and a tree whose depth, size and build work
//! stay within bounds proportional to n·log n (the builder used to be quadratic there: a
//! bound on counted work, not a timed test).

use glam::Vec3;
use ibl_accel::hard_meshes::{self, duplicates, grid, slivers};
use ibl_accel::{Accel, BuildOptions, Kernel, PrimRef};
use ibl_core::Ray;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// The fan, tilted out of the axis planes so that it is not a flat-box special case.
fn fan(n: usize) -> Vec<[Vec3; 3]> {
    hard_meshes::fan(n, 0.3)
}

/// n random, overlapping triangles in the plane z = 0.5 (flat boxes, coplanar hits).
fn sheet(r: &mut Pcg64, n: usize) -> Vec<[Vec3; 3]> {
    hard_meshes::sheet(n, r.random())
}

/// Where `ray` crosses triangle `t` (f64, two-sided): its distance and how far inside the
/// triangle the crossing lies (the smallest barycentric; negative outside).
fn crossing(t: &[Vec3; 3], ray: &Ray) -> Option<(f64, f64)> {
    let (o, d) = (ray.o.as_dvec3(), ray.d.as_dvec3());
    let (v0, v1, v2) = (t[0].as_dvec3(), t[1].as_dvec3(), t[2].as_dvec3());
    let (e1, e2) = (v1 - v0, v2 - v0);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-300 {
        return None;
    }
    let s = o - v0;
    let u = s.dot(p) / det;
    let q = s.cross(e1);
    let v = d.dot(q) / det;
    let t = e2.dot(q) / det;
    (t >= ray.tmin as f64 && t <= ray.tmax as f64).then_some((t, u.min(v).min(1.0 - u - v)))
}

/// Barycentric slack for crossings on an edge or vertex, where f32 and f64 may disagree:
/// such a triangle may be hit or missed.
const EDGE: f64 = 1e-5;

/// Checks `accel` against brute force over all triangles on `rays`, on every kernel: a hit
/// wherever some triangle is surely crossed, a miss where none may be; the closest hit's `t`
/// that of the nearest crossing, and its triangle one the ray crosses there (any of a tie:
/// coplanar and duplicated triangles tie); occlusion the same verdict. Returns the number
/// of hits. `rel` is the relative tolerance on `t`: the f32 watertight test's distance
/// error grows as the triangle thins (≈ ε·length/width: 4·10⁻⁴ seen on slivers 1/3000
/// wide), however the tree is built.
fn check(accel: &mut Accel, tris: &[[Vec3; 3]], rays: &[Ray], rel: f64) -> usize {
    let mut hits = 0;
    for k in [Kernel::Scalar, Kernel::Avx2] {
        if !accel.set_kernel(k) {
            eprintln!("NOTICE: no {k:?} kernel on this CPU (AVX2 + FMA); checked the others only");
            continue;
        }
        hits = 0;
        for (i, ray) in rays.iter().enumerate() {
            let all: Vec<(f64, f64)> = tris.iter().filter_map(|t| crossing(t, ray)).collect();
            let nearest = |slack: f64| {
                all.iter()
                    .filter(|c| c.1 >= slack)
                    .map(|c| c.0)
                    .fold(f64::INFINITY, f64::min)
            };
            let (sure, maybe) = (nearest(EDGE), nearest(-EDGE));
            let got = accel.intersect(ray);
            assert_eq!(accel.occluded(ray), got.is_some(), "{k:?} ray {i}");
            let Some(h) = got else {
                assert!(
                    sure.is_infinite(),
                    "{k:?} ray {i} {ray:?}: missed t = {sure}"
                );
                continue;
            };
            hits += 1;
            let t = h.t as f64;
            let tol = rel * t.max(1.0);
            let PrimRef::Triangle(p) = h.prim else {
                panic!("no spheres here")
            };
            let crossed = crossing(&tris[p as usize], ray);
            assert!(
                crossed.is_some_and(|(tp, inside)| (tp - t).abs() <= tol && inside >= -EDGE),
                "{k:?} ray {i} {ray:?}: t {t} on prim {p}, which it crosses at {crossed:?}"
            );
            assert!(
                t >= maybe - tol && t <= sure + tol,
                "{k:?} ray {i}: t {t}, {maybe}..{sure}"
            );
        }
    }
    accel.set_kernel(Kernel::best());
    hits
}

/// Rays from a sphere around the mesh's bounds towards random points inside them; a quarter
/// with a random `[tmin, tmax]` window.
fn rays_into(tris: &[[Vec3; 3]], r: &mut Pcg64, n: usize) -> Vec<Ray> {
    let (lo, hi) = tris
        .iter()
        .flatten()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
    let (c, rad) = ((lo + hi) * 0.5, (hi - lo).length());
    (0..n)
        .map(|_| {
            let from = c + Vec3::new(r.random(), r.random(), r.random()).normalize() * rad
                - Vec3::splat(rad * 0.5);
            let to = lo + (hi - lo) * Vec3::new(r.random(), r.random(), r.random());
            let mut ray = Ray::new(from, (to - from).normalize(), f32::INFINITY);
            if r.random_bool(0.25) {
                ray.tmin = r.random_range(0.0..rad);
                ray.tmax = ray.tmin + r.random_range(0.0..rad);
            }
            ray
        })
        .collect()
}

#[test]
fn degenerate_meshes_answer_as_brute_force() {
    let mut r = Pcg64::seed_from_u64(31);
    let meshes = [
        ("fan", fan(3000), 1e-4),
        ("sheet", sheet(&mut r, 1500), 1e-4),
        ("grid", grid(40), 1e-4),
        ("duplicates", duplicates(3000), 1e-4),
        ("slivers", slivers(3000), 3e-3),
    ];
    for (name, tris, rel) in meshes {
        let mut accel = Accel::build(&tris, &[]);
        let rays = rays_into(&tris, &mut r, 600);
        let hits = check(&mut accel, &tris, &rays, rel);
        assert!(hits > 60, "{name}: only {hits} of {} rays hit", rays.len());
    }
}

#[test]
fn rays_through_a_fans_shared_vertex_and_along_its_edges_hit() {
    // Every triangle of a fan holds the centre; rays through it (and through the spokes
    // between neighbours) cross a shared vertex or edge, which the watertight test counts.
    let n = 5000;
    let mut accel = Accel::build(&fan(n), &[]);
    let tilt = glam::Quat::from_rotation_x(0.3);
    let normal = tilt * Vec3::Z;
    for k in [Kernel::Scalar, Kernel::Avx2] {
        if !accel.set_kernel(k) {
            eprintln!("NOTICE: no {k:?} kernel on this CPU (AVX2 + FMA); checked the others only");
            continue;
        }
        for i in (0..n).step_by(97) {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            for s in [0.0, 0.25, 0.5, 0.999] {
                let target = tilt * Vec3::new(a.cos(), a.sin(), 0.0) * s;
                let from = target + normal * 2.0 + tilt * Vec3::new(0.3, -0.2, 0.0);
                let ray = Ray::new(from, (target - from).normalize(), f32::INFINITY);
                let h = accel
                    .intersect(&ray)
                    .unwrap_or_else(|| panic!("{k:?} {i} {s}"));
                let want = (target - from).length();
                assert!((h.t - want).abs() < 1e-5 * want, "{k:?} {i} {s}: {}", h.t);
                assert!(accel.occluded(&ray));
            }
        }
    }
}

/// The build's bound for n primitives: at most 2n references (the spatial-split budget); a
/// binary tree at most 2·log₂ n + 8 levels deep (these meshes split well or by count, never
/// down to SAH_DEPTH), so each split pass over at most references·depth of them; an 8-wide
/// tree with fewer nodes than primitives, not from the balanced fallback.
fn assert_bounded(name: &str, n: usize, accel: &Accel) {
    let s = accel.build_stats();
    let levels = 2 * (n as f64).log2().ceil() as u32 + 8;
    assert!(s.binary_depth <= levels, "{name} {n}: {s:?}");
    assert!(
        s.references >= n as u64 && s.references <= 2 * n as u64,
        "{name} {n}: {s:?}"
    );
    assert!(
        s.visits <= s.references * u64::from(s.binary_depth),
        "{name} {n}: {s:?}"
    );
    assert!(
        s.nodes < n && s.depth <= 24 && !s.balanced_fallback,
        "{name} {n}: {s:?}"
    );
}

#[test]
fn degenerate_builds_do_work_proportional_to_n_log_n() {
    let mut r = Pcg64::seed_from_u64(32);
    for n in [5_000, 40_000] {
        let meshes = [
            ("fan", fan(n)),
            ("sheet", sheet(&mut r, n)),
            ("grid", grid(((n / 2) as f64).sqrt() as usize)),
            ("duplicates", duplicates(n)),
            ("slivers", slivers(n)),
        ];
        for (name, tris) in meshes {
            let accel = Accel::build(&tris, &[]);
            assert_bounded(name, tris.len(), &accel);
        }
    }
    // Identical triangles: every piece of them has the same centroid, so every node is cut
    // by count or by a plane (which clips all of them alike), and only the budget bounds
    // the planes: a balanced tree over the references.
    let n = 40_000u64;
    let s = Accel::build(&vec![[Vec3::ZERO, Vec3::X, Vec3::Y]; n as usize], &[]).build_stats();
    let m = s.references;
    assert!(m >= n && m <= 2 * n, "{s:?}");
    assert_eq!(s.count_splits + s.spatial_splits, m - 1, "{s:?}");
    let balanced = 64 - (m - 1).leading_zeros() + 1;
    assert!(s.binary_depth <= balanced + 1, "{s:?}");
    // Each reference is passed over once per inner ancestor.
    assert!(s.visits <= m * u64::from(s.binary_depth - 1), "{s:?}");
}

#[test]
fn a_fan_among_ordinary_triangles_answers_as_brute_force() {
    // The case that exposed the old builder: one huge polygon (triangulated as a fan) in an
    // otherwise ordinary scene.
    let mut r = Pcg64::seed_from_u64(33);
    let mut tris: Vec<[Vec3; 3]> = (0..2000)
        .map(|_| {
            let c = Vec3::new(r.random(), r.random(), r.random()) * 4.0 - 2.0;
            let mut v = || c + Vec3::new(r.random(), r.random(), r.random()) * 0.2;
            [v(), v(), v()]
        })
        .collect();
    tris.extend(fan(4000).iter().map(|t| t.map(|p| p * 1.5)));
    let mut accel = Accel::build(&tris, &[]);
    assert_bounded("fan in a scene", tris.len(), &accel);
    let rays = rays_into(&tris, &mut r, 500);
    assert!(check(&mut accel, &tris, &rays, 1e-4) > 100);
}

/// n/2 small random triangles in the unit cube and n/2 long ones across it: the case spatial
/// splits are for (long triangles' boxes overlap everything).
fn long_and_small(r: &mut Pcg64, n: usize) -> Vec<[Vec3; 3]> {
    let mut p = || Vec3::new(r.random(), r.random(), r.random());
    (0..n)
        .map(|i| {
            let c = p();
            if i % 2 == 0 {
                [c, c + (p() - 0.5) * 0.05, c + (p() - 0.5) * 0.05]
            } else {
                [c, p(), c + (p() - 0.5) * 0.02]
            }
        })
        .collect()
}

#[test]
fn spatial_splits_answer_as_brute_force_within_their_budget() {
    // Every budget gives the brute-force answers, and exactly the same closest distances
    // (a triangle referenced from several leaves gives the same t in each; the nearest is
    // the nearest whatever the tree); the references stay within the budget.
    let mut r = Pcg64::seed_from_u64(34);
    let meshes = [
        ("fan", fan(3000), 1e-4),
        ("sheet", sheet(&mut r, 1500), 1e-4),
        ("slivers", slivers(3000), 3e-3),
        ("long and small", long_and_small(&mut r, 3000), 1e-4),
    ];
    for (name, tris, rel) in meshes {
        let rays = rays_into(&tris, &mut r, 400);
        let mut first: Option<Vec<Option<f32>>> = None;
        for split_budget in [0.0, 0.5, 2.0] {
            let opts = BuildOptions { split_budget };
            let mut accel = Accel::build_with(&tris, &[], &opts);
            let s = accel.build_stats();
            let n = tris.len() as f64;
            assert!(
                s.references as f64 <= n * (1.0 + f64::from(split_budget)),
                "{name}: {s:?}"
            );
            if split_budget == 0.0 {
                assert!(
                    s.spatial_splits == 0 && s.references == tris.len() as u64,
                    "{name}: {s:?}"
                );
            } else if name == "long and small" {
                assert!(s.spatial_splits > 0, "{name} {split_budget}: {s:?}");
            }
            assert!(check(&mut accel, &tris, &rays, rel) > 40, "{name}");
            let ts: Vec<Option<f32>> = rays
                .iter()
                .map(|ray| accel.intersect(ray).map(|h| h.t))
                .collect();
            match &first {
                None => first = Some(ts),
                Some(t0) => assert!(
                    t0.iter()
                        .zip(&ts)
                        .all(|(a, b)| a.map(f32::to_bits) == b.map(f32::to_bits)),
                    "{name} {split_budget}: closest distances differ from the unsplit tree's"
                ),
            }
        }
    }
}

#[test]
fn spatial_splits_cut_the_work_on_long_triangles_across_small_ones() {
    // Where spatial splits are for (long triangles whose boxes overlap everything), they
    // must pay: fewer node visits and triangle tests per ray than the unsplit tree, counted.
    let mut r = Pcg64::seed_from_u64(35);
    let tris = long_and_small(&mut r, 20_000);
    let rays = rays_into(&tris, &mut r, 2000);
    let work = |split_budget: f32| {
        let accel = Accel::build_with(&tris, &[], &BuildOptions { split_budget });
        let total = |f: &dyn Fn(&Ray) -> ibl_accel::QueryWork| {
            rays.iter()
                .map(|ray| {
                    let w = f(ray);
                    u64::from(w.nodes) + u64::from(w.triangles)
                })
                .sum::<u64>()
        };
        (
            total(&|ray| accel.closest_work(ray)),
            total(&|ray| accel.occlusion_work(ray)),
        )
    };
    let (split, unsplit) = (work(0.5), work(0.0));
    eprintln!("work with / without spatial splits: {split:?} / {unsplit:?}");
    assert!(split.0 * 10 < unsplit.0 * 8, "{split:?} vs {unsplit:?}");
    assert!(split.1 * 10 < unsplit.1 * 9, "{split:?} vs {unsplit:?}");
}

#[test]
fn rays_leaving_a_flat_fan_visit_only_its_root() {
    // The renderer's AO rays on a flat polygon fan: from error-bounded hit points, offset
    // along the normal, away from the plane on either side. Every box of the fan is flat in
    // that plane, so the root's test must reject them all: one node, no triangle.
    let tris = hard_meshes::fan(20_000, 0.0);
    let accel = Accel::build(&tris, &[]);
    let mut r = Pcg64::seed_from_u64(36);
    for i in 0..2000 {
        let t = &tris[r.random_range(0..tris.len())];
        let (b1, b2) = (r.random::<f32>(), r.random::<f32>());
        let (b1, b2) = if b1 + b2 > 1.0 {
            (1.0 - b1, 1.0 - b2)
        } else {
            (b1, b2)
        };
        let (p, p_error) = ibl_accel::triangle_hit_point(t, b1, b2);
        let side = if i % 2 == 0 { 1.0 } else { -1.0 };
        let mut d = Vec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), 0.0);
        // Down to grazing: cos θ from 1 to 10⁻³.
        d.z = side * 10f32.powf(r.random_range(-3.0..0.0)) * d.length().max(1e-3);
        let d = d.normalize();
        let o = ibl_core::ray::offset_origin(p, p_error, Vec3::Z, d);
        let ray = Ray::new(o, d, f32::INFINITY);
        assert!(
            !accel.occluded(&ray) && accel.intersect(&ray).is_none(),
            "{ray:?}"
        );
        let work = ibl_accel::QueryWork {
            nodes: 1,
            triangles: 0,
        };
        assert_eq!(accel.occlusion_work(&ray), work, "{ray:?}");
        assert_eq!(accel.closest_work(&ray), work, "{ray:?}");
    }
}
