//! Capture benchmarks: `envmap-convert merge` of a synthetic 7-photo bracket (4096² JPEGs with
//! EXIF, 2 stops apart, through `ibl_capture::synth`'s known camera) as a whole process —
//! wall time (median), peak RSS, accuracy against the truth — and the same bracket through
//! OpenCV's `createCalibrateDebevec` + `createMergeDebevec` (opencv-python-headless in a venv
//! under target/, installed when missing; skipped with a notice when it cannot be).
//!
//! Accuracy, for both: per channel the unknown scale is fitted as the median ratio to the
//! truth, then the median relative error over texels that some photo measured (every channel
//! inside the trusted codes 4..=249). One function per case, so that more cases can join.

use super::{BenchArgs, median};
use anyhow::{Result, bail};
use ibl_capture::synth::{self, Camera};
use ibl_image::Image;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// A bracket on disk and what it was made from.
struct Bracket {
    truth: Image,
    exposures: Vec<f64>,
    photos: Vec<PathBuf>,
    /// Texels some photo measured (every channel in the trusted range).
    measured: Vec<bool>,
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// Seven JPEGs of the generated scene, 2 stops apart, EXIF at f/8, ISO 100.
fn make_bracket(dir: &Path, side: usize) -> Result<Bracket> {
    let truth = synth::scene(side, side);
    let cam = Camera::default();
    let mut g: Vec<f32> = truth.pixels.par_iter().map(|p| p.y).collect();
    g.par_sort_unstable_by(f32::total_cmp);
    let mid = cam.exposure_at(128.0) / g[g.len() / 2] as f64;
    let exposures: Vec<f64> = (-3..=3).map(|k| mid * 4f64.powi(k)).collect();
    let photos = exposures
        .iter()
        .enumerate()
        .map(|(j, &x)| {
            let bytes = synth::jpeg(
                &cam.photograph(&truth, x),
                side,
                side,
                95,
                Some((64.0 * x, 8.0, 100)),
            )?;
            let p = dir.join(format!("bracket{j}.jpg"));
            ibl_atomic::write_bytes_atomically(&p, &bytes)?;
            Ok(p)
        })
        .collect::<Result<Vec<_>>>()?;
    let measured = truth
        .pixels
        .par_iter()
        .map(|p| {
            exposures.iter().any(|&x| {
                [p.x, p.y, p.z].iter().all(|&v| {
                    let z = cam.code(v as f64 * x).round();
                    z > 3.0 && z < 250.0
                })
            })
        })
        .collect();
    Ok(Bracket {
        truth,
        exposures,
        photos,
        measured,
    })
}

/// Median relative error after fitting each channel's scale, over measured texels.
fn accuracy(b: &Bracket, merged: &Image) -> f64 {
    let pairs = |c: usize| {
        merged
            .pixels
            .par_iter()
            .zip(&b.truth.pixels)
            .zip(&b.measured)
            .filter(|(_, m)| **m)
            .map(move |((m, t), _)| (m.to_array()[c] as f64, t.to_array()[c] as f64))
    };
    let mut errs = Vec::new();
    for c in 0..3 {
        let scale = median(pairs(c).map(|(m, t)| m / t).collect());
        errs.par_extend(pairs(c).map(|(m, t)| (m / scale - t).abs() / t));
    }
    median(errs)
}

/// Our merge as users run it: the whole `envmap-convert merge` process.
fn ours(b: &Bracket, dir: &Path, reps: usize) -> Result<()> {
    let bin = crate::render_bin::tool_binary("envmap-convert")?;
    let out = dir.join("merged.exr");
    let mut times = Vec::new();
    let mut last = String::new();
    for _ in 0..reps.max(3) {
        let t = Instant::now();
        let o = Command::new(&bin)
            .arg("merge")
            .args(&b.photos)
            .arg("-o")
            .arg(&out)
            .output()?;
        times.push(t.elapsed().as_secs_f64());
        last = String::from_utf8_lossy(&o.stderr).into_owned();
        if !o.status.success() {
            bail!("envmap-convert merge failed: {last}");
        }
    }
    let rss = last
        .split("peak RSS ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or("?");
    let phases = last.lines().find(|l| l.starts_with("time:")).unwrap_or("");
    let merged = ibl_image::read(&out)?.image;
    println!(
        "ours (envmap-convert merge, whole process, {} threads): {:.2} s median of {}, peak RSS {rss} MiB, median relative error {:.2} %",
        rayon::current_num_threads(),
        median(times),
        reps.max(3),
        100.0 * accuracy(b, &merged)
    );
    println!("  last run's {phases}");
    Ok(())
}

/// A python with OpenCV: the venv under target/, created when missing.
fn opencv_python() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let target = exe.parent()?.parent()?;
    let venv = target.join("capture-venv");
    let py = venv.join("bin/python");
    let has_cv2 = |py: &Path| {
        Command::new(py)
            .args(["-c", "import cv2"])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if !has_cv2(&py) {
        eprintln!("installing opencv-python-headless into {}", venv.display());
        let made = Command::new("python3")
            .arg("-m")
            .arg("venv")
            .arg(&venv)
            .status();
        let pip = Command::new(venv.join("bin/pip"))
            .args(["install", "-q", "opencv-python-headless"])
            .status();
        if !(made.is_ok_and(|s| s.success()) && pip.is_ok_and(|s| s.success())) {
            return None;
        }
    }
    has_cv2(&py).then_some(py)
}

const OPENCV_SCRIPT: &str = r#"
import sys, time, cv2, numpy as np
out, times, paths = sys.argv[1], np.array([float(t) for t in sys.argv[2].split(',')], np.float32), sys.argv[3:]
t0 = time.perf_counter()
imgs = [cv2.imread(p, cv2.IMREAD_COLOR) for p in paths]
t1 = time.perf_counter()
response = cv2.createCalibrateDebevec().process(imgs, times)
t2 = time.perf_counter()
hdr = cv2.createMergeDebevec().process(imgs, times, response)
t3 = time.perf_counter()
cv2.imwrite(out, hdr)
print(f"{t1 - t0} {t2 - t1} {t3 - t2}")
"#;

/// OpenCV's Debevec calibration and merge of the same photos (in-process times: decode,
/// calibrate, merge; its own threads).
fn opencv(b: &Bracket, dir: &Path, reps: usize) -> Result<()> {
    let Some(py) = opencv_python() else {
        println!(
            "NOTICE: opencv-python-headless could not be installed; OpenCV comparison skipped"
        );
        return Ok(());
    };
    let script = dir.join("opencv_merge.py");
    ibl_atomic::write_bytes_atomically(&script, OPENCV_SCRIPT.as_bytes())?;
    let out = dir.join("opencv.pfm");
    let times: Vec<String> = b.exposures.iter().map(|x| format!("{x:e}")).collect();
    let mut runs: Vec<[f64; 3]> = Vec::new();
    for _ in 0..reps.max(3) {
        let o = Command::new(&py)
            .arg(&script)
            .arg(&out)
            .arg(times.join(","))
            .args(&b.photos)
            .output()?;
        if !o.status.success() {
            bail!(
                "OpenCV script failed: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        let v: Vec<f64> = String::from_utf8_lossy(&o.stdout)
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
        if v.len() == 3 {
            runs.push([v[0], v[1], v[2]]);
        }
    }
    let m = |k: usize| median(runs.iter().map(|r| r[k]).collect());
    // OpenCV writes PFM rows bottom-up and channels as R, G, B; ibl_image reads PFM as its spec
    // says, so the image comes back in our layout.
    let merged = ibl_image::read(&out)?.image;
    let version = Command::new(&py)
        .args(["-c", "import cv2; print(cv2.__version__)"])
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    println!(
        "OpenCV {version} (CalibrateDebevec defaults + MergeDebevec, its own threads): decode {:.2} s, calibrate {:.2} s, merge {:.2} s (medians of {}), median relative error {:.2} %",
        m(0),
        m(1),
        m(2),
        runs.len(),
        100.0 * accuracy(b, &merged)
    );
    Ok(())
}

/// Runs the capture benchmark group.
pub fn run(args: &BenchArgs) -> Result<()> {
    let side = if args.quick { 1024 } else { 4096 };
    let reps = if args.quick { 3 } else { args.reps.max(3) };
    println!(
        "capture: 7 JPEGs of {side}×{side}, 2 stops apart, on {}",
        cpu_model()
    );
    let dir = tempfile::tempdir()?;
    let t = Instant::now();
    let b = make_bracket(dir.path(), side)?;
    eprintln!("(bracket made in {:.1} s)", t.elapsed().as_secs_f64());
    ours(&b, dir.path(), reps)?;
    opencv(&b, dir.path(), reps)?;
    Ok(())
}
