//! Parallel, deterministic rendering in passes: each pass adds a range of sample indices to
//! every pixel's exact sums, tile by tile over rayon.
//!
//! With exact sums ([`crate::accumulator`]) neither the pass schedule nor the thread count
//! can change the image, so passes are sized by the clock (about a second each) and a caller
//! may stop between any two of them and keep an image equal to a render of that many spp.

use crate::accumulator::PixelSum;
use crate::estimators::{Estimator, occlusion_value};
use crate::film::{Accumulators, Crop, Film, TILE};
use crate::{RenderOptions, World};
use anyhow::{Context, Result, bail};
use ibl_core::{PixelSeeds, Ray, Rgb, SampleStream, Vec2, Vec3};
use ibl_envmap::EnvSample;
use ibl_scene::{Scene, SurfacePoint};
use rayon::prelude::*;
use std::ops::Range;
use std::time::Instant;

/// Camera samples of a pixel traced together before any is shaded, and then shaded
/// together: eight fill the AVX2 path of the environment's batches ([`ibl_envmap::Lanes`];
/// a group of four measured ~4 % slower with the shading in phases, docs/speed.md).
const GROUP: u32 = 8;

/// The wall-clock time a pass aims at: short enough that a stop request is honoured
/// promptly, long enough that the per-pass overhead (a walk over all pixels, hashing each
/// pixel's seeds again) is noise.
const PASS_SECONDS: f64 = 1.5;

/// A pass is at most this many times the last: the first passes' times include warm-up
/// (page faults, cold caches) and must not predict a huge pass, yet the schedule should reach
/// full-length passes in few steps.
const PASS_GROWTH: f64 = 4.0;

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
    /// Samples per pixel reached (less than asked when the render was stopped).
    pub spp: u32,
    /// Passes run.
    pub passes: u32,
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

/// What a running render reports through [`Control::progress`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Progress {
    /// A tile finished its part of the current pass: this many camera samples.
    Samples(u64),
    /// A pass finished: every pixel now has `spp` samples; the pass took `seconds`.
    Pass {
        /// Samples per pixel done.
        spp: u32,
        /// Wall-clock seconds of the pass.
        seconds: f64,
    },
}

/// How a caller steers a running render. The library does no signal handling and prints
/// nothing: a tool turns signals or a clock into `stop`, and `progress` into a bar or lines.
#[derive(Clone, Copy)]
pub struct Control<'a> {
    /// Asked after each pass (never during one): `true` ends the render with the passes
    /// completed so far. At least one pass runs, so a stopped render has at least 1 spp more
    /// than it started with.
    pub stop: &'a (dyn Fn() -> bool + Sync),
    /// Told of progress, from the worker threads.
    pub progress: &'a (dyn Fn(Progress) + Sync),
}

fn never() -> bool {
    false
}

fn ignore(_: Progress) {}

impl Default for Control<'static> {
    /// Runs to the requested spp and reports nothing.
    fn default() -> Self {
        Control {
            stop: &never,
            progress: &ignore,
        }
    }
}

/// Renders the world's camera view at `opts.spp`, laid over the world's plate if it has one.
/// Reads no file and prints nothing. The beauty only: `opts.aovs` are checked but not
/// computed (render them with [`render_passes`] into [`Accumulators::with_aovs`]).
pub fn render(world: &World, opts: &RenderOptions) -> Result<(Film, RenderStats)> {
    opts.validate()?;
    let beauty = RenderOptions {
        aovs: ibl_scene::AovSet::EMPTY,
        ..opts.clone()
    };
    let opts = &beauty;
    let est = Estimator::new(world, opts)?;
    let cam = &world.scene().camera;
    let acc = Accumulators::new(cam.width, cam.height)?;
    let (acc, stats) = render_passes(&est, opts, acc, &Control::default())?;
    Ok((acc.to_film_over(world.plate())?, stats))
}

/// Continues `acc` (fresh, or read back from a checkpoint) in passes until its samples reach
/// index `opts.spp` (all of `0..spp` for sums that start at sample 0; `A..spp` for a shard
/// made by [`Accumulators::window`] with first sample A) or `control.stop` asks to stop;
/// returns the sums with the spp reached. Only the pixels of `acc`'s window are rendered,
/// each as the frame's pixel. Samples `acc.samples().end..` are drawn exactly as a straight
/// render draws them, so the result equals a render of its spp bit for bit, and a window's
/// pixels equal the full frame's.
pub fn render_passes(
    est: &Estimator,
    opts: &RenderOptions,
    mut acc: Accumulators,
    control: &Control,
) -> Result<(Accumulators, RenderStats)> {
    let scene = est.scene();
    let cam = &scene.camera;
    if acc.frame_size() != (cam.width, cam.height) {
        bail!(
            "the sums are of a {}x{} image, the camera renders {}x{}",
            acc.frame_size().0,
            acc.frame_size().1,
            cam.width,
            cam.height
        );
    }
    if acc.aovs() != est.aovs() {
        bail!(
            "the sums hold passes {}, the render adds passes {}",
            acc.aovs(),
            est.aovs()
        );
    }
    if acc.samples().end > opts.spp {
        bail!(
            "the sums already hold samples {:?}, beyond the {} asked",
            acc.samples(),
            opts.spp
        );
    }
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = opts.threads {
        builder = builder.num_threads(t.max(1));
    }
    let pool = builder.build().context("cannot start the worker threads")?;
    let tiles = acc.tiles();
    let mut stats = RenderStats {
        threads: pool.current_num_threads(),
        ..Default::default()
    };
    let start = Instant::now();
    let mut size = GROUP;
    let crop = acc.crop();
    let window_pixels = u64::from(crop.width()) * u64::from(crop.height());
    while acc.samples().end < opts.spp {
        let done = acc.samples().end;
        let range = done..done + size.min(opts.spp - done);
        let n = range.len() as u32;
        let t = Instant::now();
        let (mut views, mut aov_views) = acc.tile_views_mut();
        let shadow_rays: u64 = pool.install(|| {
            views
                .par_iter_mut()
                .zip(aov_views.par_iter_mut())
                .zip(&tiles)
                .map(|((sums, aovs), &(tx, ty))| {
                    let tile = TileRef { crop, tx, ty };
                    let rays = render_tile(est, scene, opts.seed, range.clone(), tile, sums, aovs);
                    (control.progress)(Progress::Samples(sums.len() as u64 * u64::from(n)));
                    rays
                })
                .sum()
        });
        acc.advance_spp(n);
        let seconds = t.elapsed().as_secs_f64();
        stats.camera_rays += window_pixels * u64::from(n);
        stats.shadow_rays += shadow_rays;
        stats.passes += 1;
        (control.progress)(Progress::Pass {
            spp: acc.spp(),
            seconds,
        });
        if (control.stop)() {
            break;
        }
        size = next_pass_size(n, seconds);
    }
    stats.seconds = start.elapsed().as_secs_f64();
    stats.spp = acc.spp();
    Ok((acc, stats))
}

/// The next pass's spp: what fills [`PASS_SECONDS`] at the last pass's speed, at most
/// [`PASS_GROWTH`] times the last, in whole groups of [`GROUP`] (a pass
/// that ends inside a group would trace that group's camera rays with idle lanes). The first
/// pass is one group: its time is the measurement.
fn next_pass_size(last: u32, seconds: f64) -> u32 {
    let per_spp = seconds.max(1e-6) / f64::from(last);
    let fits = (PASS_SECONDS / per_spp).clamp(1.0, PASS_GROWTH * f64::from(last)) as u32;
    (fits / GROUP).max(1) * GROUP
}

/// Tile (`tx`, `ty`) of the window `crop` of the frame (tiles count from the window's corner).
#[derive(Clone, Copy)]
struct TileRef {
    crop: Crop,
    tx: u32,
    ty: u32,
}

/// Adds samples `range` of every pixel of a tile to its sums (the tile's pixels, row by row)
/// and to its pass sums `aovs` (empty without passes); returns the occlusion rays traced.
/// Pixels are addressed in the frame: a window's pixel draws the frame pixel's seeds and
/// camera ray.
fn render_tile(
    est: &Estimator,
    scene: &Scene,
    seed: u64,
    range: Range<u32>,
    tile: TileRef,
    sums: &mut [PixelSum],
    aovs: &mut [i128],
) -> u64 {
    let shader = est.aov_shader();
    let stride = shader.map_or(0, |a| a.layout().stride());
    let cam = &scene.camera;
    let c = tile.crop;
    let (x0, y0) = (c.x0 + tile.tx * TILE, c.y0 + tile.ty * TILE);
    let (x1, y1) = ((x0 + TILE).min(c.x1), (y0 + TILE).min(c.y1));
    let mut shadow_rays = 0u64;
    let pixels = (y0..y1).flat_map(|y| (x0..x1).map(move |x| (x, y)));
    for (j, ((x, y), sum)) in pixels.zip(sums.iter_mut()).enumerate() {
        let px = &mut aovs[j * stride..(j + 1) * stride];
        let pixel = PixelSeeds::new(seed, x, y);
        // Camera samples go in groups: their camera rays are traced back to back, so the
        // CPU overlaps the independent traversals (measured: docs/speed.md), then the group
        // is shaded in phases (`Estimator::add_hits`), each sample from its own stream, as
        // it would be alone.
        let mut i = range.start;
        while i < range.end {
            let n = (range.end - i).min(GROUP);
            // The group's draws of a dimension are made for all lanes at once
            // (`PixelSeeds::lanes_2d`), the camera rays too; each stream passes over them.
            let mut s: [SampleStream; GROUP as usize] = std::array::from_fn(|k| {
                let mut s = pixel.stream(i.wrapping_add(k as u32));
                s.skip(1);
                s
            });
            let rays = cam.rays(x, y, &pixel.lanes_2d::<{ GROUP as usize }>(i, 0));
            let mut hit: [Option<SurfacePoint>; GROUP as usize] = [None; GROUP as usize];
            for k in 0..n as usize {
                hit[k] = scene.intersect(&rays[k]);
            }
            if est.is_occlusion() {
                // AO / RO: the group's occlusion rays are traced two at a time (measured:
                // +12-17 % on the renderer's AO rays); the same values.
                let next = pixel.lanes_2d(i, 1);
                let (values, traced) = occlusion_group(est, scene, &hit, &rays, &mut s, &next, n);
                for k in 0..n as usize {
                    match values[k] {
                        Some(v) => sum.add(v, true),
                        None => sum.add(est.miss(&rays[k]), false),
                    }
                }
                if let Some(a) = shader {
                    hit.iter().flatten().for_each(|sp| a.add_first_hit(px, sp));
                }
                shadow_rays += traced;
                i += n;
                continue;
            }
            let drawn = env_draws(est, &hit, &pixel, i, 1, n);
            add_misses(est, &hit, &rays, n, sum);
            let hits = std::array::from_fn(|k| hit[k].as_ref().map(|sp| (sp, -rays[k].d)));
            let next = pixel.lanes_2d(i, 1);
            shadow_rays += est.add_hits(shader, px, hits, &mut s, &next, &drawn, sum);
            i += n;
        }
    }
    shadow_rays
}

/// Adds the background seen by each of the group's first `n` camera rays that missed, the
/// environment looked up along them as one batch ([`Estimator::misses`]).
fn add_misses<const G: usize>(
    est: &Estimator,
    hit: &[Option<SurfacePoint>; G],
    rays: &[Ray; G],
    n: u32,
    sum: &mut PixelSum,
) {
    let (mut dirs, mut m) = ([Vec3::ZERO; G], 0);
    for k in (0..n as usize).filter(|&k| hit[k].is_none()) {
        dirs[m] = rays[k].d;
        m += 1;
    }
    let mut seen = [Rgb::ZERO; G];
    est.misses(&dirs[..m], &mut seen[..m]);
    seen[..m].iter().for_each(|&v| sum.add(v, false));
}

/// The environment draws of a group's hit samples, made as one batch (each draw is a chain of
/// dependent table and texel loads; side by side in SIMD lanes they overlap: docs/speed.md),
/// each from the numbers its own stream hands the environment technique
/// ([`Estimator::env_draw_ahead`]), so that every sample shades exactly as it would alone.
/// Lane k is sample `first + k` of `pixel`, its stream standing at dimension `dim`; the
/// numbers are drawn for all lanes at once ([`PixelSeeds::lanes_2d`]). `None` for misses and
/// strategies without a single environment draw.
pub(crate) fn env_draws<const G: usize>(
    est: &Estimator,
    hit: &[Option<SurfacePoint>; G],
    pixel: &PixelSeeds,
    first: u32,
    dim: u32,
    n: u32,
) -> [Option<EnvSample>; G] {
    let mut out = [None; G];
    let Some(ahead) = est.env_draw_ahead() else {
        return out;
    };
    let lanes: [Vec2; G] = pixel.lanes_2d(first, dim + ahead);
    let (mut u, mut at, mut m) = ([Vec2::ZERO; G], [0; G], 0);
    for k in (0..n as usize).filter(|&k| hit[k].is_some()) {
        (u[m], at[m]) = (lanes[k], k);
        m += 1;
    }
    if m > 0 {
        let mut e = [EnvSample::NONE; G];
        est.sample_env_batch(&u[..m], &mut e[..m]);
        for j in 0..m {
            out[at[j]] = Some(e[j]);
        }
    }
    out
}

/// AO / RO for a group of `n` camera samples: each hit sample's occlusion ray, drawn from its
/// own stream exactly as [`Estimator::shade`] draws it (its first numbers `next[k]`, drawn for
/// the group at once), then traced two at a time
/// (`Scene::occluded2`, which answers exactly as `occluded` does). Returns each sample's
/// value (`None` where the camera ray missed) and the number of rays traced.
fn occlusion_group(
    est: &Estimator,
    scene: &Scene,
    hit: &[Option<SurfacePoint>; GROUP as usize],
    cam: &[Ray; GROUP as usize],
    s: &mut [SampleStream; GROUP as usize],
    next: &[Vec2; GROUP as usize],
    n: u32,
) -> ([Option<Rgb>; GROUP as usize], u64) {
    let wo: [Vec3; GROUP as usize] = std::array::from_fn(|k| -cam[k].d);
    let occ = est.occlusion_rays(hit, &wo, s, next, n);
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
