//! Ambient and reflection occlusion against closed forms.

use ibl_core::{Ray, SampleStream, Vec3};
use ibl_integrator::{Estimator, RenderOptions, World, render};
use ibl_scene::{Mode, SurfacePoint};

/// The world of a scene file's text (built in memory: no file is written).
fn scene(text: &str) -> World {
    ibl_tests::world_from_toml(text, std::path::Path::new("."))
}

/// The world's options in `mode`.
fn opts(w: &World, mode: Mode) -> RenderOptions {
    RenderOptions {
        mode,
        ..w.scene().settings.clone()
    }
}

/// Mean of `n` single-sample estimates at a surface point, and its standard error.
fn estimate(w: &World, mode: Mode, p: Vec3, n_: Vec3, wo: Vec3, n: u32) -> (f64, f64) {
    estimate_with(w, &opts(w, mode), p, n_, wo, n)
}

/// [`estimate`] with the given options.
fn estimate_with(
    w: &World,
    opts: &RenderOptions,
    p: Vec3,
    n_: Vec3,
    wo: Vec3,
    n: u32,
) -> (f64, f64) {
    let est = Estimator::new(w, opts).unwrap();
    let scene = w.scene();
    // The error bound a camera ray's hit at p carries (p itself is exact), from a ray that
    // meets nothing before the surface at p (from below the ground).
    let hit = scene.intersect(&Ray::new(p - n_, n_, 2.0)).unwrap();
    let sp = SurfacePoint {
        p,
        p_error: hit.p_error,
        ng: n_,
        ns: n_,
        uv: Default::default(),
        material: 0,
        t: 1.0,
    };
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for i in 0..n {
        // One stream per sample, as the renderer uses per camera sample (dimension 0 skipped
        // like the camera jitter).
        let mut s = SampleStream::new(11, 0, 0, i);
        s.next_2d();
        let v = est.shade(&sp, wo, &mut s).0.x as f64;
        s1 += v;
        s2 += v * v;
    }
    let mean = s1 / n as f64;
    let var = (s2 / n as f64 - mean * mean).max(0.0);
    (mean, (var / n as f64).sqrt())
}

const GROUND: &str = r#"
[[object]]
plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 1000.0 }
"#;

#[test]
fn open_plane_is_fully_unoccluded_in_every_pixel() {
    // Far from the origin and seen at a grazing angle, to exercise the ray offsets.
    let s = scene(
        r#"
[camera]
from = [10000.0, 10000.5, 10000.0]
to = [10030.0, 10000.0, 10000.0]
width = 48
height = 32
[render]
spp = 8
[[object]]
plane = { point = [10000.0, 10000.0, 10000.0], normal = [0.0, 1.0, 0.0], size = 20000.0 }
"#,
    );
    for mode in [Mode::Ao, Mode::Ro] {
        let opts = opts(&s, mode);
        let (film, stats) = render(&s, &opts).unwrap();
        let below_horizon = film.pixels.iter().filter(|p| p.w > 0.0).count();
        assert!(below_horizon > 0);
        for p in &film.pixels {
            // Every sample that hit the plane is unoccluded: RGB equals coverage exactly.
            assert_eq!(p.x, p.w, "{mode:?}: {p}");
        }
        assert!(stats.shadow_rays > 0);
    }
}

#[test]
fn sphere_on_plane_matches_the_closed_form() {
    // A sphere of radius r resting on the plane. From a ground point at distance L from the
    // sphere's centre the sphere subtends a cap with sin α = r/L whose axis is at cos β = r/L
    // from the normal, wholly above the horizon, so its projected solid angle is
    // π sin²α cos β and AO = 1 − r³/L³ (L² = D² + r² for distance D to the contact point).
    let r = 0.5f32;
    let s = scene(&format!(
        "{GROUND}\n[[object]]\nsphere = {{ center = [0.0, {r}, 0.0], radius = {r} }}\n"
    ));
    for dist in [0.3f32, 0.7, 1.5, 4.0] {
        let p = Vec3::new(dist, 0.0, 0.0);
        let l = (dist * dist + r * r).sqrt() as f64;
        let exact = 1.0 - (r as f64 / l).powi(3);
        let (m, se) = estimate(&s, Mode::Ao, p, Vec3::Y, Vec3::Y, 1 << 16);
        let tol = 4.0 * se.max(1e-4) + 1e-3;
        assert!(
            (m - exact).abs() < tol,
            "D = {dist}: AO {m} vs {exact} (se {se})"
        );
    }
}

#[test]
fn base_of_a_tall_wall_is_half_occluded() {
    let s = scene(&format!(
        "{GROUND}\n[[object]]\nplane = {{ point = [0.0, 0.0, 0.0], normal = [1.0, 0.0, 0.0], size = 100000.0 }}\n"
    ));
    let (m, se) = estimate(
        &s,
        Mode::Ao,
        Vec3::new(1e-3, 0.0, 0.0),
        Vec3::Y,
        Vec3::Y,
        1 << 16,
    );
    assert!((m - 0.5).abs() < 4.0 * se + 2e-3, "AO {m} (se {se})");
}

#[test]
fn max_distance_ignores_far_occluders() {
    // The same wall, but only hits within 1e-4 count: nothing is that close along the
    // directions that matter, so the point is (almost) open.
    let s = scene(&format!(
        "{GROUND}\n[[object]]\nplane = {{ point = [0.0, 0.0, 0.0], normal = [1.0, 0.0, 0.0], size = 100000.0 }}\n"
    ));
    let o = RenderOptions {
        max_distance: 1e-2,
        ..opts(&s, Mode::Ao)
    };
    let (m, _) = estimate_with(&s, &o, Vec3::new(1.0, 0.0, 0.0), Vec3::Y, Vec3::Y, 1 << 12);
    assert_eq!(m, 1.0);
}

/// RO at a point of the ground (normal +Y) seen from `wo`, with a wall x = `dist` (relative to
/// the point) facing it, a square of half-size `half` centred level with the point:
/// ∫ V cosⁿ(R·ω) dω / ∫ cosⁿ(R·ω) dω over the upper hemisphere (cos clamped at 0), V = 0 where
/// the ray meets the wall. A midpoint sum over equal-area cells (cos θ, φ), 1536 × 3072: the
/// integrand is smooth but for the wall's edge, and the cells the edge crosses weigh less than
/// 10⁻³ of the whole.
fn ro_beside_a_wall(n: f64, wo: glam::DVec3, dist: f64, half: f64) -> f64 {
    let r = glam::DVec3::new(-wo.x, wo.y, -wo.z);
    let (nu, nphi) = (1536, 3072);
    let (mut open, mut all) = (0.0, 0.0);
    for i in 0..nu {
        let u = (i as f64 + 0.5) / nu as f64;
        let s = (1.0 - u * u).sqrt();
        for j in 0..nphi {
            let phi = (j as f64 + 0.5) / nphi as f64 * std::f64::consts::TAU;
            let w = glam::DVec3::new(s * phi.cos(), u, s * phi.sin());
            let lobe = w.dot(r).max(0.0).powf(n);
            let t = dist / w.x;
            let blocked = w.x > 0.0 && (t * w.y).abs() <= half && (t * w.z).abs() <= half;
            all += lobe;
            if !blocked {
                open += lobe;
            }
        }
    }
    open / all
}

#[test]
fn ro_beside_a_wall_has_the_limits_it_must() {
    // No wall: open. A wall all around the +X side, with the lobe straight up: the lobe
    // cos(θ) is symmetric in x, so exactly half of it is blocked.
    let up = glam::DVec3::Y;
    assert!((ro_beside_a_wall(1.0, up, 7.0, 0.0) - 1.0).abs() < 1e-12);
    assert!((ro_beside_a_wall(1.0, up, 1e-9, 1e12) - 0.5).abs() < 1e-6);
    // Facing the wall at 45° with a sharp lobe: all blocked.
    let wo = glam::DVec3::new(-1.0, 1.0, 0.0).normalize();
    assert!(ro_beside_a_wall(1000.0, wo, 7.0, 500.0) < 1e-6);
}

#[test]
fn reflection_occlusion_open_and_facing_a_wall() {
    let s = scene(&format!(
        "{GROUND}\n[render]\nro_exponent = 10000\n[[object]]\nplane = {{ point = [2.0, 0.0, 0.0], normal = [-1.0, 0.0, 0.0], size = 1000.0 }}\n"
    ));
    // Looking at the ground from the −X side at 45°: the mirror direction heads toward +X
    // and up, straight into the wall at x = 2.
    let wo = Vec3::new(-1.0, 1.0, 0.0).normalize();
    let (m, _) = estimate(&s, Mode::Ro, Vec3::ZERO, Vec3::Y, wo, 1 << 12);
    assert!(m < 1e-3, "RO facing the wall: {m}");
    // Looking the other way, the mirror lobe sees open sky for any exponent.
    let wo = Vec3::new(1.0, 1.0, 0.0).normalize();
    for n in [1.0f32, 50.0, 10000.0] {
        let o = RenderOptions {
            ro_exponent: n,
            ..opts(&s, Mode::Ro)
        };
        let (m, se) = estimate_with(&s, &o, Vec3::new(-5.0, 0.0, 0.0), Vec3::Y, wo, 1 << 12);
        // Low exponents reach the wall 7 units away at low angles; only the sharp lobes are
        // fully open.
        if n >= 50.0 {
            assert_eq!(m, 1.0, "n = {n}");
        } else {
            // Each sample is V of one lobe direction, so the mean is RO itself and its
            // standard error comes from the sample variance; the quadrature's own error is
            // below 1e-3 (see `ro_beside_a_wall`).
            let exact = ro_beside_a_wall(n as f64, wo.as_dvec3(), 7.0, 500.0);
            assert!(
                (m - exact).abs() < 4.0 * se + 1e-3,
                "n = {n}: RO {m} (se {se}) vs {exact}"
            );
        }
    }
}

#[test]
fn images_are_identical_for_any_thread_count() {
    let s = scene(&format!(
        "[camera]\nfrom = [0.0, 1.5, 3.0]\nto = [0.0, 0.3, 0.0]\nwidth = 40\nheight = 24\n[render]\nspp = 5\n{GROUND}\n[[object]]\nsphere = {{ center = [0.0, 0.5, 0.0], radius = 0.5 }}\n"
    ));
    for mode in [Mode::Ao, Mode::Ro] {
        let mut opts = opts(&s, mode);
        opts.threads = Some(1);
        let (a, _) = render(&s, &opts).unwrap();
        opts.threads = Some(2);
        let (b, _) = render(&s, &opts).unwrap();
        opts.threads = Some(5);
        let (c, _) = render(&s, &opts).unwrap();
        assert!(
            a.pixels
                .iter()
                .zip(&b.pixels)
                .all(|(x, y)| x.to_array().map(f32::to_bits) == y.to_array().map(f32::to_bits))
        );
        assert_eq!(a, c);
        // And the image is not trivially uniform: the sphere occludes the ground.
        assert!(a.pixels.iter().any(|p| p.x < 0.5 * p.w));
    }
}

#[test]
fn tiled_occlusion_render_is_the_plain_sample_loop_bit_for_bit() {
    // The tile loop traces a group's occlusion rays two at a time (`occluded2`, on a mesh:
    // the shipped knot over a ground quad, no spheres); every pixel must still be the plain
    // mean of its samples shaded one by one, for sample counts below, at and past a group.
    let knot = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/models/knot.obj");
    let s = scene(&format!(
        "[camera]\nfrom = [0.0, 1.0, 3.5]\nto = [0.0, 0.3, 0.0]\nwidth = 24\nheight = 16\n[render]\nspp = 1\n{GROUND}\n[[object]]\nmesh = \"{knot}\"\nscale = 0.5\ntranslate = [0.0, 0.5, 0.0]\n"
    ));
    for mode in [Mode::Ao, Mode::Ro] {
        for spp in [1, 3, 4, 7] {
            let mut o = opts(&s, mode);
            o.spp = spp;
            o.threads = Some(2);
            let (film, _) = render(&s, &o).unwrap();
            let what = format!("{mode:?}, {spp} spp");
            ibl_tests::assert_is_plain_sample_loop(&film.pixels, &s, &o, &what);
            let want = &film.pixels;
            let open = want.iter().filter(|p| p.x > 0.0).count();
            let blocked = want.iter().filter(|p| p.x < p.w).count();
            // Both open and occluded samples occur: the test sees real occlusion.
            assert!(
                open > 10 && blocked > 10,
                "{mode:?}: {open} open, {blocked} blocked"
            );
        }
    }
}

/// The ground of `ground`'s material before a wall of default material at x = 2 (its top at
/// y = 1), seen from −X looking down at the ground: the ground's RO depends on how far its
/// lobe spreads up past the wall's top.
fn ground_before_a_wall(ground: ibl_scene::Material) -> ibl_scene::Scene {
    use ibl_core::Mat4;
    use ibl_scene::{CameraDesc, Material, Plane, SceneBuilder};
    let mut b = SceneBuilder::new();
    let g = b.material(ground);
    let floor = Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
        size: 20.0,
    };
    b.plane(&floor, Mat4::IDENTITY, g, "ground").unwrap();
    let w = b.material(Material::default_diffuse());
    let wall = Plane {
        point: Vec3::new(2.0, 0.0, 0.0),
        normal: -Vec3::X,
        size: 2.0,
    };
    b.plane(&wall, Mat4::IDENTITY, w, "wall").unwrap();
    b.camera(CameraDesc {
        from: Some([-2.0, 1.2, 0.0]),
        to: Some([1.0, 0.0, 0.0]),
        width: Some(24),
        height: Some(16),
        ..Default::default()
    });
    b.build().unwrap()
}

#[test]
fn reflection_occlusion_of_a_measured_material_uses_its_equivalent_phong_exponent() {
    // The shipped gold pack, given in memory as the ground's BRDF (a measured material whose
    // file is never read): its RO must be, bit for bit, that of a Phong ground of the pack's
    // equivalent exponent (docs/brdf.md), and not that of the fallback `ro_exponent`.
    let gold = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenes/materials/gold.ibrdf"
    );
    let table = ibl_brdf::load_pack(std::path::Path::new(gold)).unwrap();
    let brdf = ibl_brdf::Brdf::measured(std::sync::Arc::new(table));
    let n = brdf.phong_exponent().expect("the gold pack has a lobe");
    let measured = ibl_scene::Material::Measured {
        file: "gold (in memory)".into(),
    };
    let (measured, _) = World::builder(ground_before_a_wall(measured))
        .brdf(0, brdf)
        .build()
        .unwrap();
    let phong = |exponent: f32| {
        ibl_tests::world(ground_before_a_wall(ibl_scene::Material::Phong {
            kd: ibl_core::Rgb::ZERO,
            ks: ibl_core::Rgb::ONE,
            exponent,
            kd_texture: None,
        }))
    };
    let o = RenderOptions {
        mode: Mode::Ro,
        spp: 8,
        ..Default::default()
    };
    assert!((n - o.ro_exponent).abs() > 1.0, "gold's n = {n}");
    let bits = |w: &World| {
        let (film, _) = render(w, &o).unwrap();
        film.pixels
            .iter()
            .map(|p| p.to_array().map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    let got = bits(&measured);
    assert_eq!(got, bits(&phong(n)), "n = {n}");
    assert_ne!(got, bits(&phong(o.ro_exponent)), "n = {n}");
    // The wall occludes part of the lobe in some pixels and none in others.
    let (film, _) = render(&measured, &o).unwrap();
    assert!(film.pixels.iter().any(|p| p.w == 1.0 && p.x < 0.9));
    assert!(film.pixels.iter().any(|p| p.w == 1.0 && p.x == 1.0));
}
