//! Scene import: glTF node transforms and cameras, .gltf vs .glb, OBJ/MTL, TOML scene files,
//! and the errors malformed inputs must give.

use glam::{Mat4, Quat, Vec3};
use ibl_scene::{Material, Scene};
use ibl_tests::{shared_asset, write_file};
use std::path::Path;

/// One triangle under a three-level node hierarchy (TRS → matrix → TRS) plus a camera node.
struct TestGltf {
    json: String,
    bin: Vec<u8>,
    world: Mat4,
    camera_world: Mat4,
}

fn test_gltf(buffer_uri: Option<&str>) -> TestGltf {
    let positions: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let mut bin = Vec::new();
    for p in positions {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0] {
        bin.extend_from_slice(&i.to_le_bytes()); // the 4th index is padding
    }
    let rot = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
    let m0 = Mat4::from_scale_rotation_translation(Vec3::splat(2.0), rot, Vec3::new(1.0, 2.0, 3.0));
    let m1 = Mat4::from_cols_array(&[
        1.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0, 1.0,
    ]);
    let m2 = Mat4::from_translation(Vec3::new(0.5, 0.0, 0.0));
    let mc = Mat4::from_translation(Vec3::new(0.0, 0.0, 5.0));
    let uri = buffer_uri
        .map(|u| format!(r#""uri": "{u}", "#))
        .unwrap_or_default();
    let json = format!(
        r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [0]}}],
  "nodes": [
    {{"translation": [1, 2, 3], "rotation": [0, {s}, 0, {s}], "scale": [2, 2, 2], "children": [1, 3]}},
    {{"matrix": [1,0,0,0, 0,3,0,0, 0,0,1,0, 0,0,-1,1], "children": [2]}},
    {{"translation": [0.5, 0, 0], "mesh": 0}},
    {{"translation": [0, 0, 5], "camera": 0}}
  ],
  "cameras": [{{"type": "perspective", "perspective": {{"yfov": 0.8, "aspectRatio": 1.5, "znear": 0.01}}}}],
  "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1}}]}}],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]}},
    {{"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}}
  ],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 36}},
    {{"buffer": 0, "byteOffset": 36, "byteLength": 6}}
  ],
  "buffers": [{{{uri}"byteLength": {len}}}]
}}"#,
        s = std::f32::consts::FRAC_1_SQRT_2,
        len = bin.len()
    );
    TestGltf {
        json,
        bin,
        world: m0 * m1 * m2,
        camera_world: m0 * mc,
    }
}

fn all_triangles(s: &Scene) -> Vec<[Vec3; 3]> {
    s.meshes()
        .iter()
        .flat_map(|m| (0..m.indices.len()).map(move |t| m.triangle(t)))
        .collect()
}

#[test]
fn gltf_node_transforms_and_camera() {
    let dir = tempfile::tempdir().unwrap();
    let g = test_gltf(Some("tri.bin"));
    write_file(dir.path(), "tri.bin", &g.bin);
    let s = Scene::load(&write_file(dir.path(), "tri.gltf", &g.json)).unwrap();
    let tris = all_triangles(&s);
    assert_eq!(tris.len(), 1);
    let expected = [Vec3::ZERO, Vec3::X, Vec3::Y].map(|p| g.world.transform_point3(p));
    for (a, b) in tris[0].iter().zip(expected) {
        assert!((*a - b).length() < 1e-5, "{a} vs {b}");
    }
    // Flat normals were generated and follow the transformed winding.
    let n = (tris[0][1] - tris[0][0])
        .cross(tris[0][2] - tris[0][0])
        .normalize();
    assert!(
        s.meshes()[0]
            .normals
            .iter()
            .all(|m| (*m - n).length() < 1e-5)
    );
    // The camera: position, looking along its node's −Z, fov and aspect from the file.
    let c = &s.camera;
    assert!((c.from - g.camera_world.transform_point3(Vec3::ZERO)).length() < 1e-5);
    let fwd = g.camera_world.transform_vector3(-Vec3::Z).normalize();
    assert!((c.forward - fwd).length() < 1e-5, "{} vs {fwd}", c.forward);
    assert!((c.fov_y_deg - 0.8f32.to_degrees()).abs() < 1e-4);
    assert_eq!((c.width, c.height), (512, 341));
}

#[test]
fn gltf_and_glb_load_the_same_triangles() {
    let dir = tempfile::tempdir().unwrap();
    let g = test_gltf(Some("tri.bin"));
    write_file(dir.path(), "tri.bin", &g.bin);
    let a = Scene::load(&write_file(dir.path(), "tri.gltf", &g.json)).unwrap();
    let g2 = test_gltf(None);
    let bytes = ibl_assets::glb::glb_container(&g2.json, &g2.bin);
    let b = Scene::load(&write_file(dir.path(), "tri.glb", &bytes)).unwrap();
    assert_eq!(all_triangles(&a), all_triangles(&b));
    // A truncated .glb is an error that names the file, not a panic.
    let cut = write_file(dir.path(), "cut.glb", &bytes[..bytes.len() - 10]);
    let err = format!(
        "{:#}",
        Scene::load(&cut).err().expect("truncated glb must fail")
    );
    assert!(err.contains("cut.glb"), "{err}");

    if let (Some(gltf), Some(glb)) = (
        shared_asset("models/gltf/Box/glTF/Box.gltf"),
        shared_asset("models/gltf/Box/glTF-Binary/Box.glb"),
    ) {
        let a = Scene::load(&gltf).unwrap();
        let b = Scene::load(&glb).unwrap();
        assert_eq!(all_triangles(&a).len(), 12);
        assert_eq!(all_triangles(&a), all_triangles(&b));
        // Box's root matrix turns Z-up into Y-up: the unit box stays a unit box.
        let (c, r) = a.bounding_sphere();
        assert!(c.length() < 1e-5 && (r - 3f32.sqrt() / 2.0).abs() < 1e-4);
    }
}

#[test]
fn shared_gltf_models_load() {
    if let Some(p) = shared_asset("models/gltf/Cameras/glTF/Cameras.gltf") {
        let s = Scene::load(&p).unwrap();
        // Camera 0 is perspective, yfov 0.7, aspect 1, at its node's translation.
        assert!((s.camera.fov_y_deg - 0.7f32.to_degrees()).abs() < 1e-4);
        assert_eq!((s.camera.width, s.camera.height), (512, 512));
        assert!((s.camera.forward - -Vec3::Z).length() < 1e-5);
        let e =
            Scene::load(&shared_asset("models/gltf/Cameras/glTF-Embedded/Cameras.gltf").unwrap())
                .unwrap();
        assert_eq!(all_triangles(&s), all_triangles(&e));
    }
    if let Some(p) = shared_asset("models/gltf/BoxTextured/glTF-Binary/BoxTextured.glb") {
        let s = Scene::load(&p).unwrap();
        assert_eq!(s.textures().len(), 1);
        assert_eq!(
            (s.textures()[0].width(), s.textures()[0].height()),
            (211, 211)
        );
        assert!(matches!(
            s.materials()[s.meshes()[0].material as usize],
            Material::Diffuse {
                texture: Some(0),
                ..
            }
        ));
    }
    if let Some(p) = shared_asset("models/gltf/Duck/Duck.gltf") {
        let s = Scene::load(&p).unwrap();
        assert!(s.triangle_count() > 4000);
        assert!((s.camera.fov_y_deg - 0.660_592_6f32.to_degrees()).abs() < 1e-3);
        assert_eq!(s.textures().len(), 1);
    }
}

fn obj_scene(dir: &Path) -> std::path::PathBuf {
    let mut tex = ibl_image::Image::new(2, 2).unwrap();
    for p in &mut tex.pixels {
        *p = glam::Vec4::new(0.5, 0.25, 1.0, 1.0);
    }
    ibl_image::write(&dir.join("tex.png"), &tex, &Default::default()).unwrap();
    write_file(
        dir,
        "m.mtl",
        "newmtl matte\nKd 0.5 0.6 0.7\nmap_Kd tex.png\n\nnewmtl shiny\nKd 0.1 0.1 0.1\nKs 0.5 0.5 0.5\nNs 30\n",
    );
    write_file(
        dir,
        "m.obj",
        "mtllib m.mtl\r\nv 0 0 0\r\nv 1 0 0\r\nv 1 0 -1\r\nv 0 0 -1\r\nvt 0 0\r\nvt 1 0\r\nvt 1 1\r\nvt 0 1\r\nusemtl matte\r\nf 1/1 2/2 3/3 4/4\r\nusemtl shiny\r\nf -4/-4 -2/-2 -1/-1\r\n",
    )
}

#[test]
fn obj_with_mtl() {
    let dir = tempfile::tempdir().unwrap();
    let s = Scene::load(&obj_scene(dir.path())).unwrap();
    assert_eq!(s.triangle_count(), 3); // a quad (triangulated) and a triangle with negative indices
    let kinds: Vec<&Material> = s
        .meshes()
        .iter()
        .map(|m| &s.materials()[m.material as usize])
        .collect();
    assert!(matches!(
        kinds[0],
        Material::Diffuse {
            texture: Some(_),
            ..
        }
    ));
    match kinds[1] {
        Material::Phong {
            kd, ks, exponent, ..
        } => {
            assert_eq!(
                (*kd, *ks, *exponent),
                (Vec3::splat(0.1), Vec3::splat(0.5), 30.0)
            );
        }
        m => panic!("expected phong, got {m:?}"),
    }
    // Smooth normals of a flat quad point up; texture decoded from sRGB.
    assert!(
        s.meshes()[0]
            .normals
            .iter()
            .all(|n| (*n - Vec3::Y).length() < 1e-6)
    );
    let c = s.materials()[0].diffuse_at(s.textures(), glam::Vec2::new(0.3, 0.3));
    assert!(
        (c - Vec3::new(0.5 * 0.5, 0.6 * 0.25, 0.7))
            .abs()
            .max_element()
            < 0.01,
        "{c}"
    );
    // OBJ texture v is flipped to the top-left origin.
    assert!((s.meshes()[0].uvs[0] - glam::Vec2::new(0.0, 1.0)).length() < 1e-6);
}

#[test]
fn shared_obj_models_load() {
    if let Some(p) = shared_asset("models/obj/CornellBox-Original/CornellBox-Original.obj") {
        let s = Scene::load(&p).unwrap();
        assert_eq!(s.triangle_count(), 36);
        assert!(s.materials().len() >= 8);
    }
    if let Some(p) = shared_asset("models/obj/bunny/bunny.obj") {
        let s = Scene::load(&p).unwrap();
        assert_eq!(s.triangle_count(), 4968);
    }
}

fn load_err(dir: &Path, name: &str, text: &str) -> String {
    let p = write_file(dir, name, text);
    format!(
        "{:#}",
        Scene::load(&p)
            .err()
            .unwrap_or_else(|| panic!("{name} must fail to load"))
    )
}

#[test]
fn malformed_inputs_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let e = load_err(
        d,
        "typo.toml",
        "[render]\nsp = 4\n[[object]]\nsphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\n",
    );
    assert!(e.contains("typo.toml") && e.contains("sp"), "{e}");
    let e = load_err(
        d,
        "mat.toml",
        "[[object]]\nsphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\nmaterial = { type = \"glass\" }\n",
    );
    assert!(e.contains("mat.toml") && e.contains("glass"), "{e}");
    let e = load_err(
        d,
        "key.toml",
        "[[object]]\nsphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\nmaterial = { type = \"diffuse\", albedo = [1.0, 1.0, 1.0], rougness = 1.0 }\n",
    );
    assert!(e.contains("rougness"), "{e}");
    let e = load_err(
        d,
        "radius.toml",
        "[[object]]\nsphere = { center = [0.0, 0.0, 0.0], radius = 0.0 }\n",
    );
    assert!(e.contains("radius"), "{e}");
    let e = load_err(
        d,
        "size.toml",
        "[camera]\nwidth = 0\n[[object]]\nsphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\n",
    );
    assert!(e.contains("image size"), "{e}");
    let e = load_err(d, "empty.toml", "[render]\nspp = 4\n");
    assert!(e.contains("no geometry"), "{e}");
    let e = load_err(d, "missing.toml", "[[object]]\nmesh = \"nope.obj\"\n");
    assert!(e.contains("nope.obj"), "{e}");
    let e = load_err(
        d,
        "two.toml",
        "[[object]]\nmesh = \"a.obj\"\nsphere = { center = [0.0, 0.0, 0.0], radius = 1.0 }\n",
    );
    assert!(e.contains("exactly one"), "{e}");
    let e = load_err(d, "badidx.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n");
    assert!(
        e.contains("badidx.obj:4") && e.contains("vertex 7 does not exist"),
        "{e}"
    );
    let e = load_err(d, "nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
    assert!(
        e.contains("nan.obj:2") && e.contains("not a finite number"),
        "{e}"
    );
    let e = load_err(
        d,
        "nomtl.obj",
        "mtllib gone.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    );
    assert!(
        e.contains("nomtl.obj") && e.contains("material library"),
        "{e}"
    );
    let e = load_err(
        d,
        "notex.obj",
        "mtllib t.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
    );
    let _ = e; // t.mtl does not exist either; covered above. Now a missing texture:
    write_file(d, "t2.mtl", "newmtl a\nKd 1 1 1\nmap_Kd missing.png\n");
    let e = load_err(
        d,
        "notex2.obj",
        "mtllib t2.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
    );
    assert!(e.contains("missing.png"), "{e}");
    let e = load_err(d, "scene.xyz", "");
    assert!(e.contains("unknown scene type"), "{e}");
}

/// A data: URI holding `bytes`.
fn data_uri(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::from("data:application/octet-stream;base64,");
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            s.push(if k <= c.len() {
                A[(n >> (18 - 6 * k) & 63) as usize] as char
            } else {
                '='
            });
        }
    }
    s
}

#[test]
fn gltf_sparse_positions_and_normalized_uvs_read_exactly() {
    // Positions: a triangle, then sparse entry (vertex 2 ← (0, 5, 0)); UVs: normalized u8.
    let mut bin = Vec::new();
    for c in [
        0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 5.0, 0.0,
    ] {
        bin.extend_from_slice(&c.to_le_bytes());
    }
    bin.extend_from_slice(&[2, 0, 0, 0]); // sparse index 2 (u8), padded
    bin.extend_from_slice(&[0, 0, 255, 0, 0, 255, 0, 0]); // uv (0,0) (1,0) (0,1), u8 stride 2
    let json = format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}], "nodes": [{{"mesh": 0}}],
"meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0, "TEXCOORD_0": 1}}}}]}}],
"accessors": [
 {{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0,0,0], "max": [1,5,0],
   "sparse": {{"count": 1, "indices": {{"bufferView": 2, "componentType": 5121}}, "values": {{"bufferView": 1}}}}}},
 {{"bufferView": 3, "componentType": 5121, "normalized": true, "count": 3, "type": "VEC2"}}],
"bufferViews": [{{"buffer": 0, "byteLength": 36}}, {{"buffer": 0, "byteOffset": 36, "byteLength": 12}},
 {{"buffer": 0, "byteOffset": 48, "byteLength": 1}}, {{"buffer": 0, "byteOffset": 52, "byteLength": 6}}],
"buffers": [{{"uri": "{}", "byteLength": {}}}]}}"#,
        data_uri(&bin),
        bin.len()
    );
    let dir = tempfile::tempdir().unwrap();
    let s = Scene::load(&write_file(dir.path(), "sparse.gltf", json)).unwrap();
    assert_eq!(
        all_triangles(&s),
        vec![[Vec3::ZERO, Vec3::X, Vec3::new(0.0, 5.0, 0.0)]]
    );
    let uvs = &s.meshes()[0].uvs;
    assert_eq!(uvs[0], glam::Vec2::ZERO);
    assert_eq!(uvs[1], glam::Vec2::X);
    assert_eq!(uvs[2], glam::Vec2::Y);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}

#[test]
fn unsupported_material_content_is_one_warning_per_file() {
    let dir = tempfile::tempdir().unwrap();
    let g = test_gltf(Some("tri.bin"));
    write_file(dir.path(), "tri.bin", &g.bin);
    let json = g
        .json
        .replacen(
            r#""asset": {"version": "2.0"},"#,
            r#""asset": {"version": "2.0"}, "extensionsUsed": ["KHR_materials_clearcoat"],
  "materials": [{"normalTexture": {"index": 0}, "emissiveFactor": [1, 0, 0], "pbrMetallicRoughness": {"metallicFactor": 0.5}}],
  "textures": [{"source": 0}], "images": [{"uri": "unused.png"}],"#,
            1,
        )
        .replacen(r#""indices": 1}"#, r#""indices": 1, "material": 0}"#, 1);
    let s = Scene::load(&write_file(dir.path(), "mat.gltf", json)).unwrap();
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    let w = &s.warnings[0];
    for part in [
        "mat.gltf",
        "normal maps",
        "emission",
        "metallic-roughness",
        "KHR_materials_clearcoat",
    ] {
        assert!(w.contains(part), "{part}: {w}");
    }
    // MTL: bump, emission and an unknown statement in one warning; a neutral Tf is not one.
    write_file(
        dir.path(),
        "w.mtl",
        "newmtl a\nKd 1 1 1\nKe 1 1 1\nmap_Bump b.png\nTf 1 1 1\nPr 0.5\n",
    );
    let obj = write_file(
        dir.path(),
        "w.obj",
        "mtllib w.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nusemtl a\nf 1 2 3\nf 1 1 4\n",
    );
    let s = Scene::load(&obj).unwrap();
    assert_eq!(s.warnings.len(), 2, "{:?}", s.warnings);
    let w = &s.warnings[0];
    assert!(
        w.contains("w.obj")
            && w.contains("map_Bump/bump")
            && w.contains("Ke (emission)")
            && w.contains("Pr")
            && !w.contains("Tf"),
        "{w}"
    );
    assert!(
        s.warnings[1].contains("dropped 1 zero-area triangles"),
        "{:?}",
        s.warnings
    );
}
