//! Passes through the `render` command: `--aov` and `[render] aov` write the layers of one
//! EXR, the beauty unchanged; shards and crops merge into the same layers bit for bit;
//! mismatched parts and outputs that cannot hold passes are clear errors; `render merge`
//! takes `--tonemap` and `--alpha` as `render` does.

use ibl_image::{Channels, read_channels};
use std::path::Path;

mod common;
use common::{fails, ok};

/// Direct light on a glossy sphere over a diffuse floor, the environment hidden (every
/// pixel's colour is the objects'); 24×16 so that crops cut the 16-pixel tiles.
const SCENE: &str = "[camera]\nfrom = [0.0, 1.0, 3.5]\nto = [0.0, 0.4, 0.0]\nwidth = 24\nheight = 16\n\
    [render]\nmode = \"direct\"\nspp = 6\n\
    [environment]\nconstant = [0.6, 0.7, 0.9]\nhide = true\n\
    [[light]]\ntype = \"sun\"\ndirection = [0.4, 1.0, 0.3]\nangular_radius = 4.0\nradiance = [900.0, 850.0, 800.0]\n\
    [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 10.0 }\n\
    [[object]]\nsphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }\n\
    material = { type = \"phong\", kd = [0.3, 0.2, 0.1], ks = [0.5, 0.5, 0.5], exponent = 30.0 }\n";

const EVERY: &str = "albedo,normal,depth,position,diffuse,specular";

fn setup() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    std::fs::write(
        dir.path().join("visible.toml"),
        SCENE.replace("hide = true", "hide = false"),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("listed.toml"),
        SCENE.replace("spp = 6\n", "spp = 6\naov = [\"depth\", \"normal\"]\n"),
    )
    .unwrap();
    dir
}

fn channels(path: &Path) -> Channels {
    read_channels(path).unwrap()
}

fn bits(c: &Channels) -> Vec<(String, Vec<u32>)> {
    c.list
        .iter()
        .map(|(n, v)| (n.clone(), v.iter().map(|x| x.to_bits()).collect()))
        .collect()
}

#[test]
fn passes_are_layers_of_one_exr_and_the_beauty_is_unchanged() {
    let dir = setup();
    let d = dir.path();
    ok(&["s.toml", "-o", "a.exr", "--aov", EVERY, "-q"], d);
    ok(&["s.toml", "-o", "plain.exr", "-q"], d);
    let a = channels(&d.join("a.exr"));
    let names: Vec<&str> = a.list.iter().map(|(n, _)| n.as_str()).collect();
    for want in [
        "R",
        "G",
        "B",
        "A",
        "albedo.R",
        "albedo.G",
        "albedo.B",
        "normal.X",
        "normal.Y",
        "normal.Z",
        "Z",
        "position.X",
        "position.Y",
        "position.Z",
        "diffuse.R",
        "diffuse.G",
        "diffuse.B",
        "specular.R",
        "specular.G",
        "specular.B",
    ] {
        assert!(names.contains(&want), "no {want} in {names:?}");
    }
    assert_eq!(names.len(), 20, "{names:?}");
    let plain = channels(&d.join("plain.exr"));
    assert_eq!(plain.list.len(), 4);
    for c in ["R", "G", "B", "A"] {
        assert_eq!(
            a.get(c)
                .unwrap()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>(),
            plain
                .get(c)
                .unwrap()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>(),
            "{c}"
        );
    }
    // diffuse + specular = the beauty (every colour is the objects'), and the normals are
    // unit where a pixel is wholly covered.
    let (r, dr, sr) = (
        a.get("R").unwrap(),
        a.get("diffuse.R").unwrap(),
        a.get("specular.R").unwrap(),
    );
    for i in 0..r.len() {
        assert!(
            (dr[i] + sr[i] - r[i]).abs() <= 1e-5 * r[i] + 1e-7,
            "pixel {i}"
        );
    }
    let alpha = a.get("A").unwrap();
    let n = |c: &str| a.get(c).unwrap();
    let covered = (0..alpha.len()).filter(|&i| alpha[i] == 1.0);
    for i in covered {
        let len =
            (n("normal.X")[i].powi(2) + n("normal.Y")[i].powi(2) + n("normal.Z")[i].powi(2)).sqrt();
        // A wholly covered pixel may straddle the sphere's edge and the floor: averaged unit
        // normals are at most unit.
        assert!(len <= 1.0 + 1e-5, "pixel {i}: |n| = {len}");
    }
    // The scene file's own list, written the same way.
    ok(&["listed.toml", "-o", "l.exr", "-q"], d);
    let l = channels(&d.join("l.exr"));
    assert!(l.get("Z").is_some() && l.get("normal.Y").is_some() && l.get("albedo.R").is_none());
    assert_eq!(
        bits(&l).into_iter().find(|(n, _)| n == "Z"),
        bits(&a).into_iter().find(|(n, _)| n == "Z")
    );
}

#[test]
fn shards_and_crops_merge_into_the_same_layers() {
    let dir = setup();
    let d = dir.path();
    ok(&["s.toml", "-o", "full.exr", "--aov", EVERY, "-q"], d);
    let full = bits(&channels(&d.join("full.exr")));
    let parts = [
        ("0..6", "0,0,10,16"),
        ("0..2", "10,0,24,16"),
        ("2..6", "10,0,24,16"),
    ];
    for (i, (samples, crop)) in parts.iter().enumerate() {
        let name = format!("p{i}.ckpt");
        let args = [
            "s.toml",
            "--samples",
            samples,
            "--crop",
            crop,
            "--aov",
            EVERY,
        ];
        let mut args = args.to_vec();
        args.extend(["-o", &name, "-q"]);
        ok(&args, d);
    }
    ok(
        &[
            "merge", "p2.ckpt", "p0.ckpt", "p1.ckpt", "-o", "m.exr", "-q",
        ],
        d,
    );
    assert_eq!(bits(&channels(&d.join("m.exr"))), full);
    // A partial with passes resumes (to more samples) with the same passes only.
    ok(
        &[
            "s.toml",
            "--samples",
            "0..3",
            "--aov",
            EVERY,
            "-o",
            "r3.ckpt",
            "-q",
        ],
        d,
    );
    let resume = [
        "s.toml",
        "--samples",
        "0..6",
        "--resume",
        "r3.ckpt",
        "-o",
        "r6.ckpt",
    ];
    let e = fails(&[&resume[..], &["--aov", "depth"]].concat(), d);
    assert!(
        e.contains("r3.ckpt") && e.contains("holds passes albedo"),
        "{e}"
    );
    ok(&[&resume[..], &["--aov", EVERY, "-q"]].concat(), d);
    ok(&["merge", "r6.ckpt", "-o", "r.exr", "-q"], d);
    assert_eq!(bits(&channels(&d.join("r.exr"))), full);
    // Parts with other passes are not parts of the same render.
    ok(
        &[
            "s.toml",
            "--samples",
            "2..6",
            "--crop",
            "10,0,24,16",
            "--aov",
            "albedo",
            "-o",
            "q.ckpt",
            "-q",
        ],
        d,
    );
    let e = fails(&["merge", "p0.ckpt", "p1.ckpt", "q.ckpt", "-o", "x.exr"], d);
    assert!(
        e.contains("q.ckpt: not a part of the same render as p0.ckpt")
            && e.contains("holds passes albedo, not passes")
            && e.contains("specular"),
        "{e}"
    );
    // Passes cannot go to a PNG.
    let e = fails(
        &["merge", "p0.ckpt", "p1.ckpt", "p2.ckpt", "-o", "x.png"],
        d,
    );
    assert!(e.contains("x.png is not .exr"), "{e}");
    assert!(!d.join("x.exr").exists() && !d.join("x.png").exists());
}

#[test]
fn merge_takes_the_display_flags_of_render() {
    let dir = setup();
    let d = dir.path();
    for (scene, part) in [("s.toml", "h.ckpt"), ("visible.toml", "v.ckpt")] {
        ok(&[scene, "--samples", "0..6", "-o", part, "-q"], d);
    }
    // The same PNG as render writes with the same flags.
    for flags in [
        &["--tonemap", "aces"][..],
        &["--alpha", "--tonemap", "agx"][..],
    ] {
        let mut r = vec!["s.toml", "-o", "r.png", "-q"];
        r.extend(flags);
        ok(&r, d);
        let mut m = vec!["merge", "h.ckpt", "-o", "m.png", "-q"];
        m.extend(flags);
        ok(&m, d);
        assert_eq!(
            std::fs::read(d.join("r.png")).unwrap(),
            std::fs::read(d.join("m.png")).unwrap(),
            "{flags:?}"
        );
    }
    let rgba = image::open(d.join("m.png")).unwrap();
    assert!(rgba.color().has_alpha());
    let e = fails(&["merge", "v.ckpt", "-o", "x.png", "--alpha"], d);
    assert!(e.contains("--alpha") && e.contains("v.ckpt"), "{e}");
    let e = fails(&["merge", "h.ckpt", "-o", "x.exr", "--tonemap", "aces"], d);
    assert!(e.contains("PNG output only"), "{e}");
}

#[test]
fn passes_that_cannot_be_rendered_or_written_are_refused() {
    let dir = setup();
    let d = dir.path();
    for (args, says) in [
        (
            &["s.toml", "-o", "x.exr", "--aov", "albedo,fur"][..],
            "unknown pass `fur`",
        ),
        (
            &["s.toml", "-o", "x.png", "--aov", "depth"][..],
            "x.png is not .exr",
        ),
        (&["listed.toml", "-o", "x.png"][..], "render.aov"),
        (
            &["s.toml", "-o", "x.exr", "--mode", "ro", "--aov", "shadow"][..],
            "ratio of a catcher's direct light",
        ),
        (
            &["s.toml", "-o", "x.exr", "--mode", "ao", "--aov", "diffuse"][..],
            "direct mode only",
        ),
        (
            &["s.toml", "-o", "x.exr", "--aov", "depth,depth"][..],
            "twice",
        ),
    ] {
        let e = fails(args, d);
        assert!(e.contains(says) && !e.contains("panicked"), "{args:?}: {e}");
        assert!(!d.join(args[2]).exists());
    }
    // A scene file naming an unknown pass is refused with its line.
    std::fs::write(
        d.join("bad.toml"),
        SCENE.replace("spp = 6\n", "spp = 6\naov = [\"fur\"]\n"),
    )
    .unwrap();
    let e = fails(&["bad.toml", "-o", "x.exr"], d);
    assert!(e.contains("bad.toml") && e.contains("fur"), "{e}");
    // AO keeps the first-hit passes.
    ok(
        &[
            "s.toml",
            "-o",
            "ao.exr",
            "--mode",
            "ao",
            "--aov",
            "albedo,depth",
            "-q",
        ],
        d,
    );
}
