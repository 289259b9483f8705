//! Budgets checked before any work: worker threads, the output's folder, and the memory a
//! render will need against the memory the process can have. Each fails at once with the
//! flag or file it is about, instead of after minutes of loading or rendering.

use anyhow::{Context, Result, bail};
use ibl_integrator::PixelSum;
use std::path::Path;

/// `--threads` above this many per core is refused: more threads than that cannot speed a
/// CPU-bound render up, and starting tens of thousands of them takes longer than most renders.
pub const MAX_THREADS_PER_CORE: usize = 16;

/// Bytes a worker thread costs besides the sums it writes into: its stack (rayon's default,
/// the platform's 2 MiB) and the estimator's per-sample state on it.
const THREAD_BYTES: u64 = 2 << 20;

/// Bytes per pixel of encoding the output (PNG's 8-bit rows, the EXR encoder's compressed
/// blocks in flight): a generous allowance, the float formats stream row by row.
const ENCODE_BYTES_PER_PIXEL: u64 = 8;

/// The share of the machine's available memory a render may plan to take: MemAvailable is
/// itself an estimate, and a process that takes all of it pushes the page cache and every
/// other process out (or meets the OOM killer) — a shared machine needs the margin.
const AVAILABLE_SHARE: f64 = 0.9;

/// The cores this process may run on.
fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Makes the allocator hand blocks of 128 KiB or more back to the system when they are
/// freed. glibc raises its mmap threshold to the size of every mmapped block freed (up to
/// 32 MiB); from then on, blocks up to that size come from the heap and stay resident
/// after they are freed. The loader's and the BVH build's temporaries are such blocks, and
/// they raised the peak of a 1M-triangle render under a 4096×2048 EXR from 382 to 430
/// MiB. A fixed threshold turns the raising off. Call it first thing, before any thread.
pub fn return_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt sets one of the allocator's parameters; no other thread runs yet.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 << 10);
    }
}

/// Refuses `--threads 0` and absurd thread counts before anything is loaded.
pub fn check_threads(threads: usize) -> Result<()> {
    let cores = cores();
    let max = MAX_THREADS_PER_CORE * cores;
    if threads == 0 {
        bail!("--threads must be at least 1");
    }
    if threads > max {
        bail!(
            "--threads {threads}: at most {max} on this machine ({MAX_THREADS_PER_CORE} per core, {cores} cores)"
        );
    }
    Ok(())
}

/// Fails unless `file`'s folder exists and a file can be created in it (by creating and
/// removing one: permission bits alone do not say, e.g. on a read-only mount or for root).
pub fn check_folder_writable(file: &Path) -> Result<()> {
    let dir = match file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "{}: the folder {} does not exist",
            file.display(),
            dir.display()
        );
    }
    tempfile::Builder::new()
        .prefix(".render-probe.")
        .tempfile_in(dir)
        .with_context(|| {
            format!(
                "{}: cannot create files in the folder {}",
                file.display(),
                dir.display()
            )
        })?;
    Ok(())
}

/// Parses a memory size: bytes, or a number with K, M, G or T (powers of 1024; `KiB`, `MB`
/// and the like are read the same way), e.g. `8G`, `1.5G`, `512M`.
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let unit = unit.trim().to_ascii_uppercase();
    let unit = unit.trim_end_matches("IB").trim_end_matches('B');
    let scale: u64 = match unit {
        "" => 1,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return Err(format!("{s:?}: unknown unit (expected K, M, G or T)")),
    };
    let n: f64 = num
        .parse()
        .map_err(|_| format!("{s:?}: not a size like 8G or 512M"))?;
    let bytes = n * scale as f64;
    if !(bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("{s:?}: not a positive size"));
    }
    Ok(bytes as u64)
}

/// Formats bytes for messages, in binary units.
pub fn format_size(bytes: u64) -> String {
    let b = bytes as f64;
    match bytes {
        0..1024 => format!("{bytes} B"),
        1024..1_048_576 => format!("{:.1} KiB", b / 1024.0),
        1_048_576..1_073_741_824 => format!("{:.1} MiB", b / 1_048_576.0),
        _ => format!("{:.1} GiB", b / 1_073_741_824.0),
    }
}

/// What a render will need, part by part.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    /// (what, bytes).
    pub parts: Vec<(&'static str, u64)>,
}

impl Estimate {
    /// The peak of a `width`×`height` render on `threads` threads, given what the process
    /// already holds (`resident`: the scene, its accel and textures, and, once built, the
    /// estimator's maps: measured, not guessed).
    pub fn new(width: u32, height: u32, threads: usize, resident: u64) -> Estimate {
        let px = u64::from(width) * u64::from(height);
        Estimate {
            parts: vec![
                ("loaded so far", resident),
                ("accumulators", px * size_of::<PixelSum>() as u64),
                ("film", px * 16),
                ("output encoding", px * ENCODE_BYTES_PER_PIXEL),
                ("worker threads", threads as u64 * THREAD_BYTES),
            ],
        }
    }

    /// With the passes' part: `channels` exact sums per pixel, and their finished planes
    /// (two f32 copies of each, as the EXR writer takes them). Nothing for no passes.
    pub fn with_passes(mut self, width: u32, height: u32, channels: usize) -> Estimate {
        if channels > 0 {
            let px = u64::from(width) * u64::from(height);
            let per_pixel = channels as u64 * (size_of::<i128>() as u64 + 2 * 4);
            self.parts.push(("passes", px * per_pixel));
        }
        self
    }

    /// All parts.
    pub fn total(&self) -> u64 {
        self.parts.iter().map(|p| p.1).sum()
    }

    fn describe(&self) -> String {
        let parts: Vec<String> = self
            .parts
            .iter()
            .map(|(what, b)| format!("{what} {}", format_size(*b)))
            .collect();
        parts.join(", ")
    }
}

/// The memory the process can have, and where that limit comes from.
#[derive(Clone, Debug, PartialEq)]
pub struct Limit {
    /// Bytes (of resident memory: what the estimate counts).
    pub bytes: u64,
    /// Where it comes from, for the message.
    pub source: String,
}

/// The lower of 90 % of the machine's available memory (plus what this process already holds,
/// which MemAvailable does not count) and the address-space limit (less the address space the
/// process holds beyond its resident memory); `max_memory` (`--max-memory`) overrides both.
/// `None` when neither can be read (a system without /proc and without a limit).
pub fn limit(max_memory: Option<u64>) -> Option<Limit> {
    if let Some(bytes) = max_memory {
        return Some(Limit {
            bytes,
            source: "--max-memory".into(),
        });
    }
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let resident = kib_field(&status, "VmRSS:").unwrap_or(0);
    let mut best: Option<Limit> = None;
    let mut offer = |bytes: u64, source: String| {
        if best.as_ref().is_none_or(|b| bytes < b.bytes) {
            best = Some(Limit { bytes, source });
        }
    };
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    if let Some(avail) = kib_field(&meminfo, "MemAvailable:") {
        let share = (avail as f64 * AVAILABLE_SHARE) as u64;
        offer(
            share + resident,
            format!(
                "90 % of the machine's available memory of {}",
                format_size(avail)
            ),
        );
    }
    if let Some(limit) = address_space_limit() {
        let virt = kib_field(&status, "VmSize:").unwrap_or(resident);
        let reserved = virt.saturating_sub(resident);
        offer(
            limit.saturating_sub(reserved),
            format!(
                "the address-space limit RLIMIT_AS of {}",
                format_size(limit)
            ),
        );
    }
    best
}

/// Refuses a render whose estimate exceeds the limit, naming both, every part, and the way
/// out. `what` names the render (its scene file).
pub fn check_memory(what: &str, estimate: &Estimate, limit: Option<&Limit>) -> Result<()> {
    let Some(limit) = limit else {
        return Ok(());
    };
    if estimate.total() > limit.bytes {
        bail!(
            "{what}: the render needs about {} ({}), more than the {} the process can have ({}); render fewer pixels (--width/--height), or set --max-memory if the limit is wrong",
            format_size(estimate.total()),
            estimate.describe(),
            format_size(limit.bytes),
            limit.source
        );
    }
    Ok(())
}

/// The resident memory the process holds now (Linux `VmRSS`), 0 when unknown.
pub fn resident_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| kib_field(&s, "VmRSS:"))
        .unwrap_or(0)
}

/// A `NAME: N kB` line of a /proc file, in bytes.
fn kib_field(text: &str, name: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with(name))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The soft RLIMIT_AS, `None` when unlimited.
fn address_space_limit() -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into the struct we pass and reads nothing else.
    let ok = unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut r) } == 0;
    (ok && r.rlim_cur != libc::RLIM_INFINITY).then_some(r.rlim_cur)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_in_binary_units() {
        assert_eq!(parse_size("8G"), Ok(8 << 30));
        assert_eq!(parse_size("512M"), Ok(512 << 20));
        assert_eq!(parse_size("512MiB"), Ok(512 << 20));
        assert_eq!(parse_size("1.5g"), Ok(3 << 29));
        assert_eq!(parse_size("4096"), Ok(4096));
        assert_eq!(parse_size("2 KB"), Ok(2048));
        for bad in ["", "G", "8Q", "-1G", "0", "1e3", "1.2.3M"] {
            assert!(parse_size(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn the_estimate_counts_the_pixels_and_the_limit_refuses_it() {
        let e = Estimate::new(65_536, 4096, 2, 10 << 20);
        let px = 65_536u64 * 4096;
        assert_eq!(
            e.total(),
            (10 << 20) + px * (size_of::<PixelSum>() as u64 + 16 + 8) + 2 * (2 << 20)
        );
        let lim = Limit {
            bytes: 20 << 30,
            source: "test".into(),
        };
        let err = check_memory("s.toml", &e, Some(&lim))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("s.toml") && err.contains("GiB") && err.contains("test"),
            "{err}"
        );
        let small = Estimate::new(64, 64, 2, 10 << 20);
        assert!(check_memory("s.toml", &small, Some(&lim)).is_ok());
        assert!(check_memory("s.toml", &e, None).is_ok());
    }

    #[test]
    fn thread_counts_are_bounded_by_the_cores() {
        assert!(check_threads(1).is_ok());
        assert!(check_threads(MAX_THREADS_PER_CORE * cores()).is_ok());
        let err = check_threads(100_000).unwrap_err().to_string();
        assert!(err.contains("--threads 100000"), "{err}");
        assert!(check_threads(0).is_err());
    }
}
