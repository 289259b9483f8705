//! The `envmap-convert` binary end to end: conversions and their round trip, faces output,
//! `info`, mirror-ball photos (`--crop`, `--detect`, `--ball-fov`), and errors that leave no
//! output behind.

use glam::{Vec3, Vec4};
use ibl_image::{Image, WriteOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_envmap-convert"))
}

fn run(args: &[&str]) -> (bool, String, String) {
    let out = bin().args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn shared_asset(rel: &str) -> Option<PathBuf> {
    let root = std::env::var_os("IBL_SHARED_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets"));
    let p = root.join(rel);
    if p.exists() {
        Some(p)
    } else {
        notice(format_args!(
            "NOTICE: shared asset {} is absent (set IBL_SHARED_ASSETS); skipping that part",
            p.display()
        ));
        None
    }
}

fn latlong(w: usize) -> Image {
    let h = w / 2;
    let mut img = Image::new(w, h).unwrap();
    for j in 0..h {
        for i in 0..w {
            let phi = (0.5 - (i as f32 + 0.5) / w as f32) * std::f32::consts::TAU;
            let th = (j as f32 + 0.5) / h as f32 * std::f32::consts::PI;
            let d = Vec3::new(th.sin() * phi.sin(), th.cos(), th.sin() * phi.cos());
            img.set(
                i,
                j,
                Vec4::new(
                    1.0 + 0.5 * d.x,
                    1.0 + 0.5 * d.y,
                    1.0 + 0.5 * d.z + 2.0 * d.x.max(0.0).powi(8),
                    1.0,
                ),
            );
        }
    }
    img
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn latlong_cube_latlong_round_trip_and_faces() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let src = d.join("src.pfm");
    ibl_image::write(&src, &latlong(128), &WriteOptions::default()).unwrap();
    let cube = d.join("cube.exr");
    let (ok, _, err) = run(&[s(&src), s(&cube), "--to", "cube", "--size", "32"]);
    assert!(ok, "{err}");
    assert!(err.contains("Mtexel/s"), "{err}");
    let c = ibl_image::read(&cube).unwrap();
    assert_eq!(
        (c.image.width, c.image.height, c.envmap),
        (32, 192, Some(ibl_image::EnvmapAttr::Cube))
    );
    let back = d.join("back.pfm");
    let (ok, _, err) = run(&[s(&cube), s(&back), "--size", "128"]);
    assert!(ok, "{err}");
    let b = ibl_image::read(&back).unwrap().image;
    let a = latlong(128);
    let rmse = (a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(x, y)| (*x - *y).truncate().length_squared() as f64)
        .sum::<f64>()
        / (3.0 * a.pixels.len() as f64))
        .sqrt();
    assert!(rmse < 0.02, "round trip RMSE {rmse}");
    // Faces output: six files; reading any one back gives the map again.
    let faces = d.join("sky.hdr");
    let (ok, _, err) = run(&[
        s(&src),
        s(&faces),
        "--to",
        "faces",
        "--size",
        "16",
        "--supersample",
        "2",
    ]);
    assert!(ok, "{err}");
    for f in ["px", "nx", "py", "ny", "pz", "nz"] {
        assert!(d.join(format!("sky_{f}.hdr")).exists(), "sky_{f}.hdr");
    }
    assert!(!faces.exists());
    let png = d.join("preview.png");
    let (ok, _, err) = run(&[
        s(&d.join("sky_ny.hdr")),
        s(&png),
        "--exposure",
        "-1",
        "--rotate-y",
        "-90",
        "--mirror",
        "--scale",
        "2",
    ]);
    assert!(ok, "{err}");
    assert_eq!(
        ibl_image::read(&png).unwrap().image.width,
        2 * ibl_image::read(&png).unwrap().image.height
    );
    // Mirror ball and angular, and info on each.
    for kind in ["mirrorball", "angular", "cross"] {
        let out = d.join(format!("{kind}.exr"));
        let (ok, _, err) = run(&[
            s(&src),
            s(&out),
            "--to",
            kind,
            "--size",
            "32",
            "--supersample",
            "1",
        ]);
        assert!(ok, "{kind}: {err}");
        let (ok, stdout, err) = run(&["info", s(&out), "--from", kind]);
        assert!(ok, "{kind}: {err}");
        assert!(
            stdout.contains(&format!("parameterization: {kind}")),
            "{stdout}"
        );
    }
}

#[test]
fn info_reports_resolution_luminance_brightest_direction_and_power() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.exr");
    // Constant 1 except a bright texel at +X (u = 1/4, v = 1/2).
    let mut img = Image::new(64, 32).unwrap();
    img.pixels.iter_mut().for_each(|p| *p = Vec4::ONE);
    img.set(16, 16, Vec4::new(100.0, 100.0, 100.0, 1.0));
    ibl_image::write(&p, &img, &WriteOptions::default()).unwrap();
    let (ok, stdout, err) = run(&["info", s(&p)]);
    assert!(ok, "{err}");
    assert!(stdout.contains("parameterization: latlong"), "{stdout}");
    assert!(stdout.contains("resolution:       64×32"), "{stdout}");
    assert!(stdout.contains("max 1.000000e2"), "{stdout}");
    assert!(stdout.contains("min 1.000000e0"), "{stdout}");
    // The texel centre at u = 16.5/64, v = 16.5/32.
    let phi = (0.5f32 - 16.5 / 64.0) * std::f32::consts::TAU;
    let th = 16.5f32 / 32.0 * std::f32::consts::PI;
    let x = th.sin() * phi.sin();
    assert!(stdout.contains(&format!("direction ({x:.4}")), "{stdout}");
    // Power: 4π + 99 × the texel's solid angle.
    let omega = std::f64::consts::TAU / 64.0
        * ((16.0 / 32.0 * std::f64::consts::PI).cos() - (17.0 / 32.0 * std::f64::consts::PI).cos());
    let power = 4.0 * std::f64::consts::PI + 99.0 * omega;
    let line = stdout
        .lines()
        .find(|l| l.starts_with("total power:"))
        .unwrap();
    let got: f64 = line.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(
        (got - power).abs() < 1e-4 * power,
        "power {got} vs {power}: {line}"
    );
}

#[test]
fn errors_are_clear_and_leave_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let src = d.join("src.pfm");
    ibl_image::write(&src, &latlong(32), &WriteOptions::default()).unwrap();
    let out = d.join("out.exr");
    for (args, needle) in [
        (vec![s(&src), s(&out), "--to", "sphere"], "sphere"),
        (vec![s(&src), s(&src)], "refusing to overwrite"),
        (vec![s(&src), s(&out), "--from", "cube"], "aspect ratio"),
        (vec![s(&src), s(&out), "--size", "33"], "even"),
        (
            vec![s(&src), s(&out), "--supersample", "0"],
            "supersampling",
        ),
        (
            vec![s(&src), s(&d.join("out.tif"))],
            "unknown image extension",
        ),
        (vec![s(&d.join("missing.exr")), s(&out)], "missing.exr"),
        (vec![s(&src), s(&out), "--crop", "1,2"], "CX,CY,R"),
        (vec![s(&src), s(&out), "--from", "mirrorball"], "not square"),
    ] {
        let (ok, _, err) = run(&args);
        assert!(!ok, "{args:?} should fail");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} left an output");
    }
    let names: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn mirror_ball_photos_with_crop_detect_and_fov() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A synthetic photo: a mirror ball of radius 40 at (50, 45) in a 100 × 90 frame.
    let mut photo = Image::new(100, 90).unwrap();
    for y in 0..90 {
        for x in 0..100 {
            let (px, py) = (
                (x as f32 + 0.5 - 50.0) / 40.0,
                (45.0 - y as f32 - 0.5) / 40.0,
            );
            let r2 = px * px + py * py;
            let v = if r2 <= 1.0 {
                let n = Vec3::new(px, py, (1.0 - r2).sqrt());
                let refl = -Vec3::Z + 2.0 * n.z * n;
                Vec4::new(
                    1.0 + 0.5 * refl.x,
                    1.0 + 0.5 * refl.y,
                    1.0 + 0.5 * refl.z,
                    1.0,
                )
            } else {
                Vec4::new(0.1, 0.1, 0.1, 1.0)
            };
            photo.set(x, y, v);
        }
    }
    let p = d.join("photo.pfm");
    ibl_image::write(&p, &photo, &WriteOptions::default()).unwrap();
    let out = d.join("ll.pfm");
    let (ok, _, err) = run(&[
        s(&p),
        s(&out),
        "--crop",
        "50,45,40",
        "--size",
        "64",
        "--supersample",
        "2",
    ]);
    assert!(ok, "{err}");
    let ll = ibl_image::read(&out).unwrap().image;
    // Its centre column looks at +Z: (1, 1, 1.5).
    let c = ll.get(32, 16).truncate();
    assert!(
        (c - Vec3::new(1.0, 1.0, 1.5)).abs().max_element() < 0.05,
        "{c}"
    );
    // --detect finds the same disc.
    let (ok, _, err) = run(&[
        s(&p),
        s(&out),
        "--detect",
        "--size",
        "64",
        "--supersample",
        "1",
    ]);
    assert!(ok, "{err}");
    assert!(err.contains("detected ball"), "{err}");
    let (ok, _, err) = run(&[
        s(&p),
        s(&out),
        "--crop",
        "50,45,40",
        "--ball-fov",
        "20",
        "--size",
        "64",
        "--supersample",
        "1",
    ]);
    assert!(ok, "{err}");
    // The real photographs.
    if let Some(room) = shared_asset("probes/mirrorball-photos/room.jpg") {
        let out = d.join("room.exr");
        let (ok, _, err) = run(&[
            s(&room),
            s(&out),
            "--detect",
            "--size",
            "256",
            "--supersample",
            "1",
        ]);
        assert!(ok, "{err}");
        assert!(err.contains("detected ball: centre (20"), "{err}");
        assert_eq!(ibl_image::read(&out).unwrap().image.width, 256);
    }
}

#[test]
fn dishonest_inputs_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ll = d.join("world.exr");
    ibl_image::write(&ll, &latlong(128), &WriteOptions::default()).unwrap();
    let ball = d.join("ball.pfm");
    ibl_image::write(
        &ball,
        &Image::new(64, 64).unwrap(),
        &WriteOptions::default(),
    )
    .unwrap();
    let out = d.join("out.exr");
    for (args, needle) in [
        // A crop off the photo used to give an all-black map and exit 0.
        (
            vec![s(&ball), s(&out), "--crop", "500,32,30"],
            "beyond the 64×64 image",
        ),
        // Detection in a lat-long map used to "find" an 8 px ball.
        (vec![s(&ll), s(&out), "--detect"], "no clear ball"),
        (
            vec![s(&ll), s(&out), "--ball-reflectance", "1.5"],
            "reflectance",
        ),
        (vec![s(&ll), s(&out), "--rotate", "1,2"], "X,Y,Z"),
        (
            vec![s(&ll), s(&out), "--from", "latlong", "--crop", "1,1,1"],
            "apply to mirror-ball",
        ),
    ] {
        let (ok, _, err) = run(&args);
        assert!(!ok, "{args:?} should fail");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} left an output");
    }
    let (ok, _, err) = run(&["info", s(&ball), "--crop", "500,32,30"]);
    assert!(!ok && err.contains("beyond"), "{err}");
}

#[test]
fn merge_views_matches_the_library_and_refuses_opposite_views() {
    use ibl_envmap::two_view::{TwoViewOptions, View, merge_views};
    use ibl_envmap::{EnvMap, Mapping, Transform};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ll = d.join("world.exr");
    ibl_image::write(&ll, &latlong(128), &WriteOptions::default()).unwrap();
    // View A in the world's frame; view B's camera turned by 90° about +Y, so its own frame
    // is the world turned by −90°.
    let (a, b) = (d.join("a.exr"), d.join("b.exr"));
    for (out, rot) in [(&a, "0"), (&b, "-90")] {
        let args = [s(&ll), s(out), "--to", "mirrorball", "--size", "96"];
        let (ok, _, err) = run(&[&args[..], &["--rotate-y", rot]].concat());
        assert!(ok, "{err}");
    }
    let m = d.join("merged.exr");
    let args = ["merge-views", s(&a), s(&b), "-o", s(&m), "--angle", "90"];
    let (ok, _, err) = run(&[&args[..], &["--size", "64", "--supersample", "2"]].concat());
    assert!(ok, "{err}");
    let got = ibl_image::read(&m).unwrap();
    assert_eq!(
        ibl_envmap::recorded_mapping(&got).unwrap(),
        Some(Mapping::LatLong)
    );
    let load = |p: &Path| EnvMap::load(p, Some(Mapping::MirrorBall), &Transform::default());
    let (ea, eb) = (load(&a).unwrap(), load(&b).unwrap());
    let va = View {
        map: &ea,
        blind_deg: 0.0,
        mask: None,
    };
    let vb = View { map: &eb, ..va };
    let o = TwoViewOptions {
        angle_deg: 90.0,
        width: 64,
        supersample: 2,
        openexr: true,
        ..Default::default()
    };
    let want = merge_views(&va, &vb, &o, &|_, _| {}).unwrap().image;
    assert_eq!(got.image.pixels, want.pixels);
    // Opposite views hide each other's photographer in their blind spots: refused, no output.
    let m2 = d.join("m2.exr");
    let (ok, _, err) = run(&["merge-views", s(&a), s(&b), "-o", s(&m2), "--angle", "180"]);
    assert!(!ok && err.contains("apart"), "{err}");
    assert!(!m2.exists());
    let (ok, _, err) = run(&[&args[..], &["--mask", "no_such_mask.png"]].concat());
    assert!(!ok && err.contains("no_such_mask.png"), "{err}");
}

#[test]
fn an_angular_map_written_is_read_back_as_angular() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ll = d.join("world.exr");
    ibl_image::write(&ll, &latlong(128), &WriteOptions::default()).unwrap();
    for ext in ["exr", "hdr"] {
        // The name says nothing: without the recorded kind a square map is a mirror ball.
        let ang = d.join(format!("map.{ext}"));
        let (ok, _, err) = run(&[s(&ll), s(&ang), "--to", "angular", "--size", "64"]);
        assert!(ok, "{err}");
        let (ok, info, err) = run(&["info", s(&ang)]);
        assert!(ok, "{err}");
        assert!(info.contains("parameterization: angular"), "{info}");
        // Back to lat-long, it is the map again (not a mirror ball's warp of it).
        let back = d.join(format!("back_{ext}.pfm"));
        let (ok, _, err) = run(&[s(&ang), s(&back), "--size", "64"]);
        assert!(ok, "{err}");
        let a = ibl_image::read(&back).unwrap().image;
        let b = latlong(64);
        let err = (0..64 * 32)
            .map(|k| (a.pixels[k] - b.pixels[k]).truncate().abs().max_element())
            .fold(0.0f32, f32::max);
        assert!(err < 0.15, ".{ext}: max error {err}");
    }
}

#[test]
fn rotate_matches_the_library_and_threads_do_not_change_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ll = d.join("world.exr");
    ibl_image::write(&ll, &latlong(128), &WriteOptions::default()).unwrap();
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = d.join(format!("rot{threads}.pfm"));
        let (ok, _, err) = run(&[
            s(&ll),
            s(&out),
            "--rotate",
            "24,-10,1",
            "--rotate-y",
            "30",
            "--size",
            "96",
            "--threads",
            threads,
        ]);
        assert!(ok, "{err}");
        outs.push(std::fs::read(&out).unwrap());
    }
    assert!(outs[0] == outs[1], "1 and 2 threads differ");
    // The same transform through the library, as a scene's [environment] rotate builds it.
    let t = ibl_envmap::Transform {
        rotate_y_deg: 30.0,
        rotate_deg: Vec3::new(24.0, -10.0, 1.0),
        ..Default::default()
    };
    let env = ibl_envmap::EnvMap::load(&ll, None, &t).unwrap();
    let opts = ibl_envmap::convert::ConvertOptions {
        to: ibl_envmap::Mapping::LatLong,
        size: Some(96),
        supersample: 4,
        openexr: false,
    };
    let lib = ibl_envmap::convert::convert(&env, &opts)
        .unwrap()
        .remove(0)
        .image;
    let cli = ibl_image::read(&d.join("rot1.pfm")).unwrap().image;
    let rgb = |i: &Image| {
        i.pixels
            .iter()
            .flat_map(|p| p.truncate().to_array())
            .map(f32::to_bits)
            .collect::<Vec<_>>()
    };
    assert_eq!(rgb(&lib), rgb(&cli));
}

/// Prints a notice straight to the process's stderr: libtest captures `eprintln!` of passing
/// tests, and a skipped check must be visible.
fn notice(args: std::fmt::Arguments) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{args}");
}
