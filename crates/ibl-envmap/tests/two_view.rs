//! Two mirror-ball views merged into one lat-long: the photographer blob at each view's camera
//! direction and the black blind spot behind each ball are gone from the merge (within 0.5 % of
//! the known map everywhere), while a single view shows them.

mod common;

use common::*;
use glam::{Mat3, Vec2, Vec3};
use ibl_envmap::convert::{ConvertOptions, convert};
use ibl_envmap::two_view::{TwoViewOptions, View, merge_views};
use ibl_envmap::{BallView, EnvMap, Mapping, Transform};
use ibl_image::Image;

const N: usize = 256;

/// A passer-by seen only by view A (for the mask test), in A's frame.
fn passer_by() -> Vec3 {
    Vec3::new(-0.5, 0.3, 0.8).normalize()
}

/// An orthographic ball photo of the world map `f` from a camera turned by `angle` degrees
/// about +Y: each pixel looks up `f` at its direction in the view's frame turned into the
/// world's, except a 12° disc of value `blob` around the camera (the photographer), black
/// beyond 165° (the blind spot and the stand), and `extra` painted over the world.
fn view(angle: f32, blob: Vec3, extra: &dyn Fn(Vec3) -> Option<Vec3>) -> EnvMap {
    let world_from_view = Mat3::from_rotation_y(angle.to_radians());
    let mut img = Image::new(N, N).unwrap();
    let c = N as f32 * 0.5;
    for y in 0..N {
        for x in 0..N {
            let xy = Vec2::new(x as f32 + 0.5 - c, c - y as f32 - 0.5) / c;
            let v = if xy.length() < 1.0 {
                let th = 2.0 * xy.length().asin();
                let a = xy.normalize_or(Vec2::X);
                let d = Vec3::new(th.sin() * a.x, th.sin() * a.y, th.cos());
                let world = world_from_view * d;
                if th < 12f32.to_radians() {
                    blob
                } else if th > 165f32.to_radians() {
                    Vec3::ZERO
                } else {
                    extra(world).unwrap_or_else(|| smooth(world))
                }
            } else {
                Vec3::splat(0.02)
            };
            img.set(x, y, v.extend(1.0));
        }
    }
    let t = Transform::default();
    EnvMap::from_disc_owned(img, Mapping::MirrorBall, BallView::inscribed(N, N), &t).unwrap()
}

/// The largest relative error of a lat-long (our texel placement) against `smooth`, and where.
fn worst(img: &Image) -> (f32, Vec3) {
    let (w, h) = (img.width, img.height);
    let mut out = (0.0f32, Vec3::ZERO);
    for j in 0..h {
        for i in 0..w {
            let d = latlong_dir(i, j, w, h);
            let want = smooth(d);
            let e = ((rgb(img, i, j) - want).abs() / want).max_element();
            if e > out.0 {
                out = (e, d);
            }
        }
    }
    out
}

fn opts(angle: f32) -> TwoViewOptions {
    TwoViewOptions {
        angle_deg: angle,
        width: 256,
        supersample: 2,
        ..Default::default()
    }
}

fn alone(v: &EnvMap) -> Image {
    let o = ConvertOptions {
        to: Mapping::LatLong,
        size: Some(256),
        supersample: 2,
        openexr: false,
    };
    convert(v, &o).unwrap().remove(0).image
}

#[test]
fn the_merge_has_neither_photographer_nor_blind_spot() {
    let none = |_: Vec3| None;
    for angle in [90.0, -120.0, 75.0] {
        let a = view(0.0, Vec3::splat(8.0), &none);
        let b = view(angle, Vec3::ZERO, &none);
        // Each view alone shows its photographer (at its camera direction) and its blind spot.
        let (ea, da) = worst(&alone(&a));
        assert!(ea > 1.0, "view A alone: worst error {ea} at {da}");
        let va = View {
            map: &a,
            blind_deg: 0.0,
            mask: None,
        };
        let vb = View { map: &b, ..va };
        let m = merge_views(&va, &vb, &opts(angle), &|_, _| {}).unwrap();
        assert_eq!(m.holes, 0);
        let (e, d) = worst(&m.image);
        eprintln!("{angle}°: A alone worst {ea:.3} at {da}, merged worst {e:.4} at {d}");
        assert!(e < 0.005, "{angle}°: merged worst error {e} at {d}");
        // Swapping the roles (A's camera is B's turned by −angle) gives the same map in B's frame.
        let m2 = merge_views(&vb, &va, &opts(-angle), &|_, _| {}).unwrap();
        let rotated = EnvMap::from_image_owned(
            m2.image,
            None,
            Mapping::LatLong,
            &Transform {
                rotate_y_deg: angle,
                ..Default::default()
            },
        )
        .unwrap();
        let (e2, d2) = worst(&alone(&rotated));
        assert!(e2 < 0.005, "{angle}° swapped: worst error {e2} at {d2}");
    }
}

#[test]
fn a_mask_paints_a_passer_by_out_of_one_view() {
    let near = |d: Vec3| d.dot(passer_by()) > 10f32.to_radians().cos();
    let a = view(0.0, Vec3::splat(8.0), &|d| near(d).then_some(Vec3::ZERO));
    let b = view(90.0, Vec3::ZERO, &|_| None);
    let mask_img = latlong_of(128, |d| {
        Vec3::splat(if d.dot(passer_by()) > 16f32.to_radians().cos() {
            1.0
        } else {
            0.0
        })
    });
    let mask =
        EnvMap::from_image_owned(mask_img, None, Mapping::LatLong, &Transform::default()).unwrap();
    let va = View {
        map: &a,
        blind_deg: 0.0,
        mask: None,
    };
    let vb = View { map: &b, ..va };
    let (e, d) = worst(
        &merge_views(&va, &vb, &opts(90.0), &|_, _| {})
            .unwrap()
            .image,
    );
    assert!(
        e > 0.5 && d.dot(passer_by()) > 0.95,
        "unmasked: worst {e} at {d}"
    );
    let masked = View {
        mask: Some(&mask),
        ..va
    };
    let m = merge_views(&masked, &vb, &opts(90.0), &|_, _| {}).unwrap();
    let (e, d) = worst(&m.image);
    assert!(e < 0.03, "masked: worst error {e} at {d}");
    // Masked in both views: the texels there are holes, filled from around them.
    let both = View {
        mask: Some(&mask),
        ..vb
    };
    let m = merge_views(&masked, &both, &opts(90.0), &|_, _| {}).unwrap();
    assert!(m.holes > 0);
    let (e, d) = worst(&m.image);
    assert!(e < 0.15, "filled holes: worst error {e} at {d}");
}

#[test]
fn views_too_close_or_opposite_are_refused() {
    let a = view(0.0, Vec3::ONE, &|_| None);
    let va = View {
        map: &a,
        blind_deg: 0.0,
        mask: None,
    };
    for angle in [180.0, 30.0, 160.0, -170.0] {
        let e = match merge_views(&va, &va, &opts(angle), &|_, _| {}) {
            Ok(_) => panic!("{angle}° accepted"),
            Err(e) => format!("{e:#}"),
        };
        assert!(e.contains("apart"), "{e}");
    }
    // A perspective ball's blind cone widens the back cone: 90° with a 100° field of view
    // leaves 180° − 20° − 50° = 110° > 90°, but a 150° field of view does not.
    let wide = View {
        blind_deg: 75.0,
        ..va
    };
    assert!(merge_views(&wide, &va, &opts(90.0), &|_, _| {}).is_err());
    let ok = View {
        blind_deg: 50.0,
        ..va
    };
    assert!(merge_views(&ok, &va, &opts(90.0), &|_, _| {}).is_ok());
}
