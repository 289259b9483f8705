//! Round trips through every format, the shared OpenEXR samples, and malformed inputs.

use glam::Vec4;
use ibl_core::color::{srgb_to_linear, srgb8_to_linear_table};
use ibl_image::{AttrValue, EnvmapAttr, Image, WriteOptions, read, write};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

fn shared_assets() -> Option<PathBuf> {
    let p = std::env::var_os("IBL_SHARED_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets"));
    if p.is_dir() {
        Some(p)
    } else {
        notice(format_args!(
            "NOTICE: shared assets not found at {} (set IBL_SHARED_ASSETS); skipping that part",
            p.display()
        ));
        None
    }
}

fn random_image(w: usize, h: usize, seed: u64, lo: f32, hi: f32) -> Image {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut img = Image::new(w, h).unwrap();
    for p in &mut img.pixels {
        *p = Vec4::new(
            rng.random_range(lo..hi),
            rng.random_range(lo..hi),
            rng.random_range(lo..hi),
            rng.random_range(0.0..1.0),
        );
    }
    img
}

/// A picture whose rows differ, so a flipped or transposed read cannot pass.
fn asymmetric(w: usize, h: usize) -> Image {
    let mut img = Image::new(w, h).unwrap();
    for y in 0..h {
        for x in 0..w {
            img.set(
                x,
                y,
                Vec4::new(
                    x as f32 + 0.25,
                    y as f32 * 3.0 + 0.5,
                    (x * y) as f32 * 0.125,
                    1.0,
                ),
            );
        }
    }
    img
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn exr_f32_round_trip_is_exact_with_envmap_attribute() {
    let dir = tempfile::tempdir().unwrap();
    let img = random_image(37, 19, 1, -5.0, 1e4);
    for attr in [None, Some(EnvmapAttr::LatLong), Some(EnvmapAttr::Cube)] {
        let p = dir.path().join("a.exr");
        write(
            &p,
            &img,
            &WriteOptions {
                exposure: 3.0,
                envmap: attr,
                ..Default::default()
            },
        )
        .unwrap();
        let back = read(&p).unwrap();
        assert_eq!(back.envmap, attr);
        assert_eq!(
            back.image, img,
            "EXR must be bit-exact (exposure applies to PNG only)"
        );
    }
    let p = dir.path().join("b.exr");
    write(&p, &asymmetric(5, 3), &WriteOptions::default()).unwrap();
    assert_eq!(read(&p).unwrap().image, asymmetric(5, 3));
    assert_eq!(files_in(dir.path()), ["a.exr", "b.exr"]);
}

#[test]
fn pfm_round_trip_is_exact_and_rows_run_bottom_up() {
    let dir = tempfile::tempdir().unwrap();
    let mut img = random_image(23, 11, 2, -1e3, 1e3);
    for p in &mut img.pixels {
        p.w = 1.0; // PFM has no alpha
    }
    let p = dir.path().join("a.pfm");
    write(&p, &img, &WriteOptions::default()).unwrap();
    assert_eq!(read(&p).unwrap().image, img);
    // The first stored row is the bottom of the picture.
    write(&p, &asymmetric(4, 3), &WriteOptions::default()).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let data = &bytes[b"PF\n4 3\n-1.0\n".len()..];
    let g0 = f32::from_le_bytes(data[4..8].try_into().unwrap());
    assert_eq!(g0, asymmetric(4, 3).get(0, 2).y);
}

#[test]
fn pfm_big_endian_and_greyscale_are_read() {
    let dir = tempfile::tempdir().unwrap();
    // 2×2 big-endian RGB.
    let mut bytes = b"PF\n2 2\n1.0\n".to_vec();
    let vals: Vec<f32> = (0..12).map(|i| i as f32 * 0.5).collect();
    for v in &vals {
        bytes.extend_from_slice(&v.to_be_bytes());
    }
    let p = dir.path().join("be.pfm");
    std::fs::write(&p, &bytes).unwrap();
    let img = read(&p).unwrap().image;
    // bottom row in the file = row 1 of the image
    assert_eq!(img.get(0, 1), Vec4::new(0.0, 0.5, 1.0, 1.0));
    assert_eq!(img.get(1, 0), Vec4::new(4.5, 5.0, 5.5, 1.0));
    // 3×1 little-endian grey.
    let mut bytes = b"Pf\n3 1\n-1\n".to_vec();
    for v in [1.0f32, 2.0, 3.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    let p = dir.path().join("grey.pfm");
    std::fs::write(&p, &bytes).unwrap();
    let img = read(&p).unwrap().image;
    assert_eq!(img.get(2, 0), Vec4::new(3.0, 3.0, 3.0, 1.0));
}

#[test]
fn hdr_round_trip_within_rgbe_precision() {
    let dir = tempfile::tempdir().unwrap();
    let img = random_image(31, 17, 3, 0.001, 5e4);
    let p = dir.path().join("a.hdr");
    write(&p, &img, &WriteOptions::default()).unwrap();
    let back = read(&p).unwrap().image;
    assert_eq!((back.width, back.height), (31, 17));
    for (a, b) in img.pixels.iter().zip(&back.pixels) {
        // RGBE keeps 8 mantissa bits relative to the largest channel.
        let m = a.x.max(a.y).max(a.z);
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() <= m / 128.0, "{a} vs {b}");
        }
        assert_eq!(b.w, 1.0);
    }
    write(&p, &asymmetric(6, 4), &WriteOptions::default()).unwrap();
    let back = read(&p).unwrap().image;
    assert!((back.get(5, 3).y - asymmetric(6, 4).get(5, 3).y).abs() < 0.1);
}

#[test]
fn png_8bit_round_trip_is_exact_on_srgb_values_and_applies_exposure() {
    let dir = tempfile::tempdir().unwrap();
    let table = srgb8_to_linear_table();
    let mut img = Image::new(16, 16).unwrap();
    for (i, p) in img.pixels.iter_mut().enumerate() {
        *p = Vec4::new(
            table[i % 256],
            table[(i * 7) % 256],
            table[255 - i % 256],
            1.0,
        );
    }
    let p = dir.path().join("a.png");
    write(&p, &img, &WriteOptions::default()).unwrap();
    assert_eq!(read(&p).unwrap().image, img);
    // One stop of exposure doubles the linear values before encoding.
    let half: Vec<Vec4> = img
        .pixels
        .iter()
        .map(|v| Vec4::new(v.x * 0.5, v.y * 0.5, v.z * 0.5, 1.0))
        .collect();
    let halved = Image::from_pixels(16, 16, half).unwrap();
    write(
        &p,
        &halved,
        &WriteOptions {
            exposure: 1.0,
            envmap: None,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(read(&p).unwrap().image, img);
}

#[test]
fn png_16bit_and_alpha_and_jpeg_are_decoded_to_linear() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("deep.png");
    let mut buf = image::ImageBuffer::<image::Rgba<u16>, Vec<u16>>::new(3, 2);
    buf.put_pixel(2, 1, image::Rgba([65535, 32768, 0, 16384]));
    buf.save(&p).unwrap();
    let img = read(&p).unwrap().image;
    let v = img.get(2, 1);
    assert_eq!(v.x, 1.0);
    assert!((v.y - srgb_to_linear(32768.0 / 65535.0)).abs() < 1e-6);
    assert_eq!(v.z, 0.0);
    assert!((v.w - 16384.0 / 65535.0).abs() < 1e-6);
    assert_eq!(img.get(0, 0).w, 0.0);

    let p = dir.path().join("grey_alpha.png");
    let mut buf = image::ImageBuffer::<image::LumaA<u8>, Vec<u8>>::new(2, 2);
    buf.put_pixel(1, 0, image::LumaA([128, 51]));
    buf.save(&p).unwrap();
    let v = read(&p).unwrap().image.get(1, 0);
    let l = srgb8_to_linear_table()[128];
    assert_eq!(v, Vec4::new(l, l, l, 0.2));

    let p = dir.path().join("flat.jpg");
    let buf = image::RgbImage::from_pixel(16, 16, image::Rgb([200, 100, 50]));
    buf.save(&p).unwrap();
    let v = read(&p).unwrap().image.get(8, 8);
    let t = srgb8_to_linear_table();
    assert!(
        (v.x - t[200]).abs() < 0.02 && (v.y - t[100]).abs() < 0.02 && (v.z - t[50]).abs() < 0.02,
        "{v}"
    );
    assert_eq!(v.w, 1.0);
}

#[test]
fn reads_the_shared_openexr_samples_and_their_envmap_attribute() {
    let Some(assets) = shared_assets() else {
        return;
    };
    let dir = assets.join("envmaps/openexr-images");
    for (name, attr, size) in [
        ("KernerEnvCube.exr", Some(EnvmapAttr::Cube), (256, 1536)),
        (
            "KernerEnvLatLong.exr",
            Some(EnvmapAttr::LatLong),
            (1024, 512),
        ),
        ("OrientationCube.exr", Some(EnvmapAttr::Cube), (512, 3072)),
        (
            "OrientationLatLong.exr",
            Some(EnvmapAttr::LatLong),
            (1024, 512),
        ),
        ("WavyLinesCube.exr", Some(EnvmapAttr::Cube), (256, 1536)),
        (
            "WavyLinesLatLong.exr",
            Some(EnvmapAttr::LatLong),
            (1024, 512),
        ),
        ("WavyLinesSphere.exr", None, (480, 480)),
    ] {
        let l = read(&dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        assert_eq!(l.envmap, attr, "{name}");
        assert_eq!((l.image.width, l.image.height), size, "{name}");
        let max = l
            .image
            .pixels
            .iter()
            .map(|p| p.x.max(p.y).max(p.z))
            .fold(0.0f32, f32::max);
        assert!(max > 0.1 && max.is_finite(), "{name}: max {max}");
    }
    // Blender's studio lights are DWAB-compressed lat-long maps.
    for name in ["studio.exr", "forest.exr"] {
        let p = assets.join("envmaps/blender-studiolights").join(name);
        let meta = exr::meta::MetaData::read_from_file(&p, false).unwrap();
        assert!(
            matches!(
                meta.headers[0].compression,
                exr::compression::Compression::DWAB(_)
            ),
            "{name} is {:?}, expected DWAB",
            meta.headers[0].compression
        );
        let l = read(&p).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        assert_eq!(l.image.width, 2 * l.image.height, "{name}");
        assert!(l.image.pixels.iter().all(|p| p.is_finite()), "{name}");
    }
    let l = read(&assets.join("probes/mirrorball-photos/room.jpg")).unwrap();
    assert_eq!((l.image.width, l.image.height), (4096, 4096));
}

fn expect_err(p: &Path, needle: &str) {
    let e = match read(p) {
        Ok(_) => panic!("{} should not load", p.display()),
        Err(e) => format!("{e:#}"),
    };
    eprintln!("{e}");
    assert!(
        e.contains(&p.display().to_string()),
        "error must name the file: {e}"
    );
    assert!(
        e.to_lowercase().contains(&needle.to_lowercase()),
        "error {e:?} should mention {needle:?}"
    );
}

#[test]
fn malformed_and_truncated_inputs_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let img = random_image(64, 32, 4, 0.0, 2.0);
    for ext in ["exr", "pfm", "hdr", "png"] {
        let p = d.join(format!("good.{ext}"));
        write(&p, &img, &WriteOptions::default()).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let t = d.join(format!("trunc.{ext}"));
        std::fs::write(&t, &bytes[..bytes.len() / 2]).unwrap();
        assert!(read(&t).is_err(), "truncated .{ext} must not load");
        expect_err(&t, "");
        let t = d.join(format!("header_only.{ext}"));
        std::fs::write(&t, &bytes[..12.min(bytes.len())]).unwrap();
        expect_err(&t, "");
    }
    let p = d.join("empty.exr");
    std::fs::write(&p, b"").unwrap();
    expect_err(&p, "empty");
    let p = d.join("text.exr");
    std::fs::write(&p, b"hello, I am not an image").unwrap();
    expect_err(&p, "OpenEXR signature");
    let p = d.join("what.xyz");
    std::fs::write(&p, b"hello, I am not an image").unwrap();
    expect_err(&p, "unrecognised");
    expect_err(&d.join("missing.exr"), "cannot open");
    // Huge header dimensions are rejected before allocation.
    let p = d.join("huge.pfm");
    std::fs::write(&p, b"PF\n200000 200000\n-1.0\n\0\0\0\0").unwrap();
    expect_err(&p, "exceeds");
    let p = d.join("huge2.pfm");
    std::fs::write(&p, b"PF\n60000 60000\n-1.0\n\0\0\0\0").unwrap();
    expect_err(&p, "exceeds");
    let p = d.join("huge.hdr");
    std::fs::write(
        &p,
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1000000 +X 1000000\n\0\0\0\0",
    )
    .unwrap();
    expect_err(&p, "limit");
    // An EXR whose data window claims a million pixels per side.
    let good = std::fs::read(d.join("good.exr")).unwrap();
    let key = b"dataWindow\0box2i\0";
    let at = good.windows(key.len()).position(|w| w == key).unwrap() + key.len() + 4;
    let mut bad = good.clone();
    bad[at + 8..at + 12].copy_from_slice(&1_000_000i32.to_le_bytes());
    bad[at + 12..at + 16].copy_from_slice(&1_000_000i32.to_le_bytes());
    let p = d.join("huge.exr");
    std::fs::write(&p, &bad).unwrap();
    expect_err(&p, "");
    // A PFM with a bad scale and with a non-numeric width.
    let p = d.join("scale.pfm");
    std::fs::write(&p, b"PF\n1 1\nnan\n\0\0\0\0\0\0\0\0\0\0\0\0").unwrap();
    expect_err(&p, "scale");
    let p = d.join("width.pfm");
    std::fs::write(&p, b"PF\nx 1\n-1\n\0\0\0\0\0\0\0\0\0\0\0\0").unwrap();
    expect_err(&p, "width");
}

#[test]
fn failed_writes_leave_no_file_behind() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let img = random_image(8, 8, 5, 0.0, 1.0);
    // Unknown extension: refused before anything is created.
    let e = write(&d.join("out.tiff"), &img, &WriteOptions::default()).unwrap_err();
    assert!(
        format!("{e:#}").contains("out.tiff")
            && format!("{e:#}").contains("unknown image extension")
    );
    // JPEG output fails inside the atomic writer: the temp file must be gone.
    assert!(write(&d.join("out.jpg"), &img, &WriteOptions::default()).is_err());
    assert!(files_in(d).is_empty(), "left behind: {:?}", files_in(d));
    // A failed overwrite keeps the old file intact.
    let p = d.join("keep.jpg");
    std::fs::write(&p, b"old").unwrap();
    assert!(write(&p, &img, &WriteOptions::default()).is_err());
    assert_eq!(std::fs::read(&p).unwrap(), b"old");
    assert_eq!(files_in(d), ["keep.jpg"]);
    // A missing directory is a clear error.
    let e = write(&d.join("nope/out.exr"), &img, &WriteOptions::default()).unwrap_err();
    assert!(format!("{e:#}").contains("temporary file"), "{e:#}");
}

/// Prints a notice straight to the process's stderr: libtest captures `eprintln!` of passing
/// tests, and a skipped check must be visible.
fn notice(args: std::fmt::Arguments) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{args}");
}

#[test]
fn header_attributes_round_trip_through_exr_and_hdr_and_leave_the_pixels_alone() {
    let dir = tempfile::tempdir().unwrap();
    let img = random_image(9, 7, 3, 0.0, 50.0);
    let mut attributes = ibl_image::Attributes::new();
    attributes.set("ibl:spp", AttrValue::Int(37)).unwrap();
    attributes.set("ibl:scale", AttrValue::Float(0.3)).unwrap();
    attributes
        .set("ibl:kind", AttrValue::Text("mirror_ball".into()))
        .unwrap();
    let opts = WriteOptions {
        attributes: attributes.clone(),
        ..Default::default()
    };
    for name in ["a.exr", "a.hdr"] {
        let p = dir.path().join(name);
        write(&p, &img, &opts).unwrap();
        let with = read(&p).unwrap();
        assert_eq!(with.attributes, attributes, "{name}");
        write(&p, &img, &WriteOptions::default()).unwrap();
        let without = read(&p).unwrap();
        assert!(without.attributes.is_empty(), "{name}");
        assert_eq!(
            with.image, without.image,
            "{name}: attributes change no pixel"
        );
    }
}
