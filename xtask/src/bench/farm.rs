//! `cargo xtask bench farm`: one turntable frame on the Ray farm with 1 and with 2 local
//! workers (the time from Ray's start to the frame merged, as the farm logs it: Ray's own
//! start-up is reported apart, it is not the farm's cost), and the exact merge's overhead
//! against the shards it merges.
//!
//! Needs Ray in `target/farm-venv` (what `cargo test -p render --test farm` installs, or
//! `python3 -m venv target/farm-venv && target/farm-venv/bin/pip install ./farm`).

use super::{BenchArgs, median, time_median};
use crate::render_bin::tool_binary;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Shards per frame in both measurements.
const SHARDS: u32 = 4;

pub fn run(args: &BenchArgs) -> Result<()> {
    let render = tool_binary("render")?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let python = root.join("target/farm-venv/bin/python");
    if !python.exists() {
        bail!(
            "{}: no farm venv; create it with `python3 -m venv target/farm-venv && target/farm-venv/bin/pip install ./farm`",
            python.display()
        );
    }
    let (w, h, spp) = if args.quick {
        (80, 50, 16)
    } else {
        (160, 100, 32)
    };
    let size = [w.to_string(), h.to_string(), spp.to_string()];
    let reps = if args.quick { 1 } else { args.reps.clamp(1, 3) };
    let dir = tempfile::tempdir()?;
    println!("## farm: turntable frame {w}x{h}, {spp} spp, {SHARDS} shards (medians of {reps})");
    println!("| case | seconds |");
    println!("|---|---:|");
    let mut one = 0.0;
    for workers in [1, 2] {
        let runs: Vec<(f64, f64)> = (0..reps)
            .map(|i| farm_once(&python, &root, &render, dir.path(), workers, &size, i))
            .collect::<Result<_>>()?;
        let ray = median(runs.iter().map(|r| r.0).collect());
        let work = median(runs.iter().map(|r| r.1).collect());
        if workers == 1 {
            one = work;
        }
        println!("| {workers} worker(s): tasks and merge | {work:.2} |");
        println!("| {workers} worker(s): Ray start (not counted) | {ray:.2} |");
    }
    let (shard, merge) = merge_overhead(&render, &root, dir.path(), &size, reps.max(3))?;
    println!(
        "| one shard ({} spp), render alone | {shard:.3} |",
        spp / SHARDS
    );
    println!("| render merge of {SHARDS} parts | {merge:.3} |");
    println!(
        "\n1 worker / 2 workers: see the table; merge / shard = {:.3} (1 worker: {one:.2} s)",
        merge / shard
    );
    Ok(())
}

/// One farm run of frame 0; returns (Ray start, tasks and merges) seconds from its log.
fn farm_once(
    python: &Path,
    root: &Path,
    render: &Path,
    dir: &Path,
    workers: u32,
    size: &[String; 3],
    rep: usize,
) -> Result<(f64, f64)> {
    let out = dir.join(format!("farm{workers}-{rep}"));
    let o = Command::new(python)
        .args(["-m", "ibl_farm.cli"])
        .arg(root.join("scenes/turntable.toml"))
        .args(["--frames", "0..1", "--shards", &SHARDS.to_string()])
        .args(["--workers", &workers.to_string(), "--spp", &size[2]])
        .args(["--width", &size[0], "--height", &size[1]])
        .arg("--render")
        .arg(render)
        .arg("-o")
        .arg(&out)
        .env("PYTHONPATH", root.join("farm"))
        .env("RAY_USAGE_STATS_ENABLED", "0")
        .output()
        .context("cannot run the farm")?;
    let log = String::from_utf8_lossy(&o.stdout);
    if !o.status.success() {
        bail!(
            "the farm failed: {log}{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let number = |after: &str| -> Option<f64> {
        log.split(after)
            .nth(1)?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    };
    match (number("(Ray start "), number("tasks and merges ")) {
        (Some(ray), Some(work)) => Ok((ray, work)),
        _ => bail!("no timing line in the farm's log: {log}"),
    }
}

/// Median seconds of one shard rendered alone, and of `render merge` of all the shards.
fn merge_overhead(
    render: &Path,
    root: &Path,
    dir: &Path,
    size: &[String; 3],
    reps: usize,
) -> Result<(f64, f64)> {
    let spp: u32 = size[2].parse()?;
    let scene = root.join("scenes/turntable.toml");
    let mut parts: Vec<PathBuf> = vec![];
    let mut shard_times = vec![];
    for i in 0..SHARDS {
        let (a, b) = (i * spp / SHARDS, (i + 1) * spp / SHARDS);
        let part = dir.join(format!("part{i}.ckpt"));
        let samples = format!("{a}..{b}");
        shard_times.push(time_median(1, || {
            let ok = Command::new(render)
                .arg(&scene)
                .args([
                    "--samples",
                    &samples,
                    "--width",
                    &size[0],
                    "--height",
                    &size[1],
                ])
                .args(["--threads", "1", "--quiet", "-o"])
                .arg(&part)
                .status()
                .is_ok_and(|s| s.success());
            assert!(ok, "render --samples {samples} failed");
        }));
        parts.push(part);
    }
    let out = dir.join("merged.exr");
    let merge = time_median(reps, || {
        let ok = Command::new(render)
            .arg("merge")
            .args(&parts)
            .arg("-o")
            .arg(&out)
            .arg("--quiet")
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "render merge failed");
    });
    Ok((median(shard_times), merge))
}
