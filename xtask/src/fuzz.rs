//! `cargo xtask fuzz TARGET --seconds S`: a seeded, structure-aware fuzzer for every loader
//! of untrusted files (targets in [`ibl_tests::loaders::TARGETS`], or `all`).
//!
//! Stable Rust has no coverage instrumentation for cargo-fuzz/libFuzzer, so this is a
//! mutation fuzzer ([`mutate`]) over valid seeds ([`seeds`]). The work runs in a child process
//! (`xtask fuzz-worker`) whose address space is capped (`RLIMIT_AS`, `--mem-mib`): a huge
//! allocation or a stack overflow kills the child, and the parent records the input that was
//! running. In the child each input is written beside the seeds' sibling files and loaded in
//! process under `catch_unwind`. A finding is any of:
//! - `panic` — the loader panicked;
//! - `abort` — the child died (allocation over the cap, stack overflow, abort) or hung;
//! - `unnamed` — an error that does not name the input file;
//! - `slow` — one load took more than [`SLOW`].
//!
//! Findings are written to `--out` (default `tests/corpus/found/<target>/`) for the regression
//! corpus. Same seed, same sequence of inputs. `cargo xtask` builds in release, where integer
//! overflow wraps silently; run `cargo run -p xtask -- fuzz …` (a debug build, overflow checks
//! on, as CI's short pass is) to catch overflows as panics.

mod mutate;
mod seeds;

use anyhow::{Context, Result, bail};
use clap::Args;
use ibl_tests::loaders::{TARGETS, Target};
use mutate::Rng;
use std::collections::HashSet;
use std::io::{BufRead, BufReader};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// One load slower than this is a finding (inputs are a few KB; only MERL's 35 MB seed is
/// big, and it loads in well under this).
const SLOW: Duration = Duration::from_secs(2);

/// Inputs kept for mutation at most (seeds, then inputs with new errors).
const POOL_MAX: usize = 2000;

/// `cargo xtask fuzz` arguments.
#[derive(Args)]
pub struct FuzzArgs {
    /// The loader to fuzz (scene-toml, gltf, glb, obj, mtl, merl, ibrdf, hdr, pfm, exr, png)
    /// or `all`.
    target: String,
    /// Seconds per target.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Seed of the input sequence.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Where findings are written (a folder per target).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Address-space cap of the worker process, MiB.
    #[arg(long, default_value_t = 2048)]
    mem_mib: u64,
}

/// `xtask fuzz-worker` arguments (internal: the parent starts it).
#[derive(Args)]
pub struct WorkerArgs {
    target: String,
    #[arg(long)]
    seconds: f64,
    #[arg(long)]
    seed: u64,
    #[arg(long)]
    work: PathBuf,
    #[arg(long)]
    out: PathBuf,
    #[arg(long)]
    mem_mib: u64,
}

/// What one target's run found.
#[derive(Default)]
struct Tally {
    execs: u64,
    errors: u64,
    findings: Vec<String>,
    seconds: f64,
}

/// Runs the fuzzer; fails when anything was found.
pub fn run(args: &FuzzArgs) -> Result<()> {
    let targets: Vec<&Target> = match args.target.as_str() {
        "all" => TARGETS.iter().collect(),
        name => vec![ibl_tests::loaders::target(name).with_context(|| {
            let names: Vec<&str> = TARGETS.iter().map(|t| t.name).collect();
            format!(
                "unknown fuzz target `{name}` (expected all or one of {})",
                names.join(", ")
            )
        })?],
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| ibl_tests::repo_root().join("tests/corpus/found"));
    println!(
        "{:<11} {:>9} {:>9} {:>8} {:>8}",
        "target", "execs", "execs/s", "errors", "findings"
    );
    let mut total = 0;
    for t in targets {
        let tally = run_target(t, args, &out)?;
        println!(
            "{:<11} {:>9} {:>9.0} {:>8} {:>8}",
            t.name,
            tally.execs,
            tally.execs as f64 / tally.seconds.max(1e-9),
            tally.errors,
            tally.findings.len()
        );
        for f in &tally.findings {
            println!("  finding: {f}");
        }
        total += tally.findings.len();
    }
    if total > 0 {
        bail!("{total} finding(s); inputs are in {}", out.display());
    }
    Ok(())
}

/// Runs one target's workers until its time is up, restarting after each crash.
fn run_target(t: &Target, args: &FuzzArgs, out: &Path) -> Result<Tally> {
    // In memory where there is a tmpfs: every execution writes its input.
    let shm = Path::new("/dev/shm");
    let work = if shm.is_dir() {
        tempfile::tempdir_in(shm)
    } else {
        tempfile::tempdir()
    }?;
    let start = Instant::now();
    let mut tally = Tally::default();
    let mut restarts = 0;
    loop {
        let left = args.seconds - start.elapsed().as_secs_f64();
        if left <= 0.0 || restarts > 50 {
            break;
        }
        let status = worker_once(
            t,
            args,
            work.path(),
            out,
            left,
            args.seed + restarts,
            &mut tally,
        )?;
        if let Some(why) = status {
            let input = work.path().join(format!("input.{}", t.ext));
            let bytes = std::fs::read(&input).unwrap_or_default();
            let saved = save(out, t, "abort", &bytes)?;
            tally
                .findings
                .push(format!("abort ({why}): {}", saved.display()));
            restarts += 1;
        } else {
            break;
        }
    }
    tally.seconds = start.elapsed().as_secs_f64();
    Ok(tally)
}

/// One worker process; `Some(reason)` when it died or hung instead of finishing.
fn worker_once(
    t: &Target,
    args: &FuzzArgs,
    work: &Path,
    out: &Path,
    seconds: f64,
    seed: u64,
    tally: &mut Tally,
) -> Result<Option<String>> {
    let exe = std::env::current_exe().context("cannot locate the xtask binary")?;
    let mut child = Command::new(exe)
        .arg("fuzz-worker")
        .arg(t.name)
        .args([
            "--seconds",
            &seconds.to_string(),
            "--seed",
            &seed.to_string(),
        ])
        .arg("--work")
        .arg(work)
        .arg("--out")
        .arg(out)
        .args(["--mem-mib", &args.mem_mib.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .context("cannot start the fuzz worker")?;
    let stdout = child.stdout.take().context("worker stdout")?;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    // Setup (the MERL seed) and the last load may overrun the budget a little; a hang may not.
    let deadline = Instant::now() + Duration::from_secs_f64(seconds + 30.0);
    let mut base = (tally.execs, tally.errors);
    let status = loop {
        while let Ok(line) = rx.try_recv() {
            record(&line, tally, &mut base);
        }
        if let Some(s) = child.try_wait()? {
            break Some(s);
        }
        if Instant::now() > deadline {
            child.kill()?;
            child.wait()?;
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    for line in rx.iter() {
        record(&line, tally, &mut base);
    }
    Ok(match status {
        Some(s) if s.success() => None,
        Some(s) => Some(format!("worker exited with {s}")),
        None => Some("hang: the worker did not finish in time".into()),
    })
}

/// Parses a worker's stdout line: `progress EXECS ERRORS` (cumulative for this worker; `base`
/// holds the totals before it) or `finding TEXT`.
fn record(line: &str, tally: &mut Tally, base: &mut (u64, u64)) {
    if let Some(rest) = line.strip_prefix("progress ") {
        let mut it = rest.split(' ').filter_map(|x| x.parse::<u64>().ok());
        if let (Some(e), Some(r)) = (it.next(), it.next()) {
            tally.execs = base.0 + e;
            tally.errors = base.1 + r;
        }
    } else if let Some(f) = line.strip_prefix("finding ") {
        tally.findings.push(f.to_owned());
    }
}

/// Writes a finding's input to `out/<target>/<kind>-<hash>.<ext>`.
fn save(out: &Path, t: &Target, kind: &str, bytes: &[u8]) -> Result<PathBuf> {
    let dir = out.join(t.name);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let hash = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    let p = dir.join(format!("{kind}-{hash:016x}.{}", t.ext));
    ibl_atomic::write_bytes_atomically(&p, bytes)?;
    Ok(p)
}

/// The worker: caps its address space, then loads mutants until the time is up, printing
/// progress and findings on stdout for the parent.
pub fn worker(args: &WorkerArgs) -> Result<()> {
    use rustix::process::{Resource, Rlimit, setrlimit};
    let cap = args.mem_mib << 20;
    setrlimit(
        Resource::As,
        Rlimit {
            current: Some(cap),
            maximum: Some(cap),
        },
    )
    .context("cannot cap the worker's address space")?;
    let t = ibl_tests::loaders::target(&args.target).context("unknown target")?;
    let seeds = seeds::setup(t.name, &args.work)?;
    let input = args.work.join(format!("input.{}", t.ext));
    let needle = format!("input.{}", t.ext);
    let last_panic = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    let hook_slot = last_panic.clone();
    std::panic::set_hook(Box::new(move |info| {
        *hook_slot.lock().unwrap_or_else(|e| e.into_inner()) = info.to_string();
    }));
    let mut rng = Rng::new(args.seed);
    let mut pool = seeds.inputs.clone();
    let mut seen = HashSet::new();
    let (mut execs, mut errors) = (0u64, 0u64);
    let deadline = Instant::now() + Duration::from_secs_f64(args.seconds);
    let report = |kind: &str, bytes: &[u8], msg: &str| -> Result<()> {
        let p = save(&args.out, t, kind, bytes)?;
        println!(
            "finding {kind}: {}: {}",
            p.display(),
            msg.replace('\n', " | ")
        );
        Ok(())
    };
    while Instant::now() < deadline {
        let data = match pool
            .get(execs as usize)
            .filter(|_| (execs as usize) < seeds.inputs.len())
        {
            Some(seed) => seed.clone(),
            None => {
                let parent = &pool[rng.below(pool.len())];
                let mut m = mutate::mutate(parent, &pool, seeds.dict, seeds.text, &mut rng);
                seeds::fix_checksums(t.name, &mut m, rng.next());
                m
            }
        };
        // Rewritten for every execution: atomic, but not flushed to disk each time.
        ibl_atomic::write_scratch_atomically(&input, &data)?;
        let start = Instant::now();
        let result = catch_unwind(AssertUnwindSafe(|| (t.load)(&input)));
        let took = start.elapsed();
        execs += 1;
        match result {
            Err(_) => report(
                "panic",
                &data,
                &last_panic.lock().unwrap_or_else(|e| e.into_inner()),
            )?,
            Ok(Err(e)) => {
                errors += 1;
                let msg = format!("{e:#}");
                if !msg.contains(&needle) {
                    report("unnamed", &data, &msg)?;
                }
                let shape = error_shape(&msg, &args.work);
                if seen.insert(shape) && pool.len() < POOL_MAX && data.len() < 1 << 20 {
                    pool.push(data.clone());
                }
            }
            Ok(Ok(())) => {}
        }
        if took > SLOW {
            report(
                "slow",
                &data,
                &format!("one load took {:.1} s", took.as_secs_f64()),
            )?;
        }
        if execs % 64 == 0 {
            println!("progress {execs} {errors}");
        }
    }
    println!("progress {execs} {errors}");
    Ok(())
}

/// An error message without its numbers and the work folder: inputs that fail in a new way
/// (a new check reached) are kept for mutation.
fn error_shape(msg: &str, work: &Path) -> String {
    msg.replace(&work.display().to_string(), "")
        .chars()
        .filter(|c| !c.is_ascii_digit())
        .collect()
}
