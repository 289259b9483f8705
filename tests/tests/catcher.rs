//! Shadow catchers, holdouts and the background plate (issue #15), against closed forms and
//! exact identities: a sphere's shadow on a diffuse catcher under a uniform sky, the
//! invisibility of an unshadowed catcher (EXR exactly, PNG within one code), a holdout's
//! alpha against its silhouette, determinism across threads, crops and shards, bad input.

use glam::{Vec2, Vec3, Vec4};
use ibl_core::{Ray, SampleStream};
use ibl_integrator::{
    Accumulators, Control, Crop, Estimator, PixelSum, QUANTUM, RenderOptions, World, render_passes,
};
use ibl_scene::{Material, Mode, Role, Scene, SceneBuilder};
use ibl_tests::ESTIMATORS;
use std::path::Path;

fn world(text: &str, dir: &Path) -> World {
    ibl_tests::world_from_toml(text, dir)
}

fn direct(world: &World, (strategy, compensated): (ibl_scene::Strategy, bool)) -> RenderOptions {
    RenderOptions {
        mode: Mode::Direct,
        strategy,
        compensated,
        ..world.scene().settings.clone()
    }
}

/// A uniform white sky, a diffuse catcher floor (y = 0) and `objects` (scene-file tables).
fn floor_scene(objects: &str) -> String {
    format!(
        r#"
[environment]
constant = [1.0, 1.0, 1.0]

[[object]]
plane = {{ point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 400.0 }}
material = {{ type = "diffuse", albedo = [0.5, 0.5, 0.5] }}
role = "catcher"
{objects}
"#
    )
}

/// A sphere table of radius `r` at `c`, with `role`.
fn sphere(c: [f32; 3], r: f32, role: &str) -> String {
    format!(
        "[[object]]\nsphere = {{ center = [{}, {}, {}], radius = {r} }}\nrole = \"{role}\"\n",
        c[0], c[1], c[2]
    )
}

/// The shadow of the floor point (x, 0, z) from `n` camera samples of one estimator: the
/// ratio of the exact sums, and its standard error (delta method over the samples).
fn shadow_at(world: &World, o: &RenderOptions, x: f32, z: f32, n: u32) -> (f64, f64) {
    let est = Estimator::new(world, o).unwrap();
    // From just above the floor (below every sphere), straight down.
    let ray = Ray::new(Vec3::new(x, 0.25, z), -Vec3::Y, f32::INFINITY);
    let sp = world.scene().intersect(&ray).expect("the floor is below");
    assert_eq!(world.scene().role(sp.material), Role::Catcher);
    let (mut total, mut pairs) = (PixelSum::default(), Vec::new());
    for i in 0..n {
        let mut s = SampleStream::new(o.seed, 3, 5, i);
        s.next_2d();
        let mut one = PixelSum::default();
        est.add_hit(&sp, -ray.d, &mut s, &mut one);
        assert_eq!((one.catchers, one.hits, one.rgb), (1, 0, [0; 3]));
        let q = |v: i128| v as f64 * QUANTUM;
        pairs.push((q(one.catcher.lit), q(one.catcher.unshadowed)));
        total.merge(&one);
    }
    let r = total.catcher.shadow64();
    let mean_b = pairs.iter().map(|p| p.1).sum::<f64>() / f64::from(n);
    let var = pairs.iter().map(|p| (p.0 - r * p.1).powi(2)).sum::<f64>() / f64::from(n - 1);
    (r, (var / f64::from(n)).sqrt() / mean_b)
}

/// Projected solid angle over π of a sphere of radius `r` centred at `c` seen from the floor
/// point `p` (wholly above its horizon): (r/d)²·cos θ.
fn blocked(c: Vec3, r: f32, p: Vec3) -> f64 {
    let v = (c - p).as_dvec3();
    let d = v.length();
    (f64::from(r) / d).powi(2) * (v.y / d)
}

#[test]
fn a_sphere_shadows_the_catcher_by_its_projected_solid_angle() {
    let dir = tempfile::tempdir().unwrap();
    let (c, r) = (Vec3::new(0.0, 2.0, 0.0), 1.0);
    let w = world(&floor_scene(&sphere(c.into(), r, "visible")), dir.path());
    let below = world(
        &floor_scene(&sphere([0.0, -2.0, 0.0], r, "visible")),
        dir.path(),
    );
    for est in ESTIMATORS {
        let o = direct(&w, est);
        for x in [0.0f32, 0.7, 1.5, 3.0, 6.0] {
            let (got, sigma) = shadow_at(&w, &o, x, 0.4, 2048);
            let want = 1.0 - blocked(c, r, Vec3::new(x, 0.0, 0.4));
            assert!(
                (got - want).abs() <= 5.0 * sigma + 2e-4,
                "{est:?} at x = {x}: shadow {got} vs {want} (σ {sigma})"
            );
            // Below the floor the sphere is under every floor point's horizon: exactly 1.
            let (under, _) = shadow_at(&below, &direct(&below, est), x, 0.4, 64);
            assert_eq!(under, 1.0, "{est:?} at x = {x}");
        }
    }
}

#[test]
fn a_holdouts_shadow_is_the_photographs_own() {
    // A synthetic sphere on one side, a second sphere on the other as a holdout or as a
    // synthetic object: the holdout blocks light in both sums (its shadow is in the plate
    // already), a synthetic one only in the lit sum.
    let dir = tempfile::tempdir().unwrap();
    let (s, h, r) = (Vec3::new(-3.0, 2.0, 0.0), Vec3::new(3.0, 2.0, 0.0), 1.0);
    let objects = |role: &str| sphere(s.into(), r, "visible") + &sphere(h.into(), r, role);
    let with_holdout = world(&floor_scene(&objects("holdout")), dir.path());
    let both_synthetic = world(&floor_scene(&objects("visible")), dir.path());
    let holdout_alone = world(&floor_scene(&sphere(h.into(), r, "holdout")), dir.path());
    let p = Vec3::new(0.0, 0.0, 0.4);
    let (bs, bh) = (blocked(s, r, p), blocked(h, r, p));
    for est in [ESTIMATORS[0], ESTIMATORS[3]] {
        let (got, sigma) = shadow_at(&with_holdout, &direct(&with_holdout, est), 0.0, 0.4, 4096);
        let want = (1.0 - bs - bh) / (1.0 - bh);
        assert!(
            (got - want).abs() <= 5.0 * sigma + 2e-4,
            "{est:?}: {got} vs {want}"
        );
        let (got, sigma) = shadow_at(
            &both_synthetic,
            &direct(&both_synthetic, est),
            0.0,
            0.4,
            4096,
        );
        let want = 1.0 - bs - bh;
        assert!(
            (got - want).abs() <= 5.0 * sigma + 2e-4,
            "{est:?}: {got} vs {want}"
        );
        let o = direct(&holdout_alone, est);
        for x in [0.0, 2.0, 3.0] {
            assert_eq!(shadow_at(&holdout_alone, &o, x, 0.4, 256).0, 1.0, "x = {x}");
        }
    }
}

/// A catcher floor, a diffuse sphere on it lit by a directional light under a black sky,
/// a 48×32 plate `plate.png`.
const INSERT: &str = r#"
[camera]
from = [0.0, 3.0, 6.0]
to = [0.0, 0.5, 0.0]
fov_y = 40.0
width = 48
height = 32
background = "plate.png"

[render]
mode = "direct"
spp = 8

[environment]
constant = [0.0, 0.0, 0.0]

[[light]]
type = "directional"
direction = [0.5, 1.0, -0.8]
irradiance = [3.0, 3.0, 3.0]

[[object]]
plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 100.0 }
role = "catcher"

[[object]]
sphere = { center = [0.0, 1.0, 0.0], radius = 0.5 }
material = { type = "diffuse", albedo = [0.7, 0.5, 0.3] }
"#;

/// A plate of distinct 8-bit codes per pixel.
fn write_plate(path: &Path, w: u32, h: u32) -> image::RgbImage {
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([
            (x * 5 + 3) as u8,
            (y * 7 + 20) as u8,
            ((x + y) * 3 + 60) as u8,
        ])
    });
    img.save(path).unwrap();
    img
}

fn sums(world: &World, o: &RenderOptions, acc: Accumulators) -> Accumulators {
    let est = Estimator::new(world, o).unwrap();
    render_passes(&est, o, acc, &Control::default()).unwrap().0
}

#[test]
fn an_unshadowed_catcher_shows_the_plate_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let plate_codes = write_plate(&dir.path().join("plate.png"), 48, 32);
    let w = world(INSERT, dir.path());
    let plate = w.plate().expect("the scene's plate is loaded").clone();
    let o = w.scene().settings.clone();
    let acc = sums(&w, &o, Accumulators::new(48, 32).unwrap());
    let cut = acc.to_film();
    let beauty = acc.to_film_over(Some(&plate)).unwrap();
    assert_eq!(ibl_integrator::render(&w, &o).unwrap().0, beauty);
    let (mut clear, mut umbra) = (0, 0);
    for (i, (c, b)) in cut.pixels.iter().zip(&beauty.pixels).enumerate() {
        if c.w == 0.0 {
            // Unshadowed floor and sky: transparent black, and the plate bit for bit.
            assert_eq!(c.truncate(), Vec3::ZERO, "pixel {i}");
            assert_eq!(*b, plate.pixels[i], "pixel {i}");
            clear += 1;
        }
        if c.w == 1.0 && c.truncate() == Vec3::ZERO {
            // The floor in the sphere's umbra: opaque black, the plate times shadow 0.
            assert_eq!(*b, Vec4::new(0.0, 0.0, 0.0, 1.0), "pixel {i}");
            umbra += 1;
        }
    }
    assert!(clear > 48 * 32 / 2, "{clear} clear pixels");
    assert!(umbra > 0, "the umbra is in view");
    // The beauty as a PNG: the clear pixels are the plate's codes within one.
    let png = dir.path().join("beauty.png");
    let image = beauty.clone().into_image().unwrap();
    ibl_image::write(&png, &image, &Default::default()).unwrap();
    let back = image::open(&png).unwrap().to_rgb8();
    for (i, c) in cut.pixels.iter().enumerate() {
        if c.w == 0.0 {
            let (x, y) = (i as u32 % 48, i as u32 / 48);
            let (a, b) = (back.get_pixel(x, y).0, plate_codes.get_pixel(x, y).0);
            for k in 0..3 {
                assert!(a[k].abs_diff(b[k]) <= 1, "({x}, {y}): {a:?} vs {b:?}");
            }
        }
    }
}

#[test]
fn catcher_renders_are_bit_identical_across_threads_crops_and_shards() {
    let dir = tempfile::tempdir().unwrap();
    write_plate(&dir.path().join("plate.png"), 48, 32);
    let text = format!("{INSERT}{}", sphere([1.2, 0.4, 0.6], 0.4, "holdout"));
    let w = world(&text, dir.path());
    let mut o = w.scene().settings.clone();
    o.threads = Some(1);
    let one = sums(&w, &o, Accumulators::new(48, 32).unwrap());
    assert!((0..32).any(|y| (0..48).any(|x| one.get(x, y).catchers > 0)));
    o.threads = Some(3);
    assert_eq!(sums(&w, &o, Accumulators::new(48, 32).unwrap()), one);
    // A crop is the same pixels (sums and plated film).
    let crop = Crop {
        x0: 7,
        y0: 5,
        x1: 40,
        y1: 29,
    };
    let part = sums(&w, &o, Accumulators::window(48, 32, crop, 0).unwrap());
    let (full, cropped) = (
        one.to_film_over(w.plate()).unwrap(),
        part.to_film_over(w.plate()).unwrap(),
    );
    for y in 0..crop.height() {
        for x in 0..crop.width() {
            assert_eq!(part.get(x, y), one.get(crop.x0 + x, crop.y0 + y));
            assert_eq!(cropped.at(x, y), full.at(crop.x0 + x, crop.y0 + y));
        }
    }
    // Samples 0..3 and 3..8 merged are samples 0..8.
    let mut first = RenderOptions {
        spp: 3,
        ..o.clone()
    };
    let mut a = sums(&w, &first, Accumulators::new(48, 32).unwrap());
    first.spp = 8;
    let b = sums(
        &w,
        &first,
        Accumulators::window(48, 32, Crop::full(48, 32), 3).unwrap(),
    );
    a.merge(&b).unwrap();
    assert_eq!(a, one);
}

#[test]
fn a_holdouts_alpha_is_its_coverage_and_hides_what_is_behind() {
    // A holdout sphere on the camera's axis in front of a lit wall, a synthetic sphere
    // behind it: alpha is 1 − the holdout's circular silhouette's share of each pixel.
    let dir = tempfile::tempdir().unwrap();
    let base = r#"
[camera]
from = [0.0, 0.0, 5.0]
to = [0.0, 0.0, 0.0]
fov_y = 40.0
width = 64
height = 64

[render]
mode = "direct"
spp = 64

[[object]]
plane = { point = [0.0, 0.0, -3.0], normal = [0.0, 0.0, 1.0], size = 100.0 }

[[object]]
sphere = { center = [0.0, 0.0, -1.5], radius = 0.5 }
"#;
    let text = format!("{base}{}", sphere([0.0, 0.0, 0.0], 1.0, "holdout"));
    let w = world(&text, dir.path());
    let o = w.scene().settings.clone();
    let film = sums(&w, &o, Accumulators::new(64, 64).unwrap()).to_film();
    // The silhouette: a circle of radius tan(asin(r/D)) on the image plane at distance 1.
    let step = 2.0 * (20f64.to_radians()).tan() / 64.0;
    let rho = (1f64 / 5.0).asin().tan() / step;
    let covered = |x: f64, y: f64| (x - 32.0).powi(2) + (y - 32.0).powi(2) < rho * rho;
    let coverage = |px: u32, py: u32| {
        let n = 128;
        let mut k = 0;
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (
                    f64::from(px) + (f64::from(i) + 0.5) / f64::from(n),
                    f64::from(py) + (f64::from(j) + 0.5) / f64::from(n),
                );
                k += u32::from(covered(x, y));
            }
        }
        f64::from(k) / f64::from(n * n)
    };
    let (mut inside, mut edge, mut total) = (0, 0, 0.0);
    for y in 0..64 {
        for x in 0..64 {
            let p = film.at(x, y);
            let c = coverage(x, y);
            total += 1.0 - f64::from(p.w);
            if c == 1.0 {
                assert_eq!(p, Vec4::ZERO, "({x}, {y}): wholly held out");
                inside += 1;
            } else if c == 0.0 {
                assert_eq!(p.w, 1.0, "({x}, {y}): the wall");
            } else {
                let sigma = (c * (1.0 - c) / 64.0).sqrt();
                let a = f64::from(p.w);
                assert!(
                    (a - (1.0 - c)).abs() <= 5.0 * sigma + 0.01,
                    "({x}, {y}): alpha {a} vs 1 − {c}"
                );
                edge += 1;
            }
        }
    }
    assert!(
        inside > 700 && edge > 50,
        "{inside} inside, {edge} on the edge"
    );
    let area = std::f64::consts::PI * rho * rho;
    assert!((total - area).abs() < 0.01 * area, "{total} vs {area}");
    // Without the holdout the centre pixel sees the synthetic sphere it hides.
    let unheld = Scene::from_toml_str(base, dir.path()).unwrap();
    let hit = unheld
        .intersect(&unheld.camera.ray(32, 32, Vec2::splat(0.5)))
        .unwrap();
    assert!((hit.t - 5.0).abs() < 2.0 && hit.p.z > -1.5, "{:?}", hit.p);
}

#[test]
fn bad_roles_modes_and_plates_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let text = floor_scene("").replace("\"catcher\"", "\"shiny\"");
    let e = format!(
        "{:#}",
        Scene::from_toml_str(&text, dir.path()).err().unwrap()
    );
    assert!(
        e.contains("shiny") && e.contains("role") && e.contains("holdout"),
        "{e}"
    );
    // A catcher in AO mode is an error naming the mode key.
    let w = world(
        &floor_scene(&sphere([0.0, 1.0, 0.0], 0.5, "visible")),
        dir.path(),
    );
    for mode in [Mode::Ao, Mode::Ro] {
        let o = RenderOptions {
            mode,
            ..w.scene().settings.clone()
        };
        let e = format!("{:#}", Estimator::new(&w, &o).err().unwrap());
        assert!(e.contains("[render] mode") && e.contains("catcher"), "{e}");
    }
    // A plate that is missing, or not an image.
    let text = format!(
        "[camera]\nbackground = \"nowhere.png\"\n{}",
        floor_scene("")
    );
    let e = format!(
        "{:#}",
        Scene::from_toml_str(&text, dir.path()).err().unwrap()
    );
    assert!(e.contains("nowhere.png"), "{e}");
    std::fs::write(dir.path().join("junk.png"), b"not a png").unwrap();
    let text = text.replace("nowhere.png", "junk.png");
    let e = format!(
        "{:#}",
        Scene::from_toml_str(&text, dir.path()).err().unwrap()
    );
    assert!(e.contains("junk.png"), "{e}");
    // The builder refuses a role for a material that does not exist.
    let mut b = SceneBuilder::new();
    let m = b.material(Material::default_diffuse());
    assert!(b.role(m, Role::Holdout).is_ok());
    assert!(b.role(m + 1, Role::Catcher).is_err());
}

#[test]
fn the_insert_scene_has_its_plates_camera() {
    let scene = Scene::load(&ibl_tests::repo_root().join("scenes/insert.toml")).unwrap();
    let c = ibl_assets::plate::INSERT_CAMERA;
    let want = ibl_scene::Camera::look_at(
        c.from.into(),
        c.to.into(),
        Vec3::Y,
        c.fov_y,
        c.width as u32,
        c.height as u32,
    )
    .unwrap();
    assert_eq!(
        scene.camera.ray(17, 9, Vec2::splat(0.5)),
        want.ray(17, 9, Vec2::splat(0.5))
    );
    assert_eq!((scene.camera.width, scene.camera.height), (480, 270));
    assert!(scene.has_stand_ins());
    assert!(
        scene
            .background
            .as_ref()
            .unwrap()
            .ends_with("plates/insert.png")
    );
}
