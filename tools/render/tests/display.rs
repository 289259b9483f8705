//! Display outputs and pass flags as a user meets them: `--tonemap`, `--alpha` (RGBA PNG with
//! straight alpha), `--aov` errors, the camera in the summary line.

mod common;
use common::{render, stderr};

/// A sphere on nothing, the environment hidden: RGB is premultiplied by coverage.
const HIDDEN: &str = "[camera]\nfrom = [0, 0, 3]\nto = [0, 0, 0]\nfocal_length = 50\nsensor_width = 36\nwidth = 24\nheight = 16\n\
                      [render]\nmode = \"direct\"\nspp = 8\n[environment]\nconstant = [2, 2, 2]\nhide = true\n\
                      [[object]]\nsphere = { center = [0, 0, 0], radius = 0.5 }\n";

#[test]
fn alpha_png_is_straight_and_the_summary_names_the_lens() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), HIDDEN).unwrap();
    let o = render(&["s.toml", "-o", "f.exr"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("[camera] focal_length 50 mm, sensor_width 36 mm"),
        "{e}"
    );
    let o = render(&["s.toml", "-o", "a.png", "--alpha", "--quiet"], dir.path());
    assert!(o.status.success(), "{}", stderr(&o));
    let film = ibl_image::read(&dir.path().join("f.exr")).unwrap().image;
    let png = image::open(dir.path().join("a.png")).unwrap().into_rgba8();
    let (mut edges, mut empty) = (0, 0);
    for (x, y, p) in png.enumerate_pixels() {
        let f = film.get(x as usize, y as usize);
        assert_eq!(p.0[3], (f.w * 255.0).round() as u8, "alpha at {x},{y}");
        for c in 0..3 {
            // Straight colour: the premultiplied film colour over its coverage.
            let want = if f.w > 0.0 {
                ibl_core::color::linear_to_srgb8(f[c] / f.w)
            } else {
                0
            };
            assert_eq!(p.0[c], want, "{x},{y} channel {c}");
        }
        edges += usize::from(f.w > 0.0 && f.w < 1.0);
        empty += usize::from(f.w == 0.0);
    }
    assert!(
        edges > 0 && empty > 0,
        "the test must see edge and empty pixels"
    );
    // A tone curve changes the bytes (the lit sphere goes above 1 under a sky of 2).
    let o = render(
        &["s.toml", "-o", "t.png", "--tonemap", "aces", "--quiet"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let clamp = render(&["s.toml", "-o", "c.png", "--quiet"], dir.path());
    assert!(clamp.status.success());
    let t = std::fs::read(dir.path().join("t.png")).unwrap();
    assert_ne!(t, std::fs::read(dir.path().join("c.png")).unwrap());
}

#[test]
fn display_and_pass_flags_refuse_what_they_cannot_do() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), HIDDEN).unwrap();
    let visible = HIDDEN.replace("hide = true\n", "");
    std::fs::write(dir.path().join("v.toml"), visible).unwrap();
    for (args, needle) in [
        (
            &["s.toml", "-o", "x.exr", "--tonemap", "agx"][..],
            "--tonemap agx",
        ),
        (&["s.toml", "-o", "x.hdr", "--alpha"][..], "--alpha"),
        (&["v.toml", "-o", "x.png", "--alpha"][..], "hide = true"),
        (
            &["s.toml", "-o", "x.exr", "--aov", "albedo,fur"][..],
            "unknown pass `fur`",
        ),
        (
            &["s.toml", "-o", "x.png", "--aov", "depth"][..],
            "x.png is not .exr",
        ),
        (
            &["s.toml", "-o", "x.exr", "--mode", "ao", "--aov", "shadow"][..],
            "direct mode only",
        ),
        (
            &["s.toml", "-o", "x.png", "--tonemap", "filmic"][..],
            "filmic",
        ),
    ] {
        let o = render(args, dir.path());
        let e = stderr(&o);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(e.contains(needle), "{args:?}: {e}");
        assert!(
            !dir.path().join(args[2]).exists(),
            "{args:?} wrote an output"
        );
    }
}
