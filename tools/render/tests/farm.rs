//! The Ray farm (`farm/`, `ibl-farm`) end to end on a local Ray instance (loopback only,
//! usage statistics off): a 4-frame turntable at 3 shards per frame gives frames
//! bit-identical to four single renders; then the same while a Ray worker process is killed
//! in the middle of its task: every frame still arrives, bit-identical, and the log shows
//! Ray's retry.
//!
//! Ray is installed (with the farm package, `pip install ./farm`) into a venv under the
//! target folder the first time; the test skips with a NOTICE only when that fails (no
//! python3, no package registry). The farm then runs from the repository's sources.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

mod common;
use common::{render, stderr};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The venv's python with Ray importable, installing it on first use; `None` (after a
/// NOTICE) when it cannot be installed.
fn farm_python() -> Option<PathBuf> {
    // target/debug/render -> target/
    let target = Path::new(env!("CARGO_BIN_EXE_render")).parent()?.parent()?;
    let venv = target.join("farm-venv");
    let python = venv.join("bin/python");
    let has_ray = |p: &Path| {
        Command::new(p)
            .args(["-c", "import ray"])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if python.exists() && has_ray(&python) {
        return Some(python);
    }
    let made = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .status()
        .is_ok_and(|s| s.success());
    let installed = made
        && Command::new(&python)
            .args(["-m", "pip", "install", "-q"])
            .arg(repo().join("farm"))
            .status()
            .is_ok_and(|s| s.success());
    if installed && has_ray(&python) {
        return Some(python);
    }
    eprintln!(
        "NOTICE: skipping the Ray farm test: cannot install ray into {}",
        venv.display()
    );
    None
}

/// `ibl-farm` from the repository's sources, with the debug `render`.
fn farm(python: &Path, out: &Path, spp: u32) -> Command {
    let mut c = Command::new(python);
    c.args(["-m", "ibl_farm.cli"])
        .arg(repo().join("scenes/turntable.toml"))
        .args(["--frames", "0..4", "--shards", "3", "--workers", "2"])
        .args(["--spp", &spp.to_string(), "--width", "40", "--height", "25"])
        .arg("--render")
        .arg(env!("CARGO_BIN_EXE_render"))
        .arg("-o")
        .arg(out)
        .env("PYTHONPATH", repo().join("farm"))
        .env("RAY_USAGE_STATS_ENABLED", "0");
    c
}

fn bits(path: &Path) -> Vec<[u32; 4]> {
    let img = ibl_image::read(path)
        .unwrap_or_else(|e| panic!("{}: {e:#}", path.display()))
        .image;
    img.pixels
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect()
}

/// Frames 0..4 of `out` against single renders at `spp`.
fn assert_frames_equal_single_renders(out: &Path, refs: &Path, spp: u32) {
    let tt = repo().join("scenes/turntable.toml");
    for k in 0..4 {
        let r = refs.join(format!("ref{spp}_{k}.exr"));
        if !r.exists() {
            let o = render(
                &[
                    tt.to_str().unwrap(),
                    "--frame",
                    &k.to_string(),
                    "--spp",
                    &spp.to_string(),
                    "--width",
                    "40",
                    "--height",
                    "25",
                    "-o",
                    r.to_str().unwrap(),
                    "--quiet",
                ],
                refs,
            );
            assert!(o.status.success(), "{}", stderr(&o));
        }
        let f = out.join(format!("turntable_{k:04}.exr"));
        assert!(
            bits(&f) == bits(&r),
            "frame {k} differs from the single render"
        );
    }
}

#[test]
fn the_farm_renders_frames_bit_identical_to_single_renders_even_when_a_worker_dies() {
    let Some(python) = farm_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    let t = Instant::now();
    let out = d.join("plain");
    let o = farm(&python, &out, 6).output().unwrap();
    let log = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{log}\n{}", stderr(&o));
    assert_eq!(log.matches(" merged -> ").count(), 4, "{log}");
    assert_frames_equal_single_renders(&out, d, 6);
    eprintln!(
        "farm, 4 frames x 3 shards: {:.1} s",
        t.elapsed().as_secs_f64()
    );

    // Again, killing the worker of the first task as soon as it reports that it runs. Its
    // shards are long enough (32 spp of 40x25 in a debug build) to be still in flight.
    let t = Instant::now();
    let out = d.join("killed");
    let mut child = farm(&python, &out, 96)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut log = String::new();
    let mut killed = None;
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        let line = line.unwrap();
        if killed.is_none()
            && let Some(pid) = line
                .split("running in worker pid ")
                .nth(1)
                .and_then(|s| s.split_whitespace().next())
                .and_then(|s| s.parse::<i32>().ok())
        {
            // SAFETY: kill(2) on a pid the farm reported, a Ray worker of this test's own
            // local instance.
            assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
            killed = Some((pid, line.clone()));
        }
        log.push_str(&line);
        log.push('\n');
    }
    let status = child.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{log}\n{err}");
    let (pid, line) = killed.expect("a task was reported running");
    // The task in flight when the kill lands is retried. It is the one whose report was read,
    // or the next task the same worker took if that one ended first; when the kill lands before
    // a task's first report, our log shows its retry as a first attempt, and only Ray's own
    // message records it. Either record proves the retry; the frames below prove it was right.
    let ours = log.lines().any(|l| {
        l.split(": retry (attempt 2)")
            .next()
            .filter(|_| l.contains(": retry (attempt 2)"))
            .map(|t| t.trim_start_matches("ibl-farm: "))
            .is_some_and(|t| log.contains(&format!("{t}: running in worker pid {pid} ")))
    });
    let rays = log.contains("Task render_shard failed") && log.contains("will be retried");
    assert!(
        ours || rays,
        "no retry after worker {pid} was killed (after `{line}`) in the log:\n{log}"
    );
    assert_eq!(log.matches(" merged -> ").count(), 4, "{log}");
    assert_frames_equal_single_renders(&out, d, 96);
    eprintln!(
        "farm with a killed worker: {:.1} s",
        t.elapsed().as_secs_f64()
    );
}
