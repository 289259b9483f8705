//! Synthetic brackets of a real HDR map through a known non-linear camera (8-bit codes, JPEG,
//! EXIF exposure): the recovered response and the merged image against the truth, exact
//! clipped/dark counts, and re-alignment of shifted brackets.

use glam::Vec4;
use ibl_capture::bracket::from_codes;
use ibl_capture::synth::{self, Camera};
use ibl_capture::{Calibration, Response, Shift, align, calibrate, load_bracket, merge};
use ibl_image::{CodeData, Codes, Image};
use std::path::{Path, PathBuf};

/// A Poly Haven map from the shared assets, or a generated sky (with a NOTICE) when absent.
fn source_map() -> Image {
    let root = std::env::var_os("IBL_SHARED_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets"));
    let p = root.join("envmaps/polyhaven-1k/empty_warehouse_01_1k.hdr");
    match ibl_image::read(&p) {
        Ok(l) => l.image,
        Err(_) => {
            eprintln!(
                "NOTICE: {} is absent (set IBL_SHARED_ASSETS); using a generated scene",
                p.display()
            );
            sky(1024, 512)
        }
    }
}

fn sky(w: usize, h: usize) -> Image {
    synth::scene(w, h)
}

fn luminance(p: Vec4) -> f32 {
    0.2126 * p.x + 0.7152 * p.y + 0.0722 * p.z
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Exposures two stops apart that put the map's median luminance at code 128 in the middle
/// photo.
fn exposures(map: &Image, cam: &Camera, n: usize) -> Vec<f64> {
    let med = median(map.pixels.iter().map(|p| luminance(*p) as f64).collect());
    let mid = cam.exposure_at(128.0) / med;
    (0..n)
        .map(|j| mid * 4f64.powi(j as i32 - (n / 2) as i32))
        .collect()
}

/// Whether some photo has every channel of the texel inside the trusted range.
fn measured(p: Vec4, cam: &Camera, xs: &[f64]) -> bool {
    xs.iter().any(|&x| {
        [p.x, p.y, p.z].iter().all(|&v| {
            let z = cam.code(v as f64 * x).round();
            z > 3.0 && z < 250.0
        })
    })
}

/// The bracket written as JPEGs with EXIF (f/8, ISO 100, so t = 64·X) and loaded back.
fn jpeg_bracket(map: &Image, cam: &Camera, xs: &[f64], dir: &Path) -> Vec<PathBuf> {
    xs.iter()
        .enumerate()
        .map(|(j, &x)| {
            let codes = cam.photograph(map, x);
            let bytes = synth::jpeg(
                &codes,
                map.width,
                map.height,
                95,
                Some((64.0 * x, 8.0, 100)),
            )
            .unwrap();
            let p = dir.join(format!("b{j}.jpg"));
            std::fs::write(&p, bytes).unwrap();
            p
        })
        .collect()
}

/// The recovered response's ratio to the truth over the middle codes, after fitting the
/// unknown scale: (scale, worst relative deviation).
fn response_error(r: &Response, cam: &Camera, c: usize) -> (f64, f64) {
    let mid = 32..=223usize;
    let ratio: Vec<f64> = mid
        .clone()
        .map(|z| r.curves[c][z] / cam.exposure_at(z as f64))
        .collect();
    let scale = median(ratio.clone());
    let worst = ratio
        .iter()
        .map(|q| (q / scale - 1.0).abs())
        .fold(0.0, f64::max);
    (scale, worst)
}

fn check_method(method: Calibration) {
    let map = source_map();
    let cam = Camera::default();
    let xs = exposures(&map, &cam, 7);
    let dir = tempfile::tempdir().unwrap();
    let paths = jpeg_bracket(&map, &cam, &xs, dir.path());
    let (bracket, warnings) = load_bracket(&paths, None).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    // EXIF: t = 64·X at f/8, ISO 100 gives back X.
    for (p, x) in bracket.photos.iter().zip(&xs) {
        assert!((p.exposure / x - 1.0).abs() < 1e-5, "{} vs {x}", p.exposure);
    }
    let r = calibrate(&bracket, method).unwrap();
    let mut scales = [0.0; 3];
    for (c, s) in scales.iter_mut().enumerate() {
        let (scale, worst) = response_error(&r, &cam, c);
        println!(
            "{}: channel {c}: response within {:.2} %",
            method.name(),
            100.0 * worst
        );
        assert!(
            worst < 0.02,
            "{}: channel {c} response off by {worst}",
            method.name()
        );
        *s = scale;
    }
    let merged = merge(&bracket, &r, &[]).unwrap();
    let errs: Vec<f64> = merged
        .image
        .pixels
        .iter()
        .zip(&map.pixels)
        .filter(|(_, t)| measured(**t, &cam, &xs))
        .flat_map(|(m, t)| {
            (0..3).map(move |c| {
                let (m, t) = (m.to_array()[c] as f64, t.to_array()[c] as f64);
                (m / scales[c] - t).abs() / t.max(1e-12)
            })
        })
        .collect();
    let n = errs.len();
    let med = median(errs);
    println!(
        "{}: merged median relative error {:.3} % over {n} values",
        method.name(),
        100.0 * med
    );
    assert!(n > map.pixels.len() * 3 / 2, "too few measured texels: {n}");
    assert!(med < 0.03, "{}: median relative error {med}", method.name());
}

#[test]
fn debevec_recovers_the_camera_and_the_map() {
    check_method(Calibration::Debevec { lambda: 100.0 });
}

#[test]
fn robertson_recovers_the_camera_and_the_map() {
    check_method(Calibration::Robertson {
        iterations: 100,
        lambda: 100.0,
    });
}

fn codes_of(rgb: Vec<u8>, w: usize, h: usize) -> Codes {
    Codes {
        width: w,
        height: h,
        data: CodeData::U8(rgb),
    }
}

#[test]
fn clipped_and_dark_counts_are_exact() {
    let (w, h) = (256, 128);
    let mut map = sky(w, h);
    let cam = Camera::default();
    let max = map
        .pixels
        .iter()
        .map(|p| p.max_element())
        .fold(0.0, f32::max) as f64;
    // The shortest photo keeps the whole sky below the clip; a lamp is clipped in all three,
    // a black patch dark in all three.
    let x0 = cam.exposure_at(200.0) / max;
    let xs = [x0, 4.0 * x0, 16.0 * x0];
    for y in 10..34 {
        for x in 50..90 {
            map.set(x, y, Vec4::new(1e6, 1e6, 1e6, 1.0));
        }
    }
    for y in 100..110 {
        for x in 7..37 {
            map.set(x, y, Vec4::new(0.0, 0.0, 0.0, 1.0));
        }
    }
    let dark_truth = map
        .pixels
        .iter()
        .filter(|p| {
            [p.x, p.y, p.z]
                .iter()
                .any(|&v| cam.code(v as f64 * xs[2]).round() <= 3.0)
        })
        .count();
    let photos = xs
        .iter()
        .map(|&x| (codes_of(cam.photograph(&map, x), w, h), x))
        .collect();
    let bracket = from_codes(photos).unwrap();
    let r = calibrate(&bracket, Calibration::Debevec { lambda: 100.0 }).unwrap();
    let m = merge(&bracket, &r, &[]).unwrap();
    assert_eq!(m.clipped, 40 * 24);
    assert_eq!(m.dark, dark_truth);
    assert!(dark_truth >= 300);
    // Clipped pixels come from the shortest photo: f(255)/X0, a lower bound far below 1e6.
    let lamp = m.image.get(60, 20);
    let expect = r.curves[0][255] / x0;
    assert!(
        (lamp.x as f64 / expect - 1.0).abs() < 1e-5,
        "{lamp} vs {expect}"
    );
}

#[test]
fn shifted_brackets_are_realigned_to_a_pixel() {
    let map = source_map();
    let cam = Camera::default();
    let xs = exposures(&map, &cam, 5);
    let (w, h) = (map.width - 96, map.height - 96);
    let offsets: [(i32, i32); 5] = [(48, 48), (31, 60), (48, 48), (70, 31), (39, 66)];
    let photos = xs
        .iter()
        .zip(offsets)
        .map(|(&x, (ox, oy))| {
            let crop = map.crop(ox as usize, oy as usize, w, h).unwrap();
            (codes_of(cam.photograph(&crop, x), w, h), x)
        })
        .collect();
    let bracket = from_codes(photos).unwrap();
    let shifts = align(&bracket, 64);
    let (rx, ry) = offsets[xs.len() / 2];
    for (s, (ox, oy)) in shifts.iter().zip(offsets) {
        let expect = Shift {
            dx: rx - ox,
            dy: ry - oy,
        };
        println!("shift {s:?}, expected {expect:?}");
        assert!(
            (s.dx - expect.dx).abs() <= 1 && (s.dy - expect.dy).abs() <= 1,
            "{s:?} vs {expect:?}"
        );
    }
}
