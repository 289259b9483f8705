//! `cargo xtask bench peers`: ibl against Mitsuba 3 (`llvm_ad_rgb`, its `direct` integrator)
//! on the same machine, in one run (issue #16). A speed target is a ratio to the peer
//! measured side by side, so this prints the CPU, both renderers' figures per round, the
//! medians and the ratios, and refuses to print a ratio of images that do not agree.
//!
//! - Installs Mitsuba when missing ([`install`]): pip into `target/peers-venv`, the LLVM
//!   shared library from the system's packages.
//! - Two scenes ([`scenes`]): the diffuse sphere on a plane under the 512×256 generated sky of
//!   `bench render`, and a 1 002 528-triangle displaced sphere on the plane under Poly Haven's
//!   venice_sunset_1k.hdr (skipped with a notice when the shared assets are absent).
//!   256×256, 64 spp, box filter, one environment and one BRDF sample per camera sample
//!   combined by the power heuristic on both sides (ours `mis` without the compensated
//!   density, which Mitsuba's `envmap` does not use by default).
//! - The map resampled to Mitsuba's texel placement ([`mitsuba_map`]), checked against
//!   Mitsuba's own emitter along 256 directions before any timing.
//! - A warm-up run of each (Mitsuba's JIT compiles its kernels into its on-disk cache), then
//!   `--reps` (at least 3) rounds, alternating which renderer goes first.
//! - Render time only (ours from `render`'s summary, the render loop; Mitsuba's render call
//!   timed by the driver up to `dr.sync_thread()`) and whole processes (both timed from here).
//! - The images must agree: 32×32-pixel block means of all runs within 1 % (else an error).

mod install;
pub mod mitsuba_map;
mod scenes;

use super::{BenchArgs, median};
use crate::gen_scenes::repo_root;
use anyhow::{Context, Result, bail};
use glam::{Vec2, Vec4};
use ibl_assets::sky::write_sky;
use ibl_core::hash::hash_u32;
use ibl_envmap::grid::{Grid, Placement};
use ibl_envmap::latlong::{LatLong, uv_to_dir};
use ibl_envmap::{EnvMap, Transform};
use scenes::{PeerScene, SIZE, SPP, Subject};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The driver that renders with Mitsuba (shipped beside this file).
const DRIVER: &str = "xtask/src/bench/peers/mitsuba_driver.py";

/// Block side (pixels) of the image comparison, and the largest relative difference of a
/// block's mean allowed between the two renderers. The means are over every run of the scene
/// (each with its own seed): one 64-spp image's 16×16 blocks carry ~0.8 % of Monte Carlo noise
/// (measured here, both renderers, signs at random, the whole image 0.03 % apart), so 1 %
/// needs more samples per block to tell a real difference from noise — 4 runs of 32×32 blocks
/// bring the noise to ~0.2 %.
const BLOCK: usize = 32;
const AGREEMENT: f64 = 0.01;

/// Directions along which Mitsuba's emitter is checked against ours.
const PROBES: u32 = 256;

/// One renderer's figures for one round.
#[derive(Clone, Copy, Default)]
struct Timing {
    /// Render time only, seconds.
    render: f64,
    /// The whole process, seconds.
    process: f64,
}

/// Camera samples of one render.
fn samples() -> f64 {
    f64::from(SIZE) * f64::from(SIZE) * f64::from(SPP)
}

/// The CPU model and the SIMD extensions that matter here (from /proc/cpuinfo).
fn cpu_model() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |key: &str| {
        info.lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split(':').nth(1))
            .map(|s| s.trim().to_string())
    };
    let model = field("model name").unwrap_or_else(|| "unknown CPU".into());
    let flags = field("flags").unwrap_or_default();
    let has: Vec<&str> = ["avx2", "fma", "avx512f", "gfni"]
        .into_iter()
        .filter(|f| flags.split_whitespace().any(|x| x == *f))
        .collect();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{model}, {cores} cores, {}", has.join("/"))
}

/// The 1-minute load average.
fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

/// Our lat-long map from a file, as `render` loads it (sanitized texels, our placement).
fn load_latlong(path: &Path) -> Result<LatLong> {
    let loaded = ibl_image::read(path)?;
    if loaded.envmap.is_some() {
        bail!(
            "{}: maps with OpenEXR's placement are not converted here",
            path.display()
        );
    }
    let (grid, _) = Grid::from_image_sanitized(loaded.image);
    if grid.w != 2 * grid.h {
        bail!("{}: not a 2:1 lat-long map", path.display());
    }
    Ok(LatLong {
        grid,
        placement: Placement::Centred,
    })
}

/// Writes the map in Mitsuba's placement (EXR), and the probe directions with the radiance
/// `render`'s own `EnvMap` gives along them and each one's tolerance: 10⁻⁴ of the value plus
/// 10⁻³ of the brightest texel near it (the two sides' inverse trig differ in the last bits,
/// which moves a lookup by ~10⁻⁴ texel; half a texel off would be far outside).
fn write_mitsuba_env(ours: &Path, exr: &Path, probes: &Path) -> Result<()> {
    let map = load_latlong(ours)?;
    let g = mitsuba_map::to_mitsuba(&map);
    let img = ibl_image::Image::from_pixels(g.w, g.h, g.data.clone())?;
    ibl_image::write(exr, &img, &ibl_image::WriteOptions::default())?;
    let env = EnvMap::load(ours, None, &Transform::default())?;
    let (w, h) = (map.grid.w as f32, map.grid.h as f32);
    let mut text = String::new();
    for n in 0..PROBES {
        let unit = |salt: u32| (hash_u32(n ^ hash_u32(salt)) >> 8) as f32 / (1 << 24) as f32;
        // Uniform in u and in cos θ: all of the sphere, poles and seam included.
        let uv = Vec2::new(unit(1), (1.0 - 2.0 * unit(2)).acos() / std::f32::consts::PI);
        let d = uv_to_dir(uv);
        let c = env.eval(d);
        let (x, y) = ((uv.x * w) as isize, (uv.y * h) as isize);
        let mut peak = 0.0f32;
        for dy in -1..=1 {
            for dx in -1..=1 {
                let i = (x + dx).rem_euclid(w as isize) as usize;
                let j = (y + dy).clamp(0, h as isize - 1) as usize;
                peak = peak.max(map.grid.at(i, j).max_element());
            }
        }
        let tol = 1e-4 * c.max_element() + 1e-3 * peak + 1e-12;
        writeln!(
            text,
            "{} {} {} {} {} {} {tol}",
            d.x, d.y, d.z, c.x, c.y, c.z
        )?;
    }
    ibl_image::atomic::write_bytes_atomically(probes, text.as_bytes())
}

/// One `render` process: (render-loop seconds from its summary, whole-process seconds).
fn run_ibl(bin: &Path, toml: &Path, out: &Path, threads: usize, seed: usize) -> Result<Timing> {
    let t = Instant::now();
    let o = Command::new(bin)
        .arg(toml)
        .arg("-o")
        .arg(out)
        .args(["--strategy", "mis", "--compensated=false", "--threads"])
        .arg(threads.to_string())
        .arg("--seed")
        .arg(seed.to_string())
        .output()
        .context("cannot run render")?;
    let process = t.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&o.stderr);
    if !o.status.success() {
        bail!("render {} failed: {err}", toml.display());
    }
    Ok(Timing {
        render: summary_seconds(&err)
            .with_context(|| format!("no summary line in render's output: {err}"))?,
        process,
    })
}

/// The render-loop seconds of `render`'s summary (`…, 0.55 s, 12582912 rays, 22.87 Mrays/s,
/// …`): rays ÷ rate, which has four significant digits where the seconds have two decimals.
fn summary_seconds(stderr: &str) -> Option<f64> {
    let line = stderr.lines().rev().find(|l| l.contains(" Mrays/s"))?;
    let words: Vec<&str> = line.split([',', ' ']).filter(|w| !w.is_empty()).collect();
    let before = |unit: &str| {
        let k = words.iter().position(|w| *w == unit)?;
        words.get(k.checked_sub(1)?)?.parse::<f64>().ok()
    };
    let (secs, rays, rate) = (before("s")?, before("rays")?, before("Mrays/s")?);
    Some(if rate >= 1.0 {
        rays / (rate * 1e6)
    } else {
        secs
    })
}

/// One Mitsuba driver process; checks the emitter against `probes` when given.
fn run_mitsuba(
    mi: &install::Mitsuba,
    json: &Path,
    out: &Path,
    threads: usize,
    seed: usize,
    probes: Option<&Path>,
) -> Result<Timing> {
    let mut cmd = Command::new(&mi.python);
    cmd.arg(repo_root().join(DRIVER))
        .arg(json)
        .arg(out)
        .args(["--threads", &threads.to_string()])
        .args(["--seed", &seed.to_string()])
        .env("DRJIT_LIBLLVM_PATH", &mi.libllvm);
    if let Some(p) = probes {
        cmd.arg("--probes").arg(p);
    }
    let t = Instant::now();
    let o = cmd.output().context("cannot run the Mitsuba driver")?;
    let process = t.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&o.stdout);
    if !o.status.success() {
        bail!(
            "Mitsuba on {} failed ({}): {stdout}{}",
            json.display(),
            o.status,
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let result = stdout
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .with_context(|| format!("the Mitsuba driver printed no RESULT line: {stdout}"))?;
    let field = |k: &str| {
        result
            .split_whitespace()
            .find_map(|kv| kv.strip_prefix(k)?.strip_prefix('='))
    };
    if probes.is_some() {
        println!("Mitsuba: {result}");
    }
    Ok(Timing {
        render: field("render_s")
            .and_then(|s| s.parse().ok())
            .with_context(|| format!("no render_s in `{result}`"))?,
        process,
    })
}

/// Mean RGB of each `BLOCK`×`BLOCK` block of an image file.
fn block_means(path: &Path) -> Result<Vec<Vec4>> {
    let img = ibl_image::read(path)?.image;
    let (bw, bh) = (img.width / BLOCK, img.height / BLOCK);
    let mut out = vec![Vec4::ZERO; bw * bh];
    for y in 0..bh * BLOCK {
        for x in 0..bw * BLOCK {
            let p = img.get(x, y);
            out[(y / BLOCK) * bw + x / BLOCK] += p.truncate().extend(0.0);
        }
    }
    let n = (BLOCK * BLOCK) as f32;
    Ok(out.into_iter().map(|s| s / n).collect())
}

/// Adds the block means of the image at `path` to `sums`.
fn add_blocks(sums: &mut Vec<Vec4>, path: &Path) -> Result<()> {
    let b = block_means(path)?;
    if sums.is_empty() {
        sums.resize(b.len(), Vec4::ZERO);
    }
    if sums.len() != b.len() {
        bail!("{}: the image changed size between runs", path.display());
    }
    sums.iter_mut().zip(b).for_each(|(s, x)| *s += x);
    Ok(())
}

/// How far apart the two images' block means are: (the largest relative difference over
/// blocks and channels, the mean of those differences, the whole image's relative mean
/// difference).
fn agreement(a: &[Vec4], b: &[Vec4]) -> (f64, f64, f64) {
    let (mut worst, mut sum, mut n) = (0.0f64, 0.0f64, 0usize);
    let (mut ta, mut tb) = (0.0f64, 0.0f64);
    for (p, q) in a.iter().zip(b) {
        for c in 0..3 {
            let (x, y) = (f64::from(p[c]), f64::from(q[c]));
            let d = (x - y).abs() / y.abs().max(1e-6);
            worst = worst.max(d);
            sum += d;
            n += 1;
            ta += x;
            tb += y;
        }
    }
    (worst, sum / n as f64, (ta - tb).abs() / tb.max(1e-12))
}

/// The figures of one scene, for the summary.
struct SceneResult {
    title: String,
    ibl: Vec<Timing>,
    mitsuba: Vec<Timing>,
    agreement: (f64, f64, f64),
    load: (String, String),
}

/// Median samples/s (millions) of one side's `pick`ed seconds.
fn rate(ts: &[Timing], pick: fn(&Timing) -> f64) -> f64 {
    samples() / median(ts.iter().map(pick).collect()) / 1e6
}

/// The range of per-round ratios (ours / theirs samples/s), as "min–max".
fn ratio_range(a: &[Timing], b: &[Timing], pick: fn(&Timing) -> f64) -> String {
    let r: Vec<f64> = a.iter().zip(b).map(|(x, y)| pick(y) / pick(x)).collect();
    let (lo, hi) = r
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
    format!("{lo:.2}–{hi:.2}")
}

/// Warm-up, rounds and the image check for one scene.
fn bench_scene(
    scene: &PeerScene,
    dir: &Path,
    bin: &Path,
    mi: &install::Mitsuba,
    rounds: usize,
    threads: usize,
) -> Result<SceneResult> {
    let toml = dir.join(format!("{}.toml", scene.name));
    let json = dir.join(format!("{}.json", scene.name));
    let probes = dir.join(format!("{}-probes.txt", scene.name));
    ibl_atomic::write_bytes_atomically(&toml, scene.ibl_toml().as_bytes())?;
    ibl_atomic::write_bytes_atomically(&json, scene.mitsuba_json().as_bytes())?;
    write_mitsuba_env(&scene.env, &scene.mitsuba_env, &probes)?;
    let ours = dir.join(format!("{}-ibl.exr", scene.name));
    let theirs = dir.join(format!("{}-mitsuba.exr", scene.name));

    println!("\n## peers: {}\n", scene.title);
    let load0 = load();
    // Warm-up: Mitsuba's JIT compiles (and caches) its kernels, ours fills the page cache.
    let w = run_mitsuba(mi, &json, &theirs, threads, 0, Some(&probes))?;
    let o = run_ibl(bin, &toml, &ours, threads, 0)?;
    let (mut blocks_ours, mut blocks_theirs) = (Vec::new(), Vec::new());
    add_blocks(&mut blocks_ours, &ours)?;
    add_blocks(&mut blocks_theirs, &theirs)?;
    println!(
        "warm-up: ibl {:.3} s render / {:.3} s process; Mitsuba {:.3} s render (JIT compile) / {:.3} s process\n",
        o.render, o.process, w.render, w.process
    );
    println!(
        "| round | first | ibl render s | ibl process s | Mitsuba render s | Mitsuba process s |"
    );
    println!("|---|---|---:|---:|---:|---:|");
    let (mut ibl, mut mitsuba) = (Vec::new(), Vec::new());
    for r in 0..rounds {
        let seed = r + 1;
        // Alternating which goes first, so that a drift in the machine's load hits both.
        let (a, b) = if r % 2 == 0 {
            let a = run_ibl(bin, &toml, &ours, threads, seed)?;
            (a, run_mitsuba(mi, &json, &theirs, threads, seed, None)?)
        } else {
            let b = run_mitsuba(mi, &json, &theirs, threads, seed, None)?;
            (run_ibl(bin, &toml, &ours, threads, seed)?, b)
        };
        add_blocks(&mut blocks_ours, &ours)?;
        add_blocks(&mut blocks_theirs, &theirs)?;
        println!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            r + 1,
            if r % 2 == 0 { "ibl" } else { "Mitsuba" },
            a.render,
            a.process,
            b.render,
            b.process
        );
        ibl.push(a);
        mitsuba.push(b);
    }
    let agreement = agreement(&blocks_ours, &blocks_theirs);
    for (exr, png) in [(&ours, "ibl"), (&theirs, "mitsuba")] {
        let img = ibl_image::read(exr)?.image;
        let png = dir.join(format!("{}-{png}.png", scene.name));
        ibl_image::write(&png, &img, &ibl_image::WriteOptions::default())?;
    }
    let (worst, mean, whole) = agreement;
    println!(
        "\nimages (the last: {}, {}; means of {} runs each): {BLOCK}x{BLOCK} block means differ by {:.2} % at most, {:.2} % on average; whole image {:.2} %",
        ours.display(),
        theirs.display(),
        rounds + 1,
        100.0 * worst,
        100.0 * mean,
        100.0 * whole
    );
    if worst > AGREEMENT {
        bail!(
            "{}: the two renderers' images disagree (a {BLOCK}x{BLOCK} block mean {:.2} % apart, more than {:.0} %): \
             a speed ratio of different images is meaningless; look at {} and {}",
            scene.name,
            100.0 * worst,
            100.0 * AGREEMENT,
            ours.with_extension("png").display(),
            theirs.with_extension("png").display()
        );
    }
    Ok(SceneResult {
        title: scene.title.clone(),
        ibl,
        mitsuba,
        agreement,
        load: (load0, load()),
    })
}

/// The scenes whose inputs are here (the second needs the shared assets).
fn peer_scenes(dir: &Path) -> Result<Vec<PeerScene>> {
    let sky = dir.join("sky512.hdr");
    write_sky(&sky, 512)?;
    let mut out = vec![PeerScene {
        name: "sphere",
        title: "diffuse sphere on a plane, 512x256 generated sky".into(),
        subject: Subject::Sphere,
        env: sky,
        mitsuba_env: dir.join("sky512-mitsuba.exr"),
    }];
    let venice = ibl_tests::shared_assets_dir().join("envmaps/polyhaven-1k/venice_sunset_1k.hdr");
    if !venice.is_file() {
        println!(
            "\nNOTICE: {} is absent: skipping the displaced-sphere scene",
            venice.display()
        );
        return Ok(out);
    }
    let (verts, tris) = scenes::displaced_sphere();
    let (glb, ply) = (dir.join("displaced.glb"), dir.join("displaced.ply"));
    scenes::write_mesh(&verts, &tris, &glb, &ply)?;
    out.push(PeerScene {
        name: "displaced",
        title: format!(
            "{}-triangle displaced sphere on a plane, venice_sunset_1k.hdr",
            tris.len()
        ),
        subject: Subject::Mesh { glb, ply },
        env: venice,
        mitsuba_env: dir.join("venice-mitsuba.exr"),
    });
    Ok(out)
}

/// Runs the peer benchmark.
pub fn run(args: &BenchArgs) -> Result<()> {
    let root = repo_root();
    let mi = install::ensure(&root)?;
    let bin = crate::render_bin::render_binary()?;
    // Kept after the run, so that the images can be looked at.
    let dir: PathBuf = root.join("target/peers");
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let rounds = args.reps.max(3);
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let cpu = cpu_model();
    println!(
        "\n# peers: ibl against Mitsuba 3 llvm_ad_rgb `direct`, {SIZE}x{SIZE} x {SPP} spp, {threads} threads, {rounds} rounds"
    );
    println!("CPU: {cpu}; LLVM: {}", mi.libllvm.display());
    let mut results = Vec::new();
    for scene in peer_scenes(&dir)? {
        results.push(bench_scene(&scene, &dir, &bin, &mi, rounds, threads)?);
    }
    print_summary(&cpu, threads, rounds, &results);
    Ok(())
}

/// The table for the README and docs/speed.md.
fn print_summary(cpu: &str, threads: usize, rounds: usize, results: &[SceneResult]) {
    println!(
        "\n## peers: summary ({cpu}; {threads} threads; medians of {rounds} interleaved rounds; M camera samples/s)\n"
    );
    println!(
        "| scene | ibl render | Mitsuba render | ratio (range) | ibl process | Mitsuba process | ratio (range) | images | load |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---|");
    let render = |t: &Timing| t.render;
    let process = |t: &Timing| t.process;
    for r in results {
        let (ri, rm) = (rate(&r.ibl, render), rate(&r.mitsuba, render));
        let (pi, pm) = (rate(&r.ibl, process), rate(&r.mitsuba, process));
        println!(
            "| {} | {ri:.2} | {rm:.2} | **{:.2}×** ({}) | {pi:.2} | {pm:.2} | {:.2}× ({}) | ≤ {:.2} % | {}–{} |",
            r.title,
            ri / rm,
            ratio_range(&r.ibl, &r.mitsuba, render),
            pi / pm,
            ratio_range(&r.ibl, &r.mitsuba, process),
            100.0 * r.agreement.0,
            r.load.0,
            r.load.1
        );
    }
}

#[cfg(test)]
mod tests {
    use super::summary_seconds;

    #[test]
    fn render_seconds_come_from_the_rays_and_the_rate() {
        let line = "render: 256x256 64 spp, 0.55 s, 12582912 rays, 22.87 Mrays/s, 2 threads, peak RSS 40 MiB -> out.exr";
        let s = summary_seconds(line).unwrap();
        assert!((s - 12582912.0 / 22.87e6).abs() < 1e-12, "{s}");
        // A rate below 1 Mrays/s has too few digits: the seconds are taken.
        let slow = "render: 8x8 1 spp, 1.25 s, 100 rays, 0.00 Mrays/s, 1 threads -> o.exr";
        assert_eq!(summary_seconds(slow), Some(1.25));
        assert_eq!(summary_seconds("no summary here"), None);
    }
}
