//! Where things land: a labelled synthetic map through every parameterization, round trips,
//! an analytically rendered mirror ball, seams, transforms and OpenEXR's own sample pairs.

mod common;

use common::*;
use glam::{Vec2, Vec3, Vec4};
use ibl_envmap::convert::{ConvertOptions, convert};
use ibl_envmap::{EnvMap, Mapping, Transform};
use ibl_image::{EnvmapAttr, Image};

/// Marker directions and colours.
fn markers() -> Vec<(Vec3, Vec3)> {
    vec![
        (Vec3::X, Vec3::new(1.0, 0.0, 0.0)),
        (-Vec3::X, Vec3::new(0.0, 1.0, 0.0)),
        (Vec3::Y, Vec3::new(0.0, 0.0, 1.0)),
        (-Vec3::Y, Vec3::new(1.0, 1.0, 0.0)),
        (Vec3::Z, Vec3::new(1.0, 1.0, 1.0)),
        (-Vec3::Z, Vec3::new(0.0, 1.0, 1.0)),
        (
            Vec3::new(1.0, 0.5, 0.25).normalize(),
            Vec3::new(1.0, 0.0, 1.0),
        ),
        (
            Vec3::new(-0.3, -0.6, 0.7).normalize(),
            Vec3::new(0.5, 0.25, 1.0),
        ),
    ]
}

fn marker_map(d: Vec3) -> Vec3 {
    for (m, c) in markers() {
        if d.dot(m) > 5f32.to_radians().cos() {
            return c;
        }
    }
    Vec3::ZERO
}

fn assert_marker(what: &str, img: &Image, x: f32, y: f32, colour: Vec3) {
    let (xi, yi) = (
        (x as usize).min(img.width - 1),
        (y as usize).min(img.height - 1),
    );
    let got = rgb(img, xi, yi);
    assert!(
        (got - colour).abs().max_element() < 0.15,
        "{what}: pixel ({xi}, {yi}) is {got}, expected {colour}"
    );
}

/// OpenEXR's CubeMap::faceAndPixelPosition + pixelPosition (ImfEnvmap.cpp), written out
/// independently: the pixel of direction d in an N × 6N image.
fn openexr_cube_pixel(d: Vec3, n: usize) -> (f32, f32) {
    let a = d.abs();
    let m = (n - 1) as f32;
    let (face, px, py) = if a.x >= a.y && a.x >= a.z {
        (
            if d.x > 0.0 { 0 } else { 1 },
            (d.y / a.x + 1.0) / 2.0 * m,
            (d.z / a.x + 1.0) / 2.0 * m,
        )
    } else if a.y >= a.z {
        (
            if d.y > 0.0 { 2 } else { 3 },
            (d.x / a.y + 1.0) / 2.0 * m,
            (d.z / a.y + 1.0) / 2.0 * m,
        )
    } else {
        (
            if d.z > 0.0 { 4 } else { 5 },
            (d.x / a.z + 1.0) / 2.0 * m,
            (d.y / a.z + 1.0) / 2.0 * m,
        )
    };
    let (min_y, max_y) = ((face * n) as f32, (face * n + n - 1) as f32);
    let (x, y) = match face {
        0 => (px_or(py), max_y - px),
        1 => (m - py, max_y - px),
        2 => (px, max_y - py),
        3 => (px, min_y + py),
        4 => (m - px, max_y - py),
        _ => (px, max_y - py),
    };
    fn px_or(v: f32) -> f32 {
        v
    }
    (x + 0.5, y + 0.5)
}

/// The OpenGL specification's cube-map face selection (OpenGL 4.6 core profile, §8.13, table
/// 8.19 "Selection of cube map images based on major axis direction of texture coordinates"),
/// copied row by row as the specification prints it: major axis direction, target, sc, tc, ma.
/// Read as data, not as the library's branches, so the oracle cannot share its mistakes.
const GL_TABLE_8_19: [[&str; 5]; 6] = [
    ["+rx", "TEXTURE_CUBE_MAP_POSITIVE_X", "-rz", "-ry", "rx"],
    ["-rx", "TEXTURE_CUBE_MAP_NEGATIVE_X", "rz", "-ry", "rx"],
    ["+ry", "TEXTURE_CUBE_MAP_POSITIVE_Y", "rx", "rz", "ry"],
    ["-ry", "TEXTURE_CUBE_MAP_NEGATIVE_Y", "rx", "-rz", "ry"],
    ["+rz", "TEXTURE_CUBE_MAP_POSITIVE_Z", "rx", "-ry", "rz"],
    ["-rz", "TEXTURE_CUBE_MAP_NEGATIVE_Z", "-rx", "-ry", "rz"],
];

/// A signed coordinate of the table ("-rz", "+rx", "ry") evaluated at d.
fn gl_coord(term: &str, d: Vec3) -> f32 {
    let (sign, axis) = match term.as_bytes()[0] {
        b'-' => (-1.0, &term[1..]),
        b'+' => (1.0, &term[1..]),
        _ => (1.0, term),
    };
    let c = match axis {
        "rx" => d.x,
        "ry" => d.y,
        "rz" => d.z,
        _ => panic!("not a coordinate of table 8.19: {term}"),
    };
    sign * c
}

/// The OpenGL face index (the order of [`GL_TABLE_8_19`], which is OpenGL's target order and
/// the px, nx, py, ny, pz, nz of the files) and (s, t) of d: the row whose major axis direction
/// is d's largest-magnitude coordinate with its sign, then s = ½(sc/|ma| + 1),
/// t = ½(tc/|ma| + 1) (equations 8.11). Directions with a tie are not asked (the specification
/// leaves the choice to the implementation).
fn gl_face(d: Vec3) -> (usize, f32, f32) {
    let major = [d.x, d.y, d.z]
        .iter()
        .zip(["rx", "ry", "rz"])
        .max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
        .map(|(&v, axis)| format!("{}{axis}", if v > 0.0 { '+' } else { '-' }))
        .unwrap();
    let f = GL_TABLE_8_19
        .iter()
        .position(|row| row[0] == major)
        .unwrap();
    let [_, _, sc, tc, ma] = GL_TABLE_8_19[f];
    let ma = gl_coord(ma, d).abs();
    let (sc, tc) = (gl_coord(sc, d), gl_coord(tc, d));
    (f, 0.5 * (sc / ma + 1.0), 0.5 * (tc / ma + 1.0))
}

#[test]
fn cube_faces_follow_the_opengl_table() {
    // Directions all over the sphere (a Fibonacci lattice, no ties between axes).
    let n = 4000;
    for k in 0..n {
        let z = 1.0 - (2 * k + 1) as f32 / n as f32;
        let phi = k as f32 * 2.399_963_1;
        let r = (1.0 - z * z).sqrt();
        let d = Vec3::new(r * phi.cos(), r * phi.sin(), z);
        let (f, s, t) = gl_face(d);
        let (face, st) = ibl_envmap::cube::dir_to_face(d);
        assert_eq!(face, f, "face of {d}");
        assert!(
            (st - Vec2::new(s, t)).abs().max_element() < 1e-6,
            "{d}: {st} vs ({s}, {t})"
        );
        let back = ibl_envmap::cube::face_to_dir(f, Vec2::new(s, t));
        assert!(
            (back - d).length() < 1e-5,
            "{d} → face {f} ({s}, {t}) → {back}"
        );
    }
    // The targets, in the table's order, are the files' suffixes px, nx, py, ny, pz, nz.
    for (row, suffix) in GL_TABLE_8_19.iter().zip(ibl_envmap::cube::FACE_NAMES) {
        let (sign, axis) = (&row[0][..1], &row[0][2..]);
        let (word, letter) = if sign == "+" {
            ("POSITIVE", 'p')
        } else {
            ("NEGATIVE", 'n')
        };
        assert_eq!(
            row[1],
            format!("TEXTURE_CUBE_MAP_{word}_{}", axis.to_uppercase())
        );
        assert_eq!(suffix, format!("{letter}{axis}"));
    }
}

#[test]
fn markers_land_where_the_formulas_put_them_in_every_parameterization() {
    let src = EnvMap::from_image(
        &latlong_of(512, marker_map),
        None,
        Mapping::LatLong,
        &Transform::default(),
    )
    .unwrap();
    let opts = |to, size, openexr| ConvertOptions {
        to,
        size: Some(size),
        supersample: 2,
        openexr,
    };
    // Lookups in the source itself.
    for (m, c) in markers() {
        assert!(
            (src.eval(m) - c).abs().max_element() < 0.05,
            "lookup at {m}: {}",
            src.eval(m)
        );
    }
    // Lat-long, ours and OpenEXR's placement.
    for openexr in [false, true] {
        let img = &convert(&src, &opts(Mapping::LatLong, 256, openexr)).unwrap()[0].image;
        for (d, c) in markers() {
            let u = (0.5 - d.x.atan2(d.z) / std::f32::consts::TAU).rem_euclid(1.0);
            let v = d.y.acos() / std::f32::consts::PI;
            let (x, y) = if openexr {
                (u * 255.0 + 0.5, v * 127.0 + 0.5)
            } else {
                (u * 256.0, v * 128.0)
            };
            assert_marker(&format!("lat-long (openexr {openexr}) {d}"), img, x, y, c);
        }
    }
    // OpenEXR cube.
    let out = convert(&src, &opts(Mapping::Cube, 64, true)).unwrap();
    assert_eq!(out[0].envmap, Some(EnvmapAttr::Cube));
    for (d, c) in markers() {
        let (x, y) = openexr_cube_pixel(d, 64);
        assert_marker(&format!("OpenEXR cube {d}"), &out[0].image, x, y, c);
    }
    // OpenGL faces and the horizontal cross.
    let faces = convert(&src, &opts(Mapping::Faces, 64, false)).unwrap();
    let cross = &convert(&src, &opts(Mapping::Cross, 64, false)).unwrap()[0].image;
    let cells = [(2, 1), (0, 1), (1, 0), (1, 2), (1, 1), (3, 1)];
    for (d, c) in markers() {
        let (f, s, t) = gl_face(d);
        assert_eq!(
            faces[f].suffix,
            Some(["px", "nx", "py", "ny", "pz", "nz"][f])
        );
        assert_marker(
            &format!("GL face {f} {d}"),
            &faces[f].image,
            s * 64.0,
            t * 64.0,
            c,
        );
        let (cx, cy) = cells[f];
        assert_marker(
            &format!("cross {d}"),
            cross,
            (cx as f32 + s) * 64.0,
            (cy as f32 + t) * 64.0,
            c,
        );
    }
    // Mirror ball and angular map.
    for to in [Mapping::MirrorBall, Mapping::Angular] {
        let img = &convert(&src, &opts(to, 256, false)).unwrap()[0].image;
        for (d, c) in markers() {
            if d.z < -0.9 && to == Mapping::MirrorBall {
                // −Z is the whole rim, squeezed into its outermost 0.1 % of radius.
                continue;
            }
            let theta = d.z.acos();
            let rho = if to == Mapping::MirrorBall {
                (0.5 * theta).sin()
            } else {
                theta / std::f32::consts::PI
            };
            let l = (d.x * d.x + d.y * d.y).sqrt();
            let (x, y) = if l > 0.0 {
                (rho * d.x / l, rho * d.y / l)
            } else {
                (rho, 0.0)
            };
            let (x, y) = if rho > 0.99 {
                (x * 0.995, y * 0.995)
            } else {
                (x, y)
            };
            assert_marker(
                &format!("{to} {d}"),
                img,
                128.0 + 128.0 * x,
                128.0 - 128.0 * y,
                c,
            );
        }
    }
}

#[test]
fn round_trips_through_cube_and_mirror_ball_reproduce_the_map() {
    let img = latlong_of(256, smooth);
    let src = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default()).unwrap();
    for (to, size) in [
        (Mapping::Cube, 64),
        (Mapping::Cross, 64),
        (Mapping::MirrorBall, 256),
        (Mapping::Angular, 256),
    ] {
        let mid = convert(
            &src,
            &ConvertOptions {
                to,
                size: Some(size),
                supersample: 2,
                openexr: to == Mapping::Cube,
            },
        )
        .unwrap();
        let back_env =
            EnvMap::from_image(&mid[0].image, mid[0].envmap, to, &Transform::default()).unwrap();
        let back = &convert(
            &back_env,
            &ConvertOptions {
                to: Mapping::LatLong,
                size: Some(256),
                supersample: 2,
                openexr: false,
            },
        )
        .unwrap()[0]
            .image;
        // The mirror ball's blind spot: directions within 35° of −Z.
        let e = rmse(&img, back, |x, y| {
            to != Mapping::MirrorBall || latlong_dir(x, y, 256, 128).z > -35f32.to_radians().cos()
        });
        assert!(e < 0.01, "{to}: RMSE {e}");
    }
}

#[test]
fn an_analytically_rendered_mirror_ball_converts_back_to_its_map() {
    let n = 384;
    let mut ball = Image::new(n, n).unwrap();
    for j in 0..n {
        for i in 0..n {
            let x = (i as f32 + 0.5 - n as f32 / 2.0) / (n as f32 / 2.0);
            let y = (n as f32 / 2.0 - j as f32 - 0.5) / (n as f32 / 2.0);
            let r2 = x * x + y * y;
            if r2 > 1.0 {
                continue;
            }
            let nrm = Vec3::new(x, y, (1.0 - r2).sqrt());
            let v = -Vec3::Z;
            let refl = v - 2.0 * v.dot(nrm) * nrm;
            ball.set(i, j, smooth(refl).extend(1.0));
        }
    }
    let env = EnvMap::from_image(&ball, None, Mapping::MirrorBall, &Transform::default()).unwrap();
    let ll = &convert(
        &env,
        &ConvertOptions {
            to: Mapping::LatLong,
            size: Some(256),
            supersample: 2,
            openexr: false,
        },
    )
    .unwrap()[0]
        .image;
    let truth = latlong_of(256, smooth);
    let e = rmse(&truth, ll, |x, y| {
        latlong_dir(x, y, 256, 128).z > -30f32.to_radians().cos()
    });
    assert!(e < 0.01, "RMSE {e}");
    // The blind spot is filled from the nearest data (the rim), never black.
    assert!(rgb(ll, 0, 64).min_element() > 0.2);
}

#[test]
fn cube_faces_join_without_seams() {
    // A function with strong gradients, sampled at OpenGL texel centres by test code.
    let f = |d: Vec3| {
        Vec3::new(
            1.5 + (4.0 * d.x + 2.0 * d.y).sin(),
            1.5 + (3.0 * d.z - d.x).cos(),
            1.5 + d.y * d.z,
        )
    };
    let n = 48;
    let faces: Vec<Image> = (0..6)
        .map(|face| {
            let mut img = Image::new(n, n).unwrap();
            for j in 0..n {
                for i in 0..n {
                    let (a, b) = (
                        2.0 * (i as f32 + 0.5) / n as f32 - 1.0,
                        2.0 * (j as f32 + 0.5) / n as f32 - 1.0,
                    );
                    let d = match face {
                        0 => Vec3::new(1.0, -b, -a),
                        1 => Vec3::new(-1.0, -b, a),
                        2 => Vec3::new(a, 1.0, b),
                        3 => Vec3::new(a, -1.0, -b),
                        4 => Vec3::new(a, -b, 1.0),
                        _ => Vec3::new(-a, -b, -1.0),
                    };
                    img.set(i, j, f(d.normalize()).extend(1.0));
                }
            }
            img
        })
        .collect();
    let env = EnvMap::from_faces(&faces, &Transform::default()).unwrap();
    let (w, h) = (512, 256);
    let ll = &convert(
        &env,
        &ConvertOptions {
            to: Mapping::LatLong,
            size: Some(w),
            supersample: 1,
            openexr: false,
        },
    )
    .unwrap()[0]
        .image;
    let (mut edge, mut inner) = (0.0f32, 0.0f32);
    for j in 0..h {
        for i in 0..w {
            let d = latlong_dir(i, j, w, h);
            let err = (rgb(ll, i, j) - f(d)).abs().max_element();
            let a = d.abs();
            let ma = a.max_element();
            let mid = a.x + a.y + a.z - ma - a.min_element();
            // Within one texel of a face edge: the second-largest |component| ≈ the largest.
            if mid / ma > 1.0 - 2.0 / n as f32 {
                edge = edge.max(err)
            } else {
                inner = inner.max(err)
            }
        }
    }
    assert!(inner < 0.02, "interior error {inner}");
    assert!(
        edge < 2.0 * inner + 0.01,
        "seam: error {edge} along face edges vs {inner} inside"
    );
    // Neighbouring lat-long texels never jump more than the function does.
    for j in 0..h {
        for i in 0..w {
            let k = (i + 1) % w;
            let jump = (rgb(ll, i, j) - rgb(ll, k, j)).abs().max_element();
            let truth = (f(latlong_dir(i, j, w, h)) - f(latlong_dir(k, j, w, h)))
                .abs()
                .max_element();
            assert!(
                jump < truth + 0.02,
                "discontinuity at ({i}, {j}): {jump} vs {truth}"
            );
        }
    }
}

#[test]
fn transforms_rotate_mirror_and_scale() {
    let img = latlong_of(256, marker_map);
    let plain = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default()).unwrap();
    let rot = EnvMap::from_image(
        &img,
        None,
        Mapping::LatLong,
        &Transform {
            rotate_y_deg: 90.0,
            scale: 2.0,
            mirror: false,
            ..Transform::default()
        },
    )
    .unwrap();
    // Counter-clockwise seen from above: what was at +Z is now at +X, +X moves to −Z.
    assert!((rot.eval(Vec3::X) - 2.0 * plain.eval(Vec3::Z)).length() < 1e-3);
    assert!((rot.eval(-Vec3::Z) - 2.0 * plain.eval(Vec3::X)).length() < 1e-3);
    let mir = EnvMap::from_image(
        &img,
        None,
        Mapping::LatLong,
        &Transform {
            mirror: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        (mir.eval(-Vec3::X) - Vec3::X).length() < 0.05,
        "mirror: +X marker must appear at −X"
    );
    let d = Vec3::new(0.3, 0.4, -0.5).normalize();
    assert!((mir.eval(d) - plain.eval(Vec3::new(-d.x, d.y, d.z))).length() < 1e-4);
}

#[test]
fn bad_texels_are_counted_and_zeroed() {
    let mut img = latlong_of(32, |_| Vec3::ONE);
    img.set(3, 3, Vec4::new(f32::NAN, 1.0, 1.0, 1.0));
    img.set(4, 3, Vec4::new(f32::INFINITY, 1.0, 1.0, 1.0));
    img.set(5, 3, Vec4::new(1.0, -2.0, 1.0, 1.0));
    let env = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default()).unwrap();
    assert_eq!(env.bad_texels(), 3);
    for i in 0..2000 {
        let s = env.sample(ibl_core::SampleStream::from_seed(1, i).next_2d());
        assert!(s.radiance.is_finite() && s.radiance.min_element() >= 0.0 && s.pdf.is_finite());
    }
    let d = latlong_dir(4, 3, 32, 16);
    assert!((env.eval(d) - Vec3::new(0.0, 1.0, 1.0)).abs().max_element() < 1e-5);
}

fn tonemapped_rmse(a: &Image, b: &Image) -> f32 {
    let t = |img: &Image| {
        Image::from_pixels(
            img.width,
            img.height,
            img.pixels
                .iter()
                .map(|p| (p.truncate() / (Vec3::ONE + p.truncate().max(Vec3::ZERO))).extend(1.0))
                .collect(),
        )
        .unwrap()
    };
    rmse(&t(a), &t(b), |_, _| true)
}

#[test]
fn openexr_sample_pairs_convert_into_each_other() {
    let Some(dir) = shared_asset("envmaps/openexr-images") else {
        return;
    };
    for name in ["Orientation", "WavyLines", "KernerEnv"] {
        let cube_file = ibl_image::read(&dir.join(format!("{name}Cube.exr"))).unwrap();
        let ll_file = ibl_image::read(&dir.join(format!("{name}LatLong.exr"))).unwrap();
        let cube = EnvMap::load(
            &dir.join(format!("{name}Cube.exr")),
            None,
            &Transform::default(),
        )
        .unwrap();
        assert_eq!(cube.mapping(), Some(Mapping::Cube));
        let ll = EnvMap::load(
            &dir.join(format!("{name}LatLong.exr")),
            None,
            &Transform::default(),
        )
        .unwrap();
        let (w, n) = (ll_file.image.width, cube_file.image.width);
        let to_ll = convert(
            &cube,
            &ConvertOptions {
                to: Mapping::LatLong,
                size: Some(w),
                supersample: 2,
                openexr: true,
            },
        )
        .unwrap();
        let e1 = tonemapped_rmse(&to_ll[0].image, &ll_file.image);
        let to_cube = convert(
            &ll,
            &ConvertOptions {
                to: Mapping::Cube,
                size: Some(n),
                supersample: 2,
                openexr: true,
            },
        )
        .unwrap();
        let e2 = tonemapped_rmse(&to_cube[0].image, &cube_file.image);
        // The wrong orientation must be far worse: the control shows the metric can fail.
        let mirrored = EnvMap::load(
            &dir.join(format!("{name}Cube.exr")),
            None,
            &Transform {
                mirror: true,
                ..Default::default()
            },
        )
        .unwrap();
        let bad = convert(
            &mirrored,
            &ConvertOptions {
                to: Mapping::LatLong,
                size: Some(w),
                supersample: 2,
                openexr: true,
            },
        )
        .unwrap();
        let e3 = tonemapped_rmse(&bad[0].image, &ll_file.image);
        if let Some(dump) = std::env::var_os("IBL_DUMP") {
            let o = ibl_image::WriteOptions::default();
            let d = std::path::PathBuf::from(dump);
            ibl_image::write(
                &d.join(format!("{name}_ll_from_cube.exr")),
                &to_ll[0].image,
                &o,
            )
            .unwrap();
            ibl_image::write(
                &d.join(format!("{name}_cube_from_ll.exr")),
                &to_cube[0].image,
                &o,
            )
            .unwrap();
            ibl_image::write(
                &d.join(format!("{name}_ll_from_cube.png")),
                &to_ll[0].image,
                &o,
            )
            .unwrap();
            ibl_image::write(&d.join(format!("{name}_ll_ref.png")), &ll_file.image, &o).unwrap();
            let diff: Vec<Vec4> = to_ll[0]
                .image
                .pixels
                .iter()
                .zip(&ll_file.image.pixels)
                .map(|(a, b)| ((*a - *b).abs() * 4.0).truncate().extend(1.0))
                .collect();
            ibl_image::write(
                &d.join(format!("{name}_ll_diff.png")),
                &Image::from_pixels(w, ll_file.image.height, diff).unwrap(),
                &o,
            )
            .unwrap();
        }
        eprintln!(
            "{name}: cube→lat-long RMSE {e1:.4}, lat-long→cube RMSE {e2:.4}, mirrored control {e3:.4}"
        );
        // WavyLines' thin lines are sharper in OpenEXR's lat-long than a 256² cube can hold,
        // so cube → lat-long differs by blur (RMSE ≈ 0.036); orientation errors give ≥ 0.08.
        assert!(e1 < 0.045 && e2 < 0.03, "{name}: {e1} {e2}");
        assert!(
            e3 > 2.0 * e1.max(e2).max(0.005),
            "{name}: control {e3} vs {e1}"
        );
    }
}

#[test]
fn lookups_at_texel_centres_return_texels() {
    let img = latlong_of(64, lobes);
    let env = EnvMap::from_image(&img, None, Mapping::LatLong, &Transform::default()).unwrap();
    for (i, j) in [(0, 0), (10, 5), (63, 31), (32, 16)] {
        assert!(
            (env.eval(latlong_dir(i, j, 64, 32)) - rgb(&img, i, j))
                .abs()
                .max_element()
                < 1e-4
        );
    }
    // OpenEXR placement: pixel (i, j) sits at u = i/(w−1), v = j/(h−1).
    let exr = EnvMap::from_image(
        &img,
        Some(EnvmapAttr::LatLong),
        Mapping::LatLong,
        &Transform::default(),
    )
    .unwrap();
    let (u, v) = (10.0 / 63.0, 5.0 / 31.0);
    let phi = (0.5 - u) * std::f32::consts::TAU;
    let theta = v * std::f32::consts::PI;
    let d = Vec3::new(
        theta.sin() * phi.sin(),
        theta.cos(),
        theta.sin() * phi.cos(),
    );
    assert!((exr.eval(d) - rgb(&img, 10, 5)).abs().max_element() < 1e-4);
    let _ = Vec2::ZERO;
}

#[test]
fn a_perspective_mirror_ball_converts_back_with_its_field_of_view() {
    // Ray-trace a unit chrome ball seen by a pinhole camera at distance 1/sin(fov/2), the
    // silhouette inscribed in the image.
    let (n, fov) = (320usize, 40f32);
    let half = (fov * 0.5).to_radians();
    let dist = 1.0 / half.sin();
    let mut photo = Image::new(n, n).unwrap();
    for j in 0..n {
        for i in 0..n {
            let x = (i as f32 + 0.5) / n as f32 * 2.0 - 1.0;
            let y = 1.0 - (j as f32 + 0.5) / n as f32 * 2.0;
            let v = Vec3::new(x * half.tan(), y * half.tan(), -1.0).normalize();
            let o = Vec3::new(0.0, 0.0, dist);
            let b = o.dot(v);
            let disc = b * b - (o.length_squared() - 1.0);
            if disc < 0.0 {
                continue;
            }
            let p = o + v * (-b - disc.sqrt());
            let refl = v - 2.0 * v.dot(p) * p;
            photo.set(i, j, smooth(refl.normalize()).extend(1.0));
        }
    }
    let truth = latlong_of(128, smooth);
    // Away from the blind cone around −Z (half-angle fov/2) and the squeezed rim.
    let mask =
        |x: usize, y: usize| latlong_dir(x, y, 128, 64).z > -(half + 35f32.to_radians()).cos();
    let mut errors = Vec::new();
    for fov_deg in [Some(fov), None] {
        let view = ibl_envmap::BallView {
            centre: Vec2::splat(n as f32 / 2.0),
            radius: n as f32 / 2.0,
            fov_deg,
        };
        let env =
            EnvMap::from_disc(&photo, Mapping::MirrorBall, view, &Transform::default()).unwrap();
        let ll = convert(
            &env,
            &ConvertOptions {
                to: Mapping::LatLong,
                size: Some(128),
                supersample: 2,
                openexr: false,
            },
        )
        .unwrap();
        errors.push(rmse(&truth, &ll[0].image, mask));
    }
    eprintln!("perspective / orthographic RMSE: {errors:?}");
    assert!(errors[0] < 0.01, "perspective model RMSE {}", errors[0]);
    assert!(
        errors[1] > 3.0 * errors[0],
        "the orthographic reading should be clearly worse: {errors:?}"
    );
}
