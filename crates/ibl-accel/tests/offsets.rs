//! Secondary rays started with `offset_origin` from the error-bounded hit points of
//! `triangle_hit_point` / `sphere_hit_point` never hit the surface they leave, over random
//! tilted, sliver, huge, tiny and far triangles and off-centre spheres, at grazing and steep
//! angles, on both sides; and rays back into the surface do hit it (the offsets are not huge).

use glam::Vec3;
use ibl_accel::{Accel, Kernel, PrimRef, Sphere, TRIANGLE_MARGIN_ROUNDOFFS};
use ibl_accel::{sphere_hit_point, triangle_hit_point};
use ibl_core::ray::{UNIT_ROUNDOFF, gamma, offset_origin};
use ibl_core::{Frame, Ray};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

fn rand_vec(r: &mut Pcg64) -> Vec3 {
    Vec3::new(
        r.random_range(-1.0..1.0),
        r.random_range(-1.0..1.0),
        r.random_range(-1.0..1.0),
    )
}

/// A direction leaving the surface with normal `n` on side `side` (±1): half of them grazing
/// (cos θ down to 10⁻⁴), half cosine-ish.
fn leaving(r: &mut Pcg64, n: Vec3, side: f32) -> Vec3 {
    let cos: f32 = if r.random::<bool>() {
        10f32.powf(r.random_range(-4.0..0.0))
    } else {
        r.random_range(0.01..1.0)
    };
    let phi = r.random_range(0.0..std::f32::consts::TAU);
    let sin = (1.0 - cos * cos).sqrt();
    Frame::from_normal(n * side).to_world(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos))
}

fn each_kernel(accel: &mut Accel, mut f: impl FnMut(&Accel)) {
    for k in [Kernel::Scalar, Kernel::Avx2] {
        if accel.set_kernel(k) {
            f(accel);
        } else {
            eprintln!("NOTICE: no {k:?} kernel on this CPU (AVX2 + FMA); checked the others only");
        }
    }
}

#[test]
fn rays_leaving_triangles_never_hit_them() {
    let mut r = Pcg64::seed_from_u64(12);
    let (mut tested, mut back_hits) = (0, 0);
    for k in 0..400 {
        let size = 10f32.powf(r.random_range(-2.0..3.0));
        let far = if k % 3 == 0 {
            0.0
        } else {
            10f32.powf(r.random_range(0.0..4.3))
        };
        let c = rand_vec(&mut r) * far;
        // A quarter are slivers up to 100:1.
        let aspect = if k % 4 == 0 {
            10f32.powf(r.random_range(0.0..2.0))
        } else {
            1.0
        };
        let (a, b) = (c + rand_vec(&mut r) * size, c + rand_vec(&mut r) * size);
        let v = [a, b, (a + b) * 0.5 + rand_vec(&mut r) * (size / aspect)];
        let e = (v[1] - v[0]).cross(v[2] - v[0]);
        if e.length() == 0.0 || !e.is_finite() {
            continue;
        }
        let ng = e.normalize();
        let mut accel = Accel::build(&[v], &[]);
        let two_area = e.length();
        let mut cases = Vec::new();
        for _ in 0..40 {
            let (mut b1, mut b2): (f32, f32) = (r.random(), r.random());
            if b1 + b2 > 1.0 {
                (b1, b2) = (1.0 - b1, 1.0 - b2);
            }
            let side = if r.random::<bool>() { 1.0 } else { -1.0 };
            cases.push((b1, b2, leaving(&mut r, ng, side)));
        }
        each_kernel(&mut accel, |accel| {
            for &(b1, b2, d) in &cases {
                let (p, p_error) = triangle_hit_point(&v, b1, b2);
                let o = offset_origin(p, p_error, ng, d);
                assert!(
                    !accel.occluded(&Ray::new(o, d, f32::INFINITY)),
                    "self hit: {v:?} at ({b1}, {b2}) toward {d}"
                );
                // A tenth of the intersector margin suffices too: the margin is not tuned to
                // the edge of what these cases need.
                let b0 = 1.0 - b1 - b2;
                let rounding =
                    gamma(7) * ((v[0] * b0).abs() + (v[1] * b1).abs() + (v[2] * b2).abs());
                let r2 = v
                    .iter()
                    .map(|q| (*q - p).length_squared())
                    .fold(0.0, f32::max);
                let margin =
                    TRIANGLE_MARGIN_ROUNDOFFS * UNIT_ROUNDOFF * r2.sqrt() * (1.0 + r2 / two_area);
                let lean = offset_origin(p, rounding + Vec3::splat(0.1 * margin), ng, d);
                assert!(
                    !accel.occluded(&Ray::new(lean, d, f32::INFINITY)),
                    "self hit with a tenth of the margin: {v:?} at ({b1}, {b2}) toward {d}"
                );
                // Back through the surface: a hit, when the offset is small against the
                // triangle and the point is well inside it.
                let cos = d.dot(ng).abs();
                let lateral = (o - p).length() / cos;
                if b0.min(b1).min(b2) > 0.05 && lateral < 1e-3 * size / aspect {
                    assert!(accel.occluded(&Ray::new(o, -d, f32::INFINITY)), "{v:?}");
                    back_hits += 1;
                }
                tested += 1;
            }
        });
    }
    assert!(tested > 10_000 && back_hits > 1_000, "{tested} {back_hits}");
}

#[test]
fn rays_leaving_spheres_hit_them_only_from_inside() {
    let mut r = Pcg64::seed_from_u64(13);
    let mut tested = 0;
    for k in 0..300 {
        let radius = 10f32.powf(r.random_range(-2.0..3.0));
        let far = if k % 3 == 0 {
            0.0
        } else {
            10f32.powf(r.random_range(0.0..4.3))
        };
        let center = rand_vec(&mut r) * far;
        let mut accel = Accel::build(&[], &[Sphere { center, radius }]);
        // Hit points of rays from far away (so that `o + t·d` is off the sphere by a lot).
        let mut cases = Vec::new();
        for _ in 0..30 {
            let n = rand_vec(&mut r).normalize();
            let eye = center + n * radius * 10f32.powf(r.random_range(0.5..4.0));
            let target = center + rand_vec(&mut r) * (0.9 * radius);
            let side = if r.random::<bool>() { 1.0 } else { -1.0 };
            cases.push((
                Ray::new(eye, (target - eye).normalize(), f32::INFINITY),
                side,
            ));
        }
        each_kernel(&mut accel, |accel| {
            for (ray, side) in &cases {
                let Some(hit) = accel.intersect(ray) else {
                    continue;
                };
                assert_eq!(hit.prim, PrimRef::Sphere(0));
                let (p, p_error, n) = sphere_hit_point(center, radius, ray.at(hit.t));
                let d = leaving(&mut Pcg64::seed_from_u64(tested), n, *side);
                let o = offset_origin(p, p_error, n, d);
                let h = accel.intersect(&Ray::new(o, d, f32::INFINITY));
                if *side > 0.0 {
                    assert!(
                        h.is_none(),
                        "self hit leaving {center} r {radius} at {p} toward {d}"
                    );
                } else {
                    // From inside, the far side: the chord 2r·cos θ, not a hit next to p.
                    let chord = 2.0 * radius * d.dot(-n);
                    let h = h.expect("a ray into a sphere leaves it");
                    assert!(h.t > 0.5 * chord, "t {} vs chord {chord}", h.t);
                }
                tested += 1;
            }
        });
    }
    assert!(tested > 5_000, "{tested}");
}
