//! Windows and shards of a render are the full render's pixels and samples: a 4×3 grid of
//! crops reassembles into the full film bit for bit, and sample ranges A..B of every pixel,
//! summed, are the straight render's sums (exact integers, so any split gives the same bits).

use ibl_integrator::{Accumulators, Control, Crop, Estimator, RenderOptions, World, render_passes};
use ibl_scene::Scene;

/// A small direct-lighting scene with edges, a sphere and a plane, sized so that crops cut
/// through tiles (16 px) unevenly.
fn scene() -> World {
    let toml = "[camera]\nfrom = [0.0, 1.0, 4.0]\nto = [0.0, 0.5, 0.0]\nwidth = 37\nheight = 23\n\
        [render]\nmode = \"direct\"\nspp = 6\n\
        [environment]\nconstant = [0.8, 0.9, 1.0]\n\
        [[light]]\ntype = \"sun\"\ndirection = [0.3, 1.0, 0.2]\nangular_radius = 5.0\nradiance = [500.0, 480.0, 450.0]\n\
        [[object]]\nsphere = { center = [0.0, 0.6, 0.0], radius = 0.6 }\n\
        material = { type = \"phong\", kd = [0.4, 0.3, 0.2], ks = [0.3, 0.3, 0.3], exponent = 40.0 }\n\
        [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 8.0 }\n";
    let scene = Scene::from_toml_str(toml, std::path::Path::new(".")).unwrap();
    World::from_scene(scene).unwrap().0
}

fn run(world: &World, opts: &RenderOptions, acc: Accumulators) -> Accumulators {
    let est = Estimator::new(world, opts).unwrap();
    render_passes(&est, opts, acc, &Control::default())
        .unwrap()
        .0
}

#[test]
fn a_grid_of_crops_tiles_the_full_render_exactly() {
    let scene = scene();
    let opts = scene.scene().settings.clone();
    let (w, h) = (scene.scene().camera.width, scene.scene().camera.height);
    let full = run(&scene, &opts, Accumulators::new(w, h).unwrap()).to_film();
    // 4 columns × 3 rows of uneven widths, none aligned to the 16-pixel tiles.
    let xs = [0, 5, 17, 30, w];
    let ys = [0, 9, 10, h];
    let mut covered = 0;
    for cy in ys.windows(2) {
        for cx in xs.windows(2) {
            let crop = Crop {
                x0: cx[0],
                y0: cy[0],
                x1: cx[1],
                y1: cy[1],
            };
            let part = run(&scene, &opts, Accumulators::window(w, h, crop, 0).unwrap()).to_film();
            assert_eq!((part.width, part.height), (crop.width(), crop.height()));
            for y in 0..part.height {
                for x in 0..part.width {
                    let (a, b) = (part.at(x, y), full.at(crop.x0 + x, crop.y0 + y));
                    assert_eq!(
                        a.to_array().map(f32::to_bits),
                        b.to_array().map(f32::to_bits),
                        "crop {crop} pixel ({x}, {y})"
                    );
                    covered += 1;
                }
            }
        }
    }
    assert_eq!(covered, w * h);
    // The image is not trivial: the test would pass vacuously on a blank frame.
    let lit = full.pixels.iter().filter(|p| p.x > 0.05).count();
    assert!(lit > (w * h / 2) as usize, "{lit} lit pixels");
}

#[test]
fn sample_ranges_sum_to_the_straight_render() {
    let scene = scene();
    let opts = scene.scene().settings.clone();
    let (w, h) = (scene.scene().camera.width, scene.scene().camera.height);
    let whole = run(&scene, &opts, Accumulators::new(w, h).unwrap());
    let crop = Crop::full(w, h);
    // Samples 0..6 as 3..6 + 0..1 + 1..3, added in that order.
    let mut merged: Option<Accumulators> = None;
    for (a, b) in [(3, 6), (0, 1), (1, 3)] {
        let part_opts = RenderOptions {
            spp: b,
            ..opts.clone()
        };
        let part = run(
            &scene,
            &part_opts,
            Accumulators::window(w, h, crop, a).unwrap(),
        );
        assert_eq!(part.samples(), a..b);
        match &mut merged {
            None => merged = Some(part),
            Some(m) => m.merge(&part).unwrap(),
        }
    }
    let merged = merged.unwrap();
    assert_eq!(merged.samples(), 0..6);
    assert_eq!(merged, whole);
    // A shard that already ends beyond what is asked is refused, not silently extended.
    let est = Estimator::new(&scene, &opts).unwrap();
    let late = Accumulators::window(w, h, crop, 7).unwrap();
    assert!(render_passes(&est, &opts, late, &Control::default()).is_err());
}

#[test]
fn crops_outside_the_frame_or_empty_are_refused() {
    let bad = [
        Crop {
            x0: 0,
            y0: 0,
            x1: 38,
            y1: 5,
        },
        Crop {
            x0: 0,
            y0: 20,
            x1: 5,
            y1: 24,
        },
        Crop {
            x0: 5,
            y0: 0,
            x1: 5,
            y1: 5,
        },
        Crop {
            x0: 6,
            y0: 0,
            x1: 5,
            y1: 5,
        },
    ];
    for c in bad {
        let e = Accumulators::window(37, 23, c, 0).unwrap_err().to_string();
        assert!(e.contains(&c.to_string()), "{e}");
    }
}
