//! Ray queries against independent brute-force references (f64 Möller–Trumbore for
//! triangles, f64 quadratic for spheres) over random scenes and rays.

use glam::{DVec3, Vec3};
use ibl_accel::{Accel, Hit, Kernel, PrimRef, Sphere};
use ibl_core::Ray;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

fn rand_vec(r: &mut Pcg64, lo: f32, hi: f32) -> Vec3 {
    Vec3::new(
        r.random_range(lo..hi),
        r.random_range(lo..hi),
        r.random_range(lo..hi),
    )
}

fn rand_dir(r: &mut Pcg64) -> Vec3 {
    loop {
        let v = rand_vec(r, -1.0, 1.0);
        let l = v.length();
        if l > 0.1 && l <= 1.0 {
            return v / l;
        }
    }
}

/// A soup of random triangles of random sizes inside [-s, s]³ (around `shift`).
fn soup(r: &mut Pcg64, n: usize, s: f32, shift: Vec3) -> Vec<[Vec3; 3]> {
    (0..n)
        .map(|_| {
            let c = rand_vec(r, -s, s) + shift;
            let size = s * r.random_range(0.02f32..0.4);
            [
                c + rand_vec(r, -size, size),
                c + rand_vec(r, -size, size),
                c + rand_vec(r, -size, size),
            ]
        })
        .collect()
}

fn spheres(r: &mut Pcg64, n: usize, s: f32, shift: Vec3) -> Vec<Sphere> {
    (0..n)
        .map(|_| Sphere {
            center: rand_vec(r, -s, s) + shift,
            radius: s * r.random_range(0.02f32..0.2),
        })
        .collect()
}

/// Reference closest hit: (t, prim) in f64.
fn brute_force(tris: &[[Vec3; 3]], sph: &[Sphere], ray: &Ray) -> Option<(f64, PrimRef)> {
    let o = ray.o.as_dvec3();
    let d = ray.d.as_dvec3();
    let (tmin, tmax) = (ray.tmin as f64, ray.tmax as f64);
    let mut best: Option<(f64, PrimRef)> = None;
    let mut consider = |t: f64, p: PrimRef| {
        if t >= tmin && t <= tmax && best.is_none_or(|(bt, _)| t < bt) {
            best = Some((t, p));
        }
    };
    for (i, t) in tris.iter().enumerate() {
        let (v0, v1, v2) = (t[0].as_dvec3(), t[1].as_dvec3(), t[2].as_dvec3());
        let e1 = v1 - v0;
        let e2 = v2 - v0;
        let p = d.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-300 {
            continue;
        }
        let s = o - v0;
        let u = s.dot(p) / det;
        let q = s.cross(e1);
        let v = d.dot(q) / det;
        if u < 0.0 || v < 0.0 || u + v > 1.0 {
            continue;
        }
        consider(e2.dot(q) / det, PrimRef::Triangle(i as u32));
    }
    for (i, s) in sph.iter().enumerate() {
        if s.radius.is_nan() || s.radius <= 0.0 {
            continue;
        }
        let f = o - s.center.as_dvec3();
        let b = f.dot(d);
        let c = f.dot(f) - (s.radius as f64).powi(2);
        let disc = b * b - d.dot(d) * c;
        if disc < 0.0 {
            continue;
        }
        for t in [(-b - disc.sqrt()) / d.dot(d), (-b + disc.sqrt()) / d.dot(d)] {
            consider(t, PrimRef::Sphere(i as u32));
        }
    }
    best
}

/// The point a hit names, from its barycentrics (triangles) or its distance (spheres).
fn hit_point(tris: &[[Vec3; 3]], h: &Hit) -> Option<DVec3> {
    match h.prim {
        PrimRef::Triangle(i) => {
            let t = tris[i as usize];
            let (b1, b2) = (h.b1 as f64, h.b2 as f64);
            Some(t[0].as_dvec3() * (1.0 - b1 - b2) + t[1].as_dvec3() * b1 + t[2].as_dvec3() * b2)
        }
        PrimRef::Sphere(_) => None,
    }
}

/// Runs `f` once per kernel this CPU supports (scalar always, AVX2 where available).
fn each_kernel(accel: &mut Accel, mut f: impl FnMut(&Accel)) {
    for k in [Kernel::Scalar, Kernel::Avx2] {
        if accel.set_kernel(k) {
            assert_eq!(accel.kernel(), k);
            f(accel);
        } else {
            eprintln!("NOTICE: no {k:?} kernel on this CPU (AVX2 + FMA); checked the others only");
        }
    }
    accel.set_kernel(Kernel::best());
}

/// Compares the engine with the reference over `rays`; returns the number of tie mismatches.
fn check_against_reference(
    accel: &mut Accel,
    tris: &[[Vec3; 3]],
    sph: &[Sphere],
    rays: &[Ray],
    scale: f64,
) -> usize {
    let mut ties = 0;
    each_kernel(accel, |accel| {
        ties = ties.max(check_kernel(accel, tris, sph, rays, scale))
    });
    ties
}

fn check_kernel(
    accel: &Accel,
    tris: &[[Vec3; 3]],
    sph: &[Sphere],
    rays: &[Ray],
    scale: f64,
) -> usize {
    let mut ties = 0;
    for (k, ray) in rays.iter().enumerate() {
        let got = accel.intersect(ray);
        let want = brute_force(tris, sph, ray);
        let occ = accel.occluded(ray);
        assert_eq!(
            occ,
            got.is_some(),
            "ray {k}: occluded disagrees with intersect"
        );
        match (got, want) {
            (None, None) => {}
            (Some(h), Some((t, p))) => {
                let tol = 1e-4 * scale.max(t);
                assert!(
                    (h.t as f64 - t).abs() <= tol,
                    "ray {k}: t {} vs reference {t} ({:?} vs {p:?})",
                    h.t,
                    h.prim
                );
                assert!(
                    h.t >= ray.tmin && h.t <= ray.tmax,
                    "ray {k}: t outside range"
                );
                if h.prim != p {
                    ties += 1;
                }
                if let Some(x) = hit_point(tris, &h) {
                    let y = ray.o.as_dvec3() + ray.d.as_dvec3() * h.t as f64;
                    assert!(
                        (x - y).length() <= 1e-4 * scale.max(t),
                        "ray {k}: barycentrics"
                    );
                    assert!(h.b1 >= 0.0 && h.b2 >= 0.0 && h.b1 + h.b2 <= 1.0 + 1e-6);
                }
            }
            (g, w) => panic!("ray {k} {ray:?}: got {g:?}, reference {w:?}"),
        }
    }
    ties
}

fn random_rays(r: &mut Pcg64, n: usize, s: f32, shift: Vec3, ranged: bool) -> Vec<Ray> {
    (0..n)
        .map(|_| {
            let o = rand_vec(r, -1.5 * s, 1.5 * s) + shift;
            let d = rand_dir(r);
            let mut ray = Ray::new(o, d, f32::INFINITY);
            if ranged && r.random_bool(0.5) {
                ray.tmin = r.random_range(0.0..s);
                ray.tmax = ray.tmin + r.random_range(0.0..2.0 * s);
            }
            ray
        })
        .collect()
}

#[test]
fn closest_hit_matches_brute_force_on_random_soups_and_spheres() {
    let mut r = rng(1);
    for round in 0..4 {
        let tris = soup(&mut r, 400, 1.0, Vec3::ZERO);
        let sph = spheres(&mut r, 25, 1.0, Vec3::ZERO);
        let mut accel = Accel::build(&tris, &sph);
        assert_eq!(accel.triangle_count(), 400);
        assert_eq!(accel.sphere_count(), 25);
        let rays = random_rays(&mut r, 1500, 1.0, Vec3::ZERO, round % 2 == 1);
        let ties = check_against_reference(&mut accel, &tris, &sph, &rays, 1.0);
        assert!(ties <= 2, "{ties} different primitives at equal distance");
    }
}

#[test]
fn few_primitive_scenes_match_brute_force() {
    // Up to 8 primitives of a kind are tested in a flat loop instead of traversed: check both
    // sides of that threshold, with the two kinds mixed.
    let mut r = rng(5);
    for (nt, ns) in [(1, 0), (2, 1), (8, 8), (9, 9), (3, 12), (16, 2)] {
        let tris = soup(&mut r, nt, 1.0, Vec3::ZERO);
        let sph = spheres(&mut r, ns, 1.0, Vec3::ZERO);
        let mut accel = Accel::build(&tris, &sph);
        let rays = random_rays(&mut r, 2000, 1.0, Vec3::ZERO, nt % 2 == 0);
        let ties = check_against_reference(&mut accel, &tris, &sph, &rays, 1.0);
        assert!(ties <= 1, "{nt} triangles, {ns} spheres: {ties} ties");
    }
}

#[test]
fn larger_mesh_matches_brute_force() {
    // A deeper tree: 20k small triangles.
    let mut r = rng(2);
    let tris: Vec<[Vec3; 3]> = (0..20_000)
        .map(|_| {
            let c = rand_vec(&mut r, -1.0, 1.0);
            [
                c + rand_vec(&mut r, -0.03, 0.03),
                c + rand_vec(&mut r, -0.03, 0.03),
                c + rand_vec(&mut r, -0.03, 0.03),
            ]
        })
        .collect();
    let mut accel = Accel::build(&tris, &[]);
    let rays = random_rays(&mut r, 300, 1.0, Vec3::ZERO, false);
    let ties = check_against_reference(&mut accel, &tris, &[], &rays, 1.0);
    assert!(ties <= 1);
}

#[test]
fn tiny_scale_scene_is_traced_exactly() {
    // Scene 2e-5 units across, far from the origin. obvhs' stock node test culls everything
    // closer than 1e-4 to the ray origin, which here is the whole scene.
    let mut r = rng(3);
    let s = 1e-5;
    let shift = Vec3::new(3.0, -2.0, 1.0);
    let tris = soup(&mut r, 200, s, shift);
    let sph = spheres(&mut r, 10, s, shift);
    let mut accel = Accel::build(&tris, &sph);
    let rays = random_rays(&mut r, 1000, s, shift, false);
    let hits = rays.iter().filter(|ray| accel.occluded(ray)).count();
    assert!(hits > 100, "only {hits} of 1000 rays hit");
    // Coordinates ~3 carry an absolute rounding error ~3e-7, i.e. ~3 % of the scene size.
    let ties = check_against_reference(&mut accel, &tris, &sph, &rays, 1e-5);
    assert!(ties <= 10, "{ties}");
}

#[test]
fn tmin_and_tmax_are_respected() {
    // Two parallel quads at z = 1 and z = 2, seen along +z.
    let quad = |z: f32| {
        let a = Vec3::new(-1.0, -1.0, z);
        let b = Vec3::new(1.0, -1.0, z);
        let c = Vec3::new(1.0, 1.0, z);
        let d = Vec3::new(-1.0, 1.0, z);
        [[a, b, c], [a, c, d]]
    };
    let tris: Vec<[Vec3; 3]> = quad(1.0).into_iter().chain(quad(2.0)).collect();
    let accel = Accel::build(&tris, &[]);
    let o = Vec3::new(0.1, 0.2, 0.0);
    let mk = |tmin: f32, tmax: f32| Ray {
        o,
        d: Vec3::Z,
        tmin,
        tmax,
    };
    let t = |ray: Ray| accel.intersect(&ray).map(|h| h.t);
    assert_eq!(t(mk(0.0, f32::INFINITY)), Some(1.0));
    assert_eq!(t(mk(1.001, f32::INFINITY)), Some(2.0));
    assert_eq!(t(mk(0.0, 0.999)), None);
    assert_eq!(t(mk(1.5, 1.999)), None);
    assert_eq!(t(mk(0.0, 1.0)), Some(1.0)); // inclusive range
    assert_eq!(t(mk(2.0, 5.0)), Some(2.0));
    assert!(!accel.occluded(&mk(0.0, 0.999)));
    assert!(!accel.occluded(&mk(1.001, 1.999)));
    assert!(accel.occluded(&mk(1.001, 2.5)));
    assert!(!accel.occluded(&mk(3.0, 2.0))); // empty range
    // Rays pointing away see nothing.
    assert!(!accel.occluded(&Ray::new(o, -Vec3::Z, f32::INFINITY)));
}

#[test]
fn rays_from_inside_spheres_hit_the_far_side() {
    let mut r = rng(4);
    let sph = [
        Sphere {
            center: Vec3::new(1.0, 2.0, 3.0),
            radius: 0.75,
        },
        Sphere {
            center: Vec3::new(-4.0, 0.0, 0.0),
            radius: 1e-3,
        },
    ];
    let accel = Accel::build(&[], &sph);
    for (k, s) in sph.iter().enumerate() {
        for _ in 0..200 {
            let d = rand_dir(&mut r);
            let h = accel
                .intersect(&Ray::new(s.center, d, f32::INFINITY))
                .unwrap();
            assert_eq!(h.prim, PrimRef::Sphere(k as u32));
            assert!(
                (h.t - s.radius).abs() <= 1e-5 * s.radius.max(1.0),
                "{}",
                h.t
            );
            // From an off-centre inside point the hit is the far root, on the surface.
            let o = s.center + rand_dir(&mut r) * 0.5 * s.radius;
            let h = accel.intersect(&Ray::new(o, d, f32::INFINITY)).unwrap();
            let p = o + d * h.t;
            assert!(((p - s.center).length() - s.radius).abs() <= 1e-5 * s.radius.max(1.0));
            assert!(accel.occluded(&Ray::new(o, d, f32::INFINITY)));
            assert!(!accel.occluded(&Ray::new(o, d, 0.49 * s.radius)));
        }
    }
}

#[test]
fn empty_and_degenerate_scenes_miss_everything() {
    let mut r = rng(5);
    let rays = random_rays(&mut r, 200, 1.0, Vec3::ZERO, false);
    let empty = Accel::build(&[], &[]);
    assert_eq!(empty.bounds(), (Vec3::ZERO, Vec3::ZERO));
    // Dyadic coordinates, so that the collinear triple is exactly collinear in f32 too.
    let p = Vec3::new(0.25, 0.5, -0.25);
    let q = Vec3::new(0.5, 0.5, 0.25);
    let degenerate = vec![
        [p, p, p],                             // a point
        [p, q, Vec3::new(0.75, 0.5, 0.75)],    // collinear
        [p, q, q],                             // repeated vertex
        [p, q, Vec3::new(f32::NAN, 0.0, 0.0)], // NaN vertex
        [p, q, Vec3::new(f32::INFINITY, 0.0, 0.0)],
    ];
    let bad_spheres = [
        Sphere {
            center: p,
            radius: 0.0,
        },
        Sphere {
            center: q,
            radius: -1.0,
        },
        Sphere {
            center: q,
            radius: f32::NAN,
        },
    ];
    let dg = Accel::build(&degenerate, &bad_spheres);
    assert_eq!(dg.triangle_count(), 5);
    for ray in &rays {
        assert!(empty.intersect(ray).is_none() && !empty.occluded(ray));
        assert!(dg.intersect(ray).is_none() && !dg.occluded(ray));
    }
    // Rays aimed straight at the degenerate ones still miss.
    let ray = Ray::new(p - Vec3::Z, Vec3::Z, f32::INFINITY);
    assert!(dg.intersect(&ray).is_none());
    // Mixed into a valid scene they are never reported, and hits stay NaN-free.
    let mut tris = soup(&mut r, 100, 1.0, Vec3::ZERO);
    tris.extend_from_slice(&degenerate);
    let accel = Accel::build(&tris, &[]);
    for ray in &rays {
        if let Some(h) = accel.intersect(ray) {
            assert!(matches!(h.prim, PrimRef::Triangle(i) if i < 100));
            assert!(h.t.is_finite() && h.b1.is_finite() && h.b2.is_finite());
        }
    }
}

#[test]
fn single_primitive_scenes() {
    let tri = [[
        Vec3::new(-1.0, -1.0, 2.0),
        Vec3::new(1.0, -1.0, 2.0),
        Vec3::new(0.0, 1.0, 2.0),
    ]];
    let a = Accel::build(&tri, &[]);
    let h = a
        .intersect(&Ray::new(Vec3::ZERO, Vec3::Z, f32::INFINITY))
        .unwrap();
    assert_eq!(h.prim, PrimRef::Triangle(0));
    assert!((h.t - 2.0).abs() < 1e-6);
    assert!((h.b1 - 0.25).abs() < 1e-6 && (h.b2 - 0.5).abs() < 1e-6);
    assert_eq!(
        a.bounds(),
        (Vec3::new(-1.0, -1.0, 2.0), Vec3::new(1.0, 1.0, 2.0))
    );
    let s = [Sphere {
        center: Vec3::new(0.0, 0.0, 5.0),
        radius: 1.0,
    }];
    let a = Accel::build(&[], &s);
    let h = a
        .intersect(&Ray::new(Vec3::ZERO, Vec3::Z, f32::INFINITY))
        .unwrap();
    assert_eq!(h.prim, PrimRef::Sphere(0));
    assert!((h.t - 4.0).abs() < 1e-6);
}

/// A w×w grid of quads (two triangles each) in the plane y = 0, spanning [-1, 1]².
fn grid(w: usize) -> Vec<[Vec3; 3]> {
    let p = |i: usize, j: usize| {
        Vec3::new(
            -1.0 + 2.0 * i as f32 / w as f32,
            0.0,
            -1.0 + 2.0 * j as f32 / w as f32,
        )
    };
    let mut t = Vec::new();
    for i in 0..w {
        for j in 0..w {
            t.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
            t.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
        }
    }
    t
}

#[test]
fn shared_edges_and_vertices_have_no_cracks() {
    let w = 16;
    let tris = grid(w);
    let mut accel = Accel::build(&tris, &[]);
    each_kernel(&mut accel, |accel| no_cracks(accel, w));
}

#[test]
fn shared_edges_have_no_cracks_far_from_the_origin() {
    // The same grid tilted and moved thousands of units away: box slabs are then computed
    // from large origin coordinates, where an unpadded slab test rounds rays out of boxes.
    let rot = glam::Quat::from_rotation_x(0.4) * glam::Quat::from_rotation_y(0.7);
    let shift = Vec3::new(3000.0, -1500.0, 700.0);
    let w = 16;
    let tris: Vec<[Vec3; 3]> = grid(w)
        .into_iter()
        .map(|t| t.map(|p| rot * p + shift))
        .collect();
    let mut accel = Accel::build(&tris, &[]);
    each_kernel(&mut accel, |accel| no_cracks_placed(accel, w, rot, shift));
}

fn no_cracks(accel: &Accel, w: usize) {
    no_cracks_placed(accel, w, glam::Quat::IDENTITY, Vec3::ZERO);
}

/// Rays at vertices, grid lines and diagonals of `grid(w)` placed by `rot` then `shift`.
fn no_cracks_placed(accel: &Accel, w: usize, rot: glam::Quat, shift: Vec3) {
    let mut r = rng(6);
    let mut n = 0;
    // Aim at grid vertices, at points on the grid lines and on the quad diagonals.
    for i in 1..w {
        for j in 1..w {
            let x = -1.0 + 2.0 * i as f32 / w as f32;
            let z = -1.0 + 2.0 * j as f32 / w as f32;
            let f: f32 = r.random();
            let h = 2.0 / w as f32;
            for target in [
                Vec3::new(x, 0.0, z),
                Vec3::new(x + f * h, 0.0, z),
                Vec3::new(x, 0.0, z + f * h),
                Vec3::new(x + f * h, 0.0, z + f * h),
            ] {
                for _ in 0..4 {
                    let mut d = rand_dir(&mut r);
                    d.y = -d.y.abs().max(0.05);
                    let (target, d) = (rot * target + shift, rot * d.normalize());
                    let o = target - d * r.random_range(0.5f32..3.0);
                    let ray = Ray::new(o, d, f32::INFINITY);
                    assert!(accel.occluded(&ray), "crack at {target:?} from {o:?}");
                    let hit = accel.intersect(&ray).expect("crack");
                    let local = rot.inverse() * (o + d * hit.t - shift);
                    assert!(local.y.abs() < 1e-5 * (1.0 + shift.length()));
                    n += 1;
                }
            }
        }
    }
    assert!(n > 3000);
}

#[test]
fn offset_origins_with_zero_tmin_do_not_hit_their_own_surface() {
    // A slightly tilted grid far from the origin; rays leave the surface from offset points.
    let rot = glam::Quat::from_rotation_x(0.3) * glam::Quat::from_rotation_z(0.2);
    let shift = Vec3::new(100.0, 50.0, -30.0);
    let tris: Vec<[Vec3; 3]> = grid(8)
        .into_iter()
        .map(|t| t.map(|p| rot * p + shift))
        .collect();
    let mut accel = Accel::build(&tris, &[]);
    each_kernel(&mut accel, |accel| no_self_hits(accel, rot, shift));
}

fn no_self_hits(accel: &Accel, rot: glam::Quat, shift: Vec3) {
    let n = rot * Vec3::Y;
    let frame = ibl_core::Frame::from_normal(n);
    for k in 0..2000 {
        let mut stream = ibl_core::SampleStream::from_seed(7, k);
        let u = stream.next_2d();
        let p = rot * Vec3::new(u.x * 1.8 - 0.9, 0.0, u.y * 1.8 - 0.9) + shift;
        let w = frame.to_world(ibl_core::warp::square_to_cosine_hemisphere(
            stream.next_2d(),
        ));
        let side = if k % 2 == 0 { 1.0 } else { -1.0 };
        let dir = w * side;
        let o = ibl_core::ray::offset_origin(p, Vec3::splat(1e-4), n, dir);
        assert!(
            !accel.occluded(&Ray::new(o, dir, f32::INFINITY)),
            "self hit at {p:?}"
        );
        // And a ray back through the surface does hit it.
        let back = Ray::new(o, -dir, f32::INFINITY);
        assert!(accel.occluded(&back) && accel.intersect(&back).is_some());
    }
}

#[test]
fn accel_is_shared_between_threads() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Accel>();
    let mut r = rng(8);
    let tris = soup(&mut r, 500, 1.0, Vec3::ZERO);
    let accel = Accel::build(&tris, &[]);
    let rays = random_rays(&mut r, 400, 1.0, Vec3::ZERO, false);
    let serial: Vec<Option<f32>> = rays
        .iter()
        .map(|ray| accel.intersect(ray).map(|h| h.t))
        .collect();
    let parallel: Vec<Option<f32>> = std::thread::scope(|s| {
        let hs: Vec<_> = rays
            .chunks(100)
            .map(|c| {
                s.spawn(|| {
                    c.iter()
                        .map(|ray| accel.intersect(ray).map(|h| h.t))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(serial, parallel);
}

#[test]
fn batched_queries_equal_single_ray_queries() {
    let mut r = rng(9);
    let tris = soup(&mut r, 3000, 1.0, Vec3::ZERO);
    let sph = spheres(&mut r, 5, 1.0, Vec3::ZERO);
    let mut rays = random_rays(&mut r, 3000, 1.0, Vec3::ZERO, true);
    rays.push(Ray::new(Vec3::ZERO, Vec3::ZERO, 1.0)); // untraceable
    // A quad (tested in a flat loop, not traversed) and rays along its shared diagonal, where
    // both triangles are hit at the same distance: both paths must pick the same one.
    let (a, b, c, d) = (
        Vec3::new(-1.0, -1.0, 0.1),
        Vec3::new(1.0, -1.0, 0.1),
        Vec3::new(1.0, 1.0, 0.1),
        Vec3::new(-1.0, 1.0, 0.1),
    );
    let quad = [[a, b, c], [a, c, d]];
    for k in 0..64 {
        let t = -0.9 + 1.8 * k as f32 / 63.0;
        rays.push(Ray::new(Vec3::new(t, t, 2.0), -Vec3::Z, f32::INFINITY));
    }
    for (t, s) in [
        (&tris[..], &sph[..]),
        (&tris[..], &[][..]),
        (&[][..], &sph[..]),
        (&quad[..], &[][..]),
        (&tris[..7], &sph[..2]),
    ] {
        let mut accel = Accel::build(t, s);
        each_kernel(&mut accel, |accel| {
            let mut out = vec![false; rays.len()];
            accel.occluded_batch(&rays, &mut out);
            let single: Vec<bool> = rays.iter().map(|ray| accel.occluded(ray)).collect();
            assert_eq!(out, single);
            assert!(single.iter().any(|&o| o) && single.iter().any(|&o| !o));
            let key = |h: Option<Hit>| h.map(|h| (h.t, h.prim, h.b1, h.b2));
            let mut hits = vec![None; rays.len()];
            accel.intersect_batch(&rays, &mut hits);
            for (ray, h) in rays.iter().zip(&hits) {
                assert_eq!(key(*h), key(accel.intersect(ray)), "{ray:?}");
            }
        });
    }
    let accel = Accel::build(&[], &[]);
    let mut out = vec![true; 3];
    accel.occluded_batch(&rays[..3], &mut out);
    assert_eq!(out, [false; 3]);
}

#[test]
fn unnormalised_directions_give_distances_in_direction_units() {
    let mut r = rng(10);
    let tris = soup(&mut r, 300, 1.0, Vec3::ZERO);
    let sph = spheres(&mut r, 10, 1.0, Vec3::ZERO);
    let accel = Accel::build(&tris, &sph);
    let mut n = 0;
    for ray in random_rays(&mut r, 500, 1.0, Vec3::ZERO, false) {
        let scaled = Ray::new(ray.o, ray.d * 3.0, f32::INFINITY);
        match (accel.intersect(&ray), accel.intersect(&scaled)) {
            (Some(a), Some(b)) => {
                assert_eq!(a.prim, b.prim);
                assert!((a.t - 3.0 * b.t).abs() <= 1e-4 * a.t.max(1.0));
                n += 1;
            }
            (None, None) => {}
            (a, b) => panic!("{a:?} vs {b:?}"),
        }
    }
    assert!(n > 50);
}

/// Monte Carlo ambient occlusion at `p` (normal +Y) with cosine-distributed occlusion rays.
fn ao_estimate(accel: &Accel, p: Vec3, n: u32) -> f64 {
    let frame = ibl_core::Frame::from_normal(Vec3::Y);
    let mut rays = Vec::with_capacity(n as usize);
    for i in 0..n {
        let mut s = ibl_core::SampleStream::from_seed(11, i);
        let d = frame.to_world(ibl_core::warp::square_to_cosine_hemisphere(s.next_2d()));
        let o = ibl_core::ray::offset_origin(p, Vec3::splat(1e-4), Vec3::Y, d);
        rays.push(Ray::new(o, d, f32::INFINITY));
    }
    let mut occ = vec![false; rays.len()];
    accel.occluded_batch(&rays, &mut occ);
    1.0 - occ.iter().filter(|&&o| o).count() as f64 / n as f64
}

#[test]
fn ambient_occlusion_matches_closed_forms() {
    // Ground plane y = 0 (two triangles, 200 units wide) and a unit sphere resting on it.
    let s = 100.0;
    let (a, b, c, d) = (
        Vec3::new(-s, 0.0, -s),
        Vec3::new(s, 0.0, -s),
        Vec3::new(s, 0.0, s),
        Vec3::new(-s, 0.0, s),
    );
    let plane = [[a, b, c], [a, c, d]];
    let r = 1.0f32;
    let sphere = [Sphere {
        center: Vec3::new(0.0, r, 0.0),
        radius: r,
    }];
    let n = 40_000;
    let sigma = |p: f64| (p * (1.0 - p) / n as f64).sqrt();
    // Open plane: nothing above it.
    let open = Accel::build(&plane, &[]);
    assert_eq!(ao_estimate(&open, Vec3::new(3.0, 0.0, -2.0), n), 1.0);
    // Next to the sphere: the cosine-weighted solid angle of a sphere whose centre is at
    // distance d_c from the point and elevation angle θ is (r/d_c)²·sin θ = r³/d_c³ here,
    // with d_c² = D² + r² for a point at distance D from the contact point.
    let accel = Accel::build(&plane, &sphere);
    for dist in [1.0f32, 1.5, 3.0] {
        let p = Vec3::new(dist, 0.0, 0.0);
        let dc = (dist * dist + r * r).sqrt() as f64;
        let want = 1.0 - (r as f64 / dc).powi(3);
        let got = ao_estimate(&accel, p, n);
        assert!(
            (got - want).abs() < 4.0 * sigma(want) + 1e-3,
            "D = {dist}: {got} vs {want}"
        );
    }
    // At the foot of a tall wall (x = 0 plane, 200 high): half the cosine-weighted hemisphere.
    let h = 200.0;
    let wall = [
        [
            Vec3::new(0.0, 0.0, -s),
            Vec3::new(0.0, h, -s),
            Vec3::new(0.0, h, s),
        ],
        [
            Vec3::new(0.0, 0.0, -s),
            Vec3::new(0.0, h, s),
            Vec3::new(0.0, 0.0, s),
        ],
    ];
    let scene: Vec<[Vec3; 3]> = plane.iter().chain(&wall).copied().collect();
    let accel = Accel::build(&scene, &[]);
    let got = ao_estimate(&accel, Vec3::new(1e-3, 0.0, 0.0), n);
    assert!((got - 0.5).abs() < 4.0 * sigma(0.5) + 2e-3, "wall: {got}");
}

#[test]
fn piles_of_identical_and_stacked_triangles_are_traced() {
    // Degenerate inputs for the builder (equal centroids, equal boxes) must still give a
    // tree the traversal's fixed stack can walk, and the right answers (tests/degenerate.rs
    // has fans, sheets and slivers too).
    let t = [
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(1.0, 0.0, -1.0),
        Vec3::new(0.0, 0.0, 1.0),
    ];
    // 2000 identical copies made obvhs' PLOC tree ~290 levels deep.
    let n = 2000;
    let same = vec![t; n];
    let stacked: Vec<[Vec3; 3]> = (0..n)
        .map(|i| t.map(|p| p + Vec3::Y * (i as f32 * 1e-3)))
        .collect();
    for (tris, top) in [(same, 0.0), (stacked, (n - 1) as f32 * 1e-3)] {
        let mut accel = Accel::build(&tris, &[]);
        each_kernel(&mut accel, |accel| {
            let down = Ray::new(Vec3::new(0.0, 50.0, 0.0), -Vec3::Y, f32::INFINITY);
            let h = accel.intersect(&down).expect("hit");
            assert!((h.t - (50.0 - top)).abs() < 1e-3, "{}", h.t);
            assert!(accel.occluded(&down));
            // Grazing and missing rays walk the whole pile.
            let side = Ray::new(Vec3::new(-5.0, 10.0, 0.0), Vec3::X, f32::INFINITY);
            let _ = accel.intersect(&side);
            let miss = Ray::new(Vec3::new(0.0, 50.0, 5.0), -Vec3::Y, f32::INFINITY);
            assert!(accel.intersect(&miss).is_none() && !accel.occluded(&miss));
        });
    }
}

#[test]
fn paired_occlusion_queries_equal_single_ones() {
    // `occluded2` interleaves two traversals (one instance per pair of ray axes) and falls
    // back to single queries for flat BVHs, spheres and untraceable rays: every case must
    // answer exactly as two `occluded` calls, on every kernel.
    let mut r = rng(12);
    for (nt, ns) in [(3000, 0), (3000, 5), (6, 0), (0, 0)] {
        let tris = soup(&mut r, nt, 1.0, Vec3::ZERO);
        let sph = spheres(&mut r, ns, 1.0, Vec3::ZERO);
        let mut accel = Accel::build(&tris, &sph);
        let mut rays = random_rays(&mut r, 4000, 1.0, Vec3::ZERO, true);
        rays[7].d = Vec3::ZERO; // untraceable
        rays[8].tmin = f32::NAN;
        let mut hits = 0;
        each_kernel(&mut accel, |accel| {
            for p in rays.chunks_exact(2) {
                let want = [accel.occluded(&p[0]), accel.occluded(&p[1])];
                assert_eq!(
                    accel.occluded2(&p[0], &p[1]),
                    want,
                    "{nt} tris, {ns} spheres: {p:?}"
                );
                hits += want.iter().filter(|&&h| h).count();
            }
        });
        if nt >= 1000 {
            assert!(hits > 100, "{nt} triangles: only {hits} hits");
        }
    }
}
