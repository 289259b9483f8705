//! Shadow catchers as a user meets them: the composite over the plate, the cut-out with
//! automatic alpha, the `shadow.Y` layer, shards merged over the plate, AO refused.

mod common;
use common::{render, stderr};

/// A sphere over a catcher floor under a uniform sky, 32×24, with or without a plate.
fn scene(plate: bool) -> String {
    let background = if plate {
        "background = \"plate.png\"\n"
    } else {
        ""
    };
    format!(
        "[camera]\nfrom = [0, 2, 4]\nto = [0, 0.4, 0]\nfov_y = 40\nwidth = 32\nheight = 24\n{background}\
         [render]\nmode = \"direct\"\nspp = 8\n[environment]\nconstant = [1, 1, 1]\n\
         [[object]]\nplane = {{ point = [0, 0, 0], normal = [0, 1, 0], size = 50 }}\nrole = \"catcher\"\n\
         [[object]]\nsphere = {{ center = [0, 0.6, 0], radius = 0.5 }}\n"
    )
}

#[test]
fn catchers_composite_over_the_plate_and_write_their_shadow() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let plate =
        image::RgbImage::from_fn(32, 24, |x, y| image::Rgb([100 + x as u8, 80 + y as u8, 90]));
    plate.save(d.join("plate.png")).unwrap();
    std::fs::write(d.join("p.toml"), scene(true)).unwrap();
    std::fs::write(d.join("c.toml"), scene(false)).unwrap();
    for args in [
        &["c.toml", "-o", "cut.exr", "--aov", "shadow"][..],
        &[
            "c.toml",
            "-o",
            "mixed.exr",
            "--aov",
            "normal,shadow,diffuse",
        ][..],
        &["c.toml", "-o", "cut.png"][..],
        &["p.toml", "-o", "beauty.exr"][..],
    ] {
        let o = render(args, d);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    let cut = ibl_image::read_channels(&d.join("cut.exr")).unwrap();
    let (a, shadow) = (cut.get("A").unwrap(), cut.get("shadow.Y").unwrap());
    // With summed passes beside it, `shadow` (derived from the catcher sums) and the
    // beauty are the same bits.
    let mixed = ibl_image::read_channels(&d.join("mixed.exr")).unwrap();
    for c in ["R", "G", "B", "A", "shadow.Y"] {
        assert_eq!(mixed.get(c), cut.get(c), "{c}");
    }
    assert!(mixed.get("normal.Y").is_some() && mixed.get("diffuse.R").is_some());
    let beauty = ibl_image::read(&d.join("beauty.exr")).unwrap().image;
    let linear = ibl_scene::plate::load_plate(&d.join("plate.png"), 32, 24)
        .unwrap()
        .image;
    let (mut shadowed, mut clear) = (0, 0);
    for i in 0..32 * 24 {
        let r = cut.get("R").unwrap()[i];
        if a[i] == 0.0 {
            // Floor nothing shadows and sky: the plate, exactly.
            assert_eq!(beauty.pixels[i], linear.pixels[i], "pixel {i}");
            clear += 1;
        }
        if r == 0.0 && a[i] > 0.0 {
            // Shadowed floor (and sky): the plate shows through 1 − A of it.
            assert!(shadow[i] < 1.0, "pixel {i}");
            let want = linear.pixels[i].x * (1.0 - a[i]);
            assert!((beauty.pixels[i].x - want).abs() < 1e-6, "pixel {i}");
            shadowed += 1;
        }
    }
    assert!(
        clear > 0 && shadowed > 0,
        "{clear} clear, {shadowed} shadowed"
    );
    // The PNG of a scene with a catcher is RGBA without --alpha.
    let png = image::open(d.join("cut.png")).unwrap();
    assert!(png.color().has_alpha());
    // Shards merged over the plate are the render, bit for bit.
    for (range, part) in [("0..3", "a.ckpt"), ("3..8", "b.ckpt")] {
        let o = render(&["p.toml", "--samples", range, "-o", part, "--quiet"], d);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let o = render(
        &[
            "merge",
            "a.ckpt",
            "b.ckpt",
            "-o",
            "m.exr",
            "--background",
            "plate.png",
            "--quiet",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let merged = ibl_image::read(&d.join("m.exr")).unwrap().image;
    assert_eq!(merged.pixels, beauty.pixels);
    // AO of a scene with catchers is refused, naming the mode.
    let o = render(&["c.toml", "--mode", "ao", "-o", "ao.exr"], d);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--mode") && stderr(&o).contains("catcher"),
        "{}",
        stderr(&o)
    );
}
