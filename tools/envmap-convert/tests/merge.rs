//! `envmap-convert merge` end to end: JPEG brackets with EXIF, linear 16-bit TIFFs with
//! --times, a response file round trip, --align and --white, and bad input that must fail
//! with a clear error and leave no output behind.

use glam::Vec4;
use ibl_capture::synth::{self, Camera};
use ibl_image::Image;
use std::path::{Path, PathBuf};
use std::process::Command;

fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_envmap-convert"))
        .arg("merge")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The generated scene with a lamp (40×24 px, clipped in every photo) at (50, 10).
fn scene() -> Image {
    let mut img = synth::scene(256, 128);
    for y in 10..34 {
        for x in 50..90 {
            img.set(x, y, Vec4::new(1e7, 1e7, 1e7, 1.0));
        }
    }
    img
}

/// Three JPEGs two stops apart (median at code 128 in the middle one), with EXIF exposure
/// times at f/4, ISO 200 unless `exif` is false; returns the paths and relative exposures.
fn jpegs(dir: &Path, img: &Image, exif: bool) -> (Vec<PathBuf>, Vec<f64>) {
    let cam = Camera::default();
    let mut lum: Vec<f32> = img.pixels.iter().map(|p| p.y).collect();
    lum.sort_by(f32::total_cmp);
    let mid = cam.exposure_at(128.0) / lum[lum.len() / 2] as f64;
    let xs = vec![mid / 4.0, mid, mid * 4.0];
    let paths = xs
        .iter()
        .enumerate()
        .map(|(j, &x)| {
            // X = t · 2 / 16  ⇒  t = 8 X.
            let e = exif.then_some((8.0 * x, 4.0, 200));
            let bytes = synth::jpeg(&cam.photograph(img, x), img.width, img.height, 95, e).unwrap();
            let p = dir.join(format!("p{j}.jpg"));
            std::fs::write(&p, bytes).unwrap();
            p
        })
        .collect();
    (paths, xs)
}

fn no_output(dir: &Path, out: &Path) {
    assert!(!out.exists(), "{} was written", out.display());
    let tmp: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(tmp.is_empty(), "temporary files left: {tmp:?}");
}

#[test]
fn a_jpeg_bracket_merges_to_the_scene_and_records_how() {
    let dir = tempfile::tempdir().unwrap();
    let img = scene();
    let (paths, xs) = jpegs(dir.path(), &img, true);
    let out = dir.path().join("hdr.exr");
    let csv = dir.path().join("response.csv");
    let (ok, err) = run(&[
        s(&paths[2]),
        s(&paths[0]),
        s(&paths[1]),
        "-o",
        s(&out),
        "--save-response",
        s(&csv),
    ]);
    assert!(ok, "{err}");
    let loaded = ibl_image::read(&out).unwrap();
    let a = &loaded.attributes;
    let recorded: Vec<f64> = a
        .text("ibl:exposures")
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    for (r, x) in recorded.iter().zip(&xs) {
        assert!((r / x - 1.0).abs() < 1e-5, "{r} vs {x}");
    }
    assert_eq!(a.text("ibl:response"), Some("debevec"));
    let clipped = a.int("ibl:clipped_px").unwrap();
    assert!(
        err.contains(&format!("{clipped} px clipped in every exposure")),
        "{err}"
    );
    assert!(err.contains("px clipped in every exposure — their radiance is a lower bound"));
    // The truth's count (some channel at code ≥ 250 in the shortest photo: the lamp, the sun,
    // bright windows), up to JPEG ringing at their edges.
    let cam = Camera::default();
    let truth = img
        .pixels
        .iter()
        .filter(|p| {
            [p.x, p.y, p.z]
                .iter()
                .any(|&v| cam.code(v as f64 * xs[0]).round() >= 250.0)
        })
        .count() as i32;
    assert!(
        truth >= 960 && (clipped - truth).abs() <= truth / 20,
        "{clipped} vs {truth}"
    );
    // The response file is the recorded one.
    let file = ibl_capture::Response::load(&csv).unwrap();
    let rec = ibl_capture::record::response_from(a).unwrap();
    for c in 0..3 {
        for z in 0..256 {
            let (f, r) = (file.curves[c][z], rec.curves[c][z]);
            assert!((f - r).abs() <= 1e-5 * f.abs(), "{c} {z}: {f} vs {r}");
        }
    }
    // Against the truth, after the unknown scale (the camera's f(128)), over texels some
    // photo measured.
    let k = cam.exposure_at(128.0);
    let mut errs: Vec<f64> = Vec::new();
    for (m, t) in loaded.image.pixels.iter().zip(&img.pixels) {
        let seen = xs.iter().any(|&x| {
            [t.x, t.y, t.z].iter().all(|&v| {
                let z = cam.code(v as f64 * x).round();
                z > 3.0 && z < 250.0
            })
        });
        if seen {
            for c in 0..3 {
                let (m, t) = (m.to_array()[c] as f64 * k, t.to_array()[c] as f64);
                errs.push((m - t).abs() / t);
            }
        }
    }
    errs.sort_by(f64::total_cmp);
    let med = errs[errs.len() / 2];
    assert!(errs.len() > img.pixels.len(), "{}", errs.len());
    assert!(med < 0.03, "median relative error {med}");

    // The saved response, loaded back, gives the same image bit for bit.
    let again = dir.path().join("again.exr");
    let (ok, err) = run(&[
        s(&paths[0]),
        s(&paths[1]),
        s(&paths[2]),
        "-o",
        s(&again),
        "--response",
        s(&csv),
    ]);
    assert!(ok, "{err}");
    assert_eq!(ibl_image::read(&again).unwrap().image, loaded.image);
}

#[test]
fn linear_sixteen_bit_tiffs_with_times_merge_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let img = synth::scene(128, 64);
    let xs = [0.01, 0.04, 0.16];
    let mut paths = Vec::new();
    for (j, x) in xs.iter().enumerate() {
        let buf: image::ImageBuffer<image::Rgb<u16>, Vec<u16>> =
            image::ImageBuffer::from_fn(128, 64, |u, v| {
                let p = img.get(u as usize, v as usize);
                image::Rgb(
                    [p.x, p.y, p.z].map(|c| (c as f64 * x * 65535.0).round().min(65535.0) as u16),
                )
            });
        let p = dir.path().join(format!("l{j}.tif"));
        buf.save(&p).unwrap();
        paths.push(p);
    }
    let out = dir.path().join("lin.exr");
    let (ok, err) = run(&[
        s(&paths[0]),
        s(&paths[1]),
        s(&paths[2]),
        "-o",
        s(&out),
        "--times",
        "0.01,0.04,0.16",
        "--linear",
    ]);
    assert!(ok, "{err}");
    let got = ibl_image::read(&out).unwrap();
    assert_eq!(got.attributes.text("ibl:response"), Some("linear"));
    // f(z) = z / 65535 (1 = full scale, linear): E = L wherever a photo measured it, to
    // within 16-bit quantisation of the photo with the most weight.
    let mut worst = 0.0f64;
    for (m, t) in got.image.pixels.iter().zip(&img.pixels) {
        for c in 0..3 {
            let t = t.to_array()[c] as f64;
            let measured = xs.iter().any(|x| {
                let p = t * x;
                p > 3.0 / 255.0 && p < 250.0 / 255.0
            });
            if measured {
                worst = worst.max((m.to_array()[c] as f64 - t).abs() / t);
            }
        }
    }
    assert!(worst < 2e-3, "worst relative error {worst}");
}

#[test]
fn align_and_white_report_and_record_what_they_did() {
    let dir = tempfile::tempdir().unwrap();
    let big = synth::scene(320, 160);
    let cam = Camera::default();
    let offsets = [(20usize, 20usize), (26, 15), (20, 20)];
    let xs = [0.02, 0.08, 0.32];
    let mut paths = Vec::new();
    for (j, ((ox, oy), x)) in offsets.iter().zip(xs).enumerate() {
        let crop = big.crop(*ox, *oy, 256, 128).unwrap();
        let bytes = synth::jpeg(&cam.photograph(&crop, x), 256, 128, 95, None).unwrap();
        let p = dir.path().join(format!("a{j}.jpg"));
        std::fs::write(&p, bytes).unwrap();
        paths.push(p);
    }
    let out = dir.path().join("al.exr");
    let (ok, err) = run(&[
        s(&paths[0]),
        s(&paths[1]),
        s(&paths[2]),
        "-o",
        s(&out),
        "--times",
        "0.02,0.08,0.32",
        "--align",
        "--white",
        "100,60,20,10",
    ]);
    assert!(ok, "{err}");
    // Photos 0 and 2 were taken 6 px left of and 5 px below photo 1 (the middle one), so
    // the scene point at photo 1's (x, y) is at (x + 6, y − 5) in them.
    assert!(
        err.contains("a0.jpg: relative exposure 2.0000e-2  shift +6,-5 px"),
        "{err}"
    );
    let got = ibl_image::read(&out).unwrap();
    assert_eq!(got.attributes.text("ibl:shifts"), Some("6,-5;0,0;6,-5"));
    assert!(got.attributes.text("ibl:white_gains").is_some());
    let region = got.image.crop(100, 60, 20, 10).unwrap();
    let mean = region.pixels.iter().fold(Vec4::ZERO, |a, p| a + *p) / 200.0;
    assert!(
        (mean.x / mean.y - 1.0).abs() < 1e-4 && (mean.z / mean.y - 1.0).abs() < 1e-4,
        "{mean}"
    );
}

#[test]
fn bad_brackets_fail_clearly_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let img = scene();
    let (paths, _) = jpegs(d, &img, true);
    let out = d.join("out.exr");
    let o = s(&out);
    let expect_fail = |args: &[&str], needle: &str| {
        let (ok, err) = run(args);
        assert!(!ok, "succeeded: {args:?}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        no_output(d, &out);
    };
    // One photo.
    expect_fail(&[s(&paths[0]), "-o", o], "at least two photos");
    // Different sizes.
    let small = synth::scene(64, 32);
    let cam = Camera::default();
    let p_small = d.join("small.jpg");
    std::fs::write(
        &p_small,
        synth::jpeg(
            &cam.photograph(&small, 0.1),
            64,
            32,
            90,
            Some((0.1, 4.0, 200)),
        )
        .unwrap(),
    )
    .unwrap();
    expect_fail(&[s(&paths[0]), s(&p_small), "-o", o], "small.jpg is 64×32");
    // Equal exposures.
    expect_fail(
        &[s(&paths[0]), s(&paths[1]), "-o", o, "--times", "0.1,0.1"],
        "have the same exposure",
    );
    // No EXIF and no --times: the error names the file.
    let (bare, _) = jpegs(&d.join("bare").tap_mkdir(), &img, false);
    expect_fail(
        &[s(&bare[0]), s(&bare[1]), "-o", o],
        "p0.jpg: no EXIF exposure time",
    );
    // A corrupt JPEG (truncated after its headers).
    let bytes = std::fs::read(&paths[1]).unwrap();
    let broken = d.join("broken.jpg");
    std::fs::write(&broken, &bytes[..bytes.len() / 3]).unwrap();
    expect_fail(&[s(&paths[0]), s(&broken), "-o", o], "broken.jpg");
    // All black and all white.
    for (name, v) in [("black", 0u8), ("white", 255u8)] {
        let ps: Vec<PathBuf> = (0..2)
            .map(|j| {
                let p = d.join(format!("{name}{j}.jpg"));
                let codes = vec![v; 64 * 32 * 3];
                let t = 0.01 * (j + 1) as f64;
                std::fs::write(
                    &p,
                    synth::jpeg(&codes, 64, 32, 90, Some((t, 4.0, 200))).unwrap(),
                )
                .unwrap();
                p
            })
            .collect();
        expect_fail(&[s(&ps[0]), s(&ps[1]), "-o", o], "all-black or all-white");
    }
    // Overwriting an input.
    expect_fail(
        &[s(&paths[0]), s(&paths[1]), "-o", s(&paths[1])],
        "refusing to overwrite the input",
    );
    assert!(paths[1].exists());
}

#[test]
fn a_bracket_whose_aperture_varies_merges_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let img = synth::scene(128, 64);
    let cam = Camera::default();
    // Same time and ISO, f/4 then f/8: two stops apart through the aperture alone.
    let paths: Vec<PathBuf> = [(4.0, 0.02), (8.0, 0.005)]
        .iter()
        .enumerate()
        .map(|(j, &(n, x))| {
            let bytes = synth::jpeg(
                &cam.photograph(&img, x),
                128,
                64,
                95,
                Some((x * n * n, n, 100)),
            )
            .unwrap();
            let p = dir.path().join(format!("f{j}.jpg"));
            std::fs::write(&p, bytes).unwrap();
            p
        })
        .collect();
    let out = dir.path().join("f.exr");
    let (ok, err) = run(&[s(&paths[0]), s(&paths[1]), "-o", s(&out)]);
    assert!(ok, "{err}");
    assert!(
        err.contains("warning: the aperture varies across the bracket (f/4 … f/8)"),
        "{err}"
    );
}

trait TapMkdir {
    fn tap_mkdir(self) -> Self;
}

impl TapMkdir for PathBuf {
    fn tap_mkdir(self) -> Self {
        std::fs::create_dir_all(&self).unwrap();
        self
    }
}
