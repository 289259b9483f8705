//! The `render` command as a user runs it: the default scene, flags overriding the file,
//! outputs, and clear failures (exit code ≠ 0, one message, no partial output).

use std::path::Path;

mod common;
use common::{render, stderr};

const SCENE: &str = "[camera]\nfrom = [0.0, 1.0, 3.0]\nto = [0.0, 0.3, 0.0]\nwidth = 16\nheight = 12\n[render]\nspp = 2\n\
                     [[object]]\nplane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 10.0 }\n\
                     [[object]]\nsphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }\n";

#[test]
fn renders_the_default_scene_with_no_scene_argument() {
    let dir = tempfile::tempdir().unwrap();
    // Run from the repository root, as the README does.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = dir.path().join("default.exr");
    let o = render(
        &[
            "-o",
            out.to_str().unwrap(),
            "--spp",
            "1",
            "--width",
            "48",
            "--height",
            "20",
            "--quiet",
        ],
        &root,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let img = ibl_image::read(&out).unwrap().image;
    assert_eq!((img.width, img.height), (48, 20));
    // The sky is visible above the horizon and the ground below it is lit.
    assert!(img.get(24, 0).truncate().min_element() > 0.0);
    assert!(img.get(24, 19).w == 1.0 && img.get(24, 19).x > 0.0);
}

#[test]
fn flags_override_the_scene_and_the_summary_is_printed() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), SCENE).unwrap();
    let o = render(
        &[
            "s.toml",
            "-o",
            "ao.exr",
            "--width",
            "20",
            "--height",
            "10",
            "--spp",
            "3",
            "--threads",
            "1",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("20x10") && e.contains("3 spp") && e.contains("Mrays/s"),
        "{e}"
    );
    let img = ibl_image::read(&dir.path().join("ao.exr")).unwrap().image;
    assert_eq!((img.width, img.height), (20, 10));
    // Alpha is coverage: the sky rows miss, the ground rows hit.
    assert_eq!(img.get(10, 9).w, 1.0);
    assert!(img.pixels.iter().any(|p| p.w == 0.0));
    // Reflection occlusion through --mode, and PNG output.
    let o = render(
        &["s.toml", "-o", "ro.png", "--mode", "ro", "--quiet"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("ro.png").is_file());
    // --compensated alone is a switch (the scene path after it is not its value) and overrides
    // the scene file's `compensated = false`, as `=true` does; `=false` keeps the file's choice.
    let sky = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/probes/sky.hdr");
    std::fs::write(
        dir.path().join("sky.toml"),
        format!(
            "{SCENE}[environment]\nfile = {:?}\n[render]\nmode = \"direct\"\nstrategy = \"mis\"\ncompensated = false\n",
            sky.to_str().unwrap()
        )
        .replace("[render]\nspp = 2\n", ""),
    )
    .unwrap();
    let image_with = |flag: Option<&str>| {
        // The flag goes first, right before the scene path.
        let mut args: Vec<&str> = flag.into_iter().collect();
        args.extend(["sky.toml", "-o", "d.exr", "--spp", "4", "-q"]);
        let o = render(&args, dir.path());
        assert!(o.status.success(), "{flag:?}: {}", stderr(&o));
        ibl_image::read(&dir.path().join("d.exr"))
            .unwrap()
            .image
            .pixels
    };
    let (file, on, on_eq, off) = (
        image_with(None),
        image_with(Some("--compensated")),
        image_with(Some("--compensated=true")),
        image_with(Some("--compensated=false")),
    );
    assert_eq!(on, on_eq);
    assert_eq!(off, file);
    assert_ne!(on, off, "compensation changed nothing");
}

#[test]
fn bad_input_fails_cleanly_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("s.toml"), SCENE).unwrap();
    std::fs::write(d.join("typo.toml"), "[render]\nsamples = 4\n").unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["missing.toml", "-o", "a.png"], "missing.toml"),
        (&["typo.toml", "-o", "b.png"], "samples"),
        (&["s.toml", "-o", "c.tiff"], "unknown output format"),
        (&["s.toml", "-o", "d.png", "--spp", "0"], "--spp"),
        (&["s.toml", "-o", "e.png", "--width", "0"], "image size"),
        (&["s.toml", "-o", "f.png", "--threads", "0"], "--threads"),
        (&["s.toml", "-o", "g.png", "--ris", "4,0"], "--ris"),
        (&["s.toml", "-o", "s.toml"], "unknown output format"),
        (
            &[
                "s.toml",
                "-o",
                "h.png",
                "--mode",
                "direct",
                "--strategy",
                "env",
                "--compensated",
            ],
            "--compensated",
        ),
        (
            &["s.toml", "-o", "i.png", "--compensated=maybe"],
            "--compensated",
        ),
    ];
    for (args, needle) in cases {
        let o = render(args, d);
        assert!(!o.status.success(), "{args:?} must fail");
        let e = stderr(&o);
        assert!(e.contains(needle), "{args:?}: {e}");
        assert!(!e.contains("panicked"), "{args:?}: {e}");
    }
    // An unknown flag is clap's error, also non-zero.
    let o = render(&["s.toml", "--sppp", "3"], d);
    assert!(!o.status.success() && stderr(&o).contains("--sppp"));
    // No partial outputs were left behind, and the inputs are intact.
    let mut names: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["s.toml", "typo.toml"]);
    assert_eq!(std::fs::read_to_string(d.join("s.toml")).unwrap(), SCENE);
}

#[test]
fn refuses_to_overwrite_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut tex = ibl_image::Image::new(2, 2).unwrap();
    tex.pixels.fill(glam::Vec4::ONE);
    ibl_image::write(&d.join("tex.png"), &tex, &Default::default()).unwrap();
    let before = std::fs::read(d.join("tex.png")).unwrap();
    let scene = SCENE.replace(
        "radius = 0.5 }\n",
        "radius = 0.5 }\nmaterial = { type = \"diffuse\", albedo = [1.0, 1.0, 1.0], texture = \"tex.png\" }\n",
    );
    std::fs::write(d.join("s.toml"), scene).unwrap();
    let o = render(&["s.toml", "-o", "tex.png"], d);
    assert!(
        !o.status.success() && stderr(&o).contains("refusing to overwrite"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(d.join("tex.png")).unwrap(), before);
}
