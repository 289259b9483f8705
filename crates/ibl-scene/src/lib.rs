//! Scene import and ray queries for the ibl renderer.
//!
//! A [`Scene`] is everything a render needs besides the light and the materials' measured
//! data: world-space geometry (meshes from glTF and OBJ, analytic spheres, planes), the
//! camera, per-object materials and textures, render settings, and the *descriptions* of the
//! environment and analytic lights (the integrator turns those into light sources). It answers
//! ray queries through [`ibl_accel::Accel`] and turns a hit into a [`SurfacePoint`].
//!
//! Inputs are untrusted: every loader reports malformed files, NaNs, bad indices and unknown
//! keys as errors that name the file, never as panics.
//!
//! Scenes come from a file ([`Scene::load`]), from scene-file text ([`Scene::from_toml_str`])
//! or from code, through the [`SceneBuilder`] that the loaders use too:
//!
//! ```
//! use ibl_core::{Mat4, Ray, Vec3};
//! use ibl_scene::{Material, Plane, SceneBuilder};
//!
//! let mut b = SceneBuilder::new();
//! let grey = b.material(Material::default_diffuse());
//! b.sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, grey)?;
//! let ground = Plane { point: Vec3::ZERO, normal: Vec3::Y, size: 10.0 };
//! b.plane(&ground, Mat4::IDENTITY, grey, "ground")?;
//! let scene = b.build()?;
//!
//! // A ray straight down onto the sphere's top hits it at y = 2, facing the ray.
//! let hit = scene
//!     .intersect(&Ray::new(Vec3::new(0.0, 5.0, 0.0), -Vec3::Y, f32::INFINITY))
//!     .expect("the sphere is below");
//! assert!((hit.p - Vec3::new(0.0, 2.0, 0.0)).length() < 1e-5);
//! assert_eq!(hit.ng, Vec3::Y);
//!
//! // The same scene as scene-file text (paths would resolve against the given folder).
//! let text = "[[object]]\nsphere = { center = [0.0, 1.0, 0.0], radius = 1.0 }\n";
//! let same = ibl_scene::Scene::from_toml_str(text, std::path::Path::new("."))?;
//! assert_eq!(same.spheres()[0].center, scene.spheres()[0].center);
//! # anyhow::Ok(())
//! ```

mod animation;
mod aov;
mod builder;
mod camera;
mod file;
mod gltf_accessor;
mod gltf_import;
mod gltf_material;
mod input_file;
mod light;
mod material;
mod mesh;
mod obj_import;
mod obj_scan;
pub mod plate;
mod role;
mod settings;
mod shapes;
mod texture;
mod uri;

pub use animation::{Animation, KeyValue, Target, Track};
pub use aov::{Aov, AovSet};
pub use builder::{CameraDesc, SceneBuilder};
pub use camera::{Camera, FieldOfView, Lens, Projection};
pub use gltf_import::MAX_NODE_DEPTH;
pub use light::{BallDesc, EnvironmentDesc, EnvironmentSource, LightDesc};
pub use material::{Material, MaterialId};
pub use mesh::Mesh;
pub use role::Role;
pub use settings::{
    InvalidOption, MAX_RIS_CANDIDATES, Mode, RenderOptions, RisCandidates, Strategy,
};
pub use shapes::{Plane, SphereShape};
pub use texture::{Texture, TextureId};

use anyhow::{Context, Result};
use ibl_accel::{Accel, Hit, PrimRef, sphere_hit_point, triangle_hit_point_with_area};
use ibl_core::{Ray, Vec2, Vec3};
use std::path::{Path, PathBuf};

/// A loaded scene: geometry in world space, camera, materials, settings and light
/// descriptions, plus the acceleration structure over the geometry. Built by
/// [`Scene::load`], [`Scene::from_toml_str`] or a [`SceneBuilder`]; the geometry and the
/// materials it refers to are read through accessors, since the accel is built from them once.
pub struct Scene {
    /// The camera rays start from.
    pub camera: Camera,
    /// `[camera] background`: the plate photograph (path resolved against the scene file),
    /// loaded for a film with [`plate::load_plate`].
    pub background: Option<PathBuf>,
    /// Render options from the scene file (a tool's flags or a program may override them;
    /// [`RenderOptions::validate`] after changing them).
    pub settings: RenderOptions,
    meshes: Vec<Mesh>,
    spheres: Vec<SphereShape>,
    materials: Vec<Material>,
    textures: Vec<Texture>,
    /// The environment light (a uniform white sky unless the file says otherwise).
    pub environment: EnvironmentDesc,
    /// Analytic point and directional lights.
    pub lights: Vec<LightDesc>,
    /// The file the scene came from (error messages, relative paths).
    pub source: PathBuf,
    /// Every file the scene reads (the scene file, meshes, textures, environment, BRDF
    /// packs): outputs must never overwrite one of them.
    pub inputs: Vec<PathBuf>,
    /// What the loaders could not honour but did not refuse (unsupported material features,
    /// dropped zero-area triangles), one message per source file and kind, each naming the
    /// file. Libraries do not print: tools show these.
    pub warnings: Vec<String>,
    accel: Accel,
    /// The role of each material's objects ([`Scene::role`]), one per material.
    roles: Vec<Role>,
    /// The accel over the catchers and holdouts alone (`None` when the scene has none): the
    /// second visibility test of a catcher's shadow, cheap because it holds only them.
    stand_ins: Option<Accel>,
    /// For each accel triangle: (mesh index, triangle index within the mesh).
    tri_owner: Vec<(u32, u32)>,
    /// World-space bounding sphere (centre, radius) of all geometry.
    bounding_sphere: (Vec3, f32),
}

/// What a ray hit, ready for shading.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    /// Hit position, recomputed from the primitive (not `o + t·d`, whose error grows with the
    /// ray's length).
    pub p: Vec3,
    /// Per-axis bound on how far `p` may lie from the surface as the ray queries see it: what
    /// [`ibl_core::ray::offset_origin`] needs to start secondary rays off the surface.
    pub p_error: Vec3,
    /// Geometric normal, facing the side the ray came from.
    pub ng: Vec3,
    /// Shading normal (interpolated or exact), on the same side as `ng`.
    pub ns: Vec3,
    /// Texture coordinates (0 when the geometry has none, and on spheres whose material is
    /// untextured, where nothing reads them).
    pub uv: Vec2,
    /// The material at the hit.
    pub material: MaterialId,
    /// Distance along the ray.
    pub t: f32,
}

impl Scene {
    /// Loads a scene: a `.toml` scene file, or a `.gltf`/`.glb`/`.obj` model rendered with
    /// default settings (its first camera if it has one, else the automatic camera).
    pub fn load(path: &Path) -> Result<Scene> {
        Self::load_frame(path, None)
    }

    /// Loads frame `frame` of an animated `.toml` scene file (its `[animation]` keys
    /// evaluated at that frame, [`Animation`]); `None` is frame 0 of an animated file and the
    /// file itself otherwise. A frame asked of a still scene, or outside the animation's
    /// frames, is an error.
    pub fn load_frame(path: &Path, frame: Option<u32>) -> Result<Scene> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        let builder = match ext.as_str() {
            "toml" => file::load(path, frame)?,
            "gltf" | "glb" | "obj" if frame.is_some() => anyhow::bail!(
                "{}: a model file has no animation; frames need a .toml scene with [animation]",
                path.display()
            ),
            "gltf" | "glb" | "obj" => {
                let mut b = SceneBuilder::new();
                b.source(path);
                b.model(path, ibl_core::Mat4::IDENTITY, None)?;
                b
            }
            _ => anyhow::bail!(
                "{}: unknown scene type (expected a .toml scene file or a .gltf, .glb or .obj model)",
                path.display()
            ),
        };
        builder
            .build()
            .with_context(|| format!("{}: cannot build the scene", path.display()))
    }

    /// A scene from the text of a scene file, its relative paths resolved against
    /// `base_dir`; messages name it `(scene text)`.
    pub fn from_toml_str(text: &str, base_dir: &Path) -> Result<Scene> {
        let name = "(scene text)";
        let mut b = SceneBuilder::new();
        b.source(name);
        file::parse(text, base_dir, b, None)?
            .build()
            .with_context(|| format!("{name}: cannot build the scene"))
    }

    /// Triangle meshes, in world space.
    pub fn meshes(&self) -> &[Mesh] {
        &self.meshes
    }

    /// Analytic spheres, in world space.
    pub fn spheres(&self) -> &[SphereShape] {
        &self.spheres
    }

    /// Materials; meshes and spheres refer to them by index ([`MaterialId`]).
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// Textures referred to by materials.
    pub fn textures(&self) -> &[Texture] {
        &self.textures
    }

    /// The role of the objects made of material `m` (roles belong to materials, so that a
    /// hit's role is one load away; the scene file gives each object its own materials).
    #[inline]
    pub fn role(&self, m: MaterialId) -> Role {
        self.roles[m as usize]
    }

    /// Whether the scene has shadow catchers or holdouts.
    pub fn has_stand_ins(&self) -> bool {
        self.stand_ins.is_some()
    }

    /// Whether anything but the synthetic objects blocks `ray` within `[tmin, tmax]`: the
    /// catchers and holdouts alone (false in a scene without them).
    #[inline]
    pub fn occluded_by_stand_ins(&self, ray: &Ray) -> bool {
        self.stand_ins.as_ref().is_some_and(|a| a.occluded(ray))
    }

    /// The acceleration structure (for statistics and benchmarks).
    pub fn accel(&self) -> &Accel {
        &self.accel
    }

    /// World-space bounding sphere of the geometry.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        self.bounding_sphere
    }

    /// The smallest distance from a surface the ray queries resolve anywhere in this scene:
    /// 2·10⁻⁶ of its bounding radius, a lower bound of every [`SurfacePoint::p_error`].
    ///
    /// A point's own error bound covers its own primitive, but not a *neighbour's*: a
    /// triangle's test is only as precise as its vertices' distance from the ray origin
    /// allows, so next to a primitive as large as the scene (a ground or wall plane) a ray
    /// starting within ~10⁻⁷ of the scene size of it may be counted on its wrong side
    /// (tests/tests/occlusion.rs, base of a 10⁵-unit wall: AO 0.489 instead of 0.5 without the
    /// floor). The floor no longer grows with the scene's distance from the origin, as the old
    /// fixed epsilon did: that part is the point's own rounding, which `p_error` now bounds.
    pub fn offset_floor(&self) -> f32 {
        self.bounding_sphere.1 * 2e-6
    }

    /// Number of triangles in the scene.
    pub fn triangle_count(&self) -> usize {
        self.tri_owner.len()
    }

    /// The closest hit along `ray`, as a shading point.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<SurfacePoint> {
        let hit = self.accel.intersect(ray)?;
        Some(self.surface_point(ray, &hit))
    }

    /// Whether anything blocks `ray` within `[tmin, tmax]`.
    #[inline(always)]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.accel.occluded(ray)
    }

    /// `[self.occluded(a), self.occluded(b)]`, traced together (faster: the two traversals
    /// overlap their latencies).
    #[inline]
    pub fn occluded2(&self, a: &Ray, b: &Ray) -> [bool; 2] {
        self.accel.occluded2(a, b)
    }

    #[inline]
    fn surface_point(&self, ray: &Ray, hit: &Hit) -> SurfacePoint {
        let (p, p_error, mut ng, mut ns, uv, material) = match hit.prim {
            PrimRef::Triangle(i) => {
                let (m, t) = self.tri_owner[i as usize];
                let mesh = &self.meshes[m as usize];
                let v = mesh.triangle(t as usize);
                // One cross product gives both the normal and the area the error bound needs.
                let cross = (v[1] - v[0]).cross(v[2] - v[0]);
                let (p, p_error) = triangle_hit_point_with_area(&v, hit.b1, hit.b2, cross.length());
                let (ng, ns, uv, material) = mesh.shading(t as usize, cross, hit.b1, hit.b2);
                (p, p_error, ng, ns, uv, material)
            }
            PrimRef::Sphere(i) => {
                let s = &self.spheres[i as usize];
                let (p, p_error, n) = sphere_hit_point(s.center, s.radius, ray.at(hit.t));
                // Only a textured material reads uv: two inverse trig functions saved per hit.
                let uv = if self.materials[s.material as usize].is_textured() {
                    s.uv(n)
                } else {
                    Vec2::ZERO
                };
                (p, p_error, n, n, uv, s.material)
            }
        };
        // Surfaces are two-sided: face the normals toward the incoming ray.
        if ng.dot(ray.d) > 0.0 {
            ng = -ng;
        }
        if ns.dot(ng) < 0.0 {
            ns = -ns;
        }
        SurfacePoint {
            p,
            p_error: p_error.max(Vec3::splat(self.offset_floor())),
            ng,
            ns,
            uv,
            material,
            t: hit.t,
        }
    }
}
