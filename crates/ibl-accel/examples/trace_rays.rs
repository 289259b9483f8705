//! Traces recorded rays through `Accel` one at a time and prints Mrays/s: the renderer's own
//! occlusion rays (recorded with `docs/accel-dump-rays.patch`) or raybench's ray sets, with
//! the crate built exactly as the renderer builds it (this workspace's release profile).
//! docs/accel.md compares these figures with raybench's Embree runs.
//!
//! `cargo run --release -p ibl-accel --example trace_rays -- MESH RAYS... [--reps N] [--max RAYS]
//! [--split-budget B] [--work]` (`--work`: mean node visits and triangle tests per ray, counted).
//! MESH is raybench's `RBMESH01` file (vertex and index arrays), each RAYS an `RBRAYS01` file
//! (origin and direction per ray; tmin 0, tmax ∞).

use anyhow::{Context, Result, bail, ensure};
use glam::Vec3;
use std::time::Instant;

/// The little-endian u32 or f32 at byte `at` of `b` (bounds checked by the callers).
fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}
fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_bits(u32_at(b, at))
}

/// Reads `path`, checks its 8-byte magic, and returns the bytes with the header's two counts.
fn read(path: &str, magic: &[u8; 8]) -> Result<(Vec<u8>, usize, usize)> {
    let b = std::fs::read(path).with_context(|| format!("reading {path}"))?;
    ensure!(
        b.len() >= 16 && &b[..8] == magic,
        "{path}: not a {} file",
        String::from_utf8_lossy(magic)
    );
    let (a, c) = (u32_at(&b, 8) as usize, u32_at(&b, 12) as usize);
    Ok((b, a, c))
}

fn load_mesh(path: &str) -> Result<Vec<[Vec3; 3]>> {
    let (b, nv, nt) = read(path, b"RBMESH01")?;
    // Sizes from the header are checked against the file before anything is allocated.
    ensure!(
        b.len() as u64 == 16 + 12 * (nv as u64 + nt as u64),
        "{path}: size does not match its header ({nv} vertices, {nt} triangles)"
    );
    let v = |i: usize| {
        let at = 16 + 12 * i;
        Vec3::new(f32_at(&b, at), f32_at(&b, at + 4), f32_at(&b, at + 8))
    };
    let ib = 16 + 12 * nv;
    (0..nt)
        .map(|t| {
            let idx = |k: usize| u32_at(&b, ib + 12 * t + 4 * k) as usize;
            let [a, b_, c] = [idx(0), idx(1), idx(2)];
            if a.max(b_).max(c) >= nv {
                bail!("{path}: triangle {t} indexes a vertex past {nv}");
            }
            Ok([v(a), v(b_), v(c)])
        })
        .collect()
}

fn load_rays(path: &str) -> Result<Vec<ibl_core::Ray>> {
    let (b, n, floats) = read(path, b"RBRAYS01")?;
    ensure!(floats == 6, "{path}: {floats} floats per ray, expected 6");
    ensure!(
        b.len() as u64 == 16 + 24 * n as u64,
        "{path}: size does not match its header ({n} rays)"
    );
    Ok((0..n)
        .map(|i| {
            let f = |k: usize| f32_at(&b, 16 + 24 * i + 4 * k);
            ibl_core::Ray::new(
                Vec3::new(f(0), f(1), f(2)),
                Vec3::new(f(3), f(4), f(5)),
                f32::INFINITY,
            )
        })
        .collect())
}

/// CPU seconds used so far by this thread (`THREAD`) or the whole process: rates on a machine
/// shared with other jobs are measured in CPU time, which their load inflates far less than
/// the wall clock (and Embree's harness does the same).
#[cfg(target_os = "linux")]
fn cpu_seconds(thread: bool) -> f64 {
    #[repr(C)]
    struct Timespec {
        sec: i64,
        nsec: i64,
    }
    // SAFETY: clock_gettime(2) from <time.h>, with x86-64 / aarch64 Linux's 64-bit timespec.
    unsafe extern "C" {
        fn clock_gettime(clock: i32, t: *mut Timespec) -> i32;
    }
    // CLOCK_THREAD_CPUTIME_ID, CLOCK_PROCESS_CPUTIME_ID.
    let clock = if thread { 3 } else { 2 };
    let mut t = Timespec { sec: 0, nsec: 0 };
    // SAFETY: `t` is a valid timespec to write.
    unsafe { clock_gettime(clock, &mut t) };
    t.sec as f64 + t.nsec as f64 * 1e-9
}

#[cfg(not(target_os = "linux"))]
fn cpu_seconds(_thread: bool) -> f64 {
    std::time::UNIX_EPOCH
        .elapsed()
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Removes `flag VALUE` from `args` and parses VALUE, if the flag is there.
fn take_flag<T: std::str::FromStr>(args: &mut Vec<String>, flag: &str) -> Result<Option<T>> {
    let Some(i) = args.iter().position(|a| a == flag) else {
        return Ok(None);
    };
    ensure!(i + 1 < args.len(), "{flag} needs a value");
    let v = args[i + 1]
        .parse()
        .map_err(|_| anyhow::anyhow!("{flag}: cannot parse {:?}", args[i + 1]))?;
    args.drain(i..i + 2);
    Ok(Some(v))
}

/// Mean node visits and triangle lanes per ray of `work` over all rays.
fn mean_work(
    rays: &[ibl_core::Ray],
    work: impl Fn(&ibl_core::Ray) -> ibl_accel::QueryWork,
) -> (f64, f64) {
    let (mut nodes, mut tris) = (0u64, 0u64);
    for r in rays {
        let w = work(r);
        nodes += u64::from(w.nodes);
        tris += u64::from(w.triangles);
    }
    let n = rays.len().max(1) as f64;
    (nodes as f64 / n, tris as f64 / n)
}

const USAGE: &str =
    "usage: trace_rays MESH RAYS... [--reps N] [--max RAYS] [--split-budget B] [--work]";

fn main() -> Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let reps: usize = take_flag(&mut args, "--reps")?.unwrap_or(5);
    ensure!(reps > 0, "--reps must be at least 1");
    // At most this many rays per set, taken at an even stride (as /tmp/fanbench's Embree
    // harness does), for meshes where every ray is slow.
    let max: Option<usize> = take_flag(&mut args, "--max")?;
    let budget: Option<f32> = take_flag(&mut args, "--split-budget")?;
    let work = match args.iter().position(|a| a == "--work") {
        Some(i) => {
            args.remove(i);
            true
        }
        None => false,
    };
    if let Some(a) = args.iter().find(|a| a.starts_with('-')) {
        bail!("unknown flag {a}\n{USAGE}");
    }
    let [mesh, rays @ ..] = &args[..] else {
        bail!("{USAGE}");
    };
    ensure!(!rays.is_empty(), "{USAGE}");
    let tris = load_mesh(mesh)?;
    let opts = match budget {
        Some(split_budget) => ibl_accel::BuildOptions { split_budget },
        None => ibl_accel::BuildOptions::default(),
    };
    let (t, cpu) = (Instant::now(), cpu_seconds(false));
    let accel = ibl_accel::Accel::build_with(&tris, &[], &opts);
    println!(
        "{mesh}: {} triangles, build {:.3} s ({:.3} s CPU), kernel {:?}, {:?}",
        tris.len(),
        t.elapsed().as_secs_f64(),
        cpu_seconds(false) - cpu,
        accel.kernel(),
        accel.build_stats()
    );
    for path in rays {
        let mut rays = load_rays(path)?;
        if let Some(m) = max.filter(|&m| m > 0 && m < rays.len()) {
            let stride = rays.len() / m;
            rays = rays.into_iter().step_by(stride).take(m).collect();
        }
        // Median of `reps` passes per query over all rays, in this thread's CPU time; the hit
        // counts check that the three queries agree. `occluded2` takes consecutive rays in
        // pairs, as the renderer does.
        let rate = |query: &dyn Fn() -> usize| {
            let mut times = Vec::new();
            let mut hits = 0;
            for _ in 0..reps {
                let t = cpu_seconds(true);
                hits = query();
                times.push(cpu_seconds(true) - t);
            }
            times.sort_by(f64::total_cmp);
            (rays.len() as f64 / times[reps / 2] / 1e6, hits)
        };
        let (closest, hits_c) =
            rate(&|| rays.iter().filter(|r| accel.intersect(r).is_some()).count());
        let (occluded, hits_o) = rate(&|| rays.iter().filter(|r| accel.occluded(r)).count());
        let (paired, hits_p) = rate(&|| {
            rays.chunks(2)
                .map(|p| match p {
                    [a, b] => accel.occluded2(a, b).iter().filter(|&&h| h).count(),
                    [a] => usize::from(accel.occluded(a)),
                    _ => unreachable!("chunks of two"),
                })
                .sum()
        });
        println!(
            "{path}: {} rays, Mrays/s of CPU time: closest {closest:.4}, occluded {occluded:.4}, occluded2 {paired:.4}; hits {hits_c} / {hits_o} / {hits_p}",
            rays.len()
        );
        if work {
            let (cn, ct) = mean_work(&rays, |r| accel.closest_work(r));
            let (on, ot) = mean_work(&rays, |r| accel.occlusion_work(r));
            println!(
                "{path}: per ray, closest {cn:.1} nodes / {ct:.1} triangles, occluded {on:.1} nodes / {ot:.1} triangles"
            );
        }
    }
    Ok(())
}
