//! Resampling an [`EnvMap`] into any parameterization: each output texel averages K×K
//! filtered lookups spread over its footprint (supersampling), in parallel over rows.
//!
//! EXR outputs of lat-long and cube maps use OpenEXR's texel placement and carry the `envmap`
//! attribute, so OpenEXR's own tools and ours read them identically; other formats use ours
//! (texel centres at (i + 0.5)/n).

use crate::chart::Chart;
use crate::cross::{self, CrossLayout};
use crate::cube::{self, Cube};
use crate::disc::{Disc, Radial};
use crate::envmap::EnvMap;
use crate::grid::{Grid, Placement};
use crate::mapping::Mapping;
use anyhow::{Result, bail};
use glam::{Vec2, Vec3, Vec4};
use ibl_image::{EnvmapAttr, Image};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What to produce.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConvertOptions {
    /// Target parameterization.
    pub to: Mapping,
    /// Lat-long width, cube face edge, or disc diameter; `None` keeps about the input's
    /// texel count.
    pub size: Option<usize>,
    /// K: each output texel averages K×K lookups.
    pub supersample: usize,
    /// Use OpenEXR's texel placement and attribute (for `.exr` lat-long and cube outputs).
    pub openexr: bool,
}

/// One output image: a face suffix (`px` … `nz`) for [`Mapping::Faces`], the pixels, and the
/// EXR `envmap` attribute to write.
#[derive(Clone, Debug)]
pub struct Output {
    /// `Some("px")` … for the six faces of [`Mapping::Faces`].
    pub suffix: Option<&'static str>,
    /// The pixels.
    pub image: Image,
    /// The attribute to write when the output is EXR.
    pub envmap: Option<EnvmapAttr>,
}

/// The number of texels that carry data in the map (for the default output size).
pub fn effective_texels(env: &EnvMap) -> f64 {
    match env.chart() {
        Some(Chart::LatLong(m)) => (m.grid.w * m.grid.h) as f64,
        Some(Chart::Cube(m)) => (6 * m.n * m.n) as f64,
        Some(Chart::Disc(m)) => std::f64::consts::PI * (m.radius as f64).powi(2),
        None => 64.0 * 32.0,
    }
}

/// The output size that keeps about the input's texel count.
pub fn default_size(env: &EnvMap, to: Mapping) -> usize {
    let n = effective_texels(env);
    let s = match to {
        Mapping::LatLong => (2.0 * n).sqrt(),
        Mapping::Cube | Mapping::Faces | Mapping::Cross => (n / 6.0).sqrt(),
        Mapping::MirrorBall | Mapping::Angular => (4.0 * n / std::f64::consts::PI).sqrt(),
    };
    ((s / 2.0).round() as usize * 2).max(2)
}

/// Reports a conversion's progress: called with (rows done, rows in all), from any thread,
/// as rows finish (a front end draws a bar; the values only grow).
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Counts finished rows over all the images one conversion makes.
struct Ticker<'a> {
    done: AtomicUsize,
    total: usize,
    report: Progress<'a>,
}

impl Ticker<'_> {
    fn tick(&self) {
        let d = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        (self.report)(d, self.total);
    }
}

/// Builds an image in parallel over rows from a per-row function (each pixel depends only on
/// its own coordinates, so the result is the same for any number of threads).
fn render_rows(
    w: usize,
    h: usize,
    ticker: &Ticker,
    f: impl Fn(usize, &mut [Vec4]) + Sync,
) -> Result<Image> {
    let mut img = Image::new(w, h)?;
    img.pixels
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(j, row)| {
            f(j, row);
            ticker.tick();
        });
    Ok(img)
}

/// Builds an image in parallel from a per-pixel function.
fn render(
    w: usize,
    h: usize,
    ticker: &Ticker,
    f: impl Fn(usize, usize) -> Vec4 + Sync,
) -> Result<Image> {
    render_rows(w, h, ticker, |j, row| {
        for (i, p) in row.iter_mut().enumerate() {
            *p = f(i, j);
        }
    })
}

/// (sin, cos) of the sub-sample positions along one lat-long axis: `angle(s)` in half turns
/// at s = centre of texel i + offset × texel width, for every texel and offset.
fn axis_table(p: Placement, n: usize, off: &[f32], angle: impl Fn(f32) -> f32) -> Vec<(f32, f32)> {
    let ws = p.coord_to_s(1.0, n) - p.coord_to_s(0.0, n);
    let angle = &angle;
    (0..n)
        .flat_map(|i| {
            let c = p.coord_to_s(i as f32, n);
            off.iter()
                .map(move |&a| ibl_core::trig::sin_cos_pi(angle(c + a * ws)))
        })
        .collect()
}

/// Rows per parallel task and columns per tile of [`render_tiles`].
const BAND_ROWS: usize = 16;
const TILE_COLS: usize = 128;

/// Builds an image in parallel from a per-pixel function, in bands of [`BAND_ROWS`] rows
/// traversed tile by tile ([`TILE_COLS`] columns × the band): neighbouring output texels read
/// neighbouring source texels, so a tile's reads stay in the cache, where a whole lat-long row
/// sweeps across the entire source (a mirror ball's row runs from its centre round its rim).
/// Each pixel depends only on its coordinates, so the order changes no value.
fn render_tiles(
    w: usize,
    h: usize,
    ticker: &Ticker,
    f: impl Fn(usize, usize) -> Vec4 + Sync,
) -> Result<Image> {
    let mut img = Image::new(w, h)?;
    img.pixels
        .par_chunks_mut(w * BAND_ROWS)
        .enumerate()
        .for_each(|(band, px)| {
            let rows = px.len() / w;
            for c0 in (0..w).step_by(TILE_COLS) {
                for r in 0..rows {
                    let j = band * BAND_ROWS + r;
                    for i in c0..(c0 + TILE_COLS).min(w) {
                        px[r * w + i] = f(i, j);
                    }
                }
            }
            (0..rows).for_each(|_| ticker.tick());
        });
    Ok(img)
}

/// [`render_tiles`] reporting finished rows to `progress` (for resamplings outside
/// [`convert`]: the two-view merge).
pub(crate) fn tiled_image(
    w: usize,
    h: usize,
    progress: Progress,
    f: impl Fn(usize, usize) -> Vec4 + Sync,
) -> Result<Image> {
    let ticker = Ticker {
        done: AtomicUsize::new(0),
        total: h,
        report: progress,
    };
    render_tiles(w, h, &ticker, f)
}

/// The lat-long resampling: [`texel`] with the sub-sample directions built from per-axis
/// tables of (sin, cos) — the same directions as [`crate::latlong::uv_to_dir`], bit for bit, without
/// four polynomial evaluations per lookup — looked up four at a time when K is a multiple of 4
/// ([`EnvMap::eval_unit_x4`]; the sums run in the same order, so the result is the same).
fn latlong_image(
    env: &EnvMap,
    (w, h): (usize, usize),
    p: Placement,
    off: &[f32],
    ticker: &Ticker,
) -> Result<Image> {
    let k = off.len();
    let (col_sin, col_cos): (Vec<f32>, Vec<f32>) =
        axis_table(p, w, off, |u| 1.0 - 2.0 * u).into_iter().unzip();
    let rows = axis_table(p, h, off, |v| v);
    let norm = 1.0 / (k * k) as f32;
    render_tiles(w, h, ticker, |i, j| {
        let (sp, cp) = (&col_sin[i * k..(i + 1) * k], &col_cos[i * k..(i + 1) * k]);
        let mut acc = Vec3::ZERO;
        for &(st, ct) in &rows[j * k..(j + 1) * k] {
            if k.is_multiple_of(4) {
                for (sp, cp) in sp.chunks_exact(4).zip(cp.chunks_exact(4)) {
                    let (sp, cp) = (Vec4::from_slice(sp), Vec4::from_slice(cp));
                    let v = env.eval_unit_x4(sp * st, Vec4::splat(ct), cp * st);
                    for c in v {
                        acc += c;
                    }
                }
            } else {
                for (&sp, &cp) in sp.iter().zip(cp) {
                    acc += env.eval_unit(Vec3::new(st * sp, ct, st * cp));
                }
            }
        }
        (acc * norm).extend(1.0)
    })
}

/// Sub-sample offsets in [−0.5, 0.5) of a texel footprint.
fn offsets(k: usize) -> Vec<f32> {
    (0..k).map(|a| (a as f32 + 0.5) / k as f32 - 0.5).collect()
}

/// Averages `env` over the footprint of texel (i, j) of an `n_s × n_t` grid whose cell
/// coordinates map to directions by `dir`.
fn texel(
    env: &EnvMap,
    p: Placement,
    (i, j): (usize, usize),
    (ns, nt): (usize, usize),
    off: &[f32],
    dir: &dyn Fn(Vec2) -> Vec3,
) -> Vec3 {
    let (cs, ct) = (p.coord_to_s(i as f32, ns), p.coord_to_s(j as f32, nt));
    let (ws, wt) = (
        p.coord_to_s(1.0, ns) - p.coord_to_s(0.0, ns),
        p.coord_to_s(1.0, nt) - p.coord_to_s(0.0, nt),
    );
    let mut acc = Vec3::ZERO;
    for &b in off {
        for &a in off {
            acc += env.eval(dir(Vec2::new(cs + a * ws, ct + b * wt)));
        }
    }
    acc / (off.len() * off.len()) as f32
}

/// The six faces of a cube resampled from `env`, OpenGL orientation.
fn cube_faces(
    env: &EnvMap,
    n: usize,
    p: Placement,
    off: &[f32],
    ticker: &Ticker,
) -> Result<Vec<Grid>> {
    (0..6)
        .map(|f| {
            let img = render(n, n, ticker, |i, j| {
                texel(env, p, (i, j), (n, n), off, &|st| {
                    cube::face_to_dir_unnormalized(f, st)
                })
                .extend(1.0)
            })?;
            Ok(Grid::from_image_rect(&img, 0, 0, n, n))
        })
        .collect()
}

fn grid_to_image(g: &Grid) -> Result<Image> {
    Image::from_pixels(
        g.w,
        g.h,
        g.data.iter().map(|c| c.truncate().extend(1.0)).collect(),
    )
}

/// Resamples `env` (including its transform and scale) into `opts.to`.
pub fn convert(env: &EnvMap, opts: &ConvertOptions) -> Result<Vec<Output>> {
    convert_with_progress(env, opts, &|_, _| {})
}

/// [`convert`], reporting finished rows to `progress` as it goes.
pub fn convert_with_progress(
    env: &EnvMap,
    opts: &ConvertOptions,
    progress: Progress,
) -> Result<Vec<Output>> {
    let size = opts.size.unwrap_or_else(|| default_size(env, opts.to));
    if !(2..=32768).contains(&size) {
        bail!("output size {size} is outside [2, 32768]");
    }
    if opts.supersample == 0 || opts.supersample > 64 {
        bail!(
            "supersampling factor {} is outside [1, 64]",
            opts.supersample
        );
    }
    let off = offsets(opts.supersample);
    let total = match opts.to {
        Mapping::LatLong => size / 2,
        Mapping::Cube | Mapping::Faces | Mapping::Cross => 6 * size,
        Mapping::MirrorBall | Mapping::Angular => size,
    };
    let ticker = Ticker {
        done: AtomicUsize::new(0),
        total,
        report: progress,
    };
    let one = |image, envmap| {
        Ok(vec![Output {
            suffix: None,
            image,
            envmap,
        }])
    };
    match opts.to {
        Mapping::LatLong => {
            if !size.is_multiple_of(2) {
                bail!("lat-long width {size} must be even (height = width / 2)");
            }
            let (w, h) = (size, size / 2);
            let p = if opts.openexr {
                Placement::Endpoints
            } else {
                Placement::Centred
            };
            let img = latlong_image(env, (w, h), p, &off, &ticker)?;
            one(img, opts.openexr.then_some(EnvmapAttr::LatLong))
        }
        Mapping::Cube => {
            let p = if opts.openexr {
                Placement::Endpoints
            } else {
                Placement::Centred
            };
            let faces = cube_faces(env, size, p, &off, &ticker)?;
            let grid = Cube::new(faces, p).to_openexr();
            one(
                grid_to_image(&grid)?,
                opts.openexr.then_some(EnvmapAttr::Cube),
            )
        }
        Mapping::Faces => {
            let faces = cube_faces(env, size, Placement::Centred, &off, &ticker)?;
            faces
                .iter()
                .enumerate()
                .map(|(f, g)| {
                    Ok(Output {
                        suffix: Some(cube::FACE_NAMES[f]),
                        image: grid_to_image(g)?,
                        envmap: None,
                    })
                })
                .collect()
        }
        Mapping::Cross => {
            let faces = cube_faces(env, size, Placement::Centred, &off, &ticker)?;
            let mut img = cross::pack(&faces, CrossLayout::Horizontal)?;
            // Unused cells: transparent black.
            for (i, p) in img.pixels.iter_mut().enumerate() {
                let (x, y) = (i % (4 * size) / size, i / (4 * size) / size);
                if !CrossLayout::Horizontal.cells().contains(&(x, y)) {
                    *p = Vec4::ZERO;
                }
            }
            one(img, None)
        }
        Mapping::MirrorBall | Mapping::Angular => {
            let disc = Disc {
                grid: Grid::new(size, size),
                centre: Vec2::splat(size as f32 * 0.5),
                radius: size as f32 * 0.5,
                radial: if opts.to == Mapping::Angular {
                    Radial::Angular
                } else {
                    Radial::MirrorBall
                },
            };
            let img = render(size, size, &ticker, |i, j| {
                let mut acc = Vec3::ZERO;
                let mut n = 0usize;
                for &b in &off {
                    for &a in &off {
                        let st = Vec2::new(
                            (i as f32 + 0.5 + a) / size as f32,
                            (j as f32 + 0.5 + b) / size as f32,
                        );
                        if let Some(d) = disc.xy_to_dir(disc.st_to_xy(st)) {
                            acc += env.eval(d);
                            n += 1;
                        }
                    }
                }
                if n == 0 {
                    Vec4::ZERO
                } else {
                    (acc / n as f32).extend(n as f32 / (off.len() * off.len()) as f32)
                }
            })?;
            one(img, None)
        }
    }
}
