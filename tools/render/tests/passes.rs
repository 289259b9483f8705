//! A real `render` process stopped and continued: SIGINT (once: the pass in flight finishes and
//! the image of the passes done is written; twice: exit at once, nothing written),
//! `--time-limit`, `--resume` from the checkpoint, and the budgets refused before any work.
//! Every stopped render is compared bit for bit with a straight render of the spp it reached.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const SCENE: &str = "[camera]\nfrom = [0.0, 1.0, 3.0]\nto = [0.0, 0.3, 0.0]\nwidth = 24\nheight = 16\n\
                     [render]\nmode = \"ao\"\nspp = 4\n\
                     [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 10.0 }\n\
                     [[object]]\nsphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }\n";

/// Far more samples than any test waits for: these renders only end when stopped.
const ENDLESS: &str = "100000000";

mod common;
use common::{render, stderr};

fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    dir
}

type Stderr = BufReader<std::process::ChildStderr>;

/// Reads `err` up to a line containing `needle` (with a pass time of at least `min_seconds`
/// when given), appending everything read to `seen`.
fn read_until(err: &mut Stderr, seen: &mut String, needle: &str, min_seconds: f64) {
    loop {
        let mut line = String::new();
        let n = err.read_line(&mut line).unwrap();
        assert!(n > 0, "render ended before {needle:?}: {seen}");
        seen.push_str(&line);
        let seconds = line
            .rsplit_once('(')
            .and_then(|(_, t)| t.trim_end().strip_suffix(" s)"))
            .and_then(|t| t.parse::<f64>().ok())
            .unwrap_or(0.0);
        if line.contains(needle) && seconds >= min_seconds {
            return;
        }
    }
}

/// Starts a render and returns it once it has reported its first completed pass (stderr is a
/// pipe, so it prints one line per pass), with the rest of its stderr to be read later.
fn start_and_wait_for_a_pass(args: &[&str], dir: &Path) -> (Child, Stderr, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_render"))
        .args(args)
        .current_dir(dir)
        .stderr(Stdio::piped())
        .spawn()
        .expect("start render");
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    read_until(&mut err, &mut seen, "pass 1 done", 0.0);
    (child, err, seen)
}

fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: kill only sends a signal to the child we started (and have not yet reaped).
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
}

/// The spp in "interrupted after K spp" or in the summary's "K of N spp".
fn spp_reached(text: &str, marker: &str) -> u32 {
    let at = text
        .find(marker)
        .unwrap_or_else(|| panic!("no {marker:?} in {text}"))
        + marker.len();
    text[at..]
        .split_whitespace()
        .next()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no spp after {marker:?} in {text}"))
}

fn pixels_and_spp(path: &Path) -> (Vec<[u32; 4]>, Option<i32>) {
    let loaded = ibl_image::read(path).unwrap();
    let px = loaded
        .image
        .pixels
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect();
    (px, loaded.attributes.int("ibl:spp"))
}

/// Renders `spp` straight (no interruption) to `name` and returns its pixels.
fn straight(dir: &Path, spp: u32, name: &str, extra: &[&str]) -> Vec<[u32; 4]> {
    let spp = spp.to_string();
    let mut args = vec!["s.toml", "-o", name, "--spp", &spp, "--quiet"];
    args.extend(extra);
    let o = render(&args, dir);
    assert!(o.status.success(), "{}", stderr(&o));
    let (px, recorded) = pixels_and_spp(&dir.join(name));
    if name.ends_with(".exr") {
        assert_eq!(recorded, Some(spp.parse().unwrap()));
    }
    px
}

#[test]
fn sigint_stops_after_the_pass_in_flight_and_keeps_an_exact_image() {
    let dir = setup();
    let d = dir.path();
    let (mut child, mut err, mut text) = start_and_wait_for_a_pass(
        &[
            "s.toml",
            "-o",
            "int.exr",
            "--spp",
            ENDLESS,
            "--threads",
            "2",
        ],
        d,
    );
    signal(&child, libc::SIGINT);
    let status = child.wait().unwrap();
    err.read_to_string(&mut text).unwrap();
    assert_eq!(status.code(), Some(130), "{text}");
    let k = spp_reached(&text, "interrupted after ");
    assert!(k >= 1, "{text}");
    let (got, recorded) = pixels_and_spp(&d.join("int.exr"));
    assert_eq!(recorded, Some(k as i32), "ibl:spp");
    assert!(d.join("int.exr.ckpt").is_file(), "no checkpoint: {text}");
    // Bit for bit what a straight K-spp render gives, at another thread count.
    assert_eq!(
        got,
        straight(d, k, "straight.exr", &["--threads", "1"]),
        "{text}"
    );

    // Resume to K + 7 (not a whole number of passes or groups): a straight render of K + 7.
    let n = (k + 7).to_string();
    let o = render(
        &[
            "s.toml",
            "-o",
            "resumed.exr",
            "--resume",
            "int.exr.ckpt",
            "--spp",
            &n,
            "-q",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (resumed, recorded) = pixels_and_spp(&d.join("resumed.exr"));
    assert_eq!(recorded, Some(k as i32 + 7));
    assert_eq!(resumed, straight(d, k + 7, "straight7.exr", &[]));
    // Resuming to fewer spp than the checkpoint holds is an error, and writes nothing.
    let fewer = (k - 1).to_string();
    if k > 1 {
        let o = render(
            &[
                "s.toml",
                "-o",
                "no.exr",
                "--resume",
                "int.exr.ckpt",
                "--spp",
                &fewer,
            ],
            d,
        );
        assert_eq!(o.status.code(), Some(1));
        assert!(stderr(&o).contains("more than --spp"), "{}", stderr(&o));
        assert!(!d.join("no.exr").exists());
    }
}

#[test]
fn a_second_sigint_exits_at_once_without_writing() {
    let dir = setup();
    let d = dir.path();
    let (mut child, mut err, mut text) =
        start_and_wait_for_a_pass(&["s.toml", "-o", "twice.exr", "--spp", ENDLESS], d);
    // Once passes take a good part of a second, interrupt right after one ends, so that the
    // next pass has most of its second to go; then, once the first signal is acknowledged
    // (two signals sent back to back would merge into one), the second.
    read_until(&mut err, &mut text, "done", 0.3);
    signal(&child, libc::SIGINT);
    read_until(
        &mut err,
        &mut text,
        "stopping after the pass in flight",
        0.0,
    );
    signal(&child, libc::SIGINT);
    let status = child.wait().unwrap();
    err.read_to_string(&mut text).unwrap();
    assert_eq!(status.code(), Some(130), "{text}");
    assert!(!text.contains("interrupted after"), "{text}");
    assert!(!d.join("twice.exr").exists() && !d.join("twice.exr.ckpt").exists());
}

#[test]
fn a_time_limit_stops_cleanly_and_the_checkpoint_resumes_exactly() {
    let dir = setup();
    let d = dir.path();
    let t = Instant::now();
    let o = render(
        &[
            "s.toml",
            "-o",
            "t.pfm",
            "--spp",
            ENDLESS,
            "--time-limit",
            "0.5",
        ],
        d,
    );
    assert!(t.elapsed() < Duration::from_secs(60));
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(0), "{e}");
    let k = spp_reached(&e, "time limit: ");
    assert!(e.contains(&format!(" {k} spp")), "{e}");
    let got = pixels_and_spp(&d.join("t.pfm")).0;
    assert_eq!(got, straight(d, k, "k.pfm", &[]));

    // A checkpoint is refused by another seed, other options, another resolution, another
    // scene; a corrupt one is refused; none of these write an image.
    let n = (k + 3).to_string();
    let resume = |extra: &[&str], scene: &str| {
        let mut args = vec![scene, "-o", "r.pfm", "--resume", "t.pfm.ckpt", "--spp", &n];
        args.extend(extra);
        render(&args, d)
    };
    let refused: &[(&[&str], &str, &str)] = &[
        (&["--seed", "9"], "s.toml", "seed"),
        (&["--mode", "ro"], "s.toml", "other options"),
        (&["--width", "23"], "s.toml", "24x16"),
        (&[], "other.toml", "other scene files"),
    ];
    std::fs::write(
        d.join("other.toml"),
        SCENE.replace("radius = 0.5", "radius = 0.4"),
    )
    .unwrap();
    for (extra, scene, needle) in refused {
        let o = resume(extra, scene);
        assert_eq!(o.status.code(), Some(1), "{extra:?}");
        assert!(
            stderr(&o).contains(needle) && stderr(&o).contains("t.pfm.ckpt"),
            "{extra:?}: {}",
            stderr(&o)
        );
    }
    let good = std::fs::read(d.join("t.pfm.ckpt")).unwrap();
    let mut bad = good.clone();
    bad[100] ^= 1;
    std::fs::write(d.join("t.pfm.ckpt"), &bad).unwrap();
    assert!(stderr(&resume(&[], "s.toml")).contains("corrupt"));
    std::fs::write(d.join("t.pfm.ckpt"), &good[..good.len() / 2]).unwrap();
    assert!(stderr(&resume(&[], "s.toml")).contains("truncated"));
    assert!(!d.join("r.pfm").exists());
    // The intact checkpoint resumes to exactly a straight render.
    std::fs::write(d.join("t.pfm.ckpt"), &good).unwrap();
    let o = resume(&["-q"], "s.toml");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        pixels_and_spp(&d.join("r.pfm")).0,
        straight(d, k + 3, "k3.pfm", &[])
    );
}

#[test]
fn a_completed_render_removes_the_checkpoint_it_finished_and_keeps_any_other() {
    let dir = setup();
    let d = dir.path();
    let o = render(
        &[
            "s.toml",
            "-o",
            "c.exr",
            "--spp",
            ENDLESS,
            "--time-limit",
            "0.5",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let k = spp_reached(&stderr(&o), "time limit: ");
    assert!(d.join("c.exr.ckpt").is_file());
    // A render of something else to the same output keeps it (it holds work this image
    // does not), and says so.
    let o = render(&["s.toml", "-o", "c.exr", "--spp", "1", "--seed", "9"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("kept") && e.contains("c.exr.ckpt") && e.contains("seed"),
        "{e}"
    );
    assert!(d.join("c.exr.ckpt").is_file());
    // Resumed to the end into the same output, the image holds all of it: it goes.
    let n = (k + 2).to_string();
    let o = render(
        &[
            "s.toml",
            "-o",
            "c.exr",
            "--resume",
            "c.exr.ckpt",
            "--spp",
            &n,
            "-q",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!d.join("c.exr.ckpt").exists());
    assert_eq!(
        pixels_and_spp(&d.join("c.exr")).0,
        straight(d, k + 2, "s.exr", &[])
    );
}

#[test]
fn budgets_are_refused_before_any_work() {
    let dir = setup();
    let d = dir.path();
    std::fs::write(d.join("file"), "not a folder").unwrap();
    let cases: &[(&[&str], &str)] = &[
        // ~30 GiB of accumulators and film: more than this machine (or CI's) has.
        (
            &[
                "s.toml", "-o", "big.exr", "--width", "65536", "--height", "4096",
            ],
            "the render needs about",
        ),
        (
            &["s.toml", "-o", "m.exr", "--max-memory", "1M"],
            "--max-memory",
        ),
        (&["s.toml", "-o", "missing_dir/out.png"], "missing_dir"),
        (&["s.toml", "-o", "file/out.png"], "file"),
        (
            &["s.toml", "-o", "x.png", "--threads", "100000"],
            "--threads 100000",
        ),
        (
            &["s.toml", "-o", "x.png", "--time-limit", "0"],
            "--time-limit",
        ),
        (
            &["s.toml", "-o", "x.png", "--resume", "nothing.ckpt"],
            "nothing.ckpt",
        ),
        (
            &["s.toml", "-o", "x.png", "--resume", "s.toml"],
            "not an ibl checkpoint",
        ),
    ];
    for (args, needle) in cases {
        let t = Instant::now();
        let o = render(args, d);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.contains(needle) && !e.contains("panicked"),
            "{args:?}: {e}"
        );
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "{args:?} took {:?}",
            t.elapsed()
        );
    }
    // A size that is not one is clap's usage error (status 2).
    let o = render(&["s.toml", "-o", "m.exr", "--max-memory", "8Q"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-memory"), "{}", stderr(&o));
    let o = render(
        &[
            "s.toml", "-o", "big.exr", "--width", "65536", "--height", "4096",
        ],
        d,
    );
    assert!(
        stderr(&o).contains("accumulators") && stderr(&o).contains("GiB"),
        "{}",
        stderr(&o)
    );
    // An address-space limit counts too: under 1 GiB, a 4096x4096 render (~1.4 GiB) is refused.
    let o = Command::new("sh")
        .args([
            "-c",
            &format!(
                "ulimit -v 1048576 && exec {} s.toml -o as.exr --width 4096 --height 4096",
                env!("CARGO_BIN_EXE_render")
            ),
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("RLIMIT_AS"), "{}", stderr(&o));
    // A generous --max-memory lets a small render through.
    let o = render(&["s.toml", "-o", "ok.png", "--max-memory", "8G", "-q"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["file", "ok.png", "s.toml"]);
}
