//! The scene builder is the scene file's assembly: a scene built in code equals the same scene
//! read from TOML text, and the builder refuses what shading could not index.

use ibl_core::{Mat4, Quat, Ray, Rgb, Vec3};
use ibl_scene::{
    CameraDesc, EnvironmentDesc, LightDesc, Material, Plane, RenderOptions, Scene, SceneBuilder,
};
use std::path::Path;

const TEXT: &str = r#"
[camera]
from = [0.0, 1.0, 5.0]
to = [0.0, 0.5, 0.0]
width = 40
height = 30
[render]
spp = 3
seed = 9
[environment]
constant = [0.5, 0.6, 0.7]
[[light]]
type = "point"
position = [1.0, 4.0, 2.0]
intensity = [10.0, 10.0, 10.0]
[[object]]
plane = { point = [0.0, 0.0, 0.0], normal = [0.0, 1.0, 0.0], size = 8.0 }
rotate = [0.0, 30.0, 0.0]
translate = [0.0, -0.25, 0.0]
[[object]]
sphere = { center = [0.0, 0.5, 0.0], radius = 0.5 }
material = { type = "phong", kd = [0.2, 0.3, 0.4], ks = [0.5, 0.5, 0.5], exponent = 20.0 }
"#;

/// The same scene, call by call.
fn built() -> Scene {
    let mut b = SceneBuilder::new();
    b.camera(CameraDesc {
        from: Some([0.0, 1.0, 5.0]),
        to: Some([0.0, 0.5, 0.0]),
        width: Some(40),
        height: Some(30),
        ..Default::default()
    });
    b.settings(RenderOptions {
        spp: 3,
        seed: 9,
        ..Default::default()
    })
    .unwrap();
    b.environment(EnvironmentDesc::constant(Rgb::new(0.5, 0.6, 0.7)))
        .unwrap();
    b.light(LightDesc::Point {
        position: [1.0, 4.0, 2.0],
        intensity: [10.0; 3],
    })
    .unwrap();
    let ground = b.material(Material::default_diffuse());
    let plane = Plane {
        point: Vec3::ZERO,
        normal: Vec3::Y,
        size: 8.0,
    };
    let rot = Quat::from_rotation_z(0.0)
        * Quat::from_rotation_y(30f32.to_radians())
        * Quat::from_rotation_x(0.0);
    let xform = Mat4::from_scale_rotation_translation(Vec3::ONE, rot, Vec3::new(0.0, -0.25, 0.0));
    b.plane(&plane, xform, ground, "ground").unwrap();
    let shiny = b.material(Material::Phong {
        kd: Rgb::new(0.2, 0.3, 0.4),
        ks: Rgb::splat(0.5),
        exponent: 20.0,
        kd_texture: None,
    });
    b.sphere(Vec3::new(0.0, 0.5, 0.0), 0.5, shiny).unwrap();
    b.build().unwrap()
}

#[test]
fn a_scene_built_in_code_equals_its_scene_file() {
    let a = built();
    let f = Scene::from_toml_str(TEXT, Path::new(".")).unwrap();
    assert_eq!(a.camera, f.camera);
    assert_eq!(a.settings, f.settings);
    assert_eq!(a.environment, f.environment);
    assert_eq!(a.lights, f.lights);
    assert_eq!(a.materials(), f.materials());
    assert_eq!(a.spheres(), f.spheres());
    assert_eq!(a.meshes().len(), f.meshes().len());
    for (m, n) in a.meshes().iter().zip(f.meshes()) {
        assert_eq!(
            (&m.positions, &m.normals, &m.uvs, &m.indices, m.material),
            (&n.positions, &n.normals, &n.uvs, &n.indices, n.material)
        );
    }
    assert_eq!(a.bounding_sphere(), f.bounding_sphere());
    assert_eq!(a.triangle_count(), 2);
    // The same accel: every probe ray finds the same hit in both.
    for k in 0..64 {
        let (x, y) = (k % 8, k / 8);
        let ray = a.camera.ray(x * 5, y * 4, ibl_core::Vec2::splat(0.5));
        let (ha, hf) = (a.intersect(&ray), f.intersect(&ray));
        assert_eq!(ha.map(|h| (h.p, h.material)), hf.map(|h| (h.p, h.material)));
    }
    // The ground is where the transform put it: 0.25 below the origin.
    let down = Ray::new(Vec3::new(1.0, 3.0, 1.0), -Vec3::Y, f32::INFINITY);
    let hit = a.intersect(&down).expect("the ground is hit");
    assert!((hit.p.y + 0.25).abs() < 1e-6, "{}", hit.p);
}

#[test]
fn the_builder_refuses_what_shading_could_not_index() {
    let mut b = SceneBuilder::new();
    b.sphere(Vec3::ZERO, 1.0, 3).unwrap();
    let e = b.build().err().expect("a missing material accepted");
    assert!(
        format!("{e:#}").contains("material 3 does not exist"),
        "{e:#}"
    );

    let mut b = SceneBuilder::new();
    let m = b.material(Material::Diffuse {
        albedo: Rgb::ONE,
        texture: Some(0),
    });
    b.sphere(Vec3::ZERO, 1.0, m).unwrap();
    let e = b.build().err().expect("a missing texture accepted");
    assert!(
        format!("{e:#}").contains("texture 0 does not exist"),
        "{e:#}"
    );

    let mut b = SceneBuilder::new();
    assert!(b.sphere(Vec3::ZERO, -1.0, 0).is_err());
    assert!(
        b.settings(RenderOptions {
            spp: 0,
            ..Default::default()
        })
        .is_err()
    );
    let bad_sun = LightDesc::Sun {
        direction: [0.0, 1.0, 0.0],
        angular_radius: 91.0,
        radiance: [1.0; 3],
    };
    assert!(b.light(bad_sun).is_err());
    assert!(
        b.environment(EnvironmentDesc::constant(Rgb::splat(-1.0)))
            .is_err()
    );
    assert!(b.build().err().unwrap().to_string().contains("no geometry"));
}
