//! `cargo xtask bench farm`: turntable frames on the Ray farm with 1 and with 2 local workers,
//! each run interleaved with one `render --frames … --spp N` of the same frames at as many
//! threads (the farm's overhead is the difference), and the exact merge's cost against the
//! shards it merges. The farm's time is from Ray ready to the last frame merged, as its log
//! says; Ray's own start-up is reported apart (once per run, not per frame). Every farm frame
//! is checked to be the single render's, bit for bit, so a wrong farm cannot time well.
//!
//! Needs Ray in `target/farm-venv` (what `cargo test -p render --test farm` installs, or
//! `python3 -m venv target/farm-venv && target/farm-venv/bin/pip install ./farm`).

use super::capture::{cpu_model, load_average};
use super::{BenchArgs, median, time_median};
use crate::render_bin::tool_binary;
use anyhow::{Context, Result, bail, ensure};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Shards per frame in every farm run.
const SHARDS: u32 = 4;

/// What is rendered: frames 0..`frames` of the turntable at this size and spp.
struct Job {
    frames: u32,
    width: String,
    height: String,
    spp: u32,
}

/// One farm run's seconds: its set-up and Ray's start (the driver's probe, its resume scan), and
/// tasks and merges.
struct FarmRun {
    ray: f64,
    work: f64,
}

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
    let job = if args.quick {
        Job::new(1, 80, 50, 16)
    } else {
        Job::new(2, 160, 100, 32)
    };
    let reps = if args.quick { 1 } else { args.reps.clamp(1, 3) };
    let dir = tempfile::tempdir()?;
    println!(
        "## farm: turntable frames 0..{}, {}x{}, {} spp, {SHARDS} shards per frame (medians of {reps}, interleaved)",
        job.frames, job.width, job.height, job.spp
    );
    println!(
        "CPU: {} ({} cores), load average {} at the start",
        cpu_model(),
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        load_average()
    );
    let mut farm: [Vec<FarmRun>; 2] = [vec![], vec![]];
    let mut single: [Vec<f64>; 2] = [vec![], vec![]];
    for rep in 0..reps {
        for (i, workers) in [1, 2].into_iter().enumerate() {
            let out = dir.path().join(format!("farm{workers}-{rep}"));
            farm[i].push(farm_once(&python, &root, &render, &out, workers, &job)?);
            let refs = dir.path().join(format!("single{workers}-{rep}"));
            single[i].push(single_render(&render, &root, &refs, workers, &job)?);
            same_frames(&out, &refs, job.frames)?;
        }
    }
    println!("\n| case | seconds (median; runs) |");
    println!("|---|---:|");
    for (i, workers) in [1, 2].into_iter().enumerate() {
        let work: Vec<f64> = farm[i].iter().map(|r| r.work).collect();
        let (f, s) = (median(work.clone()), median(single[i].clone()));
        println!(
            "| farm, {workers} worker(s): tasks and merges | {f:.2} ({}) |",
            list(&work)
        );
        println!(
            "| `render --frames --spp {}`, {workers} thread(s), whole process | {s:.2} ({}) |",
            job.spp,
            list(&single[i])
        );
        println!(
            "| farm overhead, {workers} worker(s): farm − render | {:.2} ({:+.0} %) |",
            f - s,
            100.0 * (f / s - 1.0)
        );
    }
    let ray: Vec<f64> = farm.iter().flatten().map(|r| r.ray).collect();
    println!(
        "| set-up and Ray start-up, local instance (once per run, not counted above) | {:.2} ({}) |",
        median(ray.clone()),
        list(&ray)
    );
    let (shard, merge) = merge_overhead(&render, &root, dir.path(), &job, reps.max(3))?;
    println!(
        "| one shard ({} spp) rendered alone, 1 thread, whole process | {shard:.3} |",
        job.spp / SHARDS
    );
    println!("| `render merge` of {SHARDS} parts, whole process | {merge:.3} |");
    println!(
        "\nmerge / shard = {:.3}; 1 worker / 2 workers (farm) = {:.2}; every farm frame equals the single render's, bit for bit; load average {} at the end",
        merge / shard,
        median(farm[0].iter().map(|r| r.work).collect())
            / median(farm[1].iter().map(|r| r.work).collect()),
        load_average()
    );
    Ok(())
}

impl Job {
    fn new(frames: u32, width: u32, height: u32, spp: u32) -> Job {
        Job {
            frames,
            width: width.to_string(),
            height: height.to_string(),
            spp,
        }
    }

    fn frame_range(&self) -> String {
        format!("0..{}", self.frames)
    }
}

/// The runs' seconds, for the table.
fn list(xs: &[f64]) -> String {
    xs.iter()
        .map(|x| format!("{x:.2}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One farm run of the job into `out`.
fn farm_once(
    python: &Path,
    root: &Path,
    render: &Path,
    out: &Path,
    workers: u32,
    job: &Job,
) -> Result<FarmRun> {
    let o = Command::new(python)
        .args(["-m", "ibl_farm.cli"])
        .arg(root.join("scenes/turntable.toml"))
        .args([
            "--frames",
            &job.frame_range(),
            "--shards",
            &SHARDS.to_string(),
        ])
        .args([
            "--workers",
            &workers.to_string(),
            "--spp",
            &job.spp.to_string(),
        ])
        .args(["--width", &job.width, "--height", &job.height])
        .arg("--render")
        .arg(render)
        .arg("-o")
        .arg(out)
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
    match (
        number("(set-up and Ray start "),
        number("tasks and merges "),
    ) {
        (Some(ray), Some(work)) => Ok(FarmRun { ray, work }),
        _ => bail!("no timing line in the farm's log: {log}"),
    }
}

/// `render --frames A..B --spp N --threads T` of the job into `out`; its whole-process seconds.
fn single_render(render: &Path, root: &Path, out: &Path, threads: u32, job: &Job) -> Result<f64> {
    std::fs::create_dir_all(out)?;
    let t = Instant::now();
    let o = Command::new(render)
        .arg(root.join("scenes/turntable.toml"))
        .args([
            "--frames",
            &job.frame_range(),
            "--spp",
            &job.spp.to_string(),
        ])
        .args(["--width", &job.width, "--height", &job.height])
        .args(["--threads", &threads.to_string(), "--quiet", "-o"])
        .arg(out.join("turntable.exr"))
        .output()
        .context("cannot run render")?;
    let seconds = t.elapsed().as_secs_f64();
    ensure!(
        o.status.success(),
        "render --frames failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    Ok(seconds)
}

/// Fails unless every frame of the farm's folder has the single render's pixels, bit for bit.
fn same_frames(farm: &Path, single: &Path, frames: u32) -> Result<()> {
    for k in 0..frames {
        let name = format!("turntable_{k:04}.exr");
        let bits = |p: PathBuf| -> Result<Vec<[u32; 4]>> {
            let img = ibl_image::read(&p)
                .with_context(|| p.display().to_string())?
                .image;
            Ok(img
                .pixels
                .iter()
                .map(|p| p.to_array().map(f32::to_bits))
                .collect())
        };
        ensure!(
            bits(farm.join(&name))? == bits(single.join(&name))?,
            "{name}: the farm's frame differs from the single render's"
        );
    }
    Ok(())
}

/// Median seconds of one shard rendered alone, and of `render merge` of all the shards.
fn merge_overhead(
    render: &Path,
    root: &Path,
    dir: &Path,
    job: &Job,
    reps: usize,
) -> Result<(f64, f64)> {
    let scene = root.join("scenes/turntable.toml");
    let mut parts: Vec<PathBuf> = vec![];
    let mut shard_times = vec![];
    for i in 0..SHARDS {
        let (a, b) = (i * job.spp / SHARDS, (i + 1) * job.spp / SHARDS);
        let part = dir.join(format!("part{i}.ckpt"));
        let samples = format!("{a}..{b}");
        let mut ok = true;
        shard_times.push(time_median(1, || {
            ok &= Command::new(render)
                .arg(&scene)
                .args(["--samples", &samples])
                .args(["--width", &job.width, "--height", &job.height])
                .args(["--threads", "1", "--quiet", "-o"])
                .arg(&part)
                .status()
                .is_ok_and(|s| s.success());
        }));
        ensure!(ok, "render --samples {samples} failed");
        parts.push(part);
    }
    let out = dir.join("merged.exr");
    let mut ok = true;
    let merge = time_median(reps, || {
        ok &= Command::new(render)
            .arg("merge")
            .args(&parts)
            .arg("-o")
            .arg(&out)
            .arg("--quiet")
            .status()
            .is_ok_and(|s| s.success());
    });
    ensure!(ok, "render merge failed");
    Ok((median(shard_times), merge))
}
