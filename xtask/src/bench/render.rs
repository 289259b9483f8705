//! `cargo xtask bench render`: whole `render` processes, timed from outside.
//!
//! - Direct-lighting throughput: a diffuse sphere on a plane under a 512×256 lat-long map at
//!   256×256 × 64 spp, every strategy, 1 and all threads: direct-lighting samples per second of
//!   wall clock for the whole process (start-up, map loading and sampler construction included),
//!   and the thread-scaling ratio.
//! - The cost of compositing: the same scene with every summed pass (`--aov`), with its
//!   plane a shadow catcher, and a catcher with its `shadow` pass, against the plain render.
//! - The AO render time of the shipped `scenes/ao-ro.toml`.
//! - Peak RSS of a 1M-triangle scene under a 4096×2048 map (from `render`'s summary line).

use super::{BenchArgs, median};
use crate::gen_scenes::repo_root;
use anyhow::{Context, Result, bail};
use ibl_assets::glb::glb_container;
use ibl_assets::sky::write_sky;
use ibl_atomic::write_bytes_atomically;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// Runs `render` once; returns (wall seconds, stderr).
fn run_render(bin: &Path, args: &[&str]) -> Result<(f64, String)> {
    let t = Instant::now();
    let out = Command::new(bin)
        .args(args)
        .output()
        .context("run render")?;
    let secs = t.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    if !out.status.success() {
        bail!("render {args:?} failed: {err}");
    }
    Ok((secs, err))
}

const SPHERE_SCENE: &str = r#"
[camera]
from = [0.0, 1.2, 3.2]
to = [0.0, 0.45, 0.0]
fov_y = 40.0
width = 256
height = 256

[render]
mode = "direct"
spp = 64

[environment]
file = "sky512.hdr"

[[object]]
sphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }
material = { type = "diffuse", albedo = [0.7, 0.7, 0.7] }

[[object]]
plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 40.0 }
material = { type = "diffuse", albedo = [0.5, 0.5, 0.5] }
"#;

/// The cost of passes and catchers (issue #15): the sphere scene (`mis`, all threads) plain,
/// with every summed pass, with its plane a shadow catcher, and that with the `shadow` pass;
/// the variants interleaved round by round so that the machine's load hits them alike.
fn compositing(bin: &Path, dir: &Path, scene: &str, spp: &str, reps: usize) -> Result<()> {
    // The plane is the scene's last object: a role appended belongs to it.
    let catcher = dir.join("catcher.toml");
    let text = format!("{SPHERE_SCENE}role = \"catcher\"\n");
    write_bytes_atomically(&catcher, text.as_bytes())?;
    let catcher = catcher.to_str().unwrap();
    let out = dir.join("passes.exr");
    let out = out.to_str().unwrap();
    let every = "albedo,normal,depth,position,diffuse,specular";
    let variants: [(&str, &str, &[&str]); 4] = [
        ("plain", scene, &[]),
        ("every summed pass", scene, &["--aov", every]),
        ("plane a catcher", catcher, &[]),
        ("catcher + shadow pass", catcher, &["--aov", "shadow"]),
    ];
    let mut times = vec![Vec::new(); variants.len()];
    for _ in 0..reps {
        for (k, (_, file, extra)) in variants.iter().enumerate() {
            let mut a = vec![
                *file,
                "-o",
                out,
                "--spp",
                spp,
                "--strategy",
                "mis",
                "--quiet",
            ];
            a.extend_from_slice(extra);
            times[k].push(run_render(bin, &a)?.0);
        }
    }
    println!(
        "\n## render: compositing costs, the sphere scene, mis, {spp} spp, all threads (whole process, median of {reps})\n"
    );
    println!("| variant | wall s | vs plain |");
    println!("|---|---|---|");
    let medians: Vec<f64> = times.into_iter().map(median).collect();
    for ((name, _, _), s) in variants.iter().zip(&medians) {
        println!("| {name} | {s:.3} | {:.2} |", s / medians[0]);
    }
    Ok(())
}

/// Runs the render benchmarks.
pub fn run(args: &BenchArgs) -> Result<()> {
    let bin = crate::render_bin::render_binary()?;
    let tmp = tempfile::tempdir()?;
    let dir = tmp.path();
    write_sky(&dir.join("sky512.hdr"), 512)?;
    let scene = dir.join("sphere.toml");
    write_bytes_atomically(&scene, SPHERE_SCENE.as_bytes())?;
    let out = dir.join("out.exr");
    let (scene_s, out_s) = (scene.to_str().unwrap(), out.to_str().unwrap());
    let reps = if args.quick { 1 } else { args.reps.max(1) };
    let spp = if args.quick { "16" } else { "64" };
    let samples = 256.0 * 256.0 * spp.parse::<f64>()?;
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());

    println!(
        "\n## render: diffuse sphere on a plane, 512x256 map, 256x256 x {spp} spp (whole process, median of {reps})\n"
    );
    println!("| strategy | threads | wall s | M samples/s | scaling |");
    println!("|---|---|---|---|---|");
    for strategy in ["mis", "product", "brdf", "env"] {
        // The thread counts alternate run by run, so that a burst of load from the machine's
        // other tenants hits both sides of the scaling ratio alike.
        let counts = [1, threads];
        let mut times = vec![Vec::new(); counts.len()];
        for _ in 0..reps {
            for (k, t) in counts.iter().enumerate() {
                let ts = t.to_string();
                let (s, _) = run_render(
                    &bin,
                    &[
                        scene_s,
                        "-o",
                        out_s,
                        "--spp",
                        spp,
                        "--strategy",
                        strategy,
                        "--threads",
                        &ts,
                        "--quiet",
                    ],
                )?;
                times[k].push(s);
            }
        }
        let mut one = 0.0;
        for (t, times) in counts.iter().zip(times) {
            let s = median(times);
            let rate = samples / s / 1e6;
            if *t == 1 {
                one = rate;
            }
            let scaling = if *t == 1 {
                "1.00".to_string()
            } else {
                format!("{:.2}", rate / one)
            };
            println!("| {strategy} | {t} | {s:.3} | {rate:.2} | {scaling} |");
        }
    }

    compositing(&bin, dir, scene_s, spp, reps)?;

    let ao = repo_root().join("scenes/ao-ro.toml");
    let ao_out = dir.join("ao.exr");
    let times: Vec<f64> = (0..reps)
        .map(|_| {
            run_render(
                &bin,
                &[
                    ao.to_str().unwrap(),
                    "-o",
                    ao_out.to_str().unwrap(),
                    "--quiet",
                ],
            )
            .map(|r| r.0)
        })
        .collect::<Result<_>>()?;
    println!(
        "\n## render: scenes/ao-ro.toml (AO, 640x400 x 64 spp, whole process): {:.2} s median\n",
        median(times)
    );

    if !args.quick {
        // Memory: a 1M-triangle mesh under a 4k map.
        let tris = super::accel::blob(289);
        let mut bin_data = Vec::with_capacity(tris.len() * 36);
        for t in &tris {
            for p in t {
                for c in p.to_array() {
                    bin_data.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
        let json = format!(
            r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}], "nodes": [{{"mesh": 0}}],
"meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}}}]}}],
"accessors": [{{"bufferView": 0, "componentType": 5126, "count": {}, "type": "VEC3", "min": [-2, -2, -2], "max": [2, 2, 2]}}],
"bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": {}}}], "buffers": [{{"byteLength": {}}}]}}"#,
            tris.len() * 3,
            bin_data.len(),
            bin_data.len()
        );
        write_bytes_atomically(&dir.join("blob.glb"), &glb_container(&json, &bin_data))?;
        write_sky(&dir.join("sky4k.hdr"), 4096)?;
        let big = dir.join("big.toml");
        write_bytes_atomically(
            &big,
            b"[camera]\nwidth = 256\nheight = 256\n[render]\nmode = \"direct\"\nspp = 4\n[environment]\nfile = \"sky4k.hdr\"\n[[object]]\nmesh = \"blob.glb\"\n",
        )?;
        let (s, err) = run_render(&bin, &[big.to_str().unwrap(), "-o", out_s])?;
        let rss = err
            .split("peak RSS ")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .unwrap_or("?");
        println!(
            "## render: {} triangles under a 4096x2048 map, 256x256 x 4 spp: {s:.2} s, peak RSS {rss} MiB\n",
            tris.len()
        );
        // AO over the same mesh: incoherent occlusion rays into a BVH far larger than the
        // caches, traced one at a time as the integrator does (docs/accel.md: batching a
        // pixel's rays measured slower).
        let ao = dir.join("big-ao.toml");
        write_bytes_atomically(
            &ao,
            b"[camera]\nwidth = 256\nheight = 256\n[render]\nmode = \"ao\"\nspp = 64\n[[object]]\nmesh = \"blob.glb\"\n",
        )?;
        let mut times = Vec::new();
        for _ in 0..reps {
            times.push(run_render(&bin, &[ao.to_str().unwrap(), "-o", out_s])?.0);
        }
        println!(
            "## render: AO of the {} triangles, 256x256 x 64 spp (whole process): {:.2} s median\n",
            tris.len(),
            median(times)
        );
    }
    Ok(())
}
