//! Bad inputs give clear errors; real mirror-ball photos are found by `detect`.

mod common;

use common::*;
use glam::{Vec2, Vec3, Vec4};
use ibl_envmap::{EnvMap, Mapping, Transform};
use ibl_image::{Image, WriteOptions, write};
use std::path::Path;

fn err(path: &Path, mapping: Option<Mapping>) -> String {
    match EnvMap::load(path, mapping, &Transform::default()) {
        Ok(_) => panic!("{} should not load as {mapping:?}", path.display()),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn bad_inputs_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = WriteOptions::default();
    // Wrong aspect ratios.
    let p = d.join("odd.pfm");
    write(&p, &Image::new(30, 20).unwrap(), &o).unwrap();
    let e = err(&p, Some(Mapping::LatLong));
    assert!(e.contains("odd.pfm") && e.contains("aspect ratio"), "{e}");
    assert!(err(&p, Some(Mapping::Cube)).contains("aspect ratio"));
    assert!(err(&p, Some(Mapping::Cross)).contains("aspect ratio"));
    assert!(err(&p, Some(Mapping::MirrorBall)).contains("aspect ratio"));
    let p = d.join("strange.pfm");
    write(&p, &Image::new(30, 7).unwrap(), &o).unwrap();
    assert!(err(&p, None).contains("cannot tell the parameterization"));
    // A cross with a missing face: the −Z cell left transparent.
    let n = 8;
    let mut cross = Image::new(4 * n, 3 * n).unwrap();
    for (c, r) in [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1)] {
        for y in 0..n {
            for x in 0..n {
                cross.set(c * n + x, r * n + y, Vec4::new(1.0, 0.5, 0.25, 1.0));
            }
        }
    }
    let p = d.join("cross.exr");
    write(&p, &cross, &o).unwrap();
    let e = err(&p, None);
    assert!(e.contains("cross.exr") && e.contains("no −Z face"), "{e}");
    // The same as an opaque PNG: the empty cell equals the black background.
    let p = d.join("cross.png");
    write(&p, &cross, &o).unwrap();
    assert!(err(&p, Some(Mapping::Cross)).contains("no −Z face"));
    // Truncated and huge-header files.
    let p = d.join("t.exr");
    write(&p, &latlong_of(64, smooth), &o).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..bytes.len() / 3]).unwrap();
    assert!(err(&p, None).contains("t.exr"));
    let p = d.join("huge.pfm");
    std::fs::write(&p, b"PF\n100000 50000\n-1\n").unwrap();
    let e = err(&p, None);
    assert!(e.contains("exceeds"), "{e}");
    // A set of faces with one file missing, and mismatched face sizes.
    for name in ["px", "nx", "py", "ny", "pz"] {
        write(
            &d.join(format!("sky_{name}.pfm")),
            &Image::new(4, 4).unwrap(),
            &o,
        )
        .unwrap();
    }
    let e = err(&d.join("sky_px.pfm"), None);
    assert!(e.contains("sky_nz.pfm") && e.contains("missing"), "{e}");
    write(&d.join("sky_nz.pfm"), &Image::new(5, 5).unwrap(), &o).unwrap();
    assert!(err(&d.join("sky_py.pfm"), Some(Mapping::Faces)).contains("expected 4×4"));
    write(&d.join("sky_nz.pfm"), &Image::new(4, 4).unwrap(), &o).unwrap();
    let env = EnvMap::load(&d.join("sky_py.pfm"), None, &Transform::default()).unwrap();
    assert_eq!(env.mapping(), Some(Mapping::Faces));
    // Unknown kinds.
    let e = "spherical".parse::<Mapping>().unwrap_err().to_string();
    assert!(e.contains("spherical") && e.contains("latlong"));
    assert_eq!(
        "MirrorBall".parse::<Mapping>().unwrap(),
        Mapping::MirrorBall
    );
    // Bad discs.
    let img = Image::new(16, 16).unwrap();
    let bad = ibl_envmap::BallView {
        centre: Vec2::new(8.0, 8.0),
        radius: 0.0,
        fov_deg: None,
    };
    assert!(EnvMap::from_disc(&img, Mapping::MirrorBall, bad, &Transform::default()).is_err());
    let bad = ibl_envmap::BallView {
        centre: Vec2::new(8.0, 8.0),
        radius: 8.0,
        fov_deg: Some(200.0),
    };
    assert!(EnvMap::from_disc(&img, Mapping::MirrorBall, bad, &Transform::default()).is_err());
}

#[test]
fn inference_follows_attribute_name_and_aspect() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = WriteOptions::default();
    for (name, w, h, m) in [
        ("a.pfm", 32, 16, Mapping::LatLong),
        ("b.pfm", 8, 48, Mapping::Cube),
        ("c.pfm", 32, 24, Mapping::Cross),
        ("d.pfm", 48, 8, Mapping::Cross),
        ("e.pfm", 16, 16, Mapping::MirrorBall),
        ("e_angmap.pfm", 16, 16, Mapping::Angular),
    ] {
        let mut img = Image::new(w, h).unwrap();
        img.pixels.iter_mut().for_each(|p| *p = Vec4::ONE);
        if name == "c.pfm" {
            img.set(0, 0, Vec4::ZERO); // the unused corner cell differs from the faces
        }
        write(&d.join(name), &img, &o).unwrap();
        let env = EnvMap::load(&d.join(name), None, &Transform::default()).unwrap();
        assert_eq!(env.mapping(), Some(m), "{name}");
        assert!(
            (env.eval(Vec3::new(0.2, 0.3, 0.9)) - Vec3::ONE)
                .abs()
                .max_element()
                < 1e-5,
            "{name}"
        );
    }
}

#[test]
fn detect_finds_the_ball_in_the_real_photos() {
    // Calibration from the photos' source (SOURCES.md): crop (top, bottom, left, right).
    for (name, top, bottom, left, right) in [
        ("room.jpg", 71.0, 62.0, 62.0, 74.0),
        ("lamp.jpg", 151.0, 110.0, 145.0, 119.0),
    ] {
        let Some(p) = shared_asset(&format!("probes/mirrorball-photos/{name}")) else {
            continue;
        };
        let t = std::time::Instant::now();
        let img = ibl_image::read(&p).unwrap().image;
        let t_read = t.elapsed().as_secs_f32();
        let (c, r) = ibl_envmap::detect::detect_ball(&img).unwrap();
        eprintln!(
            "{name}: read {t_read:.2} s, detect {:.2} s",
            t.elapsed().as_secs_f32() - t_read
        );
        let (w, h) = (img.width as f32, img.height as f32);
        let expect_c = Vec2::new((left + w - right) / 2.0, (top + h - bottom) / 2.0);
        let expect_r = ((w - left - right) + (h - top - bottom)) / 4.0;
        eprintln!("{name}: detected centre {c} radius {r}; calibration {expect_c} {expect_r}");
        assert!(
            (c - expect_c).length() < 0.01 * expect_r,
            "{name}: centre {c} vs {expect_c}"
        );
        assert!(
            (r - expect_r).abs() < 0.01 * expect_r,
            "{name}: radius {r} vs {expect_r}"
        );
    }
}

#[test]
fn detect_finds_a_synthetic_ball() {
    // A bright textured disc off-centre on a mid-grey textured background.
    let (w, h) = (300, 260);
    let (c, r) = (Vec2::new(160.0, 125.0), 97.0);
    let mut img = Image::new(w, h).unwrap();
    for y in 0..h {
        for x in 0..w {
            let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            let t = ((x / 7 + y / 5) % 3) as f32 * 0.05;
            let v = if (p - c).length() < r {
                0.8 + t + 0.1 * (p.x * 0.2).sin()
            } else {
                0.2 + t
            };
            img.set(x, y, Vec4::new(v, v, v, 1.0));
        }
    }
    let (dc, dr) = ibl_envmap::detect::detect_ball(&img).unwrap();
    assert!((dc - c).length() < 1.5 && (dr - r).abs() < 1.5, "{dc} {dr}");
}
