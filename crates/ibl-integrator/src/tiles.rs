//! Parallel, deterministic tiling of the image over rayon.

use crate::RenderOptions;
use crate::estimators::{Estimator, occlusion_value};
use crate::film::Film;
use anyhow::{Context, Result};
use ibl_core::{PixelSeeds, Ray, Rgb, SampleStream, Vec4};
use ibl_scene::{Scene, SurfacePoint};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;
use std::time::Instant;

/// Tile edge in pixels: small enough to balance load across threads, large enough that
/// scheduling costs nothing.
const TILE: u32 = 16;

/// Camera samples of a pixel traced together before any is shaded.
const GROUP: u32 = 4;

/// What a render did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Camera rays traced.
    pub camera_rays: u64,
    /// Occlusion (shadow, AO, RO) rays traced.
    pub shadow_rays: u64,
    /// Wall-clock seconds of the render loop.
    pub seconds: f64,
    /// Threads used.
    pub threads: usize,
}

impl RenderStats {
    /// All rays traced.
    pub fn rays(&self) -> u64 {
        self.camera_rays + self.shadow_rays
    }

    /// Millions of rays per second of wall clock.
    pub fn mrays_per_second(&self) -> f64 {
        self.rays() as f64 / self.seconds.max(1e-9) / 1e6
    }
}

/// Renders the scene's camera view.
pub fn render(scene: &Scene, opts: &RenderOptions) -> Result<(Film, RenderStats)> {
    let est = Estimator::new(scene, opts)?;
    let cam = &scene.camera;
    let (w, h) = (cam.width, cam.height);
    let tiles: Vec<(u32, u32)> = (0..h.div_ceil(TILE))
        .flat_map(|ty| (0..w.div_ceil(TILE)).map(move |tx| (tx, ty)))
        .collect();
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = opts.threads {
        builder = builder.num_threads(t.max(1));
    }
    let pool = builder.build().context("cannot start the worker threads")?;
    let bar = if opts.progress && std::io::stderr().is_terminal() {
        let b =
            ProgressBar::with_draw_target(Some(tiles.len() as u64), ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template("{bar:40} {percent:>3}% {elapsed_precise} eta {eta}")
                .expect("static template"),
        );
        b
    } else {
        ProgressBar::hidden()
    };
    let start = Instant::now();
    let results: Vec<(Vec<Vec4>, u64, u64)> = pool.install(|| {
        tiles
            .par_iter()
            .map(|&(tx, ty)| {
                let r = render_tile(&est, scene, opts, tx, ty);
                bar.inc(1);
                r
            })
            .collect()
    });
    let seconds = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let mut film = Film {
        width: w,
        height: h,
        pixels: vec![Vec4::ZERO; w as usize * h as usize],
    };
    let mut stats = RenderStats {
        seconds,
        threads: pool.current_num_threads(),
        ..Default::default()
    };
    for (&(tx, ty), (px, cam_rays, shadow_rays)) in tiles.iter().zip(results) {
        stats.camera_rays += cam_rays;
        stats.shadow_rays += shadow_rays;
        let (x0, y0) = (tx * TILE, ty * TILE);
        let tw = TILE.min(w - x0);
        for (k, v) in px.into_iter().enumerate() {
            let (x, y) = (x0 + k as u32 % tw, y0 + k as u32 / tw);
            film.pixels[(y * w + x) as usize] = v;
        }
    }
    Ok((film, stats))
}

fn render_tile(
    est: &Estimator,
    scene: &Scene,
    opts: &RenderOptions,
    tx: u32,
    ty: u32,
) -> (Vec<Vec4>, u64, u64) {
    let cam = &scene.camera;
    let (x0, y0) = (tx * TILE, ty * TILE);
    let (x1, y1) = ((x0 + TILE).min(cam.width), (y0 + TILE).min(cam.height));
    let mut out = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
    let mut shadow_rays = 0u64;
    for y in y0..y1 {
        for x in x0..x1 {
            let mut rgb = ibl_core::Rgb::ZERO;
            let mut hits = 0u32;
            let pixel = PixelSeeds::new(opts.seed, x, y);
            // Camera samples go in groups of four: their camera rays are traced back to back,
            // so the CPU overlaps the independent traversals (measured: docs/speed.md), then
            // each is shaded in sample order (the sums are those of one-by-one order, bit for
            // bit).
            let mut i = 0;
            while i < opts.spp {
                let n = (opts.spp - i).min(GROUP);
                let stream = |k: u32| pixel.stream(i.wrapping_add(k));
                let mut s = [stream(0), stream(1), stream(2), stream(3)];
                let rays = [
                    cam.ray(x, y, s[0].next_2d()),
                    cam.ray(x, y, s[1].next_2d()),
                    cam.ray(x, y, s[2].next_2d()),
                    cam.ray(x, y, s[3].next_2d()),
                ];
                let trace = |k: u32| {
                    (k < n)
                        .then(|| scene.intersect(&rays[k as usize]))
                        .flatten()
                };
                let hit = [trace(0), trace(1), trace(2), trace(3)];
                if est.is_occlusion() {
                    // AO / RO: the group's occlusion rays are traced two at a time (measured:
                    // +12-17 % on the renderer's AO rays); the same values, summed in order.
                    let (values, traced) = occlusion_group(est, scene, &hit, &rays, &mut s, n);
                    for k in 0..n as usize {
                        match values[k] {
                            Some(v) => {
                                hits += 1;
                                rgb += v;
                            }
                            None => rgb += est.miss(&rays[k]),
                        }
                    }
                    shadow_rays += traced;
                    i += n;
                    continue;
                }
                for k in 0..n as usize {
                    match &hit[k] {
                        Some(sp) => {
                            hits += 1;
                            let (v, rays) = est.shade(sp, -rays[k].d, &mut s[k]);
                            rgb += v;
                            shadow_rays += rays as u64;
                        }
                        None => rgb += est.miss(&rays[k]),
                    }
                }
                i += n;
            }
            let inv = 1.0 / opts.spp as f32;
            out.push((rgb * inv).extend(hits as f32 * inv));
        }
    }
    let camera_rays = out.len() as u64 * opts.spp as u64;
    (out, camera_rays, shadow_rays)
}

/// AO / RO for a group of `n` camera samples: each hit sample's occlusion ray, drawn from its
/// own stream exactly as [`Estimator::shade`] draws it, then traced two at a time
/// (`Scene::occluded2`, which answers exactly as `occluded` does). Returns each sample's
/// value (`None` where the camera ray missed) and the number of rays traced.
fn occlusion_group(
    est: &Estimator,
    scene: &Scene,
    hit: &[Option<SurfacePoint>; GROUP as usize],
    cam: &[Ray; GROUP as usize],
    s: &mut [SampleStream; GROUP as usize],
    n: u32,
) -> ([Option<Rgb>; GROUP as usize], u64) {
    let mut occ: [Option<Ray>; GROUP as usize] = [None; GROUP as usize];
    for k in 0..n as usize {
        if let Some(sp) = &hit[k] {
            occ[k] = est.occlusion_ray(sp, -cam[k].d, &mut s[k]);
        }
    }
    let (mut traced, mut m) = ([0usize; GROUP as usize], 0);
    for k in (0..n as usize).filter(|&k| occ[k].is_some()) {
        traced[m] = k;
        m += 1;
    }
    let mut blocked = [false; GROUP as usize];
    for pair in traced[..m].chunks(2) {
        let ray = |k: usize| occ[k].as_ref().expect("only samples with a ray");
        match *pair {
            [a, b] => [blocked[a], blocked[b]] = scene.occluded2(ray(a), ray(b)),
            [a] => blocked[a] = scene.occluded(ray(a)),
            _ => unreachable!("chunks of two"),
        }
    }
    let value = |k: usize| {
        hit[k]
            .as_ref()
            .map(|_| occlusion_value(occ[k].map(|_| blocked[k])))
    };
    (std::array::from_fn(value), m as u64)
}
