//! Camera matching (issue #15): a lens (focal length, sensor width) gives the same image as
//! the fov_y it implies, a plate's EXIF lens gives that camera, bad lens keys are clear
//! errors, and a glTF orthographic camera sees exactly the footprint its ymag says.

use exif::experimental::Writer;
use exif::{Field, In, Rational, Tag, Value};
use ibl_integrator::render;
use ibl_scene::{FieldOfView, Lens, Projection, Scene};
use ibl_tests::{world, write_file};
use std::path::Path;

const OBJECTS: &str = r#"
[render]
mode = "direct"
spp = 4
[environment]
constant = [1, 1, 1]
[[object]]
sphere = { center = [0, 1, 0], radius = 1 }
material = { type = "phong", kd = [0.4, 0.3, 0.2], ks = [0.3, 0.3, 0.3], exponent = 30 }
[[object]]
plane = { point = [0, 0, 0], normal = [0, 1, 0], size = 10 }
"#;

fn scene(dir: &Path, name: &str, camera: &str) -> Scene {
    let text = format!("[camera]\nfrom = [0.5, 1.5, 6]\nto = [0, 0.8, 0]\n{camera}\n{OBJECTS}");
    Scene::load(&write_file(dir, name, text)).unwrap()
}

fn pixels(scene: Scene) -> Vec<[u32; 4]> {
    let opts = scene.settings.clone();
    let (film, _) = render(&world(scene), &opts).unwrap();
    film.pixels
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect()
}

#[test]
fn a_lens_renders_as_the_fov_y_it_implies() {
    let dir = tempfile::tempdir().unwrap();
    let lens = scene(
        dir.path(),
        "lens.toml",
        "focal_length = 50\nsensor_width = 36\nwidth = 48\nheight = 32",
    );
    // 50 mm on the 36 × 24 mm frame (the film is 3:2): fov_y = 2·atan(12/50) = 26.99°.
    let closed_form = (2.0 * (12.0f64 / 50.0).atan()).to_degrees();
    assert!((lens.camera.fov_y_deg as f64 - closed_form).abs() < 1e-5);
    let want = Lens {
        focal_mm: 50.0,
        sensor_width_mm: 36.0,
    };
    assert_eq!(lens.camera.field, FieldOfView::Lens(want));
    // `{:?}` prints the shortest decimal that reads back as the same f32.
    let fov = format!(
        "fov_y = {:?}\nwidth = 48\nheight = 32",
        lens.camera.fov_y_deg
    );
    let fov = scene(dir.path(), "fov.toml", &fov);
    assert_eq!(fov.camera.field, FieldOfView::FovY);
    // The lens keeps its sensor when the film changes shape: a square film is 36 mm high.
    let square = lens.camera.with_resolution(32, 32).unwrap();
    let want_square = (2.0 * (18.0f64 / 50.0).atan()).to_degrees();
    assert!((square.fov_y_deg as f64 - want_square).abs() < 1e-5);
    assert_eq!(pixels(lens), pixels(fov));
}

#[test]
fn bad_lens_keys_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let err = |name: &str, camera: &str| {
        let text = format!("[camera]\n{camera}\n{OBJECTS}");
        let e = Scene::load(&write_file(dir.path(), name, text))
            .err()
            .unwrap();
        format!("{e:#}")
    };
    let e = err(
        "both.toml",
        "fov_y = 30\nfocal_length = 50\nsensor_width = 36",
    );
    assert!(
        e.contains("both.toml") && e.contains("`fov_y`") && e.contains("`focal_length`"),
        "{e}"
    );
    let e = err("half.toml", "focal_length = 50");
    assert!(
        e.contains("half.toml") && e.contains("`sensor_width`"),
        "{e}"
    );
    let e = err("neg.toml", "focal_length = -5\nsensor_width = 36");
    assert!(e.contains("must be positive"), "{e}");
    let e = err("noplate.toml", "background = \"missing.jpg\"");
    assert!(e.contains("missing.jpg"), "{e}");
}

/// A JPEG of `w × h` grey pixels carrying `fields` as EXIF (an APP1 segment after SOI).
fn jpeg_with_exif(w: u32, h: u32, fields: &[Field]) -> Vec<u8> {
    let mut tiff = std::io::Cursor::new(Vec::new());
    let mut writer = Writer::new();
    for f in fields {
        writer.push_field(f);
    }
    writer.write(&mut tiff, false).unwrap();
    let tiff = tiff.into_inner();
    let mut jpeg = Vec::new();
    let codes = vec![128u8; (w * h * 3) as usize];
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90);
    image::ImageEncoder::write_image(enc, &codes, w, h, image::ExtendedColorType::Rgb8).unwrap();
    let mut out = jpeg[..2].to_vec();
    out.extend_from_slice(&[0xff, 0xe1]);
    out.extend_from_slice(&((2 + 6 + tiff.len()) as u16).to_be_bytes());
    out.extend_from_slice(b"Exif\0\0");
    out.extend_from_slice(&tiff);
    out.extend_from_slice(&jpeg[2..]);
    out
}

fn rational(n: u32, d: u32) -> Value {
    Value::Rational(vec![Rational { num: n, denom: d }])
}

#[test]
fn a_plate_with_lens_exif_gives_that_camera() {
    let dir = tempfile::tempdir().unwrap();
    let field = |tag, value| Field {
        tag,
        ifd_num: In::PRIMARY,
        value,
    };
    // 35 mm on a 23.5 mm-wide sensor of 6000 px (FocalPlaneXResolution in px/cm); the plate
    // itself was reduced to 120 × 80.
    let fields = [
        field(Tag::FocalLength, rational(35, 1)),
        field(Tag::FocalPlaneXResolution, rational(600_000, 235)),
        field(Tag::FocalPlaneResolutionUnit, Value::Short(vec![3])),
        field(Tag::PixelXDimension, Value::Long(vec![6000])),
    ];
    std::fs::write(
        dir.path().join("plate.jpg"),
        jpeg_with_exif(120, 80, &fields),
    )
    .unwrap();
    let s = scene(
        dir.path(),
        "plate.toml",
        "background = \"plate.jpg\"\nwidth = 60",
    );
    // The film takes the plate's aspect; the lens is the EXIF's.
    assert_eq!((s.camera.width, s.camera.height), (60, 40));
    let FieldOfView::PlateExif(lens, tags) = &s.camera.field else {
        panic!("{:?}", s.camera.field)
    };
    assert_eq!(*tags, "FocalLength, FocalPlaneXResolution");
    assert_eq!(lens.focal_mm, 35.0);
    assert!((lens.sensor_width_mm - 23.5).abs() < 1e-9);
    let closed_form = (2.0 * (23.5f64 * 40.0 / 60.0 / 70.0).atan()).to_degrees();
    assert!((s.camera.fov_y_deg as f64 - closed_form).abs() < 1e-5);
    assert_eq!(
        s.background.as_deref(),
        Some(dir.path().join("plate.jpg").as_path())
    );
    assert!(s.inputs.contains(&dir.path().join("plate.jpg")));
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);

    // Only the 35 mm equivalent: diagonal-matched, on a 3:2 plate the 36 mm frame.
    let f35 = [field(Tag::FocalLengthIn35mmFilm, Value::Short(vec![28]))];
    std::fs::write(dir.path().join("p35.jpg"), jpeg_with_exif(120, 80, &f35)).unwrap();
    let s = scene(
        dir.path(),
        "p35.toml",
        "background = \"p35.jpg\"\nwidth = 60",
    );
    let closed_form = (2.0 * (12.0f64 / 28.0).atan()).to_degrees();
    assert!((s.camera.fov_y_deg as f64 - closed_form).abs() < 1e-5);
    assert!(matches!(
        s.camera.field,
        FieldOfView::PlateExif(_, "FocalLengthIn35mmFilm")
    ));

    // No lens in the EXIF: the default field, and a warning naming the plate.
    let exposure_only = [field(Tag::ExposureTime, rational(1, 125))];
    let bare = jpeg_with_exif(120, 80, &exposure_only);
    std::fs::write(dir.path().join("bare.jpg"), bare).unwrap();
    let s = scene(dir.path(), "bare.toml", "background = \"bare.jpg\"");
    assert_eq!(s.camera.field, FieldOfView::Default);
    assert_eq!(s.camera.fov_y_deg, 40.0);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("bare.jpg") && w.contains("no lens"))
    );
    // Keys win over the EXIF.
    let s = scene(
        dir.path(),
        "keys.toml",
        "background = \"plate.jpg\"\nfov_y = 30",
    );
    assert_eq!(s.camera.field, FieldOfView::FovY);
}

/// A glTF of the square [-1, 1]² at z = 0 (two triangles) and an orthographic camera at
/// z = 10 looking down −Z, xmag 8, ymag 4.
fn ortho_gltf() -> String {
    let mut bin = Vec::new();
    for p in [
        [-1.0f32, -1.0, 0.0],
        [1.0, -1.0, 0.0],
        [1.0, 1.0, 0.0],
        [-1.0, 1.0, 0.0],
    ] {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let data = format!(
        "data:application/octet-stream;base64,{}",
        ibl_assets::glb::base64(&bin)
    );
    format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [0, 1]}}],
  "nodes": [{{"mesh": 0}}, {{"translation": [0, 0, 10], "camera": 0}}],
  "cameras": [{{"type": "orthographic", "orthographic": {{"xmag": 8, "ymag": 4, "znear": 0.01, "zfar": 100}}}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1}}]}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1,-1,0], "max": [1,1,0]}},
    {{"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}}
  ],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 48, "byteLength": 12}}
  ],
  "buffers": [{{"uri": "{data}", "byteLength": {len}}}]
}}"#,
        len = bin.len()
    )
}

#[test]
fn an_orthographic_view_of_a_square_covers_exactly_its_footprint() {
    let dir = tempfile::tempdir().unwrap();
    let s = Scene::load(&write_file(dir.path(), "ortho.gltf", ortho_gltf())).unwrap();
    let c = &s.camera;
    assert_eq!(c.projection, Projection::Orthographic { ymag: 4.0 });
    // The film takes the aspect xmag/ymag = 2: 512 × 256, 1/32 unit per pixel; the square's
    // 2 units are 64 pixels each way, centred: columns 224..288, rows 96..160.
    assert_eq!((c.width, c.height), (512, 256));
    let mut hits = 0;
    for y in 0..c.height {
        for x in 0..c.width {
            let ray = c.ray(x, y, glam::Vec2::splat(0.5));
            let inside = (224..288).contains(&x) && (96..160).contains(&y);
            match s.intersect(&ray) {
                Some(sp) => {
                    assert!(inside, "pixel {x},{y} hits outside the footprint");
                    // Every ray travels the same 10 units to the plane.
                    assert_eq!(sp.t, 10.0, "pixel {x},{y}");
                    hits += 1;
                }
                None => assert!(!inside, "pixel {x},{y} misses inside the footprint"),
            }
        }
    }
    assert_eq!(hits, 64 * 64);
    assert!(
        c.describe().starts_with("orthographic 16 x 8"),
        "{}",
        c.describe()
    );
}
