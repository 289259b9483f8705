//! The Ray farm (`farm/`, `ibl-farm`) end to end on a local Ray instance (usage statistics
//! off; in a network namespace with only loopback where the machine allows one): a 4-frame turntable at 3 shards per frame, with the render binary and the scene
//! shipped through Ray's runtime environment, gives frames bit-identical to four single
//! renders; a rerun after a frame is lost skips the frames recorded as merged and merges the
//! lost one from the parts left (without starting Ray); then a run (from shared paths) while a
//! Ray worker process is killed in the middle of its task, with a foreign part left in the
//! way: every frame still arrives, bit-identical, and the log shows Ray's retry and the
//! foreign part rendered again; last, the driver killed after two frames: a rerun skips them
//! and finishes the others, bit-identical.
//!
//! Ray is installed (with the farm package, `pip install ./farm`) into a venv under the
//! target folder the first time; the test skips with a NOTICE only when that fails (no
//! python3, no package registry). The farm then runs from the repository's sources.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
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

/// `program` in a network namespace of its own with only loopback up (`unshare -rn`), where
/// this machine allows it: Ray's servers listen on every interface and cannot be told
/// otherwise, so this is what keeps the test's Ray off the network. Elsewhere plainly, after a
/// NOTICE.
fn loopback_only(program: &Path) -> Command {
    static CAN: OnceLock<bool> = OnceLock::new();
    let can = *CAN.get_or_init(|| {
        let ok = Command::new("unshare")
            .args(["-rn", "sh", "-c", "ip link set lo up"])
            .output()
            .is_ok_and(|o| o.status.success());
        if !ok {
            eprintln!(
                "NOTICE: no network namespace (unshare -rn): the farm's Ray listens on this machine's interfaces"
            );
        }
        ok
    });
    if !can {
        return Command::new(program);
    }
    let mut c = Command::new("unshare");
    c.args(["-rn", "sh", "-c", "ip link set lo up && exec \"$@\"", "sh"])
        .arg(program);
    c
}

/// `ibl-farm` from the repository's sources, with the debug `render`.
fn farm(python: &Path, out: &Path, spp: u32, extra: &[&str]) -> Command {
    let mut c = loopback_only(python);
    c.args(["-m", "ibl_farm.cli"])
        .args(extra)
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
fn the_farm_renders_frames_bit_identical_to_single_renders_even_when_a_worker_or_the_driver_dies() {
    let Some(python) = farm_python() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    let t = Instant::now();
    let out = d.join("plain");
    let o = farm(&python, &out, 6, &["--ship", "--keep-parts"])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{log}\n{}", stderr(&o));
    assert!(log.contains("(shipped: "), "{log}");
    assert_eq!(log.matches(" merged -> ").count(), 4, "{log}");
    assert_frames_equal_single_renders(&out, d, 6);
    eprintln!(
        "farm, 4 frames x 3 shards, shipped: {:.1} s",
        t.elapsed().as_secs_f64()
    );

    // As if the driver had died after merging three frames: the rerun skips them (their
    // files untouched), merges the fourth from the parts left, and needs no Ray at all.
    let stamp = |k: u32| {
        std::fs::metadata(out.join(format!("turntable_{k:04}.exr")))
            .and_then(|m| m.modified())
            .unwrap()
    };
    let before: Vec<_> = (0..3).map(stamp).collect();
    std::fs::remove_file(out.join("turntable_0003.exr")).unwrap();
    let o = farm(&python, &out, 6, &[]).output().unwrap();
    let log = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{log}\n{}", stderr(&o));
    assert_eq!(log.matches(": already merged -> ").count(), 3, "{log}");
    assert_eq!(log.matches("frame 3 shard ").count(), 3, "{log}");
    assert_eq!(log.matches(": reusing ").count(), 3, "{log}");
    assert!(log.contains("no tasks left to run"), "{log}");
    assert_eq!(log.matches("frame 3 merged -> ").count(), 1, "{log}");
    assert_eq!((0..3).map(stamp).collect::<Vec<_>>(), before);
    assert_frames_equal_single_renders(&out, d, 6);

    // Again, killing the worker of the first task as soon as it reports that it runs. Its
    // shards are long enough (32 spp of 40x25 in a debug build) to be still in flight.
    // A part of another render where one of this run's parts goes (another seed and sample
    // range): refused by its header, rendered again.
    let t = Instant::now();
    let out = d.join("killed");
    std::fs::create_dir_all(out.join("parts")).unwrap();
    let foreign = out.join("parts/frame0002_shard001_32-64.ckpt");
    let tt = repo().join("scenes/turntable.toml");
    let o = render(
        &[
            tt.to_str().unwrap(),
            "--frame",
            "2",
            "--samples",
            "32..33",
            "--seed",
            "9",
            "--width",
            "40",
            "--height",
            "25",
            "--quiet",
            "-o",
            foreign.to_str().unwrap(),
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let mut child = farm(&python, &out, 96, &[])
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
        l.split_once(": retry (attempt 2)")
            .is_some_and(|(task, _)| {
                let task = task.trim_start_matches("ibl-farm: ");
                log.contains(&format!("{task}: running in worker pid {pid} "))
            })
    });
    // Ray's own message may be on either stream of the driver.
    let rays = [&log, &err]
        .iter()
        .any(|t| t.contains("Task render_shard failed") && t.contains("will be retried"));
    assert!(
        ours || rays,
        "no retry after worker {pid} was killed (after `{line}`) in the log:\n{log}"
    );
    assert!(
        log.contains("frame 2 shard 1: ") && log.contains("is not a part of this render (seed 9"),
        "{log}"
    );
    assert_eq!(log.matches(" merged -> ").count(), 4, "{log}");
    assert_frames_equal_single_renders(&out, d, 96);
    eprintln!(
        "farm with a killed worker: {:.1} s",
        t.elapsed().as_secs_f64()
    );

    // The driver itself killed once two frames are merged: a rerun finishes the job, skipping
    // those two and reusing whatever parts had arrived.
    let t = Instant::now();
    let out = d.join("driver");
    let mut child = farm(&python, &out, 96, &[])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(d.join("driver.err")).unwrap())
        .spawn()
        .unwrap();
    let mut log = String::new();
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        let line = line.unwrap();
        log.push_str(&line);
        log.push('\n');
        if line.contains("frame 1 merged -> ") {
            child.kill().unwrap();
            break;
        }
    }
    child.wait().unwrap();
    assert!(log.contains("frame 1 merged -> "), "{log}");
    assert!(!out.join("turntable_0003.exr").exists(), "{log}");
    // As if it had died between receiving a part and checking it: the rerun removes the
    // unchecked file (and renders its task again).
    let stale = out.join("parts/.turntable_0003_s0.ckpt.incoming");
    std::fs::write(&stale, b"half a part").unwrap();
    // A part of frame 3 rendered as its task would render it (unless the dead driver had it
    // already), so that the rerun has at least one part to reuse.
    let planted = out.join("parts/frame0003_shard002_64-96.ckpt");
    if !planted.exists() {
        let o = Command::new(env!("CARGO_BIN_EXE_render"))
            .arg(repo().join("scenes/turntable.toml"))
            .args([
                "--frame",
                "3",
                "--samples",
                "64..96",
                "--width",
                "40",
                "--height",
                "25",
            ])
            .args(["--quiet", "-o"])
            .arg(&planted)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
    }
    // The parts the dead driver had checked and renamed, and the planted one, per frame: the
    // rerun must reuse every one of them in the frames it does not skip, and render only the
    // rest.
    let checked: Vec<String> = std::fs::read_dir(out.join("parts"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with('.') && n.ends_with(".ckpt"))
        .collect();
    let o = farm(&python, &out, 96, &[]).output().unwrap();
    let rerun = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{rerun}\n{}", stderr(&o));
    for k in [0, 1] {
        assert!(
            rerun.contains(&format!("frame {k}: already merged -> ")),
            "{rerun}"
        );
    }
    assert_eq!(rerun.matches(" merged -> ").count(), 4, "{rerun}");
    assert!(
        !stale.exists() && rerun.contains("never checked"),
        "{rerun}"
    );
    let to_reuse = (0..4)
        .filter(|k| !rerun.contains(&format!("frame {k}: already merged -> ")))
        .map(|k| {
            let prefix = format!("frame{k:04}_shard");
            checked.iter().filter(|n| n.starts_with(&prefix)).count()
        })
        .sum::<usize>();
    let reused = rerun.matches(": reusing ").count();
    assert!(reused >= 1 && reused == to_reuse, "{checked:?}\n{rerun}");
    assert_frames_equal_single_renders(&out, d, 96);
    eprintln!(
        "farm with its driver killed, then rerun ({reused} parts reused): {:.1} s",
        t.elapsed().as_secs_f64()
    );
}
