//! Passes (AOVs) against exact identities: a plane's albedo, normal, depth and position where
//! one material covers the pixel; diffuse + specular = the beauty of synthetic objects (Phong
//! with both lobes, a measured table, every strategy); the beauty unchanged by the passes;
//! every pass bit-identical across thread counts, crops and sample shards.

use glam::{Mat4, Vec2, Vec3};
use ibl_brdf::{Brdf, InOutTable, Table, Tabulated};
use ibl_core::Rgb;
use ibl_integrator::{
    Accumulators, AovPlanes, AovSet, Control, Crop, Estimator, RenderOptions, World, render_passes,
};
use ibl_scene::{CameraDesc, Material, Mode, Plane, SceneBuilder, Strategy, Texture};
use std::sync::Arc;

const FIRST_HIT: &str = "albedo,normal,depth,position";
const EVERY: &str = "albedo,normal,depth,position,diffuse,specular";

fn aovs(list: &str) -> AovSet {
    AovSet::parse(list).unwrap()
}

/// Renders `world` with `opts` into `acc` (fresh sums with the options' passes by default).
fn run(world: &World, opts: &RenderOptions, acc: Option<Accumulators>) -> Accumulators {
    let cam = &world.scene().camera;
    let acc = acc.unwrap_or_else(|| {
        Accumulators::new(cam.width, cam.height)
            .unwrap()
            .with_aovs(opts.aovs)
            .unwrap()
    });
    let est = Estimator::new(world, opts).unwrap();
    render_passes(&est, opts, acc, &Control::default())
        .unwrap()
        .0
}

fn plane_of(planes: &[AovPlanes], aov: ibl_scene::Aov) -> &[Vec<f32>] {
    &planes
        .iter()
        .find(|p| p.aov == aov)
        .expect("rendered")
        .planes
}

/// A plane z = 0 filling the view of a camera 5 units in front of it, material `m`.
fn wall_scene(m: Material, textures: Vec<Texture>) -> ibl_scene::Scene {
    let mut b = SceneBuilder::new();
    for t in textures {
        b.texture(t);
    }
    let id = b.material(m);
    let plane = Plane {
        point: Vec3::ZERO,
        normal: Vec3::Z,
        size: 40.0,
    };
    b.plane(&plane, Mat4::IDENTITY, id, "wall").unwrap();
    b.camera(CameraDesc {
        from: Some([0.0, 0.0, 5.0]),
        to: Some([0.0, 0.0, 0.0]),
        width: Some(12),
        height: Some(8),
        ..Default::default()
    });
    b.build().unwrap()
}

fn wall(m: Material, textures: Vec<Texture>) -> World {
    let (world, _) = World::builder(wall_scene(m, textures))
        .environment(ibl_envmap::EnvMap::constant(Rgb::splat(1.0)))
        .build()
        .unwrap();
    world
}

fn direct(list: &str, spp: u32) -> RenderOptions {
    RenderOptions {
        mode: Mode::Direct,
        spp,
        aovs: aovs(list),
        ..Default::default()
    }
}

#[test]
fn a_plane_facing_the_camera_has_its_albedo_normal_depth_and_position() {
    let texel = Rgb::new(0.5, 0.25, 1.0);
    let tex = || vec![Texture::new(1, 1, vec![texel]).unwrap()];
    let (kd, ks) = (Rgb::new(0.6, 0.4, 0.2), Rgb::new(0.25, 0.125, 0.5));
    let cases = [
        (
            Material::Diffuse {
                albedo: kd,
                texture: None,
            },
            vec![],
            kd,
        ),
        (
            Material::Diffuse {
                albedo: kd,
                texture: Some(0),
            },
            tex(),
            kd * texel,
        ),
        // Phong: kd + ks, its albedo at normal incidence (the lobe integrates to ks there).
        (
            Material::Phong {
                kd,
                ks,
                exponent: 30.0,
                kd_texture: None,
            },
            vec![],
            kd + ks,
        ),
        (
            Material::Phong {
                kd,
                ks,
                exponent: 30.0,
                kd_texture: Some(0),
            },
            tex(),
            kd * texel + ks,
        ),
    ];
    for (m, textures, want) in cases {
        let world = wall(m.clone(), textures);
        for mode in [Mode::Direct, Mode::Ao] {
            let opts = RenderOptions {
                mode,
                ..direct(FIRST_HIT, 5)
            };
            let acc = run(&world, &opts, None);
            let planes = acc.aov_planes();
            let cam = &world.scene().camera;
            for y in 0..acc.height() {
                for x in 0..acc.width() {
                    let i = (y * acc.width() + x) as usize;
                    let at = |aov, c: usize| plane_of(&planes, aov)[c][i];
                    use ibl_scene::Aov::*;
                    assert_eq!(acc.get(x, y).hits, 5, "the wall covers every pixel");
                    let albedo = Rgb::new(at(Albedo, 0), at(Albedo, 1), at(Albedo, 2));
                    assert_eq!(albedo, want, "{m:?} ({x}, {y})");
                    let normal = Vec3::new(at(Normal, 0), at(Normal, 1), at(Normal, 2));
                    assert_eq!(normal, Vec3::Z, "({x}, {y})");
                    assert_eq!(at(Depth, 0), 5.0, "({x}, {y})");
                    // The mean hit lies in the pixel's footprint on the plane, z = 0 exactly.
                    let corner = |j: Vec2| {
                        let r = cam.ray(x, y, j);
                        r.o + r.d * (-r.o.z / r.d.z)
                    };
                    let (a, b) = (corner(Vec2::ZERO), corner(Vec2::ONE));
                    let (lo, hi) = (a.min(b), a.max(b));
                    let p = Vec3::new(at(Position, 0), at(Position, 1), at(Position, 2));
                    assert_eq!(p.z, 0.0);
                    let slack = 1e-5;
                    assert!(
                        p.x >= lo.x - slack && p.x <= hi.x + slack,
                        "({x}, {y}): {p} outside {lo}..{hi}"
                    );
                    assert!(p.y >= lo.y - slack && p.y <= hi.y + slack, "({x}, {y})");
                }
            }
        }
    }
}

#[test]
fn a_measured_tables_albedo_is_its_albedo_at_normal_incidence() {
    // A Lambertian table of albedo a: its normal-incidence albedo is a (to the estimate's
    // error, far below 1 %).
    let a = Rgb::new(0.7, 0.5, 0.3);
    let table = InOutTable::from_fn([16, 32, 16, 1], |_, _| a / std::f32::consts::PI).unwrap();
    let brdf = Brdf::measured(Arc::new(Tabulated::new(Table::InOut(table))));
    let scene = wall_scene(
        Material::Measured {
            file: "lambert (in memory)".into(),
        },
        vec![],
    );
    let (world, _) = World::builder(scene)
        .environment(ibl_envmap::EnvMap::constant(Rgb::splat(1.0)))
        .brdf(0, brdf)
        .build()
        .unwrap();
    let acc = run(&world, &direct("albedo", 2), None);
    let planes = acc.aov_planes();
    let albedo = plane_of(&planes, ibl_scene::Aov::Albedo);
    for c in 0..3 {
        assert!(albedo[c].iter().all(|&v| v == albedo[c][0]), "constant");
        assert!(
            (albedo[c][0] - a[c]).abs() < 5e-3 * a[c],
            "{c}: {}",
            albedo[c][0]
        );
    }
}

/// Glossy and diffuse objects on a Phong floor under a sky and a sun, the environment hidden
/// (so that every pixel's colour is its objects' light): 37×23 so that crops cut tiles.
fn objects(measured: bool) -> World {
    let toml = "[camera]\nfrom = [0.0, 1.0, 4.0]\nto = [0.0, 0.5, 0.0]\nwidth = 37\nheight = 23\n\
        [render]\nmode = \"direct\"\nspp = 6\n\
        [environment]\nconstant = [0.8, 0.9, 1.0]\nhide = true\n\
        [[light]]\ntype = \"sun\"\ndirection = [0.3, 1.0, 0.2]\nangular_radius = 5.0\nradiance = [500.0, 480.0, 450.0]\n\
        [[object]]\nsphere = { center = [-0.7, 0.6, 0.0], radius = 0.6 }\n\
        material = { type = \"phong\", kd = [0.4, 0.3, 0.2], ks = [0.3, 0.3, 0.3], exponent = 40.0 }\n\
        [[object]]\nsphere = { center = [0.7, 0.5, 0.0], radius = 0.5 }\n\
        material = { type = \"diffuse\", albedo = [0.2, 0.6, 0.3] }\n\
        [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 8.0 }\n\
        material = { type = \"phong\", kd = [0.5, 0.5, 0.5], ks = [0.2, 0.1, 0.05], exponent = 8.0 }\n";
    let scene = ibl_scene::Scene::from_toml_str(toml, std::path::Path::new(".")).unwrap();
    let mut b = World::builder(scene);
    if measured {
        // The shipped gold pack as the floor's BRDF.
        let gold = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenes/materials/gold.ibrdf"
        );
        let table = ibl_brdf::load_pack(std::path::Path::new(gold)).unwrap();
        b = b.brdf(2, Brdf::measured(Arc::new(table)));
    }
    b.build().unwrap().0
}

#[test]
fn diffuse_plus_specular_is_the_beauty_and_the_beauty_is_unchanged() {
    for measured in [false, true] {
        let world = objects(measured);
        for strategy in [
            Strategy::Brdf,
            Strategy::Env,
            Strategy::Mis,
            Strategy::Product,
        ] {
            let opts = RenderOptions {
                strategy,
                compensated: strategy.can_compensate(),
                ..direct(EVERY, 6)
            };
            let acc = run(&world, &opts, None);
            let beauty_only = RenderOptions {
                aovs: AovSet::EMPTY,
                ..opts.clone()
            };
            let plain = run(&world, &beauty_only, None);
            let film = acc.to_film();
            assert_eq!(
                film,
                plain.to_film(),
                "{strategy:?}: passes changed the beauty"
            );
            let planes = acc.aov_planes();
            let d = plane_of(&planes, ibl_scene::Aov::Diffuse);
            let s = plane_of(&planes, ibl_scene::Aov::Specular);
            let (mut both, mut lit) = (0, 0);
            for (i, p) in film.pixels.iter().enumerate() {
                for c in 0..3 {
                    let sum = d[c][i] + s[c][i];
                    // Each term splits to within an ulp; the sums then round separately.
                    assert!(
                        (sum - p[c]).abs() <= 1e-5 * p[c].abs() + 1e-7,
                        "{strategy:?} measured={measured} pixel {i} channel {c}: {} + {} vs {}",
                        d[c][i],
                        s[c][i],
                        p[c]
                    );
                    assert!(d[c][i] >= 0.0 && s[c][i] >= 0.0);
                }
                lit += usize::from(p.x > 1e-3);
                both += usize::from(d[0][i] > 1e-3 && s[0][i] > 1e-3);
            }
            // Not vacuous: most pixels are lit, and Phong shows both lobes.
            assert!(lit > film.pixels.len() / 2, "{lit}");
            assert!(both > 20, "{strategy:?}: {both} pixels with both lobes");
        }
    }
}

#[test]
fn a_measured_table_is_all_specular_and_a_diffuse_one_all_diffuse() {
    let world = objects(true);
    let acc = run(&world, &direct("diffuse,specular", 4), None);
    let planes = acc.aov_planes();
    let d = plane_of(&planes, ibl_scene::Aov::Diffuse);
    let s = plane_of(&planes, ibl_scene::Aov::Specular);
    let film = acc.to_film();
    let cam = &world.scene().camera;
    let (mut floor, mut green) = (0, 0);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let i = (y * cam.width + x) as usize;
            // What the pixel's centre ray hits: wholly the floor (gold) or the diffuse sphere
            // when its four corner rays agree.
            let ids: Vec<Option<u32>> = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                .iter()
                .map(|&(u, v)| {
                    let r = cam.ray(x, y, Vec2::new(u, v) * 0.999);
                    world.scene().intersect(&r).map(|sp| sp.material)
                })
                .collect();
            if ids.iter().all(|m| *m == Some(2)) && film.pixels[i].x > 1e-3 {
                assert_eq!(d[0][i], 0.0, "gold floor pixel ({x}, {y})");
                floor += 1;
            }
            if ids.iter().all(|m| *m == Some(1)) && film.pixels[i].y > 1e-3 {
                assert_eq!(s[1][i], 0.0, "diffuse sphere pixel ({x}, {y})");
                green += 1;
            }
        }
    }
    assert!(
        floor > 20 && green > 5,
        "{floor} floor, {green} sphere pixels"
    );
}

#[test]
fn passes_are_bit_identical_across_threads_crops_and_shards() {
    let world = objects(false);
    let opts = |threads, spp| RenderOptions {
        threads: Some(threads),
        ..direct(EVERY, spp)
    };
    let whole = run(&world, &opts(1, 6), None);
    assert_eq!(run(&world, &opts(2, 6), None), whole, "1 vs 2 threads");
    let (w, h) = (whole.width(), whole.height());
    let full_planes = whole.aov_planes();
    // A 4×3 grid of crops (edges off the 16-pixel tiles): each crop's passes are the full
    // render's pixels.
    for cy in [0, 9, 10, h].windows(2) {
        for cx in [0, 5, 17, 30, w].windows(2) {
            let crop = Crop {
                x0: cx[0],
                y0: cy[0],
                x1: cx[1],
                y1: cy[1],
            };
            let acc = Accumulators::window(w, h, crop, 0)
                .unwrap()
                .with_aovs(aovs(EVERY))
                .unwrap();
            let part = run(&world, &opts(2, 6), Some(acc)).aov_planes();
            for (pp, fp) in part.iter().zip(&full_planes) {
                for (pc, fc) in pp.planes.iter().zip(&fp.planes) {
                    for y in 0..crop.height() {
                        for x in 0..crop.width() {
                            let a = pc[(y * crop.width() + x) as usize];
                            let b = fc[((crop.y0 + y) * w + crop.x0 + x) as usize];
                            assert_eq!(a.to_bits(), b.to_bits(), "{:?} crop {crop}", pp.aov);
                        }
                    }
                }
            }
        }
    }
    // Sample shards 3..6, 0..1, 1..3, merged in that order: the straight render's sums.
    let mut merged: Option<Accumulators> = None;
    for (a, b) in [(3, 6), (0, 1), (1, 3)] {
        let acc = Accumulators::window(w, h, Crop::full(w, h), a)
            .unwrap()
            .with_aovs(aovs(EVERY))
            .unwrap();
        let part = run(&world, &opts(2, b), Some(acc));
        match &mut merged {
            None => merged = Some(part),
            Some(m) => m.merge(&part).unwrap(),
        }
    }
    assert_eq!(merged.unwrap(), whole);
    // Sums of other passes neither merge nor continue.
    let mut other = Accumulators::new(w, h).unwrap();
    assert!(other.merge(&whole).is_err());
    let est = Estimator::new(&world, &opts(1, 8)).unwrap();
    let e = render_passes(&est, &opts(1, 8), other, &Control::default()).unwrap_err();
    assert!(e.to_string().contains("passes none"), "{e}");
}

#[test]
fn passes_that_a_mode_lacks_are_refused_by_name() {
    let world = objects(false);
    for (mode, list, says) in [
        (Mode::Ao, "albedo,diffuse", "direct mode only"),
        (Mode::Ro, "specular", "direct mode only"),
        (Mode::Ao, "shadow", "ratio of a catcher's direct light"),
    ] {
        let opts = RenderOptions {
            mode,
            ..direct(list, 2)
        };
        let e = Estimator::new(&world, &opts)
            .err()
            .expect("refused")
            .to_string();
        assert!(e.contains("aov") && e.contains(says), "{e}");
    }
}
