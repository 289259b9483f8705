//! Shards, crops, merges and frames through the `render` command, as a user (or the farm)
//! runs them: every merged image is bit-identical to the single render, whatever the split
//! and the order of the parts; bad sets of parts are clear errors; frame K of an animation is
//! the still scene with frame K's values.

use std::path::Path;

mod common;
use common::{fails, ok};

/// A small direct-lighting scene (sun + sky, a glossy sphere, a plane); 21×13 so that crops
/// and tiles do not line up.
const SCENE: &str = "[camera]\nfrom = [0.0, 1.0, 3.5]\nto = [0.0, 0.4, 0.0]\nwidth = 21\nheight = 13\n\
    [render]\nmode = \"direct\"\nspp = 12\n\
    [environment]\nconstant = [0.6, 0.7, 0.9]\n\
    [[light]]\ntype = \"sun\"\ndirection = [0.4, 1.0, 0.3]\nangular_radius = 4.0\nradiance = [900.0, 850.0, 800.0]\n\
    [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 10.0 }\n\
    [[object]]\nsphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }\n\
    material = { type = \"phong\", kd = [0.3, 0.2, 0.1], ks = [0.5, 0.5, 0.5], exponent = 30.0 }\n";

fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    dir
}

fn bits(path: &Path) -> (usize, usize, Vec<[u32; 4]>) {
    let img = ibl_image::read(path).unwrap().image;
    let px = img
        .pixels
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect();
    (img.width, img.height, px)
}

/// Shards as `(samples A..B, optional crop X0,Y0,X1,Y1)`.
type Shards<'a> = Vec<(&'a str, Option<&'a str>)>;

/// Renders the shards `(samples, crop)` of s.toml and merges them in the order given.
fn shards_merged(dir: &Path, name: &str, shards: &[(&str, Option<&str>)]) -> String {
    let mut parts = vec![];
    for (i, (samples, crop)) in shards.iter().enumerate() {
        let part = format!("{name}-{i}.ckpt");
        let mut args = vec!["s.toml", "--samples", samples, "-o", &part, "--quiet"];
        if let Some(c) = crop {
            args.extend(["--crop", c]);
        }
        ok(&args, dir);
        parts.push(part);
    }
    let out = format!("{name}.exr");
    let mut args = vec!["merge"];
    args.extend(parts.iter().map(String::as_str));
    args.extend(["-o", &out, "--quiet"]);
    ok(&args, dir);
    out
}

#[test]
fn merged_shards_equal_the_single_render_whatever_the_split_and_order() {
    let dir = setup();
    let d = dir.path();
    ok(&["s.toml", "--spp", "12", "-o", "full.exr", "--quiet"], d);
    let full = bits(&d.join("full.exr"));
    // Not a blank frame: the identities below would hold vacuously on one.
    assert!(full.2.iter().filter(|p| f32::from_bits(p[0]) > 0.1).count() > 200);
    let splits: [(&str, Shards); 5] = [
        ("one", vec![("0..12", None)]),
        ("two", vec![("5..12", None), ("0..5", None)]),
        (
            "three",
            vec![("8..12", None), ("0..1", None), ("1..8", None)],
        ),
        (
            "seven",
            ["11..12", "3..4", "0..2", "6..11", "2..3", "5..6", "4..5"]
                .map(|s| (s, None))
                .to_vec(),
        ),
        (
            // 2×2 crops × two sample ranges, shuffled.
            "crops",
            vec![
                ("7..12", Some("0,0,9,6")),
                ("0..7", Some("9,6,21,13")),
                ("0..7", Some("9,0,21,6")),
                ("7..12", Some("0,6,9,13")),
                ("0..7", Some("0,0,9,6")),
                ("7..12", Some("9,0,21,6")),
                ("0..7", Some("0,6,9,13")),
                ("7..12", Some("9,6,21,13")),
            ],
        ),
    ];
    for (name, shards) in &splits {
        let out = shards_merged(d, name, shards);
        assert!(
            bits(&d.join(&out)) == full,
            "{name}: merged image differs from the single render"
        );
    }
}

#[test]
fn a_crop_is_the_full_renders_window_and_outside_the_frame_is_an_error() {
    let dir = setup();
    let d = dir.path();
    ok(&["s.toml", "-o", "full.exr", "--quiet"], d);
    ok(
        &["s.toml", "--crop", "3,2,17,9", "-o", "crop.exr", "--quiet"],
        d,
    );
    let (fw, _, full) = bits(&d.join("full.exr"));
    let (w, h, crop) = bits(&d.join("crop.exr"));
    assert_eq!((w, h), (14, 7));
    for y in 0..h {
        for x in 0..w {
            assert_eq!(
                crop[y * w + x],
                full[(y + 2) * fw + x + 3],
                "pixel ({x}, {y})"
            );
        }
    }
    let e = fails(&["s.toml", "--crop", "3,2,22,9", "-o", "bad.exr"], d);
    assert!(
        e.contains("crop 3,2,22,9 lies outside the 21x13 frame"),
        "{e}"
    );
    assert!(!d.join("bad.exr").exists());
    let e = fails(&["s.toml", "--crop", "3,2,3,9", "-o", "bad.exr"], d);
    assert!(e.contains("no pixels"), "{e}");
}

#[test]
fn overlapping_missing_and_foreign_parts_are_clear_errors() {
    let dir = setup();
    let d = dir.path();
    let part = |samples: &str, out: &str, extra: &[&str]| {
        let mut args = vec!["s.toml", "--samples", samples, "-o", out, "--quiet"];
        args.extend(extra);
        ok(&args, d);
    };
    part("0..4", "a.ckpt", &[]);
    part("3..8", "b.ckpt", &[]);
    part("4..8", "c.ckpt", &[]);
    part("5..8", "d.ckpt", &[]);
    part("4..8", "seed.ckpt", &["--seed", "9"]);
    part("4..8", "res.ckpt", &["--width", "20"]);
    part("4..8", "mode.ckpt", &["--mode", "ao"]);
    let merge = |parts: &[&str]| {
        let mut args = vec!["merge"];
        args.extend(parts);
        args.extend(["-o", "m.exr"]);
        fails(&args, d)
    };
    let e = merge(&["a.ckpt", "b.ckpt"]);
    assert!(
        e.contains("samples 3..4 are in two parts: a.ckpt and b.ckpt"),
        "{e}"
    );
    let e = merge(&["d.ckpt", "a.ckpt"]);
    assert!(e.contains("samples 4..5 are in no part"), "{e}");
    let e = merge(&["a.ckpt", "seed.ckpt"]);
    assert!(
        e.contains("seed.ckpt: not a part of the same render as a.ckpt"),
        "{e}"
    );
    assert!(e.contains("seed 9"), "{e}");
    let e = merge(&["a.ckpt", "res.ckpt"]);
    assert!(e.contains("20x12") || e.contains("20x"), "{e}");
    let e = merge(&["a.ckpt", "mode.ckpt"]);
    assert!(e.contains("other scene files or with other options"), "{e}");
    // Another scene file (one byte different) is foreign too.
    std::fs::write(d.join("s2.toml"), SCENE.replace("spp = 12", "spp = 13")).unwrap();
    ok(
        &[
            "s2.toml",
            "--samples",
            "4..8",
            "-o",
            "other.ckpt",
            "--quiet",
        ],
        d,
    );
    let e = merge(&["a.ckpt", "other.ckpt"]);
    assert!(e.contains("other scene files"), "{e}");
    // A damaged part is named.
    let mut bytes = std::fs::read(d.join("c.ckpt")).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 1;
    std::fs::write(d.join("bad.ckpt"), bytes).unwrap();
    let e = merge(&["a.ckpt", "bad.ckpt"]);
    assert!(e.contains("bad.ckpt") && e.contains("corrupt"), "{e}");
    assert!(!d.join("m.exr").exists());
    // A shard must be written as a partial.
    let e = fails(&["s.toml", "--samples", "0..4", "-o", "x.exr"], d);
    assert!(e.contains(".ckpt"), "{e}");
    ok(&["merge", "a.ckpt", "c.ckpt", "-o", "m.exr", "--quiet"], d);
}

/// The shipped turntable, small: frame K against the still scene (the same file without
/// `[animation]`, `rotate_y` set to the keyed value 360·K/24 = 15·K, exact in f32).
#[test]
fn a_turntable_frame_is_the_still_scene_at_its_keyed_rotation() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let turntable = scenes.join("turntable.toml");
    let text = std::fs::read_to_string(&turntable).unwrap();
    let still_text = |rotate_y: f32| {
        let head = &text[..text.find("[animation]").expect("turntable has [animation]")];
        let sky = scenes.join("probes/sky.hdr");
        let knot = scenes.join("models/knot.glb");
        head.replace("rotate_y = 0.0", &format!("rotate_y = {rotate_y:?}"))
            .replace(
                "\"probes/sky.hdr\"",
                &format!("{:?}", sky.display().to_string()),
            )
            .replace(
                "\"models/knot.glb\"",
                &format!("{:?}", knot.display().to_string()),
            )
    };
    let small = ["--width", "40", "--height", "25", "--spp", "4", "--quiet"];
    let tt = turntable.to_str().unwrap();
    let mut args = vec![tt, "--frames", "5..7", "-o", "tt.exr"];
    args.extend(small);
    ok(&args, d);
    for k in [5u32, 6] {
        let still = format!("still{k}.toml");
        std::fs::write(d.join(&still), still_text(15.0 * k as f32)).unwrap();
        let out = format!("still{k}.exr");
        let mut args = vec![still.as_str(), "-o", &out];
        args.extend(small);
        ok(&args, d);
        let frame = bits(&d.join(format!("tt_{k:04}.exr")));
        assert!(
            frame == bits(&d.join(&out)),
            "frame {k} differs from the still scene"
        );
    }
    // The frames differ from each other (the sky turned), so the test can fail.
    assert!(bits(&d.join("tt_0005.exr")) != bits(&d.join("tt_0006.exr")));
    // Frames of a partial are recorded, and merge refuses mixing frames.
    let mut a = vec![tt, "--frame", "3", "--samples", "0..2", "-o", "f3.ckpt"];
    a.extend(&small[..4]);
    ok(&a, d);
    let mut b = vec![tt, "--frame", "4", "--samples", "2..4", "-o", "f4.ckpt"];
    b.extend(&small[..4]);
    ok(&b, d);
    let e = fails(&["merge", "f3.ckpt", "f4.ckpt", "-o", "m.exr"], d);
    assert!(e.contains("frame 4") && e.contains("frame 3"), "{e}");
    let e = fails(&[tt, "--frame", "24", "-o", "x.exr"], d);
    assert!(
        e.contains("frame 24 is outside the animation's frames 0..24"),
        "{e}"
    );
    let e = fails(&[tt, "--frames", "20..30", "-o", "x.exr"], d);
    assert!(e.contains("has frames 0..24"), "{e}");
}

/// `render info` reads a part's header as `render merge` does and says what it holds: the
/// text line and the JSON object (what the farm reads) carry the resolution, seed, samples,
/// crop, passes and the digest the merge compares; two parts of one render have the same
/// digest, a part of another seed or scene does not; a damaged part is an error naming it,
/// and the files before it are still printed.
#[test]
fn render_info_says_what_a_part_holds() {
    let dir = setup();
    let d = dir.path();
    ok(
        &[
            "s.toml",
            "--samples",
            "4..10",
            "--crop",
            "3,2,17,11",
            "--aov",
            "albedo,depth",
            "-o",
            "a.ckpt",
            "--quiet",
        ],
        d,
    );
    ok(
        &[
            "s.toml",
            "--samples",
            "0..4",
            "--aov",
            "albedo,depth",
            "-o",
            "b.ckpt",
            "--quiet",
        ],
        d,
    );
    ok(
        &[
            "s.toml",
            "--samples",
            "0..4",
            "--seed",
            "7",
            "-o",
            "c.ckpt",
            "--quiet",
        ],
        d,
    );
    let o = common::render(&["info", "--json", "a.ckpt", "b.ckpt", "c.ckpt"], d);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let lines: Vec<serde_json::Value> = String::from_utf8(o.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    let a = &lines[0];
    assert_eq!(a["path"], "a.ckpt");
    assert_eq!(a["format"], 4);
    assert_eq!(
        (a["width"].as_u64(), a["height"].as_u64()),
        (Some(21), Some(13))
    );
    assert_eq!(a["seed"], 0);
    assert_eq!(a["frame"], serde_json::Value::Null);
    assert_eq!(a["samples"], serde_json::json!([4, 10]));
    assert_eq!(a["crop"], serde_json::json!([3, 2, 17, 11]));
    assert_eq!(a["pass_names"], serde_json::json!(["albedo", "depth"]));
    assert_eq!(a["passes"], 0b101);
    assert_eq!(a["digest"].as_str().map(str::len), Some(64));
    assert_eq!(lines[1]["crop"], serde_json::json!([0, 0, 21, 13]));
    assert_eq!(lines[1]["digest"], a["digest"], "two parts of one render");
    assert_eq!(lines[2]["seed"], 7);
    assert_eq!(lines[2]["passes"], 0);
    let text = common::render(&["info", "a.ckpt"], d);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("21x13 (a still scene), seed 0, samples 4..10, columns 3..17, rows 2..11, passes albedo,depth"),
        "{text}"
    );
    // A truncated part: an error naming it, after the good file's line.
    let bytes = std::fs::read(d.join("b.ckpt")).unwrap();
    std::fs::write(d.join("short.ckpt"), &bytes[..bytes.len() - 1]).unwrap();
    let o = common::render(&["info", "a.ckpt", "short.ckpt"], d);
    assert!(!o.status.success());
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 1);
    let e = common::stderr(&o);
    assert!(
        e.contains("render info: error: checkpoint short.ckpt"),
        "{e}"
    );
    assert!(fails(&["info", "missing.ckpt"], d).contains("missing.ckpt"));
}
