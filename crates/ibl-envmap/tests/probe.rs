//! From a ball photo to a level probe: honest inputs (a crop off the photo, detection on an
//! image without a ball, the recorded kind of a written map), levelling rotations, and the
//! chrome's reflectance.

mod common;

use common::*;
use glam::{Vec2, Vec3, Vec4};
use ibl_envmap::ball::{BallOptions, ball_from_image};
use ibl_envmap::convert::{ConvertOptions, convert};
use ibl_envmap::{BallView, EnvMap, Mapping, Transform, kind_attributes};
use ibl_image::{Image, WriteOptions};

/// A ball photo of `f`: an orthographic chrome ball of radius `r` px centred in an `n × n`
/// image, on a dark background.
fn ball_photo(n: usize, r: f32, f: impl Fn(Vec3) -> Vec3) -> Image {
    let mut img = Image::new(n, n).unwrap();
    let c = n as f32 * 0.5;
    for y in 0..n {
        for x in 0..n {
            let xy = Vec2::new(x as f32 + 0.5 - c, c - y as f32 - 0.5) / r;
            let v = if xy.length() < 1.0 {
                // θ = 2 asin r from +Z, azimuth of (x, y) (docs/envmap.md).
                let th = 2.0 * xy.length().asin();
                let a = xy.normalize_or(Vec2::X);
                f(Vec3::new(th.sin() * a.x, th.sin() * a.y, th.cos()))
            } else {
                Vec3::splat(0.02)
            };
            img.set(x, y, v.extend(1.0));
        }
    }
    img
}

#[test]
fn a_crop_off_the_photo_is_an_error() {
    let img = ball_photo(64, 30.0, smooth);
    let t = Transform::default();
    let view = |cx, cy, r| BallView {
        centre: Vec2::new(cx, cy),
        radius: r,
        fov_deg: None,
    };
    for (cx, cy, r) in [(200.0, 32.0, 30.0), (32.0, 32.0, 60.0), (-10.0, -10.0, 5.0)] {
        let e = match EnvMap::from_disc(&img, Mapping::MirrorBall, view(cx, cy, r), &t) {
            Ok(_) => panic!("disc ({cx}, {cy}, {r}) accepted on a 64×64 photo"),
            Err(e) => format!("{e:#}"),
        };
        assert!(e.contains("beyond the 64×64 image"), "{e}");
    }
    // Inside, and touching the frame (within the 2 % + 1 px slack), are fine.
    for (cx, cy, r) in [(32.0, 32.0, 30.0), (32.0, 32.0, 32.5)] {
        EnvMap::from_disc(&img, Mapping::MirrorBall, view(cx, cy, r), &t).unwrap();
    }
}

#[test]
fn detection_refuses_images_without_a_ball() {
    // A lat-long map of a textured world: strong edges everywhere, none of them round.
    let texture = |d: Vec3| {
        // (No edges at constant d.z: those are circles about the ball's centre, a second
        // ball inside the ball.)
        let c = ((d.x * 9.0).floor() + (d.y * 7.0).floor()).rem_euclid(2.0);
        lobes(d) + Vec3::splat(0.2 + 0.6 * c)
    };
    let e = ibl_envmap::detect::fit_ball(&latlong_of(512, texture))
        .expect_err("a ball found in a lat-long map");
    assert!(format!("{e:#}").contains("no clear ball"), "{e:#}");
    // The same texture seen in a chrome ball is found, with the rim seen all round.
    let fit = ibl_envmap::detect::fit_ball(&ball_photo(300, 110.0, texture)).unwrap();
    assert!(
        (fit.centre - Vec2::splat(150.0)).length() < 1.5 && (fit.radius - 110.0).abs() < 1.5,
        "{fit:?}"
    );
    assert!(fit.coverage > 0.9 && fit.residual <= 1.0, "{fit:?}");
}

#[test]
fn written_maps_are_read_back_as_their_kind() {
    let dir = tempfile::tempdir().unwrap();
    let src = EnvMap::from_image(
        &latlong_of(128, smooth),
        None,
        Mapping::LatLong,
        &Transform::default(),
    )
    .unwrap();
    // Without the recorded kind a square file is taken for a mirror ball (its name says
    // nothing); with it, as what it is.
    for (to, ext) in [
        (Mapping::Angular, "exr"),
        (Mapping::Angular, "hdr"),
        (Mapping::MirrorBall, "exr"),
        (Mapping::Cross, "hdr"),
    ] {
        let out = convert(
            &src,
            &ConvertOptions {
                to,
                size: Some(64),
                supersample: 2,
                openexr: false,
            },
        )
        .unwrap();
        let p = dir.path().join(format!("map.{ext}"));
        let o = WriteOptions {
            attributes: kind_attributes(to),
            ..Default::default()
        };
        ibl_image::write(&p, &out[0].image, &o).unwrap();
        let back = EnvMap::load(&p, None, &Transform::default()).unwrap();
        assert_eq!(back.mapping(), Some(to), "{to} as .{ext}");
        // And it shows the same light: the angular map read as a mirror ball would not.
        let d = Vec3::new(0.3, 0.8, 0.5).normalize();
        let (a, b) = (back.eval(d), src.eval(d));
        assert!(
            (a - b).abs().max_element() < 0.1 * b.max_element(),
            "{to}: {a} vs {b}"
        );
    }
    // An unknown recorded kind is an error naming it.
    let p = dir.path().join("odd.hdr");
    let mut o = WriteOptions::default();
    o.attributes
        .set("ibl:kind", ibl_image::AttrValue::Text("sphere".into()))
        .unwrap();
    ibl_image::write(&p, &Image::new(8, 8).unwrap(), &o).unwrap();
    let e = match EnvMap::load(&p, None, &Transform::default()) {
        Ok(_) => panic!("an unknown kind accepted"),
        Err(e) => format!("{e:#}"),
    };
    assert!(e.contains("ibl:kind") && e.contains("sphere"), "{e}");
}

fn rotated(img: &Image, deg: Vec3) -> EnvMap {
    let t = Transform {
        rotate_deg: deg,
        ..Transform::default()
    };
    EnvMap::from_image(img, None, Mapping::LatLong, &t).unwrap()
}

#[test]
fn rotate_follows_the_object_convention() {
    let img = latlong_of(256, lobes);
    let plain = rotated(&img, Vec3::ZERO);
    let close = |a: Vec3, b: Vec3| (a - b).abs().max_element() <= 1e-4 * (1.0 + b.max_element());
    // About X by 90°: what the map has at +Z arrives from world −Y (y' = y cos − z sin).
    let rx = rotated(&img, Vec3::new(90.0, 0.0, 0.0));
    assert!(close(rx.eval(-Vec3::Y), plain.eval(Vec3::Z)));
    assert!(close(rx.eval(Vec3::Z), plain.eval(Vec3::Y)));
    // About Y it is rotate_y; about Z by 90°, +X goes to +Y.
    let ry = rotated(&img, Vec3::new(0.0, 90.0, 0.0));
    let ry2 = EnvMap::from_image(
        &img,
        None,
        Mapping::LatLong,
        &Transform {
            rotate_y_deg: 90.0,
            ..Transform::default()
        },
    )
    .unwrap();
    let rz = rotated(&img, Vec3::new(0.0, 0.0, 90.0));
    assert!(close(rz.eval(Vec3::Y), plain.eval(Vec3::X)));
    // Order: R = Rz·Ry·Rx, checked on directions against glam's matrices.
    let r = rotated(&img, Vec3::new(24.0, -30.0, 10.0));
    let m = glam::Mat3::from_rotation_z(10f32.to_radians())
        * glam::Mat3::from_rotation_y((-30f32).to_radians())
        * glam::Mat3::from_rotation_x(24f32.to_radians());
    for k in 0..50 {
        let d = ibl_core::warp::square_to_uniform_sphere(Vec2::new(
            (k as f32 + 0.5) / 50.0,
            (k as f32 * 0.618).fract(),
        ));
        assert!(close(ry.eval(d), ry2.eval(d)));
        assert!(close(r.eval(m * d), plain.eval(d)), "{d}");
    }
}

/// A map converted to lat-long at its own size with the transform `deg` applied.
fn resampled(img: &Image, deg: Vec3) -> Image {
    let opts = ConvertOptions {
        to: Mapping::LatLong,
        size: Some(img.width),
        supersample: 4,
        openexr: false,
    };
    convert(&rotated(img, deg), &opts).unwrap().remove(0).image
}

#[test]
fn a_tilted_map_levelled_back_is_the_original() {
    // A broad-featured map, so that two resamplings blur it only a little.
    let broad = |d: Vec3| {
        smooth(d)
            + Vec3::new(3.0, 2.0, 1.0)
                * (6.0 * (d.dot(Vec3::new(0.3, 0.8, 0.5).normalize()) - 1.0)).exp()
    };
    let img = latlong_of(256, broad);
    // The filter error alone: the map resampled twice without any rotation.
    let twice = resampled(&resampled(&img, Vec3::ZERO), Vec3::ZERO);
    let floor = rmse(&twice, &img, |_, _| true);
    // Pitched down 24° and rolled 1°, then levelled: the inverse of Rz(1)·Rx(24) is
    // Rx(−24)·Rz(−1), two single-axis rotations applied one after the other.
    let tilted = resampled(&img, Vec3::new(24.0, 0.0, 1.0));
    let levelled = resampled(
        &resampled(&tilted, Vec3::new(0.0, 0.0, -1.0)),
        Vec3::new(-24.0, 0.0, 0.0),
    );
    let err = rmse(&levelled, &img, |_, _| true);
    // Levelling the wrong way round is far off: the check can fail.
    let wrong = resampled(&tilted, Vec3::new(24.0, 0.0, -1.0));
    let err_wrong = rmse(&wrong, &img, |_, _| true);
    eprintln!(
        "filter floor {floor:.2e} (2 resamplings), levelled {err:.2e} (3), wrong way {err_wrong:.2e}"
    );
    assert!(
        err < 2.0 * floor.max(1e-4),
        "levelled {err} vs floor {floor}"
    );
    assert!(err_wrong > 20.0 * err, "wrong {err_wrong} vs {err}");
}

#[test]
fn ball_reflectance_divides_the_radiance() {
    let img = ball_photo(96, 44.0, lobes);
    let opts = BallOptions {
        crop: Some((48.0, 48.0, 44.0)),
        ..Default::default()
    };
    let t = Transform::default();
    let plain = ball_from_image(img.clone(), Mapping::MirrorBall, &opts, &t, &mut |_| {}).unwrap();
    let r = Vec3::new(0.6, 0.65, 0.7);
    let chrome = BallOptions {
        reflectance: Some(r),
        ..opts
    };
    let env = ball_from_image(img.clone(), Mapping::MirrorBall, &chrome, &t, &mut |_| {}).unwrap();
    for k in 0..40 {
        let d = ibl_core::warp::square_to_uniform_sphere(Vec2::new(
            (k as f32 + 0.5) / 40.0,
            (k as f32 * 0.618).fract(),
        ));
        let (a, b) = (env.eval(d) * r, plain.eval(d));
        assert!(
            (a - b).abs().max_element() <= 1e-5 * b.max_element(),
            "{d}: {a} vs {b}"
        );
    }
    for bad in [Vec3::ZERO, Vec3::splat(1.5), Vec3::new(0.5, f32::NAN, 0.5)] {
        let o = BallOptions {
            reflectance: Some(bad),
            ..opts
        };
        assert!(ball_from_image(img.clone(), Mapping::MirrorBall, &o, &t, &mut |_| {}).is_err());
    }
    let _ = Vec4::ZERO;
}

#[test]
fn conversions_are_the_same_at_one_and_two_threads() {
    let img = ball_photo(200, 96.0, lobes);
    let opts = BallOptions {
        crop: Some((100.0, 100.0, 96.0)),
        ..Default::default()
    };
    let t = Transform {
        rotate_deg: Vec3::new(24.0, 0.0, 1.0),
        ..Transform::default()
    };
    let env = ball_from_image(img, Mapping::MirrorBall, &opts, &t, &mut |_| {}).unwrap();
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            [Mapping::LatLong, Mapping::Cube, Mapping::Angular].map(|to| {
                let o = ConvertOptions {
                    to,
                    size: Some(64),
                    supersample: 3,
                    openexr: false,
                };
                convert(&env, &o).unwrap().remove(0).image.pixels
            })
        })
    };
    let bits = |v: &[Vec4]| {
        v.iter()
            .flat_map(|p| p.to_array().map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    for (a, b) in run(1).iter().zip(run(2).iter()) {
        assert_eq!(bits(a), bits(b));
    }
}

/// A smooth sky with a disc sun of half-angle `alpha_deg` toward `axis`, `w` wide, each texel
/// the mean over 4×4 points (the sun's edge texels partly covered).
pub fn sky_with_sun(w: usize, axis: Vec3, alpha_deg: f32, radiance: f32) -> (Image, Image) {
    let h = w / 2;
    let (mut with, mut without) = (Image::new(w, h).unwrap(), Image::new(w, h).unwrap());
    let cos_max = alpha_deg.to_radians().cos();
    for j in 0..h {
        for i in 0..w {
            let mut sun = 0.0;
            for b in 0..4 {
                for a in 0..4 {
                    let u = (i as f32 + (a as f32 + 0.5) / 4.0) / w as f32;
                    let v = (j as f32 + (b as f32 + 0.5) / 4.0) / h as f32;
                    if latlong_uv_dir(u, v).dot(axis) >= cos_max {
                        sun += radiance / 16.0;
                    }
                }
            }
            let sky = smooth(latlong_dir(i, j, w, h)) * 0.5;
            with.set(i, j, (sky + Vec3::splat(sun)).extend(1.0));
            without.set(i, j, sky.extend(1.0));
        }
    }
    (with, without)
}

#[test]
fn a_sun_is_extracted_with_its_power_and_filled_in() {
    use ibl_envmap::lights::{ExtractOptions, extract_lights};
    let axis = Vec3::new(0.3, 0.8, 0.5).normalize();
    let (w, h) = (512, 256);
    let (img, sky) = sky_with_sun(w, axis, 3.0, 400.0);
    let ex = extract_lights(&img, &ExtractOptions::default()).unwrap();
    assert_eq!(ex.lights.len(), 1, "{:?}", ex.lights);
    let l = ex.lights[0];
    // The sun's power in the image: Σ (L − sky) Ω over all texels.
    let mut power = Vec3::ZERO;
    for j in 0..h {
        let om = ibl_envmap::latlong::cell_solid_angle(
            0.0,
            1.0 / w as f32,
            j as f32 / h as f32,
            (j + 1) as f32 / h as f32,
        );
        for i in 0..w {
            power += (rgb(&img, i, j) - rgb(&sky, i, j)) * om;
        }
    }
    let angle = l.direction.dot(axis).clamp(-1.0, 1.0).acos().to_degrees();
    eprintln!(
        "light {l:?}, power {} vs {power}, {angle:.3}° off",
        l.power()
    );
    assert!(angle < 0.3, "direction {angle}° off");
    assert!(
        (l.angular_radius_deg - 3.0).abs() < 0.5,
        "{}",
        l.angular_radius_deg
    );
    assert!(
        ((l.power() - power) / power).abs().max_element() < 0.02,
        "{} vs {power}",
        l.power()
    );
    // The cleaned map is the sky again where the sun was (and untouched elsewhere).
    let err = (0..w * h)
        .map(|k| {
            let (a, b) = (ex.cleaned.pixels[k].truncate(), sky.pixels[k].truncate());
            ((a - b) / b).abs().max_element()
        })
        .fold(0.0f32, f32::max);
    assert!(err < 0.03, "cleaned map {err} off the sky");
    // A map without compact lights gives none; a lat-long of the wrong shape is an error.
    let none = extract_lights(&sky, &ExtractOptions::default()).unwrap();
    assert!(none.lights.is_empty(), "{:?}", none.lights);
    assert!(extract_lights(&Image::new(30, 20).unwrap(), &ExtractOptions::default()).is_err());
}
