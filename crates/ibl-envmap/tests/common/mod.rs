//! Test helpers: synthetic maps from analytic functions, shared-asset lookup.
#![allow(dead_code)]

use glam::{Vec3, Vec4};
use ibl_image::Image;
use std::path::{Path, PathBuf};

/// `IBL_SHARED_ASSETS/rel` or `<repo>/../shared/assets/rel`, with a NOTICE when absent.
pub fn shared_asset(rel: &str) -> Option<PathBuf> {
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

/// The direction of lat-long texel (i, j) of a w × h map (our centred placement), written
/// out from the formulas of the issue, independently of the crate.
pub fn latlong_dir(i: usize, j: usize, w: usize, h: usize) -> Vec3 {
    latlong_uv_dir((i as f32 + 0.5) / w as f32, (j as f32 + 0.5) / h as f32)
}

/// The direction of lat-long coordinates (u, v), from the formulas.
pub fn latlong_uv_dir(u: f32, v: f32) -> Vec3 {
    let phi = (0.5 - u) * std::f32::consts::TAU;
    let theta = v * std::f32::consts::PI;
    Vec3::new(
        theta.sin() * phi.sin(),
        theta.cos(),
        theta.sin() * phi.cos(),
    )
}

/// A w × w/2 lat-long image of `f`.
pub fn latlong_of(w: usize, f: impl Fn(Vec3) -> Vec3) -> Image {
    let h = w / 2;
    let mut img = Image::new(w, h).unwrap();
    for j in 0..h {
        for i in 0..w {
            img.set(i, j, f(latlong_dir(i, j, w, h)).extend(1.0));
        }
    }
    img
}

/// A smooth, everywhere-positive, direction-dependent colour.
pub fn smooth(d: Vec3) -> Vec3 {
    Vec3::new(
        1.0 + 0.5 * d.x + 0.25 * d.y * d.z,
        1.0 + 0.5 * d.y - 0.2 * d.x * d.x,
        1.0 + 0.5 * d.z + 0.3 * d.x * d.y,
    )
}

/// A map with a few bright lobes of different sizes on a dim, varying background: a hard
/// case for samplers.
pub fn lobes(d: Vec3) -> Vec3 {
    let lobe = |axis: Vec3, k: f32| (k * (d.dot(axis.normalize()) - 1.0)).exp();
    Vec3::splat(0.05 + 0.05 * d.y.max(0.0))
        + Vec3::new(4.0, 3.0, 1.0) * lobe(Vec3::new(0.3, 0.8, 0.5), 40.0)
        + Vec3::new(0.5, 1.0, 2.0) * lobe(Vec3::new(-0.7, -0.2, -0.6), 8.0)
        + Vec3::new(2.0, 0.2, 0.2) * lobe(Vec3::new(0.0, -1.0, 0.05), 20.0)
}

/// Root-mean-square difference of RGB over pixels where `mask` holds.
pub fn rmse(a: &Image, b: &Image, mask: impl Fn(usize, usize) -> bool) -> f32 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let mut acc = 0.0f64;
    let mut n = 0usize;
    for y in 0..a.height {
        for x in 0..a.width {
            if mask(x, y) {
                let d = (a.get(x, y) - b.get(x, y)).truncate();
                acc += d.length_squared() as f64 / 3.0;
                n += 1;
            }
        }
    }
    ((acc / n.max(1) as f64) as f32).sqrt()
}

/// RGB of a pixel.
pub fn rgb(img: &Image, x: usize, y: usize) -> Vec3 {
    let p: Vec4 = img.get(x, y);
    p.truncate()
}

/// Prints a notice straight to the process's stderr: libtest captures `eprintln!` of passing
/// tests, and a skipped check must be visible.
fn notice(args: std::fmt::Arguments) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{args}");
}

/// A 64×32 lat-long of constant rows (so column edges sit at u = k/64 exactly): a bright polar
/// cap (3), a black band (0), a dim lower half (0.25) — pole, zero-pdf and edge cases at once.
pub fn two_level_map() -> Image {
    let mut img = Image::new(64, 32).unwrap();
    for y in 0..32 {
        for x in 0..64 {
            let v = if y < 8 {
                3.0
            } else if y < 20 {
                0.0
            } else {
                0.25
            };
            img.set(x, y, Vec4::new(v, v, v, 1.0));
        }
    }
    img
}
