//! `cargo xtask bench capture` (the conversion case): a 4096² mirror-ball photo → a 4096×2048
//! lat-long map at the default 4×4 supersampling, `envmap-convert` timed as a whole process
//! (JPEG decoding, ball detection, conversion and writing included) at 1 and all threads, with
//! its peak RSS (the tool's own VmHWM, printed in its summary). Uses the real photo `probes/mirrorball-photos/room.jpg` of the shared assets when present,
//! else a synthetic ball photo of the same size.

use super::{BenchArgs, median};
use crate::gen_scenes::repo_root;
use anyhow::{Context, Result, bail};
use glam::{Vec2, Vec3};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The real photo, or a synthetic 4096² ball photo written to `dir`.
fn photo(dir: &Path) -> Result<(PathBuf, &'static str)> {
    let root = std::env::var_os("IBL_SHARED_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared/assets"));
    let real = root.join("probes/mirrorball-photos/room.jpg");
    if real.is_file() {
        return Ok((real, "room.jpg"));
    }
    let n = 4096;
    let mut img = ibl_image::Image::new(n, n)?;
    let (c, r) = (Vec2::splat(n as f32 / 2.0), 0.47 * n as f32);
    for (k, p) in img.pixels.iter_mut().enumerate() {
        let xy = (Vec2::new((k % n) as f32, (k / n) as f32) - c) / r;
        let v = if xy.length() < 1.0 {
            Vec3::new(0.5 + 0.4 * xy.x, 0.5 + 0.4 * xy.y, 0.6)
        } else {
            Vec3::splat(0.05)
        };
        *p = v.extend(1.0);
    }
    let p = dir.join("ball.png");
    ibl_image::write(&p, &img, &Default::default())?;
    Ok((p, "synthetic ball (room.jpg absent)"))
}

/// The figure after `key` in the tool's summary line ("peak RSS 391 MiB" → 391).
pub(super) fn summary_figure(stderr: &str, key: &str) -> Option<f64> {
    stderr
        .split(key)
        .nth(1)?
        .split_whitespace()
        .next()?
        .trim_end_matches(',')
        .parse()
        .ok()
}

/// Runs the conversion benchmark.
pub fn run(args: &BenchArgs) -> Result<()> {
    let bin = crate::render_bin::tool_binary("envmap-convert")?;
    let tmp = tempfile::tempdir()?;
    let (input, what) = photo(tmp.path())?;
    let reps = if args.quick { 1 } else { args.reps.max(1) };
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    println!(
        "\n## capture: {what} → 4096×2048 lat-long, --detect, 4×4 supersampling (whole process, median of {reps}; {}, load average {})\n",
        super::capture::cpu_model(),
        super::capture::load_average()
    );
    println!("issue #14's target: ≤ 3 s and ≤ 1 GB on 2 cores\n");
    println!("| output | threads | wall s | peak RSS MiB |");
    println!("|---|---|---|---|");
    for ext in ["exr", "hdr"] {
        let out = tmp.path().join(format!("ll.{ext}"));
        let counts = [1, threads];
        let mut times = vec![Vec::new(); counts.len()];
        let mut rss = vec![Vec::new(); counts.len()];
        // Thread counts alternate run by run, so load from other tenants hits both alike.
        for _ in 0..reps {
            for (k, t) in counts.iter().enumerate() {
                let t0 = Instant::now();
                let o = Command::new(&bin)
                    .arg(&input)
                    .arg(&out)
                    .args(["--detect", "--size", "4096", "--threads", &t.to_string()])
                    .output()
                    .context("run envmap-convert")?;
                let err = String::from_utf8_lossy(&o.stderr);
                if !o.status.success() {
                    bail!("envmap-convert failed: {err}");
                }
                times[k].push(t0.elapsed().as_secs_f64());
                rss[k].extend(summary_figure(&err, "peak RSS "));
            }
        }
        for ((t, ts), rs) in counts.iter().zip(times).zip(rss) {
            println!("| .{ext} | {t} | {:.2} | {:.0} |", median(ts), median(rs));
        }
    }
    println!("\n(load average after: {})", super::capture::load_average());
    Ok(())
}
